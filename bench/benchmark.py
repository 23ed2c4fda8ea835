"""Simulator benchmark on the thesis's own switched cases (`make bench`; a script, never a test).

Per case: our simulator (``pipeline.control.simulate.simulate_switched``, its public API only) against
the best configuration of scipy's ``solve_ivp`` that a careful user would find, written on its
own code path (bench/baseline.py: events on xᵀSx or on its factors, J as an extra state, its
own Filippov sliding).

How the baseline's configuration is chosen, per case:

1. Reference J: ours at ``sliding_rtol=1e-13``, cross-checked against the baseline's most
   accurate set-ups (DOP853, LSODA and Radau at rtol 1e-13); their agreement is reported.
2. Search: every family (method × max_step × atol × kind of event) from the loosest rtol
   (1e-8) to the tightest (1e-13), stopping at the first rtol that passes — it is the
   family's fastest passing one. Passing means the same number of switches as the reference
   among those that matter (while |x| > 1e-6 |x0| along the motion), switch times within 1e-6 s,
   and J within 1e-10 relative of the reference. A run is stopped once it has used 5× the
   CPU time of the fastest passing run so far (at least 10 s): it cannot be the fastest.
3. Timing: ours and, per method, its passing set-up with the fewest right-hand-side
   evaluations (a deterministic stand-in for its fastest), warmed, then ``--repeats``
   times each, interleaved; the chosen baseline is the one with the smallest median CPU
   time, the other methods are its runner-ups (one over 10× the fastest is timed once).

The numbers other than times (J, errors, switches, which set-ups pass, each method's set-up)
are deterministic; which method is chosen depends on the timings. Writes reports/bench.md
(tables), reports/bench.csv (timed rows) and reports/bench_search.csv (every set-up tried).

Usage: python bench/benchmark.py [--repeats N] [--quick] [--case K ...]
"""
import os

# One thread everywhere, before numpy (or pipeline, which imports it) is first imported:
# these are 4 x 4 problems, and the helpers share the machine's cores.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import csv  # noqa: E402
import io  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from datetime import date  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))            # this checkout's pipeline/, not an installed one
sys.path.insert(1, str(ROOT / "bench"))

import numpy as np  # noqa: E402
import scipy  # noqa: E402

import baseline as bl  # noqa: E402
from pipeline.control import simulate as sim  # noqa: E402
from pipeline.control.design import lqr_gain, place_gain  # noqa: E402
from pipeline.io.model_file import load_models
from pipeline.io.values import read_toml# noqa: E402
from pipeline.control.switching import (santarelli_matrix, santarelli_vectors,  # noqa: E402
                                switching_matrix)

METHODS = ("LSODA", "DOP853", "RK45", "Radau", "BDF")     # roughly fastest first: prunes early
RTOLS = (1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13)
MAX_STEPS = (None, 0.05)      # 0.05 s: 1/40 of the ~2 s electromechanical period
ATOL_SCALES = (1.0, 1e-3)     # atol = scale × rtol × |x| at each segment's start
J_BAR = 1e-10                 # relative error of J that a configuration must meet
T_BAR = 1e-6                  # s, how far a switch time may be from the reference's
SIGNIFICANT = 1e-6            # switches count while |x| > this × |x0|
PRUNE = 5.0                   # a run past this × the fastest passing CPU time is stopped
SLOW = 10.0                   # a timed method over this × the fastest is timed once
MIN_BUDGET = 10.0             # s, CPU time every run may use
CROSS_CHECK = ("DOP853", "LSODA", "Radau")


@dataclass(frozen=True)
class Case:
    key: str
    title: str
    A1: np.ndarray
    A2: np.ndarray
    S: np.ndarray
    C: np.ndarray
    x0: np.ndarray
    t_end: float

    def args(self):
        return self.A1, self.A2, self.S, self.C, self.x0, self.t_end


def ch6_loops(models, loads, inp):
    loops = []
    for load in loads:
        B = models[load].input_column(inp)
        loops.append(models[load].A - B @ lqr_gain(models[load].A, B, np.eye(4), np.eye(1))[0])
    return loops


