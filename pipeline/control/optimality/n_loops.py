"""Min-switching among N loops, sampled (modes exact, σ held over h)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.control.optimality.bound import cost_matrix


@dataclass
class SampledRun:
    """A sampled-data min-switching run among N loops: J over [0, T], the tail bound
    ``minᵢ x(T)ᵀPᵢx(T)``, the switches, and the step h."""

    J: float
    tail: float
    T: float
    h: float
    n_switches: int
    sigma: np.ndarray


def min_switching_sampled(As, C, x0, t_end, h):
    """Min-switching among N loops, σ held over each step of length h:
    ``σₖ = argminᵢ x(kh)ᵀPᵢx(kh)``, the state propagated exactly (``e^{Aᵢh}``) and J by
    Van Loan's ``W(h)`` per step, so the only error is the sampling of σ (a chattering step where the
    continuous law slides). Its size is measured, not assumed: :func:`min_switching_N` runs
    h, h/2, h/4 and reports the spread."""
    from pipeline.control.simulate import output_energy_matrix
    As = [np.asarray(A, float) for A in As]
    C = np.atleast_2d(np.asarray(C, float))
    Ps = [cost_matrix(A, C) for A in As]
    Q = C.T @ C
    steps = int(round(t_end / h))
    h = t_end / steps
    prop = [output_energy_matrix(A, Q, h) for A in As]          # (W(h), e^{Ah})
    x = np.asarray(x0, float).copy()
    J, sig = 0.0, np.empty(steps, int)
    for k in range(steps):
        i = int(np.argmin([x @ P @ x for P in Ps]))
        W, Phi = prop[i]
        J += float(x @ W @ x)
        x = Phi @ x
        sig[k] = i
    tail = min(float(x @ P @ x) for P in Ps)
    return SampledRun(J, tail, t_end, h, int(np.count_nonzero(np.diff(sig))), sig)


def min_switching_N(As, C, x0, t_end, h=1e-3):
    """Min-switching among N loops by :func:`min_switching_sampled` at h, h/2 and h/4.

    Returns ``(J, error, runs)``: J over [0, t_end] at h/4 plus its tail bound (so an
    estimate of J over [0, ∞) from above when the tail is small), and ``error`` the change
    from h/2 to h/4 (the sampling error; first order in h, so the error at h/4 is about that
    change)."""
    runs = [min_switching_sampled(As, C, x0, t_end, h / 2 ** k) for k in range(3)]
    return runs[-1].J + runs[-1].tail, abs(runs[-1].J - runs[-2].J), runs
