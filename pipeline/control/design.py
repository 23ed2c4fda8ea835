"""Controller design: LQR gains with named weighting rules, pole placement, Kalman gains.

Sign convention throughout: ``u = -K x``, closed loop ``A - B K`` (as ``control.lqr``).
The Riccati solver is pinned (``method="scipy"``) so results never depend on whether
slycot happens to be installed.
"""
from __future__ import annotations

import numpy as np

from pipeline.errors import DesignError

RICCATI_METHOD = "scipy"


def weights(rule, A, B, C=None, Q=None, R=None):
    """Weighting matrices ``(Q, R)`` of a named rule.

    Parameters
    ----------
    rule : {"bryson", "boudarel", "custom"}
        ``"bryson"``: Q = I, R = I — the identity weights the thesis calls Bryson's rule
        (Ch. 7, §7.2). ``"boudarel"``: Q = CᵀC, R = BᵀB (Ch. 7, §7.2). ``"custom"``: the
        given Q and R.
    A, B : array_like
        Plant matrices (sizes only, except Boudarel's R = BᵀB).
    C : array_like, optional
        Output matrix for Boudarel's rule.
    Q, R : array_like, optional
        Weights for the custom rule.
    """
    A, B = np.atleast_2d(A), np.atleast_2d(B)
    n, m = B.shape
    if rule == "bryson":
        return np.eye(n), np.eye(m)
    if rule == "boudarel":
        if C is None:
            raise DesignError("Boudarel's rule needs an output matrix C")
        C = np.atleast_2d(C)
        return C.T @ C, B.T @ B
    if rule == "custom":
        if Q is None or R is None:
            raise DesignError("the custom rule needs Q and R")
        return np.atleast_2d(np.asarray(Q, float)), np.atleast_2d(np.asarray(R, float))
    raise DesignError(f"unknown weighting rule {rule!r} (bryson, boudarel, custom)")


MAX_ENTRY = 1e12        # |entry| of A or B beyond which double precision cannot design


def check_magnitudes(A, B):
    """Refuse entries of ``A`` or ``B`` that are not finite or beyond :data:`MAX_ENTRY`:
    the eigenvalue and Riccati computations lose every digit there, and their messages
    (e.g. "not stabilizable") would point the wrong way."""
    for name, M in (("A", A), ("B", B)):
        M = np.asarray(M, float)
        if not np.all(np.isfinite(M)):
            raise DesignError(f"{name} has an entry that is not finite")
        big = float(np.abs(M).max()) if M.size else 0.0
        if big > MAX_ENTRY:
            i, j = np.unravel_index(int(np.abs(M).argmax()), M.shape)
            raise DesignError(f"{name}[{i}][{j}] = {M[i, j]:.3g}: entries beyond "
                              f"{MAX_ENTRY:.0e} cannot be designed with in double precision "
                              "(check the units)")


def check_weights(Q, R, n, m):
    """Q (n × n) symmetric positive semidefinite and R (m × m) symmetric positive definite."""
    Q, R = np.atleast_2d(np.asarray(Q, float)), np.atleast_2d(np.asarray(R, float))
    if Q.shape != (n, n) or R.shape != (m, m):
        raise DesignError(f"Q must be {n} x {n} and R {m} x {m} (Q is {Q.shape[0]} x "
                          f"{Q.shape[1]}, R is {R.shape[0]} x {R.shape[1]})")
    if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(R))):
        raise DesignError("Q and R must be finite")
    for name, M in (("Q", Q), ("R", R)):
        if not np.allclose(M, M.T, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(M).max())):
            raise DesignError(f"{name} must be symmetric")
    q, r = np.linalg.eigvalsh(Q).min(), np.linalg.eigvalsh(R).min()
    if q < -1e-9 * max(1.0, np.abs(Q).max()) or r <= 1e-14 * max(1.0, np.abs(R).max()):
        raise DesignError(f"Q must be positive semidefinite and R positive definite (the "
                          f"smallest eigenvalue of Q is {q:.3g}, of R {r:.3g})")


