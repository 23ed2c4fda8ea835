"""How far from optimal is a switching law? Certified lower bounds and better laws.

The problem (issue 20): closed loops ``dx/dt = Aᵢ x`` (i = 1…N), ``y = C x``,
``J(x₀, σ) = ∫₀^∞ yᵀy dt`` for any switching signal σ (Filippov sliding included) whose state
tends to 0. ``J*(x₀)`` is the infimum over σ.

**Lower bound.** Any symmetric P with ``Lᵢ(P) = AᵢᵀP + PAᵢ + CᵀC ⪰ 0`` for every i gives
``dV/dt ≥ −yᵀy`` for ``V = xᵀPx`` along every mode and (the LMIs being affine in Aᵢ) every
Filippov convex combination, so ``x₀ᵀPx₀ ≤ J(x₀, σ)`` whenever ``x(t) → 0``. P need not be
positive definite. :func:`lower_bound` computes the best such P for one x₀ as a semidefinite
program (cvxpy, the bundled Clarabel interior-point solver) and then *certifies* it:

1. Scaling, exact in floating point: ``x = D z`` with D diagonal of powers of two (scipy's
   ``matrix_balance`` of ``Σ|Aᵢ|``), so ``Ãᵢ = D⁻¹AᵢD``, ``C̃ = CD``, ``z₀ = D⁻¹x₀`` carry no
   rounding; the LMIs in z are congruent to those in x (Sylvester: same inertia), and
   ``z₀ᵀP̃z₀ = x₀ᵀPx₀``. The solver sees them further divided by ``‖Ãᵢ‖`` and ``‖C̃ᵀC̃‖`` (a
   positive scaling of each LMI) and the objective normalised by ``|z₀|²``.
2. The SDP asks for ``Lᵢ ⪰ τ·‖…‖ I`` with a small margin τ so its solution is interior.
3. Check: ``L̂ᵢ = fl(ÃᵢᵀP̃ + P̃Ãᵢ + C̃ᵀC̃)`` and ``λ_min(L̂ᵢ)`` by ``numpy.linalg.eigvalsh``
   must be at least ``e_round + e_eig``, where ``e_round = γ_{n+3}(2‖|Ãᵢ|ᵀ|P̃|‖_F +
   2‖|C̃|ᵀ|C̃|‖_F)`` bounds the rounding in forming L̂ᵢ (γ_k = ku/(1−ku), u = 2⁻⁵³) and
   ``e_eig = 10·n·u·‖L̂ᵢ‖_F`` the eigensolver's (backward stable: an O(n)·u·‖L‖ perturbation,
   Weyl). By Weyl's inequality the exact ``Lᵢ(P̃)`` is then positive semidefinite.
4. If the check fails, back off towards a strictly feasible ``P̃₀`` (the Chebyshev centre of
   the LMIs, ``max t: Lᵢ ⪰ tI``): ``P̃ ← (1−δ)P̃ + δP̃₀`` with δ = 10⁻¹², 4·10⁻¹², … until the
   check passes (λ_min is concave in P, so every larger δ keeps it).
5. The certified value is ``z₀ᵀP̃z₀`` rounded down by its own rounding bound.

The certificate is the pair (D, P̃): anyone can recheck it with :func:`check_certificate`.
The bound is a *quadratic* certificate (a common quadratic lower Lyapunov function); it can
be loose where J* is not quadratic in x₀, never wrong.

**Single loops over [0, ∞):** ``x₀ᵀPᵢx₀`` with ``AᵢᵀPᵢ + PᵢAᵢ = −CᵀC`` (:func:`cost_matrix`).

**Laws with a Lyapunov value.** Each law here has a V with ``dV/dt ≤ −yᵀy`` along its own
motion, so ``J ≤ V(x₀)`` (its guaranteed cost) and the tail of a finite-horizon run obeys
``∫_T^∞ yᵀy dt ≤ V(x(T))``: :func:`infinite_horizon_J` brackets J over [0, ∞) exactly that
way, doubling the horizon until the bracket is narrow.

* Algorithm II: ``V = xᵀT₀x`` (T₀ the master's cost matrix).
* Min-switching: σ = argminᵢ xᵀPᵢx, ``V = minᵢ xᵀPᵢx`` (:func:`min_switching_matrix`); for
  two loops the surface is ``xᵀ(P₁ − P₂)x = 0`` and ``S = P₁ − P₂`` is the simulator's rule.
  ``dV/dt = −yᵀy`` inside each region; while sliding, both fields push into the surface,
  which gives ``dV/dt < −yᵀy``. So it never does worse than the best single loop.
* Lyapunov–Metzler (Geromel & Colaneri 2006): Pᵢ ≻ 0 with ``AᵢᵀPᵢ + PᵢAᵢ + γ(Pⱼ − Pᵢ) +
  CᵀC ⪯ 0`` (two loops, the Metzler matrix with equal rates γ ≥ 0), the same argmin law, and
  the guaranteed cost ``minᵢ x₀ᵀPᵢx₀`` (:func:`lyapunov_metzler`); γ = 0 is min-switching.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import matrix_balance, solve_continuous_lyapunov

from pipeline.errors import SwitchingError

__all__ = ["cost_matrix", "single_J_infinite", "scaling", "lower_bound", "Bound",
           "check_certificate", "min_switching_matrix", "lyapunov_metzler", "MetzlerLaw",
           "infinite_horizon_J", "InfiniteJ", "SOLVER", "zero_output_equilibrium", "gap_row"]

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


def _solve(Az, Cz, z0=None, solver=SOLVER, margin=MARGIN):
    """The normalised SDP: ``max ẑ₀ᵀP̂ẑ₀`` with ``L̂ᵢ ⪰ margin·I`` (or, without z0, the
    Chebyshev centre ``max t: L̂ᵢ ⪰ tI, −R·I ⪯ P̂ ⪯ R·I``, R = ``CENTRE_RADIUS``); returns
    ``P̃`` (z coordinates) and the status. The time scale a divides every Aᵢ: ``max ‖Aᵢ‖``
    first; where the solver fails or is inaccurate (stiff loops: ch. 4's −1e4 eigenvalue
    leaves the slow part at 1e-4 of the scale), its square root, twice that, its fourth
    root, 1; SCS last."""
    import cvxpy as cp
    n = Az[0].shape[0]
    top = max(np.linalg.norm(A, 2) for A in Az)
    CtC = Cz.T @ Cz
    q = max(np.linalg.norm(CtC, 2), 1e-300)
    status, fallback = "not solved", None
    scales = (top, np.sqrt(top), 2 * np.sqrt(top), top ** 0.25, 1.0)
    for a, name in [*((a, solver) for a in scales), (top, "SCS")]:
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


def lower_bound(As, C, x0, solver=SOLVER, strict=True):
    """The certified best quadratic lower bound on ``J(x₀, σ)`` over all switching σ.

    Parameters
    ----------
    As : sequence of (n, n) arrays
        The closed loops (at least one Hurwitz, else the SDP is unbounded).
    C : (p, n) array
        Output; ``J = ∫₀^∞ yᵀy dt``.
    x0 : (n,) array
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
        Pz, status = _solve(Az, Cz, z0, solver, margin)
        if Pz is None:
            continue
        solver_value = float(z0 @ Pz @ z0) if solver_value is None else solver_value
        delta, P = 0.0, Pz
        slack = min(_lmi_slack(A, P, Cz) for A in Az)
        if slack < 0:
            if P0 is None:
                P0, status0 = _solve(Az, Cz, None, solver)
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


# -- laws ----------------------------------------------------------------------------------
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


ALG_I_HORIZONS = (1, 4, 8)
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
    Ps = {}
    for i, A in enumerate(As):
        try:
            Ps[i] = cost_matrix(A, C)
        except SwitchingError:
            pass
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


# -- J over [0, ∞) of a switched run --------------------------------------------------------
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


# -- N loops -------------------------------------------------------------------------------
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
    """Min-switching among N loops, σ held over each step of length h: ``σₖ = argminᵢ
    x(kh)ᵀPᵢx(kh)``, the state propagated exactly (``e^{Aᵢh}``) and J by Van Loan's
    ``W(h)`` per step, so the only error is the sampling of σ (a chattering step where the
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
