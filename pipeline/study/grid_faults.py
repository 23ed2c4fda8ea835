"""A grid study's fault runs on the nonlinear grid (``[[faults]]``, ``[nonlinear]``):
each pair's two loops, alone and switched by the SWCTRL model, through each fault, in
ANDES's time-domain simulation (:mod:`pipeline.physics.grid.faults`).

For every start point and fault: a run with no control, each loop alone, the switched
controller; per run J = ∫ y² dt (y the speed difference of two machines, the inter-area
swing), the inter-area mode's damping from a fitted decay of y, σ's switches, the largest
converter currents; and the CCT of each by bisection. The switching matrix of the fault
runs is Algorithm II's for that output, ``S = switching_matrix(A1, A2, C)`` with the pair's
closed loops (the study's other laws keep their own S).
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

from pipeline.control.switching import switching_matrix
from pipeline.runtime.parallel import in_parallel

__all__ = ["GridFaultResult", "run_grid_faults", "fault_findings", "report_faults"]

NO_CONTROL = "no control"
FIRM_R2 = 0.8          # a damping estimate whose decrement line explains less is called weak


@dataclass
class GridFaultResult:
    """Tables (pandas) and traces of a study's fault runs."""

    plan: object
    runs: object                   # one row per point, fault and system
    cct: object                    # one row per point, fault and system (None without)
    traces: dict                   # (point, fault) -> (t, {system: y})
    sigma: dict                    # (point, fault, pair) -> (sample time, σ) rows


def _laws(study, result, plan):
    """``{pair label: (master, alternate, law tuple)}`` for the fault runs."""
    from pipeline.physics.grid.faults import speed_difference_row
    out = {}
    for pair in study.pairs:
        d1, d2 = result.designs[pair.master], result.designs[pair.alternate]
        states = d1.point.states
        C = speed_difference_row(states, *plan.machines)[None, :]
        S = switching_matrix(d1.A_cl, d2.A_cl, C)[0]
        out[pair.label] = (pair.master, pair.alternate,
                           (tuple(states), d1.K, d2.K, S, tuple(d1.inputs), tuple(d2.inputs)))
    return out


def _make(plan, point, settings, fault):
    from pipeline.physics.grid.faults import fault_case
    from pipeline.physics.grid.scaling import scale
    load, gen = plan.loads[point]
    return fault_case(plan.case, plan.line, plan.device, fault, controller=plan.controller,
                      settings=settings, addfile=plan.addfile,
                      prepare=lambda s: scale(s, load, gen))


def _run_job(plan, point, settings, fault, law, mode):
    # module level: forked workers run it
    from pipeline.physics.grid.faults import run_fault
    ss = _make(plan, point, settings, fault)
    r = run_fault(ss, law, mode, plan.horizon, step=plan.step, machines=plan.machines,
                  fit_from=fault.t_fault + fault.duration + 1.0)
    t = np.linspace(0.0, plan.horizon, int(round(plan.horizon / plan.step)) + 1)
    y = np.interp(t, r.t, r.y, right=np.nan)
    return r, t, y


def _cct_job(plan, point, settings, fault, law, mode):
    from dataclasses import replace
    from pipeline.physics.grid.faults import critical_clearing_time
    make = lambda d: (_make(plan, point, settings, replace(fault, duration=d)),  # noqa: E731
                      fault.t_fault)
    return critical_clearing_time(make, law, mode, horizon=plan.cct_horizon, lo=0.0,
                                  hi=plan.cct_max, resolution=plan.cct_resolution,
                                  step=plan.step)