def _check_stabilizable(A, B):
    # PBH test on the closed right half plane.
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        if lam.real >= -1e-12:
            M = np.hstack([lam * np.eye(n) - A, B])
            if np.linalg.matrix_rank(M, tol=1e-9 * max(1.0, np.abs(M).max())) < n:
                raise DesignError(f"(A, B) is not stabilizable: mode {lam:.6g} is "
                                  "uncontrollable")


def lqr_gain(A, B, Q, R):
    """Optimal state-feedback gain of ``∫ xᵀQx + uᵀRu dt``.

    Returns
    -------
    K : ndarray (m x n)
        The gain, ``u = -K x``.
    P : ndarray (n x n)
        Riccati solution, ``AᵀP + PA − PBR⁻¹BᵀP + Q = 0``.
    E : ndarray
        Closed-loop eigenvalues of ``A − BK``.

    Raises
    ------
    DesignError
        If (A, B) is not stabilizable or the Riccati equation has no stabilizing solution.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[0.0, 1.0], [-1.0, -0.1]])
    >>> B = np.array([[0.0], [1.0]])
    >>> K, P, E = lqr_gain(A, B, np.eye(2), np.eye(1))
    >>> K.round(4)
    array([[0.4142, 1.2559]])
    >>> bool((E.real < 0).all())
    True
    """
    A, B = np.atleast_2d(np.asarray(A, float)), np.atleast_2d(np.asarray(B, float))
    check_magnitudes(A, B)
    check_weights(Q, R, A.shape[0], B.shape[1])
    _check_stabilizable(A, B)
    try:
        import control      # python-control: at first use (it imports scipy.signal, matplotlib)
        K, P, E = control.lqr(A, B, Q, R, method=RICCATI_METHOD)
    except Exception as exc:  # python-control raises several types here
        raise DesignError(f"LQR design failed: {exc}") from None
    return np.asarray(K), np.asarray(P), np.asarray(E)


def multistage_weights(stage, n, growth=10.0):
    """Stage weights of the multistage LQR: ``Q_i = diag(growth**(i−1), 1, …, 1)``, R = 1.

    Stage 1 is Bryson's Q = I; each later stage weighs the rotor angle (state 1) ten times
    more. Not stated in the thesis: this is the schedule that reproduces its printed
    4th-stage gains (see :func:`multistage_lqr_gains`).
    """
    q = np.ones(n)
    q[0] = growth ** (stage - 1)
    return np.diag(q), np.eye(1)


def multistage_lqr_gains(A, B, stages, growth=10.0):
    """Multistage LQR (R. K. Pandey, 2010), as reconstructed from Ch. 7 §7.2.

    The thesis prints only ``[k1, s, e] = lqr(A, B, Q, R)``, "Select A1 = A − B k1,
    A2 = A − B k2, A3 = A − B k3". Read literally: stage 1 is the Bryson LQR of (A, B);
    stage i+1 designs ``k_{i+1} = lqr(A_i, B, Q_{i+1}, R)`` on ``A_i = A − B k_i`` with the
    weights of :func:`multistage_weights`; the stage-i design is the gain ``k_i`` itself,
    applied to the plant (closed loop ``A − B k_i``). With 4 stages this reproduces the
    printed normal- and heavy-load gains to every digit; the printed light-load gain is
    instead ``lqr(A, B, Q_4, R)`` on the open-loop plant (see the chapter-7 report).
    Gains adding up over stages cannot reproduce them: a sum of stage gains is an
    open-loop LQR gain, and the printed normal/heavy gains fail the return-difference test.

    Returns
    -------
    list of ndarray
        ``[k_1, …, k_stages]``, each 1 x n.
    """
    A = np.asarray(A, float)
    out, A_i = [], A
    for i in range(1, stages + 1):
        Q, R = multistage_weights(i, A.shape[0], growth)
        k, _, _ = lqr_gain(A_i, B, Q, R)
        out.append(k)
        A_i = A - B @ k
    return out