def cases():
    """The benchmark's four switched cases of the thesis."""
    out = []
    m = load_models(ROOT / "data/models/chapter4.toml")["coordinated_pss_deltaE"]
    K1 = lqr_gain(m.A, m.B, np.eye(4), np.eye(2))[0]
    # the pole list the thesis prints for its alternate design (§4.6), read from the data
    poles = [float(v) for e in read_toml(ROOT / "data/thesis/chapter4.toml")["vectors"]
             if e["id"] == "4.6/place_poles" for v in e["printed"]]
    K2 = place_gain(m.A, m.B, poles)
    A1, A2 = m.A - m.B @ K1, m.A - m.B @ K2
    out.append(Case("ch4", "ch4 coordinated PSS+δE, Alg. I (eig −1e4)", A1, A2,
                    santarelli_matrix(*santarelli_vectors(A2)), m.output_row("d_omega"),
                    np.array([0.0, 1.0, 0.0, 0.0]), 10.0))
    m = load_models(ROOT / "data/models/chapter5.toml")["normal"]
    loops = []
    for x in ("mB", "mE"):
        B = np.hstack([m.input_column("PSS"), m.input_column(x)])
        loops.append(m.A - B @ lqr_gain(m.A, B, np.eye(4), np.eye(2))[0])
    C = m.output_row("d_omega")
    out.append(Case("ch5", "ch5 PSS+mB / PSS+mE, Alg. II", *loops,
                    switching_matrix(*loops, C)[0], C, np.array([0.0, 1.0, 0.0, 0.0]), 30.0))
    m = load_models(ROOT / "data/models/chapter6.toml")
    C = m["light"].output_row("d_delta")
    loops = ch6_loops(m, ("light", "normal"), "mB")
    out.append(Case("ch6", "ch6 scenario 1, mB, Δδ (sliding)", *loops,
                    switching_matrix(*loops, C)[0], C, np.array([1.0, 0.0, 0.0, 0.0]), 30.0))
    # Long sliding: ch. 4's case over 20 s slides for 19.5 s (|x| stays above 1e-4 |x0|).
    # Not 30 s: after 29 s it leaves the surface at a time no two simulators agree on (ours
    # 29.09 s, solve_ivp 33.6–35.4 s by method: ill-conditioned, no fair reference). Not
    # ch. 6's δB loops, which slide for 29 s but reach |x| < 1e-6 |x0| within 6 s.
    ch4 = out[0]
    out.append(Case("ch4-long", "ch4 coordinated PSS+δE, Alg. I, 20 s (long sliding)",
                    ch4.A1, ch4.A2, ch4.S, ch4.C, ch4.x0, 20.0))
    return out


# ---------------------------------------------------------------------------------------------
# Checks against the reference

@dataclass
class Reference:
    J: float
    motion: object       # a baseline run close to the reference: |x(t)| along the motion
    limit: float         # switches at |x| ≤ limit are near x = 0 and are not compared
    times: list = None   # the reference's switch times that matter

    def matters(self, t):
        return self.motion.norm_at(t) > self.limit


@dataclass
class Check:
    J: float
    rel_err: float
    switches: int          # all switches of the run
    significant: int       # those that matter (|x| > 1e-6 |x0| along the reference motion)
    max_dt: float          # largest |Δt| against the reference's switches (nan: counts differ)

    @property
    def switches_ok(self):
        return self.max_dt <= T_BAR

    @property
    def passes(self):
        return self.switches_ok and self.rel_err <= J_BAR


def check(J, switch_times, ref):
    """J's error, and the switches that matter against the reference's."""
    times = [t for t in switch_times if ref.matters(t)]
    if len(times) == len(ref.times):
        dt = float(np.max(np.abs(np.subtract(times, ref.times)))) if times else 0.0
    else:
        dt = float("nan")
    return Check(J, abs(J - ref.J) / abs(ref.J), len(switch_times), len(times), dt)


