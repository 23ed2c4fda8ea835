"""What a study writes: its tables, figures, recording and report (no thesis columns).

The report opens with what was found (where switching lowered J), names the study file
and its SHA-256, then gives the set-up, the designs, the switching matrices and every run.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.present import figures
from pipeline.control import metrics
from pipeline.control.accuracy import FLAG_THRESHOLD
from pipeline.present.artifacts import Artifacts
from pipeline.runtime.outputs import OutputDir, writer
from pipeline.io.values import entity  # noqa: F401  (re-exported)
from pipeline.study import RunKey

SHOW_PAST_SETTLING = 1.5    # figures show 1.5 × the longest settling time of the pair's runs


def write_study(result, out, script="python -m pipeline study"):
    """Write a :class:`~pipeline.study.StudyResult` into ``out`` (path or OutputDir)."""
    study = result.study
    art = Artifacts(study.title or f"Study {study.name}", script, study.name)
    perf = result.performance()
    art.report.text(_provenance(study))
    art.report.heading("Findings")
    art.report.text(_findings(perf))
    faults = getattr(result, "faults", None)     # a grid study's fault runs, if any
    if faults is not None:
        from pipeline.study.grid_faults import fault_findings
        art.report.text(fault_findings(faults))
    flagged = perf[~(perf.J_rel_error_estimate <= FLAG_THRESHOLD)]
    if len(flagged):                # J less accurate than the threshold: said, not hidden
        art.report.text("\n".join(
            f"- **Accuracy flag:** {r.system}, {r.experiment}: J = {r.J:.6g} has an estimated "
            f"relative error {r.J_rel_error_estimate:.1e} > {FLAG_THRESHOLD:g} (route "
            f"{r.route}); trust it only to that." for r in flagged.itertuples()))
    art.report.heading("Set-up")
    art.report.text(_setup(study))
    art.report.heading("Designs")
    kalman = result.kalman_gains()
    art.add_table("gains", result.gains(), "Gains per loop and input (u = −Kx" +
                  ("; LQG loops: u = −Kx̂)" if len(kalman) else ")"),
                  "pipeline.study.design_loop", verdict_column="")
    if len(kalman):
        art.add_table("kalman_gains", kalman, "Kalman gains of the LQG loops (one column of "
                      "L per measured state; u = −Kx̂ with K above)",
                      "pipeline.control.design.kalman_gain", verdict_column="")
    eig = result.eigenvalues()
    of = "A − BK" + (" (LQG loops: lqg_loop's 2n x 2n matrix on [x; x̂])" if len(kalman) else "")
    art.add_figure("poles", figures.pole_map,
                   ({loop: (g["real"] + 1j * g["imag"]).to_numpy()
                     for loop, g in eig.groupby("loop", sort=False)},
                    "Closed-loop poles of every loop"),
                   "Pole map: the closed-loop eigenvalues of every loop (the table below "
                   "lists them)", f"numpy.linalg.eigvals of {of}")
    art.add_table("eigenvalues", eig, "Closed-loop eigenvalues",
                  f"numpy.linalg.eigvals of {of}", verdict_column="")
    art.add_table("switching_matrices", result.switching_matrices(),
                  "Switching matrix of each pair and experiment (Algorithm II: "
                  "S = −(A2ᵀT0 + T0A2 + CᵀC); Algorithm I: −sym(F1ᵀF2))",
                  "pipeline.control.switching", verdict_column="")
    art.report.heading("Runs")
    art.add_table("performance", perf, "J, Mp, Ts of every run; switches, sliding and "
                  "J relative to the better single loop for the switched runs",
                  "pipeline.study.run_study", verdict_column="")
    _figures(result, art)
    _recording(result, art)
    _optimality(result, art)
    if faults is not None:
        from pipeline.study.grid_faults import report_faults
        report_faults(art, faults)
    art.report.heading("Definitions")
    art.report.text("\n".join(f"- **{k}** — {v}" for k, v in metrics.DEFINITIONS.items()) +
                    "\n- **J / best loop** — the switched run's J divided by the smaller J "
                    "of its two loops run alone from the same start (below 1: switching "
                    "helped).\n- **J_rel_error_estimate**, **route** — J's estimated relative "
                    "error and the simulator's route for it (vanloan: block exponential and "
                    "doubling; stepped: balanced, no squaring past the step; dop853/ray: "
                    "sliding); above 1e-6 the run is flagged.\n- **Step disturbances** — Mp and Ts are measured on "
                    "y − y(T); J is ∫₀^T y² dt of y itself.")
    if not isinstance(out, OutputDir):
        out = OutputDir(out, writer("study", study.source) if study.source else None)
    return art.write(out, study.name)


def _optimality(result, art):
    """How far from optimal: the gap row of every pair and experiment whose motions tend
    to 0 (a step disturbance's do not: no finite J over [0, ∞))."""
    from pipeline.study.check import _disturbance_column, _output_row, _state_vector
    from pipeline.study.optimality import add_optimality_section
    study, cases = result.study, []
    for pair in study.pairs:
        d1, d2 = result.designs[pair.master], result.designs[pair.alternate]
        for e in study.experiments:
            if e.disturbance is not None and e.disturbance.kind == "step":
                continue
            x0 = _state_vector(study, e, d1.point)          # x(0+), as the runs start
            if e.disturbance is not None:                   # an impulse
                x0 = x0 + _disturbance_column(study, e, d1.point)
            cases.append(({"pair": pair.label, "experiment": e.name}, d1.A_cl, d2.A_cl,
                          d1.lift(_output_row(study, e, d1.point)), d1.lift(x0)))
    if not cases:
        return
    art.report.heading("How far from optimal")
    add_optimality_section(art, cases, study.horizon, "pairs × experiments of the study")


def _provenance(study):
    if study.source:
        return (f"**Study file:** `{study.source}` (SHA-256 `{study.sha256}`). "
                "Computed by this pipeline from that file alone; nothing here is compared "
                "with the thesis.")
    return "**Study built in Python** (no study file); nothing here is compared with the thesis."


def _findings(perf):
    sw = perf[perf.kind == "switched"]
    if sw.empty:
        return "No pairs to switch: single loops only."
    helped = sw[sw["J / best loop"] < 1.0]
    lines = [f"- Switching lowered J below both of its loops in **{len(helped)} of "
             f"{len(sw)}** switched runs."]
    finite = sw[np.isfinite(sw["J / best loop"].astype(float))]
    if len(finite) < len(sw):
        lines.append(f"- {len(sw) - len(finite)} of {len(sw)} switched runs have no finite "
                     "J / best loop (J is not a finite number, or both loops' J is 0): "
                     "see the performance table.")
    if not finite.empty:
        lines += _extremes(finite)
    sliding = sw[sw.sliding_time_s > 0]
    if len(sliding):
        lines.append(f"- {len(sliding)} of {len(sw)} switched runs slide along xᵀSx = 0 "
                     f"(in total {sliding.sliding_time_s.sum():.3g} s); "
                     f"{int(sw.switches.sum())} switches in all.")
    return "\n".join(lines)


def _extremes(sw):
    lines = []
    best = sw.loc[sw["J / best loop"].idxmin()]
    worst = sw.loc[sw["J / best loop"].idxmax()]
    lines.append(f"- Largest gain: {best.system}, {best.experiment}: J = {best.J:.6g}, "
                 f"{best['J / best loop']:.3f} × the better loop.")
    lines.append(f"- Smallest gain: {worst.system}, {worst.experiment}: J = {worst.J:.6g}, "
                 f"{worst['J / best loop']:.3f} × the better loop.")
    return lines


def _setup(study):
    lines = [f"- Horizon T = {study.horizon:g} s; law: {study.law.describe()}."]
    for p in study.points.values():
        lines.append(f"- Point **{p.name}**: states {', '.join(p.states)}; inputs "
                     f"{', '.join(p.inputs)}" + (f" ({p.location})" if p.location else "") + ".")
    for loop in study.loops:
        lines.append(f"- Loop **{loop.name}**: point {loop.point}, input "
                     f"{'+'.join(loop.inputs)}, {loop.method.describe()}.")
    for pair in study.pairs:
        law = f", law {pair.law.describe()}" if pair.law else ""
        lines.append(f"- Pair **{pair.label}**: master {pair.master}, alternate "
                     f"{pair.alternate}{law}.")
    for e in study.experiments:
        start = "x0 = 0" if e.x0 is None else f"x0 = {e.x0}"
        dist = f", {e.disturbance.describe()}" if e.disturbance else ""
        lines.append(f"- Experiment **{e.name}**: {start}{dist}, output {e.output}.")
    return "\n".join(lines)


def _figures(result, art):
    study = result.study
    for pair in study.pairs:
        t_show = _shown_window(result, pair)
        panels, sigmas, t = [], [], None
        for e in study.experiments:
            sw = result.runs[RunKey(pair.label, e.name, switched=True)]
            m = result.runs[RunKey(pair.master, e.name, pair=pair.label)]
            a = result.runs[RunKey(pair.alternate, e.name, pair=pair.label)]
            out = e.output if isinstance(e.output, str) else "y"
            panels.append((e.name, out, {f"{pair.master} (master)": m.y,
                                         f"{pair.alternate}": a.y, "switched": sw.y}))
            sigmas.append((e.name, sw.run.sigma(sw.t)))
            t = sw.t
        name = entity(pair.label)
        art.add_figure(f"response_{name}", figures.response_grid,
                       (panels, t, t_show, f"{pair.label}: single loops and switched", 2,
                        study.units),
                       f"Outputs of {pair.label}: master, alternate and the switched loop",
                       "pipeline.present.figures.response_grid")
        art.add_figure(f"sigma_{name}", figures.sigma_grid,
                       (sigmas, t, t_show, f"σ(t), {pair.label}"),
                       f"Switching signal of {pair.label} (sliding drawn as 1 + γ)",
                       "pipeline.control.simulate.Run.sigma")


def _shown_window(result, pair):
    """The time window the figures of a pair show: until its runs have settled."""
    ts = [r.metrics["Ts2"] for key, r in result.runs.items()
          if key.pair == pair.label or (key.switched and key.system == pair.label)]
    ts = [t for t in ts if np.isfinite(t)]
    longest = max(ts) if ts else result.study.horizon
    return min(result.study.horizon, max(1.0, SHOW_PAST_SETTLING * longest))


def _recording(result, art):
    """Per pair and experiment a tab: y of the switched run with its two loops run alone
    from the pair's start, running J, σ at its exact switching instants, xᵀSx and the
    states; the gains and switching matrices as one design document."""
    study = result.study
    art.recording.units.update(study.units)      # the study file's units label the curves
    for pair in study.pairs:
        states = list(result.designs[pair.master].states)
        window = _shown_window(result, pair)
        for e in study.experiments:
            loops = {f"{pair.master} (master)": result.runs[RunKey(pair.master, e.name,
                                                                  pair=pair.label)],
                     pair.alternate: result.runs[RunKey(pair.alternate, e.name,
                                                        pair=pair.label)]}
            out = e.output if isinstance(e.output, str) else "y"
            art.record_switched(f"/{entity(pair.label)}/{entity(e.name)}",
                                result.runs[RunKey(pair.label, e.name, switched=True)], loops,
                                (pair.label, f"{e.name} · {out}"), states,
                                S=result.laws[(pair.label, e.name)], window=window)
    by_point = {}
    for d in result.designs.values():
        by_point.setdefault(d.point.name, []).append(d)
    for point, designs in by_point.items():
        art.record_design(f"Gains on point {point} (u = −Kx)", {
            f"{d.name} · {inp} ({d.method.describe()})": d.K[i]
            for d in designs for i, inp in enumerate(d.inputs)}, designs[0].point.states)
    for pair in study.pairs:
        art.record_design(f"Switching matrices of {pair.label} ({pair.master} / "
                          f"{pair.alternate})", {
                              f"{e.name}": result.laws[(pair.label, e.name)]
                              for e in study.experiments},
                          result.designs[pair.master].states)