def r_for_pair_real_part(A, B, Q, real_part, log10_range=(-3.0, 4.0), samples=141):
    """The scalar R for which ``lqr(A, B, Q, R)`` puts its oscillatory pair at a given real
    part (the damping the thesis prints for its §4.2 LQR loop).

    Scans ``log10 R`` on a grid and refines the first sign change with ``brentq``.
    Returns None when no R in the range does it.
    """
    from scipy.optimize import brentq

    def excess(log_r):
        _, _, E = lqr_gain(A, B, Q, np.atleast_2d(10.0 ** log_r))
        osc = E[np.abs(E.imag) > 1e-9]
        return (osc.real.max() - real_part) if osc.size else np.nan

    grid = np.linspace(*log10_range, samples)
    vals = [excess(g) for g in grid]
    for a, b, fa, fb in zip(grid, grid[1:], vals, vals[1:]):
        if np.isfinite(fa) and np.isfinite(fb) and fa * fb < 0:
            return 10.0 ** brentq(excess, a, b, xtol=1e-12)
    return None


def place_gain(A, B, poles):
    """Gain K with ``eig(A − BK) = poles`` (``control.place``, scipy's ``place_poles``)."""
    try:
        import control
        return np.asarray(control.place(A, B, poles))
    except Exception as exc:
        raise DesignError(f"pole placement failed: {exc}") from None


def kalman_gain(A, G, C, QN, RN):
    """Steady-state Kalman gain, as ``control.lqe`` / MATLAB ``lqe``: returns ``(L, P, E)``.

    ``A P + P Aᵀ − P Cᵀ RN⁻¹ C P + G QN Gᵀ = 0``, ``L = P Cᵀ RN⁻¹``, ``E = eig(A − L C)``.
    Solved with scipy's Riccati solver directly: python-control 0.10.2's ``lqe`` refuses
    some 1 x 1 noise intensities of this thesis as "not symmetric".
    """
    from scipy.linalg import solve_continuous_are
    A, G, C = (np.atleast_2d(np.asarray(M, float)) for M in (A, G, C))
    QN, RN = np.atleast_2d(QN), np.atleast_2d(RN)
    try:
        P = solve_continuous_are(A.T, C.T, G @ QN @ G.T, RN)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"Kalman design failed: {exc}") from None
    L = P @ C.T @ np.linalg.inv(RN)
    return L, P, np.linalg.eigvals(A - L @ C)


def closed_loop(A, B, K):
    """The closed-loop state matrix ``A − B K``."""
    return np.asarray(A) - np.asarray(B) @ np.asarray(K)


def lqg_loop(A, B, C, G, K, L):
    """The LQG loop on ``z = [x; x̂]`` and its noise input for ``[w; v]``.

    Plant ``dx = A x + B u + G w``, measurement ``y = C x + v``, Kalman filter
    ``dx̂ = A x̂ + B u + L (y − C x̂)``, control ``u = −K x̂``.

    Returns
    -------
    F : ndarray (2n x 2n)
    N : ndarray (2n x (q + p))
        Input matrix of the stacked noise ``[w; v]``.
    """
    A, B, C, G = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, G))
    K, L = np.atleast_2d(K), np.atleast_2d(L)
    n = A.shape[0]
    F = np.block([[A, -B @ K], [L @ C, A - B @ K - L @ C]])
    N = np.block([[G, np.zeros((n, L.shape[1]))], [np.zeros((n, G.shape[1])), L]])
    return F, N


def printed_half_width(value):
    """Half a unit of the last digit of a number as written in a data file (``-0.056`` →
    0.0005; an integral ``4591.0`` → 0.5, i.e. printed as an integer).

    For inputs whose file values keep exactly the printed digits (no trailing zeros lost).
    """
    from decimal import Decimal
    d = Decimal(repr(float(value))).normalize()
    return 0.5 * 10.0 ** min(d.as_tuple().exponent, 0)


def precision_box(values, mode="round"):
    """The interval of true values a printed number stands for.

    ``"round"``: within half a unit of the last printed digit. ``"chop"``: the print cut
    the digits off (truncation toward zero): ``|true|`` between ``|printed|`` and one unit
    more, on the printed side of zero.

    Returns
    -------
    lo, hi : ndarray
    """
    v = np.asarray(values, float)
    h = np.array([printed_half_width(x) for x in v.ravel()]).reshape(v.shape)
    h = np.where(v == 0, 0.0, h)                     # a printed 0 of an input stays 0
    if mode == "round":
        return v - h, v + h
    if mode == "chop":
        far = v + 2 * h * np.sign(v)
        return np.minimum(v, far), np.maximum(v, far)
    raise DesignError(f"unknown precision mode {mode!r} (round, chop)")