# ---------------------------------------------------------------------------------------------
# The search

def run_baseline(case, cfg, budget):
    """(Check-able result or None, CPU seconds, status) of one baseline run."""
    t0 = time.process_time()
    try:
        run = bl.simulate(*case.args(), cfg, deadline=t0 + budget)
    except bl.TooSlow:
        return None, time.process_time() - t0, f"stopped after {budget:.1f} s CPU"
    except Exception as exc:                      # a failing set-up is a row, not a crash
        return None, time.process_time() - t0, f"error: {type(exc).__name__}: {exc}"
    return run, time.process_time() - t0, ""


def search(case, ref, quick):
    """Rows of every set-up tried, and the passing ones as (nfev, cpu, config) in search order."""
    rows, passing = [], []
    kinds = ["quadratic"] + (["factors"] if bl.factorize(case.S) is not None else [])
    rtols = RTOLS[::2] + RTOLS[-1:] if quick else RTOLS
    for method in METHODS:
        for max_step in MAX_STEPS[:1] if quick else MAX_STEPS:
            for atol_scale in ATOL_SCALES[:1] if quick else ATOL_SCALES:
                for events in kinds:
                    for rtol in rtols:
                        cfg = bl.Config(method, rtol, max_step, events, atol_scale)
                        best = min((c for _, c, _ in passing), default=None)
                        budget = max(MIN_BUDGET, PRUNE * best) if best else 30.0
                        run, cpu, status = run_baseline(case, cfg, budget)
                        row = {"case": case.key, "method": method, "rtol": rtol,
                               "atol_scale": atol_scale,
                               "max_step": "" if max_step is None else max_step,
                               "events": events, "cpu_s": cpu}
                        if run is None:
                            rows.append({**row, "status": status})
                            print(f"    {cfg.describe():78s} {status}", flush=True)
                            break                  # tighter rtols only take longer
                        c = check(run.J, run.switch_times, ref)
                        status = "pass" if c.passes else (
                            "J off" if c.switches_ok else "switches off")
                        rows.append({**row, "status": status, "J": c.J, "J_rel_err": c.rel_err,
                                     "switches": c.switches, "significant": c.significant,
                                     "max_switch_dt_s": c.max_dt, "nfev": run.nfev})
                        print(f"    {cfg.describe():78s} {cpu:7.3f} s  err {c.rel_err:.1e}  "
                              f"switches {c.significant}/{c.switches}  Δt {c.max_dt:.1e}  "
                              f"{status}", flush=True)
                        if c.passes:
                            passing.append((run.nfev, cpu, cfg))
                            break                  # the family's fastest passing rtol
    return rows, passing


# ---------------------------------------------------------------------------------------------
# Timing

def load1():
    return float(Path("/proc/loadavg").read_text().split()[0])


def time_interleaved(fns, repeats):
    """Median CPU and wall seconds of each function, the repeats interleaved across them.

    ``repeats`` maps each key of ``fns`` to its number of runs.
    """
    cpu = {k: [] for k in fns}
    wall = {k: [] for k in fns}
    for i in range(max(repeats.values())):
        for key, fn in fns.items():
            if i >= repeats[key]:
                continue
            c0, w0 = time.process_time(), time.perf_counter()
            fn()
            cpu[key].append(time.process_time() - c0)
            wall[key].append(time.perf_counter() - w0)
    return {k: (statistics.median(cpu[k]), statistics.median(wall[k])) for k in fns}


def machine_info():
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{model or platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
            f"Python {platform.python_version()}, numpy {np.__version__}, scipy "
            f"{scipy.__version__}; BLAS/OpenMP/numba threads 1")


# ---------------------------------------------------------------------------------------------