def run_grid_faults(study, result, progress=False):
    """Run the fault runs ``study.grid_faults`` asks for, with ``result``'s designs.

    Returns
    -------
    GridFaultResult
    """
    import pandas as pd
    from pipeline.physics.grid.faults import point_settings
    plan = study.grid_faults
    say = (lambda m: print(f"[{study.name}] {m}", file=sys.stderr, flush=True)) \
        if progress else (lambda m: None)
    laws = _laws(study, result, plan)
    systems = [(NO_CONTROL, "none", None, next(iter(laws.values()))[2], "off")]
    for label, (m, a, law) in laws.items():
        systems += [(m, "loop", label, law, "master"), (a, "loop", label, law, "alternate"),
                    (label, "switched", label, law, "switched")]
    seen, unique = set(), []
    for s in systems:                   # a loop in two pairs runs once
        if s[0] not in seen:
            seen.add(s[0])
            unique.append(s)
    settings = {p: point_settings(plan.case, plan.line, *plan.loads[p],
                                  mB=plan.device.get("mB", 0.05),
                                  Vdc=plan.device.get("Vdc", 2.0), addfile=plan.addfile)
                for p in plan.points}
    jobs = [(p, name, f, s) for p in plan.points for name, f in plan.faults for s in unique]
    say(f"{len(jobs)} fault runs on the nonlinear grid (ANDES)")
    runs = in_parallel(_run_job, [(plan, p, settings[p], f, s[3], s[4])
                                  for p, _, f, s in jobs], what="fault runs")
    ccts = None
    if plan.cct:
        say(f"{len(jobs)} CCT searches (bisection)")
        ccts = in_parallel(_cct_job, [(plan, p, settings[p], f, s[3], s[4])
                                      for p, _, f, s in jobs], what="CCT searches")
    rows, cct_rows, traces, sigma = [], [], {}, {}
    for k, (p, fname, f, s) in enumerate(jobs):
        r, t, y = runs[k]
        traces.setdefault((p, fname), (t, {}))[1][s[0]] = y
        if s[1] == "switched":
            sigma[(p, fname, s[0])] = r.sigma
        rows.append(_row(p, fname, f, s, r))
        if ccts is not None:
            lo, hi, n = ccts[k]
            cct_rows.append({"point": p, "fault": fname, "system": s[0], "kind": s[1],
                             "cct_s": lo, "unstable_at_s": hi if hi is not None else np.nan,
                             "bisection_runs": n, "judged_over_s": plan.cct_horizon,
                             "resolution_s": plan.cct_resolution})
    table = pd.DataFrame(rows)
    _ratio(table, laws)
    return GridFaultResult(plan, table, pd.DataFrame(cct_rows) if ccts is not None else None,
                           traces, sigma)


def _row(point, fault_name, fault, system, r):
    fit, dec = r.mode_fit or {}, r.decay or {}
    return {"point": point, "fault": fault_name, "system": system[0], "kind": system[1],
            "pair": system[2] or "", "stable": r.stable, "t_reached_s": r.t_reached,
            "J": r.J, "zeta": dec.get("zeta", np.nan), "f_hz": dec.get("f_hz", np.nan),
            "decrement_r2": dec.get("r2", np.nan), "extrema": dec.get("extrema", 0),
            "zeta_fit": fit.get("zeta", np.nan), "f_fit_hz": fit.get("f_hz", np.nan),
            "fit_r2": fit.get("r2", np.nan), "switches": r.switches,
            "max_iE_pu": r.max_iE, "max_iB_pu": r.max_iB, "limit_hits": r.limit_hits,
            "saturated_samples": r.saturated, "max_du_asked": r.du_max,
            "cpu_s": round(r.cpu_s, 1)}


def _ratio(table, laws):
    """J of each switched run over the smaller J of its pair's two loops (below 1: the
    switching helped), and ζ over the larger ζ of the two."""
    table["J / best loop"] = np.nan
    table["zeta - best loop"] = np.nan
    for label, (m, a, _) in laws.items():
        for (p, f), g in table.groupby(["point", "fault"], sort=False):
            loops = g[g.system.isin([m, a])]
            sw = g.index[g.system == label]
            if len(loops) == 2 and len(sw):
                table.loc[sw, "J / best loop"] = table.loc[sw, "J"] / loops.J.min()
                table.loc[sw, "zeta - best loop"] = table.loc[sw, "zeta"] - loops.zeta.max()