def fit_input_to_gains(A, lo, hi, designs, iterations=30):
    """The input column ``b`` within ``[lo, hi]`` whose LQR gains come closest to printed
    gains, in units of each gain entry's tolerance.

    Sequential bounded linear least squares: at each step the gains are linearized in the
    free entries of ``b`` (finite differences) and the convex bounded problem is solved
    exactly (``scipy.optimize.lsq_linear``), so a reported misfit is the box's best, not a
    local stop. Entries with ``lo == hi`` are fixed.

    Parameters
    ----------
    A : array_like (n x n)
    lo, hi : array_like (n,)
        The box (e.g. :func:`precision_box` of the printed column).
    designs : sequence of (Q, R, K_printed, K_tol)
        LQR weights and the printed gain (1 x n) each is compared with.

    Returns
    -------
    b : ndarray (n x 1)
    residual : ndarray
        ``(K(b) − K_printed) / K_tol`` of every design, concatenated.
    """
    from scipy.optimize import lsq_linear

    A = np.asarray(A, float)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    free = np.nonzero(hi > lo)[0]
    mid, half = (lo + hi) / 2, (hi - lo) / 2

    def col(u):
        b = mid.copy()
        b[free] += u * half[free]
        return b[:, None]

    def residual(u):
        b = col(u)
        return np.concatenate([((lqr_gain(A, b, Q, np.atleast_2d(R))[0] - np.atleast_2d(Kp))
                                / np.atleast_2d(t)).ravel() for Q, R, Kp, t in designs])

    u = np.zeros(free.size)
    r = residual(u)
    step = 1e-4
    for _ in range(iterations):
        J = np.array([(residual(u + step * e) - r) / step for e in np.eye(free.size)]).T
        new = lsq_linear(J, -r + J @ u, bounds=(-1.0, 1.0)).x
        r_new = residual(new)
        if r_new @ r_new >= r @ r - 1e-12 * max(1.0, r @ r):
            if r_new @ r_new < r @ r:
                u, r = new, r_new
            break
        u, r = new, r_new
    return col(u), r


def diagonal_q_for_gain(A, B, K, R):
    """Inverse LQR with a diagonal Q: the ``P`` and ``Q = diag(q)`` for which ``K`` is the
    LQR gain of ``(A, B, Q, R)``.

    Unknowns: the symmetric P and the diagonal of Q; equations ``BᵀP = RK`` and
    ``AᵀP + PA − KᵀRK + Q = 0`` — linear once K is fixed, solved by least squares. For a
    single input and n = 4 the system is square. The answer is an LQR design only if
    ``q ≥ 0`` and ``P > 0`` (check them); ``residual`` is the equations' misfit.

    Returns
    -------
    P : ndarray (n x n)
    q : ndarray (n,)
    residual : float
    """
    A, B = np.atleast_2d(np.asarray(A, float)), np.atleast_2d(np.asarray(B, float))
    K, R = np.atleast_2d(np.asarray(K, float)), np.atleast_2d(np.asarray(R, float))
    n = A.shape[0]
    idx = [(i, j) for i in range(n) for j in range(i, n)]

    def sym(x):
        M = np.zeros((n, n))
        for k, (i, j) in enumerate(idx):
            M[i, j] = M[j, i] = x[k]
        return M

    def equations(x):
        P, Q = sym(x[:len(idx)]), np.diag(x[len(idx):])
        ric = A.T @ P + P @ A + Q
        return np.r_[(B.T @ P).ravel(), [ric[i, j] for i, j in idx]]

    M = np.array([equations(e) for e in np.eye(len(idx) + n)]).T
    KRK = K.T @ R @ K
    rhs = np.r_[(R @ K).ravel(), [KRK[i, j] for i, j in idx]]
    x = np.linalg.lstsq(M, rhs, rcond=None)[0]
    return sym(x[:len(idx)]), x[len(idx):], float(np.linalg.norm(M @ x - rhs))