def fmt(x, spec):
    return "" if x is None or (isinstance(x, float) and np.isnan(x)) else format(x, spec)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats per method (median)")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 1 repeat, rtols 1e-8/1e-10/1e-12/1e-13, no fixed-step rows")
    ap.add_argument("--case", action="append", help="only these case keys (ch4, ch5, ch6, ...)")
    args = ap.parse_args()
    repeats = 1 if args.quick else args.repeats
    if repeats < 1:
        ap.error("--repeats must be at least 1")
    all_cases = cases()
    chosen_cases = [c for c in all_cases if not args.case or c.key in args.case]
    if args.case and len(chosen_cases) != len(set(args.case)):
        ap.error(f"unknown --case; known: {', '.join(c.key for c in all_cases)}")

    load_start = Path("/proc/loadavg").read_text().split()[:3]
    timed_rows, search_rows, cross_rows, summaries = [], [], [], []
    for case in chosen_cases:
        print(f"== {case.title}", flush=True)
        ours_ref = sim.simulate_switched(*case.args(), sliding_rtol=1e-13)
        # cross-check: the baseline's most accurate set-ups
        cross = {}
        for method in CROSS_CHECK:
            cfg = bl.Config(method, 1e-13, 0.05, "quadratic", 1e-3)
            run, cpu, status = run_baseline(case, cfg, 300.0)
            cross[method] = (cfg, run, cpu, status)
        done = [r for _, r, _, _ in cross.values() if r is not None]
        if not done:
            raise SystemExit(f"bench/benchmark.py: no cross-check run of case {case.key} "
                             "finished")
        closest = min(done, key=lambda r: abs(r.J - ours_ref.J))
        ref = Reference(ours_ref.J, closest, SIGNIFICANT * float(np.linalg.norm(case.x0)))
        ref.times = [t for t in ours_ref.switch_times if ref.matters(t)]
        for method, (cfg, run, cpu, status) in cross.items():
            c = check(run.J, run.switch_times, ref) if run is not None else None
            cross_rows.append((case, cfg, run, cpu, status, c))
            print(f"  cross-check {cfg.describe()}: " + (
                status if c is None else f"J {c.J:.15g} rel. diff {c.rel_err:.1e} "
                f"switches {c.significant}/{c.switches} Δt {c.max_dt:.1e}"), flush=True)
        print(f"  reference J {ref.J:.15g}, {len(ref.times)} switches at |x| > "
              f"{SIGNIFICANT:g}|x0| (of {ours_ref.n_switches})", flush=True)

        print("  search:", flush=True)
        rows, passing = search(case, ref, args.quick)
        search_rows += rows

        # timing: ours and each method's fastest passing set-up, warmed, interleaved
        ours = lambda: sim.simulate_switched(*case.args())
        fns = {"ours": ours}
        for method in METHODS:
            mine = [p for p in passing if p[2].method == method]
            if mine:    # fewest rhs evaluations (deterministic), the first in search order on ties
                cfg = min(mine, key=lambda p: p[0])[2]
                fns[cfg] = (lambda cfg=cfg: bl.simulate(*case.args(), cfg))
        results, warm = {}, {}
        for key, fn in fns.items():                             # warm-up, and the checked runs
            c0 = time.process_time()
            results[key] = fn()
            warm[key] = time.process_time() - c0
        fastest = min(warm.values())
        # a method over SLOW× the fastest is context, not a contender: timed once
        reps = {k: (1 if warm[k] > SLOW * fastest else repeats) for k in fns}
        load_before = load1()
        times = time_interleaved(fns, reps)
        load_after = load1()
        ours_cpu, ours_wall = times["ours"]
        entries = [("ours (exact)", "simulate_switched, sliding_rtol 1e-11 (default)", "ours")]
        entries += [(f"solve_ivp {cfg.method}" + (" (chosen)" if i == 0 else ""),
                     cfg.describe(), cfg)
                    for i, cfg in enumerate(sorted(
                        (k for k in fns if k != "ours"), key=lambda k: times[k][0]))]
        case_rows = []
        for label, config, key in entries:
            run = results[key]
            c = check(run.J, run.switch_times, ref)
            cpu, wall = times[key]
            case_rows.append({"case": case.key, "case_title": case.title, "method": label,
                              "configuration": config, "repeats": reps[key], "cpu_s": cpu,
                              "wall_s": wall, "cpu_ratio": cpu / ours_cpu,
                              "wall_ratio": wall / ours_wall, "J": c.J,
                              "J_rel_err": c.rel_err, "switches": c.switches,
                              "significant": c.significant, "max_switch_dt_s": c.max_dt,
                              "passes": c.passes, "load1_before": load_before,
                              "load1_after": load_after})
        if hasattr(sim, "simulate_fixed_step") and not args.quick:
            for h in (1e-4, 1e-5):          # the Simulink-like way, as context: one run each
                c0, w0 = time.process_time(), time.perf_counter()
                try:
                    fx = sim.simulate_fixed_step(*case.args(), h)
                except TypeError as exc:     # context only: a changed signature skips it
                    print(f"  fixed-step rows skipped: {exc}", flush=True)
                    break
                cpu, wall = time.process_time() - c0, time.perf_counter() - w0
                c = check(fx.J, [], ref)
                case_rows.append({"case": case.key, "case_title": case.title,
                                  "method": f"fixed step {h:g} s",
                                  "configuration": "σ frozen over each step (chatters)",
                                  "repeats": 1, "cpu_s": cpu, "wall_s": wall,
                                  "cpu_ratio": cpu / ours_cpu, "wall_ratio": wall / ours_wall,
                                  "J": c.J, "J_rel_err": c.rel_err, "switches": fx.n_switches,
                                  "significant": "", "max_switch_dt_s": float("nan"),
                                  "passes": False, "load1_before": load1(),
                                  "load1_after": load1()})
        for r in case_rows:
            print(f"  {r['method']:22s} {r['cpu_s']:8.3f} s CPU {r['wall_s']:8.3f} s wall  "
                  f"×{r['cpu_ratio']:6.2f}  J {r['J']:.13g}  err {r['J_rel_err']:.1e}  "
                  f"switches {r['switches']}  {r['configuration']}", flush=True)
        timed_rows += case_rows
        summaries.append((case, ref, ours_ref, passing))
    write_reports(timed_rows, search_rows, cross_rows, summaries, load_start, repeats, args)


