"""The certified lower bound on J over every switching signal (see the package docstring)."""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import matrix_balance, solve_continuous_lyapunov

from pipeline.errors import SwitchingError

SOLVER = "CLARABEL"
U = np.finfo(float).eps / 2          # unit roundoff
MARGIN = 1e-9                        # the SDP's interior margin τ (on the normalised LMIs)
MARGINS = (1e-9, 1e-7, 1e-5, 1e-3)   # tried in turn when a solution fails the check
CENTRE_RADIUS = 1e3                  # the Chebyshev centre's box (normalised P)
EIG_FACTOR = 10.0                    # e_eig = EIG_FACTOR · n · u · ‖L‖_F


def _gamma(k):
    return k * U / (1 - k * U)


def cost_matrix(A, C):
    """``P`` with ``AᵀP + PA = −CᵀC`` (A Hurwitz): the loop's ``J = x₀ᵀPx₀`` over [0, ∞)."""
    A, C = np.asarray(A, float), np.atleast_2d(np.asarray(C, float))
    if not np.all(np.linalg.eigvals(A).real < 0):
        raise SwitchingError("cost_matrix needs a Hurwitz loop (J over [0, ∞) is infinite)")
    P = solve_continuous_lyapunov(A.T, -C.T @ C)
    return (P + P.T) / 2


def hurwitz_cost_matrices(As, C):
    """``{i: cost_matrix(Aᵢ, C)}`` for the Hurwitz loops among ``As`` (the others left out)."""
    Ps = {}
    for i, A in enumerate(As):
        try:
            Ps[i] = cost_matrix(A, C)
        except SwitchingError:
            pass
    return Ps


def single_J_infinite(A, C, x0):
    """One loop's ``∫₀^∞ yᵀy dt`` from x₀ (Lyapunov)."""
    x0 = np.asarray(x0, float)
    return float(x0 @ cost_matrix(A, C) @ x0)


def scaling(As):
    """Diagonal of powers of two balancing ``Σ|Aᵢ|`` (so ``D⁻¹AᵢD`` is exact in floats)."""
    M = sum(np.abs(np.asarray(A, float)) for A in As)
    _, (s, _) = matrix_balance(M, permute=False, separate=True)
    return np.asarray(s, float)


def _lmi(A, P, CtC):
    L = A.T @ P
    L = L + L.T + CtC
    return (L + L.T) / 2     # exact symmetrisation of an already symmetric sum


def _lmi_slack(A, P, C):
    """``λ_min(L̂) − (e_round + e_eig)``: ≥ 0 certifies ``AᵀP + PA + CᵀC ⪰ 0`` exactly."""
    n = A.shape[0]
    CtC = C.T @ C
    L = _lmi(A, P, CtC)
    lam = np.linalg.eigvalsh(L)[0]
    e_round = _gamma(n + 3) * (2 * np.linalg.norm(np.abs(A).T @ np.abs(P))
                               + 2 * np.linalg.norm(np.abs(C).T @ np.abs(C)))
    e_eig = EIG_FACTOR * n * U * np.linalg.norm(L)
    return float(lam - 1.0000001 * (e_round + e_eig))


def check_certificate(As, C, D, Pz):
    """True when ``(D⁻¹AᵢD)ᵀP̃ + P̃(D⁻¹AᵢD) + (CD)ᵀ(CD) ⪰ 0`` for every i, certified in floats.

    D must be powers of two (then the scaled matrices are exact)."""
    D = np.asarray(D, float)
    C = np.atleast_2d(np.asarray(C, float)) * D
    return all(_lmi_slack(np.asarray(A, float) * D / D[:, None], Pz, C) >= 0 for A in As)


@dataclass
class Bound:
    """A certified lower bound ``value ≤ J(x₀, σ)`` for every σ with x → 0.

    ``value``: certified; ``solver_value``: the SDP's optimum before back-off (not certified);
    ``D``, ``Pz``: the certificate (x = Dz, V = zᵀP̃z); ``delta``: the back-off used;
    ``slack``: the smallest certified LMI slack; ``status``: the solver's.
    """

    value: float
    solver_value: float
    D: np.ndarray
    Pz: np.ndarray
    delta: float
    slack: float
    status: str

    @property
    def P(self):
        """The certificate in x coordinates, ``D⁻ᵀP̃D⁻¹`` (rounded: recheck with Pz, D)."""
        return self.Pz / self.D[:, None] / self.D


def _scaled(As, C):
    D = scaling(As)
    Az = [np.asarray(A, float) * D / D[:, None] for A in As]
    Cz = np.atleast_2d(np.asarray(C, float)) * D
    return D, Az, Cz


