"""One row of the gap table: the bound, each loop, each law, the certified gaps."""
from __future__ import annotations

import numpy as np

from pipeline.control.optimality.bound import lower_bound, single_J_infinite, zero_output_equilibrium
from pipeline.control.optimality.horizon import infinite_horizon_J
from pipeline.control.optimality.laws import lyapunov_metzler, min_switching_matrix
from pipeline.control.optimality.timed import best_timed_switching
from pipeline.control.optimality.value_iteration import dp_infinite, dp_law, dp_run
from pipeline.errors import SwitchingError

ALG_I_HORIZONS = (1, 4, 8)
LM_GAMMAS = np.logspace(-2, 4, 7)            # the Lyapunov–Metzler line search's γ (and 0)
LM_GAMMAS_FULL = np.logspace(-3, 4, 22)      # the thorough search (``thorough=True``)
# The DP law prunes its quadratics on directions of the unit sphere in R^n; beyond this many
# states it takes minutes a row (52-state grid models), so it is left out and the row says so.
DP_MAX_STATES = 12
LM_MAX_STATES = 12    # the same for the Lyapunov–Metzler line search (an SDP with N n×n P's per γ)


def gap_row(A1, A2, C, x0, horizon, metzler=True, algorithm_I=None, thorough=False,
            dp=True, **simulate_kw):
    """One row of the gap table for the pair (A1 master, A2): the certified bound, each loop
    over [0, ∞), Algorithm II and min-switching (J over the horizon and over [0, ∞)), the
    Lyapunov–Metzler law's guaranteed cost and J, the best law, the certified gaps
    ``(J − bound)/bound`` (J over [0, ∞), upper end of its bracket).

    ``algorithm_I``: Algorithm I's matrix (``santarelli_matrix``), where the thesis uses it.
    It has no Lyapunov value to bound its tail: its "J∞" is J over ``ALG_I_HORIZONS`` × the
    horizon, with ``I_tail`` the change from the previous multiple (an estimate, not a
    bracket).

    ``dp``: the value-iteration law (:mod:`pipeline.control.optimality.value_iteration`), its
    J over [0, ∞) simulated exactly and its value V(x₀) (an achievable cost); not run on
    loops of more than ``DP_MAX_STATES`` states (the row's note says so); the
    Lyapunov–Metzler law likewise beyond ``LM_MAX_STATES``.
    ``thorough``: also the best timed open-loop schedule (≤ 3 switches, Nelder–Mead; about
    1 s a row) and the Lyapunov–Metzler search on 22 γ instead of 7."""
    from pipeline.control.switching import switching_matrix
    A1, A2 = np.asarray(A1, float), np.asarray(A2, float)
    C, x0 = np.atleast_2d(np.asarray(C, float)), np.asarray(x0, float)
    b = lower_bound([A1, A2], C, x0, strict=False, scs=thorough)
    row = {"bound": b.value, "bound_solver": b.solver_value, "backoff": b.delta}
    if not np.isfinite(b.value):
        z = zero_output_equilibrium(A1, A2, C)
        row["note"] = ("not certified: the LMIs have no interior (A(γ) singular at γ = "
                       f"{z[0]:.4g} with |Cv|/‖C‖ = {z[2]:.2g})" if z is not None else
                       "not certified")
    else:
        row["note"] = ""
    singles = {}
    for name, A in (("loop1", A1), ("loop2", A2)):
        try:
            singles[name] = single_J_infinite(A, C, x0)
        except SwitchingError:
            singles[name] = float("inf")
        row[f"{name}_J_inf"] = singles[name]
    laws = {}
    S, T0 = switching_matrix(A1, A2, C)
    laws["II"] = infinite_horizon_J(A1, A2, S, C, x0, lambda x: x @ T0 @ x, horizon,
                                    **simulate_kw)
    if np.isfinite(singles["loop2"]):
        S, (P1, P2) = min_switching_matrix(A1, A2, C)
        laws["min"] = infinite_horizon_J(A1, A2, S, C, x0,
                                         lambda x: min(x @ P1 @ x, x @ P2 @ x), horizon,
                                         **simulate_kw)
    if metzler and A1.shape[0] > LM_MAX_STATES:
        metzler = False
        row["note"] = "; ".join(filter(None, [row["note"], (
            f"Lyapunov–Metzler law not run: {A1.shape[0]} states > LM_MAX_STATES = "
            f"{LM_MAX_STATES}")]))
    if metzler:
        try:
            lm = lyapunov_metzler(A1, A2, C, x0, np.r_[0.0, LM_GAMMAS_FULL if thorough
                                                        else LM_GAMMAS])
        except SwitchingError:
            lm = None
        if lm is not None and lm.gamma > 0:
            Q1, Q2 = lm.Ps
            laws["LM"] = infinite_horizon_J(A1, A2, lm.S, C, x0,
                                            lambda x: min(x @ Q1 @ x, x @ Q2 @ x), horizon,
                                            **simulate_kw)
        row["LM_gamma"] = lm.gamma if lm is not None else float("nan")
        row["LM_guaranteed"] = lm.guaranteed if lm is not None else float("nan")
    if algorithm_I is not None:
        from pipeline.control.simulate import simulate_switched
        Js = [simulate_switched(A1, A2, algorithm_I, C, x0, k * horizon, **simulate_kw).J
              for k in ALG_I_HORIZONS]
        row["I_J_horizon"], row["I_J_inf"], row["I_tail"] = Js[0], Js[-1], Js[-1] - Js[-2]
        laws["I"] = None
    if thorough:
        timed = best_timed_switching([A1, A2], C, x0)
        row["timed_J_inf"] = timed.J
        row["timed_schedule"] = " → ".join(
            [f"A{m + 1} {t:.3g} s" for m, t in zip(timed.modes, timed.durations)]
            + [f"A{timed.modes[-1] + 1} ∞"])
    if dp and A1.shape[0] > DP_MAX_STATES:
        row["note"] = "; ".join(filter(None, [row["note"], (
            f"DP law not run: {A1.shape[0]} states > DP_MAX_STATES = {DP_MAX_STATES}")]))
    elif dp:
        row.update(_dp_columns(A1, A2, C, x0, horizon, thorough))
    stuck = [f"{name}: x ↛ 0 by t = {r.T:g} s (tail bound {r.tail:.3g}: the lower bound "
             "does not apply)" for name, r in laws.items()
             if r is not None and r.tail > 1e-6 * max(r.J_T, 1e-300)]
    row["note"] = "; ".join(filter(None, [row["note"], *stuck]))
    for name in ("II", "min", "LM"):
        r = laws.get(name)
        row[f"{name}_J_horizon"] = r.J_start if r else float("nan")
        row[f"{name}_J_inf"] = r.J_T + r.tail if r else float("nan")
        row[f"{name}_tail"] = r.tail if r else float("nan")
    if "LM" not in laws and "min" in laws and metzler:     # γ = 0: the LM law is min-switching
        row["LM_J_inf"] = row["min_J_inf"]
    cands = {**{k: row[f"{k}_J_inf"] for k in laws if np.isfinite(row[f"{k}_J_inf"])},
             "loop1": singles["loop1"], "loop2": singles["loop2"],      # ties: the laws
             **{k: row[f"{k}_J_inf"] for k in ("DP", "timed") if f"{k}_J_inf" in row}}
    best = min(cands, key=cands.get)
    row["best"], row["best_J_inf"] = best, cands[best]
    row["found_by"] = _found_by(best, row)
    row["gap_II"] = (row["II_J_inf"] - b.value) / b.value
    if algorithm_I is not None:
        row["gap_I"] = (row["I_J_inf"] - b.value) / b.value
    row["gap_best"] = (cands[best] - b.value) / b.value
    if "DP_J_inf" in row:
        row["gap_DP"] = (row["DP_J_inf"] - b.value) / b.value
    return row