def write_reports(timed_rows, search_rows, cross_rows, summaries, load_start, repeats, args):
    out = ROOT / "reports"
    out.mkdir(exist_ok=True)
    load_end = Path("/proc/loadavg").read_text().split()[:3]
    L = [f"# Simulator benchmark ({date.today()})", "",
         f"Machine: {machine_info()}. Load average (1/5/15 min) {' '.join(load_start)} at the "
         f"start, {' '.join(load_end)} at the end. Times: median of {repeats} "
         f"run{'s' if repeats > 1 else ''} (CPU time = `time.process_time`, wall = "
         f"`time.perf_counter`), the methods' repeats interleaved"
         + (" — **--quick smoke run**" if args.quick else "") + ". `make bench` "
         "(bench/benchmark.py; the baseline is bench/baseline.py).", "",
         f"A configuration passes when its J is within {J_BAR:g} (relative) of the reference "
         f"(ours at sliding_rtol 1e-13) and its switches while ‖x‖ > "
         f"{SIGNIFICANT:g}‖x0‖ match the reference's in number and within {T_BAR:g} s. "
         "The baseline is the fastest passing configuration of scipy's `solve_ivp` found by "
         "the search below; × ours is its time over ours (CPU and wall).", "",
         "| case | method | CPU (s) | wall (s) | × ours CPU | × ours wall | J | rel. error of J "
         "| switches | passes | load (1 min) |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in timed_rows:
        sw = str(r["switches"]) if r["significant"] in ("", r["switches"]) else (
            f"{r['switches']} ({r['significant']} while ‖x‖ > {SIGNIFICANT:g}‖x0‖)")
        L.append(f"| {r['case_title']} | {r['method']} | {r['cpu_s']:.3f} | {r['wall_s']:.3f} "
                 f"| {r['cpu_ratio']:.2f} | {r['wall_ratio']:.2f} | {r['J']:.12g} "
                 f"| {r['J_rel_err']:.1e} | {sw} | {'yes' if r['passes'] else 'no'} "
                 f"| {r['load1_before']:.2f} |")
    L += ["", "## Configurations", ""]
    for case, ref, ours_ref, passing in summaries:
        rows = [r for r in timed_rows
                if r["case"] == case.key and r["method"].startswith("solve_ivp")]
        x0 = " ".join(f"{v:g}" for v in case.x0)
        L.append(f"**{case.title}** (x0 = [{x0}], T = {case.t_end:g} s; reference J = "
                 f"{ref.J:.15g}; {len(ref.times)} switches while ‖x‖ > {SIGNIFICANT:g}‖x0‖, "
                 f"{ours_ref.n_switches} in all; sliding "
                 f"{sum(b - a for a, b in ours_ref.sliding_intervals):.2f} s of "
                 f"{case.t_end:g} s).")
        if not rows:
            L.append("- no configuration of solve_ivp passed.")
        for r in rows:
            L.append(f"- {'chosen' if r['method'].endswith('(chosen)') else 'runner-up'}: "
                     f"{r['configuration']} — {r['cpu_s']:.3f} s CPU "
                     f"({r['cpu_ratio']:.2f}× ours), J error {r['J_rel_err']:.1e}.")
        tried = {r["method"] for r in rows}
        for method in METHODS:
            if not any(r.startswith(f"solve_ivp {method}") for r in tried):
                L.append(f"- {method}: no set-up passed within the search's limits.")
        L.append("")
    L += ["## Cross-check of the reference", "",
          "The baseline's most accurate set-ups (rtol 1e-13, atol 1e-16·‖x‖∞, max_step 0.05 s) "
          "against ours at sliding_rtol 1e-13.", "",
          "| case | baseline set-up | J | rel. difference | switches | max Δt (s) | CPU (s) |",
          "|---|---|---|---|---|---|---|"]
    for case, cfg, run, cpu, status, c in cross_rows:
        if c is None:
            L.append(f"| {case.key} | {cfg.describe()} | {status} | | | | {cpu:.2f} |")
        else:
            L.append(f"| {case.key} | {cfg.describe()} | {c.J:.15g} | {c.rel_err:.1e} | "
                     f"{c.significant}/{c.switches} | {fmt(c.max_dt, '.1e')} | {cpu:.2f} |")
    L += ["", "## Search", "",
          "Per family (method, max_step, atol, events) from the loosest rtol until one passes "
          f"(a run is stopped past {PRUNE:g}× the fastest passing CPU time so far, at least "
          f"{MIN_BUDGET:g} s). Single runs; CPU seconds. atol = scale × rtol × ‖x‖∞ at each "
          "segment's start; switches: those while ‖x‖ > 1e-6‖x0‖ / all.", "",
          "| case | method | rtol | atol scale | max_step | events | CPU (s) | rhs evaluations "
          "| rel. error of J | switches | max Δt (s) | status |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in search_rows:
        sw = f"{r['significant']}/{r['switches']}" if "switches" in r else ""
        L.append(f"| {r['case']} | {r['method']} | {r['rtol']:.0e} | {r['atol_scale']:g} | "
                 f"{r['max_step'] or 'none'} | {r['events']} | {r['cpu_s']:.3f} | "
                 f"{r.get('nfev', '')} | "
                 f"{fmt(r.get('J_rel_err'), '.1e')} | "
                 f"{sw} "
                 f"| {fmt(r.get('max_switch_dt_s'), '.1e')} | {r['status']} |")
    (out / "bench.md").write_text("\n".join(L) + "\n", encoding="utf-8")
    write_csv(out / "bench.csv", timed_rows)
    write_csv(out / "bench_search.csv", search_rows)
    print(f"written {out / 'bench.md'}, bench.csv, bench_search.csv")


def write_csv(path, rows):
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) and k.endswith(("_s", "ratio"))
                        else repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    path.write_text(buf.getvalue(), encoding="utf-8")


if __name__ == "__main__":
    main()