def _solve(Az, Cz, z0=None, solver=SOLVER, margin=MARGIN, scs=True):
    """The normalised SDP: ``max ẑ₀ᵀP̂ẑ₀`` with ``L̂ᵢ ⪰ margin·I`` (or, without z0, the
    Chebyshev centre ``max t: L̂ᵢ ⪰ tI, −R·I ⪯ P̂ ⪯ R·I``, R = ``CENTRE_RADIUS``); returns
    ``P̃`` (z coordinates) and the status. The time scale a divides every Aᵢ: ``max ‖Aᵢ‖``
    first; where the solver fails or is inaccurate (stiff loops: ch. 4's −1e4 eigenvalue
    leaves the slow part at 1e-4 of the scale), its square root, twice that, its fourth
    root, 1; SCS last (``scs``: about 2 s on a stiff loop, where it rarely reaches
    "optimal")."""
    import cvxpy as cp
    n = Az[0].shape[0]
    top = max(np.linalg.norm(A, 2) for A in Az)
    CtC = Cz.T @ Cz
    q = max(np.linalg.norm(CtC, 2), 1e-300)
    status, fallback = "not solved", None
    scales = (top, np.sqrt(top), 2 * np.sqrt(top), top ** 0.25, 1.0)
    for a, name in [*((a, solver) for a in scales), *([(top, "SCS")] if scs else [])]:
        P = cp.Variable((n, n), symmetric=True)
        Ls = [(A / a).T @ P + P @ (A / a) + CtC / q for A in Az]
        if z0 is None:
            t = cp.Variable()
            cons = [L >> t * np.eye(n) for L in Ls] + [P << CENTRE_RADIUS * np.eye(n),
                                                       P >> -CENTRE_RADIUS * np.eye(n)]
            prob = cp.Problem(cp.Maximize(t), cons)
        else:
            zh = z0 / np.linalg.norm(z0)
            cons = [L >> margin * np.eye(n) for L in Ls]
            prob = cp.Problem(cp.Maximize(zh @ P @ zh), cons)
        kw = {"eps": 1e-10, "max_iters": 200000} if name == "SCS" else {}
        try:
            with warnings.catch_warnings():      # "may be inaccurate": the check decides
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=name, **kw)
        except cp.error.SolverError:
            status = f"{name} failed"
            continue
        status = prob.status
        if P.value is not None and status in ("optimal", "optimal_inaccurate"):
            Ph = (P.value + P.value.T) / 2 * q / a
            if status == "optimal":
                return Ph, status
            fallback = fallback or (Ph, status)      # an inaccurate answer only as a last resort
    return fallback or (None, status)


def lower_bound(As, C, x0, solver=SOLVER, strict=True, scs=True):
    """The certified best quadratic lower bound on ``J(x₀, σ)`` over all switching σ.

    Parameters
    ----------
    As : sequence of (n, n) arrays
        The closed loops (at least one Hurwitz, else the SDP is unbounded).
    C : (p, n) array
        Output; ``J = ∫₀^∞ yᵀy dt``.
    x0 : (n,) array
    scs : bool
        Try SCS when Clarabel gives no optimal answer at any time scale (slow; the answer
        is certified or rejected like any other).
    strict : bool
        Raise :class:`SwitchingError` when no P passes the check (default); otherwise return
        a Bound with ``value`` NaN and the solver's value.

    Returns
    -------
    Bound

    When the check fails at every margin, the LMIs usually have no interior: some Filippov
    combination ``(1 − γ)A₁ + γA₂`` has an equilibrium (or an imaginary-axis mode) with zero
    output (:func:`zero_output_equilibrium`), which forces ``vᵀLᵢ(P)v = 0`` exactly for
    every feasible P; no floating-point P can be certified then.
    """
    D, Az, Cz = _scaled(As, C)
    z0 = np.asarray(x0, float) / D
    best, P0, solver_value = None, None, None
    for margin in MARGINS:          # a larger interior margin when the check fails
        Pz, status = _solve(Az, Cz, z0, solver, margin, scs)
        if Pz is None:
            continue
        solver_value = float(z0 @ Pz @ z0) if solver_value is None else solver_value
        delta, P = 0.0, Pz
        slack = min(_lmi_slack(A, P, Cz) for A in Az)
        if slack < 0:
            if P0 is None:
                P0, status0 = _solve(Az, Cz, None, solver, scs=scs)
                if P0 is None or min(_lmi_slack(A, P0, Cz) for A in Az) < 0:
                    P0 = False
            if P0 is False:
                continue
            delta = 1e-12
            while True:
                P = (1 - delta) * Pz + delta * P0
                slack = min(_lmi_slack(A, P, Cz) for A in Az)
                if slack >= 0:
                    break
                delta = min(1.0, 4 * delta)
        value = float(z0 @ P @ z0)
        value -= _gamma(P.size + 2) * float(np.abs(z0) @ np.abs(P) @ np.abs(z0))
        if best is None or value > best.value:
            best = Bound(value, solver_value, D, P, delta, slack, status)
        if delta <= 1e-6:           # the back-off cost at most ~1e-6 of the value
            break
    if best is None:
        if strict:
            raise SwitchingError("the lower-bound SDP gave no certifiable P at any margin "
                                 f"{MARGINS}")
        return Bound(float("nan"), float("nan") if solver_value is None else solver_value,
                     D, None, float("nan"), float("nan"), "not certified")
    return best


def zero_output_equilibrium(A1, A2, C, samples=2001):
    """The Filippov combination ``A(γ) = (1 − γ)A₁ + γA₂`` (γ in [0, 1]) that is singular,
    if any (a sign change of ``det A(γ)``, refined by brentq), its null vector v and
    ``|Cv| / (‖C‖·|v|)``: (γ, v, ratio) or None. A ratio ≈ 0 means the motion can rest at
    x = v at no cost, so the bound's LMIs have no interior."""
    from scipy.optimize import brentq
    A1, A2 = np.asarray(A1, float), np.asarray(A2, float)
    C = np.atleast_2d(np.asarray(C, float))
    det = lambda g: np.linalg.det((1 - g) * A1 + g * A2)     # noqa: E731
    gs = np.linspace(0.0, 1.0, samples)
    ds = np.array([det(g) for g in gs])
    k = np.nonzero(np.sign(ds[:-1]) * np.sign(ds[1:]) < 0)[0]
    if not k.size:
        return None
    g = brentq(det, gs[k[0]], gs[k[0] + 1], xtol=1e-15)
    _, _, Vt = np.linalg.svd((1 - g) * A1 + g * A2)
    v = Vt[-1]
    return g, v, float(np.linalg.norm(C @ v) / np.linalg.norm(C))

