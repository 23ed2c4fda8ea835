"""J over [0, ∞) of a switched run, bracketed by the law's Lyapunov value."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class InfiniteJ:
    """``J_T ≤ J over [0, ∞) ≤ J_T + tail``; ``T`` the horizon simulated; ``run`` its Run;
    ``J_start``: J over the first horizon tried (``t_start``, e.g. the thesis's)."""

    J_T: float
    tail: float
    T: float
    run: object
    J_start: float = float("nan")

    @property
    def J(self):
        """The bracket's midpoint (its half-width is ``tail / 2``)."""
        return self.J_T + self.tail / 2


def infinite_horizon_J(A1, A2, S, C, x0, value, t_start=30.0, rtol=1e-9, t_max=3000.0,
                       **simulate_kw):
    """Bracket the switched ``∫₀^∞ yᵀy dt`` of ``σ = 1 if xᵀSx ≤ 0 else 2``.

    ``value(x)``: the law's Lyapunov value (``dV/dt ≤ −yᵀy`` along its motion), so the tail
    past T is at most ``value(x(T))``. The horizon doubles from ``t_start`` until the tail is
    below ``rtol`` × J_T (or ``t_max``).
    """
    from pipeline.control.simulate import simulate_switched
    T = float(t_start)
    J_start = None
    while True:
        run = simulate_switched(A1, A2, S, C, x0, T, **simulate_kw)
        J_start = run.J if J_start is None else J_start
        xT = run.states(np.array([T]))[0]
        tail = max(float(value(xT)), 0.0)
        if tail <= rtol * max(run.J, 1e-300) or T >= t_max:
            return InfiniteJ(run.J, tail, T, run, J_start)
        T *= 2