def _dp_columns(A1, A2, C, x0, horizon, thorough=False):
    """The value-iteration law from x₀: V(x₀), J over the horizon and over [0, ∞) of its own
    exact motion, and its convergence (one residual per step)."""
    law = (dp_law([A1, A2], C, [x0], horizon, relaxed=(0.25, 0.5, 0.75), motion_points=40)
           if thorough else dp_law([A1, A2], C, [x0], horizon))
    start = dp_run(law, x0, horizon)
    r = start if start.exact or start.tail <= 1e-9 * start.J else dp_infinite(law, x0,
                                                                                2 * horizon)
    return {"DP_value": law.value(x0), "DP_J_horizon": start.J, "DP_J_inf": r.J_inf,
            "DP_tail": r.tail, "DP_steps": len(law.residuals), "DP_quadratics": len(law.Ps),
            "DP_switches": r.run.n_switches, "DP_describe": law.describe(),
            "DP_residuals": law.residuals}


def _found_by(best, row):
    """How the best J of the row was found (the method, so a cheaper search says so)."""
    return {"DP": row.get("DP_describe", ""),
            "timed": "Nelder–Mead over open-loop schedules with ≤ 3 switches",
            "LM": f"Lyapunov–Metzler SDP, γ = {row.get('LM_gamma', float('nan')):.3g} on a grid",
            "min": "min-switching (closed form)", "II": "Algorithm II (closed form)",
            "loop1": "a single loop (Lyapunov)", "loop2": "a single loop (Lyapunov)"}.get(best, best)
