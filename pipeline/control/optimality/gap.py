"""One row of the gap table: the bound, each loop, each law, the certified gaps."""
from __future__ import annotations

import numpy as np

from pipeline.control.optimality.bound import lower_bound, single_J_infinite, zero_output_equilibrium
from pipeline.control.optimality.horizon import infinite_horizon_J
from pipeline.control.optimality.laws import lyapunov_metzler, min_switching_matrix
from pipeline.control.optimality.timed import best_timed_switching
from pipeline.errors import SwitchingError

ALG_I_HORIZONS = (1, 4, 8)


def gap_row(A1, A2, C, x0, horizon, metzler=True, algorithm_I=None, **simulate_kw):
    """One row of the gap table for the pair (A1 master, A2): the certified bound, each loop
    over [0, ∞), Algorithm II and min-switching (J over the horizon and over [0, ∞)), the
    Lyapunov–Metzler law's guaranteed cost and J, the best law, the certified gaps
    ``(J − bound)/bound`` (J over [0, ∞), upper end of its bracket).

    ``algorithm_I``: Algorithm I's matrix (``santarelli_matrix``), where the thesis uses it.
    It has no Lyapunov value to bound its tail: its "J∞" is J over ``ALG_I_HORIZONS`` × the
    horizon, with ``I_tail`` the change from the previous multiple (an estimate, not a
    bracket)."""
    from pipeline.control.switching import switching_matrix
    A1, A2 = np.asarray(A1, float), np.asarray(A2, float)
    C, x0 = np.atleast_2d(np.asarray(C, float)), np.asarray(x0, float)
    b = lower_bound([A1, A2], C, x0, strict=False)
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
    if metzler:
        try:
            lm = lyapunov_metzler(A1, A2, C, x0)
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
    timed = best_timed_switching([A1, A2], C, x0)
    row["timed_J_inf"] = timed.J
    row["timed_schedule"] = " → ".join(
        [f"A{m + 1} {t:.3g} s" for m, t in zip(timed.modes, timed.durations)]
        + [f"A{timed.modes[-1] + 1} ∞"])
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
             "timed": row["timed_J_inf"]}
    best = min(cands, key=cands.get)
    row["best"], row["best_J_inf"] = best, cands[best]
    row["gap_II"] = (row["II_J_inf"] - b.value) / b.value
    if algorithm_I is not None:
        row["gap_I"] = (row["I_J_inf"] - b.value) / b.value
    row["gap_best"] = (cands[best] - b.value) / b.value
    return row

