"""Switching laws with a Lyapunov value: min-switching and Lyapunov–Metzler."""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from pipeline.control.optimality.bound import EIG_FACTOR, MARGIN, SOLVER, U, _gamma, cost_matrix
from pipeline.errors import SwitchingError


def min_switching_matrix(A1, A2, C):
    """Min-switching between two loops: ``S = P₁ − P₂`` (σ = 1 where ``xᵀSx ≤ 0``, i.e.
    where loop 1's cost-to-go is the smaller), and ``(P₁, P₂)``."""
    P1, P2 = cost_matrix(A1, C), cost_matrix(A2, C)
    S = P1 - P2
    return (S + S.T) / 2, (P1, P2)


@dataclass
class MetzlerLaw:
    """A Lyapunov–Metzler law: ``S = P₁ − P₂``, guaranteed ``J ≤ guaranteed`` from x₀."""

    S: np.ndarray
    Ps: tuple
    gamma: float
    guaranteed: float


def lyapunov_metzler(A1, A2, C, x0, gammas=None, solver=SOLVER):
    """The Lyapunov–Metzler law for two loops with the smallest guaranteed cost from x₀.

    For each γ of ``gammas`` (a line search; the conditions are bilinear in (γ, P)) and each
    i, minimise ``x₀ᵀPᵢx₀`` subject to Pᵢ ⪰ 0 and ``AₖᵀPₖ + PₖAₖ + γ(Pₗ − Pₖ) + CᵀC ⪯ 0``
    (k ≠ l); keep the best. γ = 0 (min-switching with the loops' own cost matrices, when both
    loops are Hurwitz) is always a candidate. Each solver answer is checked in floats as the
    lower bound is (:func:`_lmi_slack` on the negated LMIs and on P₁, P₂, so that
    ``−(AₖᵀPₖ + PₖAₖ + γ(Pₗ − Pₖ) + CᵀC) ⪰ 0`` and ``Pₖ ⪰ 0`` hold exactly) and γ rejected if
    it fails: the guaranteed cost is then certified (rounded up by its rounding bound).
    """
    import cvxpy as cp
    A1, A2 = np.asarray(A1, float), np.asarray(A2, float)
    C = np.atleast_2d(np.asarray(C, float))
    x0 = np.asarray(x0, float)
    CtC = C.T @ C
    n = A1.shape[0]
    gammas = np.r_[0.0, np.logspace(-3, 4, 22)] if gammas is None else gammas
    best = None
    try:
        S, Ps = min_switching_matrix(A1, A2, C)
        best = MetzlerLaw(S, Ps, 0.0, min(float(x0 @ P @ x0) for P in Ps))
    except SwitchingError:
        pass
    scale = max(np.linalg.norm(A1, 2), np.linalg.norm(A2, 2))
    # built once with γ a parameter: cvxpy compiles each problem once (DPP), not per γ
    gamma = cp.Parameter(nonneg=True)
    P1 = cp.Variable((n, n), symmetric=True)
    P2 = cp.Variable((n, n), symmetric=True)
    eye = np.eye(n)
    cons = [P1 >> MARGIN * eye, P2 >> MARGIN * eye,
            (A1.T @ P1 + P1 @ A1 + gamma * (P2 - P1) + CtC) / scale << -MARGIN * eye,
            (A2.T @ P2 + P2 @ A2 + gamma * (P1 - P2) + CtC) / scale << -MARGIN * eye]
    problems = [cp.Problem(cp.Minimize(x0 @ target @ x0), cons) for target in (P1, P2)]
    for g in gammas:
        if g == 0:
            continue
        gamma.value = float(g)
        for prob in problems:
            try:
                with warnings.catch_warnings():      # "may be inaccurate": checked below
                    warnings.simplefilter("ignore", UserWarning)
                    prob.solve(solver=solver)
            except cp.error.SolverError:
                continue
            if P1.value is None or prob.status != "optimal":
                continue
            Q1, Q2 = (P1.value + P1.value.T) / 2, (P2.value + P2.value.T) / 2
            if not _metzler_holds(A1, A2, Q1, Q2, g, C):
                continue
            value = min(float(x0 @ Q1 @ x0), float(x0 @ Q2 @ x0))
            value += _gamma(n * n + 2) * max(float(np.abs(x0) @ np.abs(Q) @ np.abs(x0))
                                             for Q in (Q1, Q2))
            if best is None or value < best.guaranteed:
                S = (Q1 - Q2 + (Q1 - Q2).T) / 2
                best = MetzlerLaw(S, (Q1, Q2), float(g), value)
    if best is None:
        raise SwitchingError("no Lyapunov–Metzler law found on the γ grid")
    return best


def _metzler_holds(A1, A2, Q1, Q2, g, C):
    """The Lyapunov–Metzler conditions for (Q1, Q2, γ), certified in floats: ``Qₖ ⪰ 0`` and
    ``−(AₖᵀQₖ + QₖAₖ + γ(Qₗ − Qₖ) + CᵀC) ⪰ 0`` with the rounding margins of
    :func:`_lmi_slack` (the γ terms' rounding added to them)."""
    n = A1.shape[0]
    CtC = C.T @ C
    for A, Qk, Ql in ((A1, Q1, Q2), (A2, Q2, Q1)):
        L = A.T @ Qk
        L = L + L.T + g * (Ql - Qk) + CtC
        L = -(L + L.T) / 2
        e_round = _gamma(n + 6) * (2 * np.linalg.norm(np.abs(A).T @ np.abs(Qk))
                                   + 2 * g * (np.linalg.norm(Ql) + np.linalg.norm(Qk))
                                   + 2 * np.linalg.norm(np.abs(C).T @ np.abs(C)))
        e_eig = EIG_FACTOR * n * U * np.linalg.norm(L)
        if np.linalg.eigvalsh(L)[0] < 1.0000001 * (e_round + e_eig):
            return False
        if np.linalg.eigvalsh(Qk)[0] < EIG_FACTOR * n * U * np.linalg.norm(Qk):
            return False
    return True