def fault_findings(faults):
    """Findings of the fault runs (Markdown bullets), every number from the tables."""
    t, plan = faults.runs, faults.plan
    lines = []
    for (p, f), g in t.groupby(["point", "fault"], sort=False):
        none = g[g.kind == "none"].zeta.iloc[0]
        for sw in g[g.kind == "switched"].to_dict("records"):
            loops = g[(g.pair == sw["pair"]) & (g.kind == "loop")].to_dict("records")
            best = max(r["zeta"] for r in loops)
            better = bool(sw["stable"] and math.isfinite(sw["zeta"]) and sw["zeta"] > best)
            verdict = ("damps the inter-area mode better than either loop alone" if better
                       else "does not damp the inter-area mode better than the better loop")
            r2 = min(r["decrement_r2"] for r in [sw, *loops])
            weak = (f"; a weak estimate: the decrement's R² is down to {r2:.2f} (< "
                    f"{FIRM_R2:g}), J is the firmer measure" if not r2 >= FIRM_R2 else "")
            lines.append(
                f"- **{f}** (from {p}): switching between "
                f"{' and '.join(r['system'] for r in loops)} {verdict} (log decrement of "
                f"ω_a − ω_b{weak}): ζ = {sw['zeta']:.3f} "
                "switched against " + ", ".join(f"{r['system']} {r['zeta']:.3f}" for r in loops)
                + f" ({NO_CONTROL}: {none:.3f}); J = {sw['J']:.3g}, "
                f"{sw['J / best loop']:.3f} × the better loop's; {sw['switches']} switches.")
        if faults.cct is not None:
            c = faults.cct[(faults.cct.point == p) & (faults.cct.fault == f)]
            lines.append(f"- CCT of **{f}** ({plan.cct_horizon:g} s judged after the fault, "
                         f"to {plan.cct_resolution * 1e3:g} ms): " + ", ".join(
                             f"{r['system']} {_cct(r)}" for r in c.to_dict("records")) + ".")
    hits = int(t.limit_hits.sum())
    lines.append(f"- Converter currents: at most {t.max_iE_pu.max():.2f} pu (shunt) and "
                 f"{t.max_iB_pu.max():.2f} pu (series) over all runs; "
                 + (f"{hits} samples found a current above its limit (that converter's Δu "
                    "held at 0 there)." if (plan.controller.IEmax or plan.controller.IBmax)
                    else "no current limit set (IEmax = IBmax = 0): reported, not enforced."))
    return "\n".join(lines)


def _cct(r):
    if not math.isfinite(r["unstable_at_s"]):
        return f"> {r['cct_s'] * 1e3:.0f} ms"
    return f"{r['cct_s'] * 1e3:.0f}–{r['unstable_at_s'] * 1e3:.0f} ms"


