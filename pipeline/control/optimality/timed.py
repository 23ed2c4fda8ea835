"""The best open-loop timed schedule: an upper bound on J* (few switches, exact cost)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.control.optimality.bound import cost_matrix, hurwitz_cost_matrices

TIMED_STARTS = {1: ((0.05,), (0.3,), (1.5,)),
                2: ((0.05, 0.3), (0.3, 0.3), (0.3, 1.5), (1.5, 0.3)),
                3: ((0.05, 0.3, 0.3), (0.3, 0.5, 0.3), (0.3, 1.5, 0.5), (1.0, 1.0, 1.0))}


@dataclass
class Timed:
    """An open-loop switching schedule from one x₀: ``modes[k]`` for ``durations[k]``, the
    last mode (Hurwitz) forever; ``J`` its exact cost over [0, ∞)."""

    J: float
    modes: tuple
    durations: tuple


def timed_cost(As, C, x0, modes, durations, Ps=None):
    """J over [0, ∞) of a schedule (Van Loan per stretch, Lyapunov for the last mode)."""
    from pipeline.control.simulate import output_energy_matrix
    C = np.atleast_2d(np.asarray(C, float))
    Q = C.T @ C
    x, J = np.asarray(x0, float), 0.0
    for m, t in zip(modes[:-1], durations):
        W, Phi = output_energy_matrix(np.asarray(As[m], float), Q, float(t))
        J += float(x @ W @ x)
        x = Phi @ x
    P = cost_matrix(As[modes[-1]], C) if Ps is None else Ps[modes[-1]]
    return J + float(x @ P @ x)


def _durations(log_t):
    """Durations from the optimiser's log-durations, kept in [e⁻³⁰, e⁷] s (≈ 1100 s: a
    longer stretch is a loop kept for good, and an unbounded one overflows)."""
    return np.exp(np.clip(log_t, -30.0, 7.0))


def best_timed_switching(As, C, x0, max_switches=3):
    """The best open-loop schedule with at most ``max_switches`` switches ending in a Hurwitz
    loop (Nelder–Mead on the log-durations from a few starts per mode sequence). Its J is
    that of one switching signal with x → 0, so it bounds J* from above: with the certified
    lower bound it brackets the optimum, telling a loose bound from a poor law."""
    import itertools

    from scipy.optimize import minimize
    C = np.atleast_2d(np.asarray(C, float))
    Ps = hurwitz_cost_matrices(As, C)
    best = None
    for i in Ps:
        J = float(np.asarray(x0) @ Ps[i] @ np.asarray(x0))
        if best is None or J < best.J:
            best = Timed(J, (i,), ())
    for k in range(1, max_switches + 1):
        for modes in itertools.product(range(len(As)), repeat=k + 1):
            if modes[-1] not in Ps or any(a == b for a, b in zip(modes, modes[1:])):
                continue
            f = lambda lt, m=modes: timed_cost(As, C, x0, m, _durations(lt), Ps)  # noqa: E731
            for start in TIMED_STARTS.get(k, (tuple([0.3] * k),)):
                r = minimize(f, np.log(start), method="Nelder-Mead",
                             options={"xatol": 1e-7, "fatol": 1e-13, "maxiter": 300 * k})
                if np.isfinite(r.fun) and r.fun < best.J:
                    best = Timed(float(r.fun), modes, tuple(_durations(r.x)))
    return best