def report_faults(art, faults):
    """The fault runs' section of a study report: tables, the outputs and σ(t)."""
    from pipeline.present import figures
    plan, c = faults.plan, plan_text(faults.plan)
    art.report.heading("Through faults on the nonlinear grid")
    art.report.text(c)
    art.add_table("fault_runs", faults.runs, "Fault runs on the nonlinear grid (ANDES): J = "
                  "∫y² dt of y = ω_a − ω_b from t = 0 to the horizon, the inter-area swing's "
                  "damping ζ and frequency by its log decrement (zeta_fit, fit_r2: by a "
                  "one-mode fit), switches, the largest converter currents",
                  "pipeline.study.grid_faults.run_grid_faults", verdict_column="")
    if faults.cct is not None:
        art.add_table("fault_cct", faults.cct, "Critical clearing times by bisection (cct_s: "
                      "the longest duration seen stable; unstable_at_s: the shortest seen "
                      "unstable)", "pipeline.physics.grid.faults.critical_clearing_time",
                      verdict_column="")
    panels, t = [], None
    for (p, f), (t, curves) in faults.traces.items():
        panels.append((f"{f} (from {p})", "ω_a − ω_b",
                       {("switched " + k if k in _switched(faults) else k): v
                        for k, v in curves.items()}))
    if panels:
        art.add_figure("fault_speed_difference", figures.response_grid,
                       (panels, t, plan.horizon, "Speed difference through each fault", 1,
                        {"ω_a − ω_b": "pu"}),
                       "Inter-area swing y = ω_a − ω_b through each fault: no control, each "
                       "loop alone, switched", "pipeline.physics.grid.faults.run_fault")
    sig = [(f"{f} (from {p}), {pair}", s) for (p, f, pair), s in faults.sigma.items()]
    if sig:
        tg = np.linspace(0.0, plan.horizon, int(round(plan.horizon / plan.step)) + 1)
        art.add_figure("fault_sigma", figures.sigma_grid,
                       ([(name, _held(s, tg)) for name, s in sig], tg, plan.horizon,
                        "σ(t) of the switched controller (SWCTRL)"),
                       "Switching signal of the sampled switched controller through each "
                       "fault", "pipeline.physics.grid.controller_model")


def _switched(faults):
    return set(faults.runs.system[faults.runs.kind == "switched"])


def _held(samples, t):
    """σ held between samples, on the grid ``t``."""
    if len(samples) == 0:
        return np.ones_like(t)
    k = np.searchsorted(samples[:, 0], t, side="right") - 1
    return np.where(k >= 0, samples[np.clip(k, 0, None), 1], 1.0)


def plan_text(plan):
    c = plan.controller
    lim = ", ".join(f"|Δ{k}| ≤ {v:g}" for k, v in c.limits.items())
    return "\n".join([
        f"- Case {plan.case} with a {plan.kind.upper()} on {plan.line}; runs from "
        f"{', '.join(plan.points)}; ANDES's time-domain simulation (implicit trapezoid, "
        f"fixed step {plan.step:g} s) to {plan.horizon:g} s; the case's own line trips off.",
        "- Faults: " + "; ".join(f"**{n}**: {f.describe()}" for n, f in plan.faults) + ".",
        f"- Controller SWCTRL (an ANDES model of this package): samples the deviation of "
        f"all the loops' states every Ts = {c.Ts:g} s, σ by the sign of ΔxᵀSΔx (Algorithm "
        f"II's S for y = ω_{plan.machines[0]} − ω_{plan.machines[1]}), hysteresis band "
        f"{c.band:g}·ΔxᵀΔx, minimum dwell {c.dwell:g} s, holds Δu = −K_σΔx; {lim}; current "
        f"limits IEmax = {c.IEmax:g}, IBmax = {c.IBmax:g} pu (0: none).",
        "- Damping of the inter-area swing (zeta, used in the findings): the logarithmic "
        "decrement of y on [t_clear + 1 s, horizon]: the extrema of y about its linear trend "
        "(at least 0.56 s apart), a least-squares line through log|extremum| against time "
        "(slope σ; decrement_r2 its R²), the frequency from their spacing, ζ = −σ/|σ + jω|. "
        "Beside it (zeta_fit): a least-squares fit of c0 + c1·t + a·e^{σt}·cos(ωt + φ) with "
        "ω in 0.4–0.9 Hz; fit_r2 says how much of y that one mode explains (low where the "
        "limited control or other modes shape y).",
        f"- Stability (runs and CCT): ANDES's criterion, rotor-angle spread below 180° "
        f"(and the simulation converging) up to the horizon; CCT judged "
        f"{plan.cct_horizon:g} s after the fault's start, bisection from [0, "
        f"{plan.cct_max:g}] s to {plan.cct_resolution * 1e3:g} ms."])
