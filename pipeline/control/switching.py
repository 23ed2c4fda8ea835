"""Switching laws between two closed loops.

Algorithm II (Ch. 3, §3.4, Eq. 3.27): with the master loop ``A1`` Hurwitz, ``T0`` solves
``A1ᵀT0 + T0A1 = −CᵀC`` and the switching matrix is ``S = −(A2ᵀT0 + T0A2 + CᵀC)``; the law is
σ = 1 where ``xᵀSx ≤ 0`` and σ = 2 where ``xᵀSx > 0``. ``T0`` gives the master loop's cost:
``∫₀^∞ y² dt = x0ᵀ T0 x0``.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from pipeline.errors import SwitchingError


def is_hurwitz(A):
    """True when every eigenvalue of A has a negative real part."""
    return bool(np.all(np.linalg.eigvals(A).real < 0))


def output_gramian(A1, C):
    """``T0`` with ``A1ᵀT0 + T0A1 = −CᵀC`` (A1 must be Hurwitz)."""
    if not is_hurwitz(A1):
        worst = max(np.linalg.eigvals(A1), key=lambda z: z.real)
        raise SwitchingError(f"the master loop A1 is not Hurwitz (eigenvalue {worst:.6g}); "
                             "Algorithm II needs a stable A1")
    C = np.atleast_2d(C)
    T0 = solve_continuous_lyapunov(np.asarray(A1).T, -C.T @ C)
    return (T0 + T0.T) / 2


def switching_matrix(A1, A2, C):
    """Algorithm II's switching matrix.

    Parameters
    ----------
    A1 : array_like
        Master closed loop (Hurwitz), used where ``xᵀSx ≤ 0``.
    A2 : array_like
        Alternate closed loop (need not be stable), used where ``xᵀSx > 0``.
    C : array_like
        Output row(s) whose energy ``∫ y² dt`` the law lowers.

    Returns
    -------
    S : ndarray
        ``−(A2ᵀT0 + T0A2 + CᵀC)``, symmetric.
    T0 : ndarray
        The master loop's output Gramian.

    Examples
    --------
    An LQR loop as master, the same loop with three times the gain as alternate:

    >>> import numpy as np
    >>> from pipeline.control.design import lqr_gain, closed_loop
    >>> A = np.array([[0.0, 1.0], [-1.0, -0.1]])
    >>> B = np.array([[0.0], [1.0]])
    >>> K = lqr_gain(A, B, np.eye(2), np.eye(1))[0]
    >>> S, T0 = switching_matrix(closed_loop(A, B, K), closed_loop(A, B, 3 * K), [[1.0, 0.0]])
    >>> S.round(4)
    array([[0.5858, 1.1041],
           [1.1041, 1.3099]])
    """
    A2, C = np.asarray(A2, float), np.atleast_2d(C)
    T0 = output_gramian(A1, C)
    S = -(A2.T @ T0 + T0 @ A2 + C.T @ C)
    return (S + S.T) / 2, T0


def mode(x, S):
    """Algorithm II's rule: 1 if ``xᵀSx ≤ 0`` else 2."""
    x = np.asarray(x, float)
    return 1 if float(x @ S @ x) <= 0.0 else 2


def santarelli_vectors(A2, partner=-1.0, tol=1e-6):
    """Algorithm I's switching vectors F1, F2 (Ch. 3 §3.4 A; Santarelli's law).

    F1: the coefficients, in ascending powers of s, of the monic polynomial whose roots
    are the n − 1 stable eigenvalues of the alternate loop A2 ("multiply the left side
    eigenvalue polynomials … ascending powers of s"). F2: twice the coefficients of the
    same polynomial with the root ``partner`` (the stable mirror of the unstable
    eigenvalue, −1 for +1) divided out, padded with a 0. The text does not state F2; this
    rule reproduces both printed pairs (§4.2 and §4.6).

    Returns
    -------
    F1, F2 : ndarray (n,)
    """
    lam = np.linalg.eigvals(np.asarray(A2, float))
    n = lam.size
    stable = lam[lam.real < 0]
    if stable.size != n - 1:
        raise SwitchingError(f"Algorithm I needs A2 with n − 1 = {n - 1} stable eigenvalues; "
                             f"it has {stable.size}")
    if np.abs(stable.imag).max() > tol * max(1.0, np.abs(stable).max()):
        raise SwitchingError("Algorithm I needs the stable eigenvalues of A2 to be real")
    stable = np.sort(stable.real)
    k = int(np.argmin(np.abs(stable - partner)))
    if abs(stable[k] - partner) > tol * max(1.0, abs(partner)):
        raise SwitchingError(f"A2 has no stable eigenvalue at {partner:g} to pair with the "
                             "unstable one")
    F1 = np.poly(stable)[::-1]
    F2 = np.zeros(n)
    F2[:n - 1] = 2.0 * np.poly(np.delete(stable, k))[::-1]
    if np.linalg.matrix_rank(np.vstack([F1, F2])) < 2:
        raise SwitchingError("F1 and F2 are parallel: the law would use A1 only on F1 x = 0")
    return F1, F2


def santarelli_matrix(F1, F2):
    """The quadratic form of Algorithm I as our simulator's rule.

    Algorithm I (Eq. 3.26, sign convention u = −Kx): σ = 1 where ``x'F1'F2x > 0``, else 2.
    The simulator uses σ = 1 where ``xᵀMx ≤ 0``; ``M = −sym(F1ᵀF2)`` gives the same law
    except on the surface itself, where the motion is defined by Filippov's rule anyway.
    """
    F1, F2 = np.asarray(F1, float), np.asarray(F2, float)
    return -(np.outer(F1, F2) + np.outer(F2, F1)) / 2.0


def kept_poles_from_vectors(F1=None, F2=None, tol1=None, tol2=None, partner=-1.0):
    """The kept poles that printed Algorithm I vectors fix (the inverse of
    :func:`santarelli_vectors`).

    Santarelli's F1 holds the ascending coefficients of ``q(s)·(s − partner)`` and F2 twice
    those of ``q(s)`` (padded with a 0), where ``q`` is the monic polynomial of the n − 2
    stable eigenvalues of A2 that are not the partner: the poles the alternate loop keeps
    from the master loop. Given either vector or both, ``q`` is the weighted least-squares
    solution of these linear equations, each printed entry weighted by 1/its tolerance.

    Parameters
    ----------
    F1, F2 : array_like (n,), optional
        Printed vectors (at least one).
    tol1, tol2 : array_like (n,), optional
        Their tolerances (half a unit of each last printed digit); default 1.

    Returns
    -------
    poles : ndarray (n − 2,)
        Roots of ``q``, sorted by real part.
    q : ndarray (n − 1,)
        Ascending coefficients of ``q`` (the last is 1).
    residual : ndarray
        Each used entry's misfit divided by its tolerance (same order: F1 then F2).
    """
    if F1 is None and F2 is None:
        raise SwitchingError("kept_poles_from_vectors needs F1 or F2")
    n = len(F1 if F1 is not None else F2)
    rows, rhs, scale = [], [], []
    # unknowns: q_0 … q_{n−3}; q_{n−2} = 1 (monic)
    if F1 is not None:
        tol1 = np.ones(n) if tol1 is None else np.asarray(tol1, float)
        for k in range(n):               # coefficient of s^k in q(s)(s − partner)
            a = np.zeros(n - 2)
            const = 0.0
            for j, c in ((k - 1, 1.0), (k, -partner)):
                if 0 <= j < n - 2:
                    a[j] += c
                elif j == n - 2:
                    const += c
            rows.append(a), rhs.append(F1[k] - const), scale.append(tol1[k])
    if F2 is not None:
        tol2 = np.ones(n) if tol2 is None else np.asarray(tol2, float)
        for k in range(n):
            a = np.zeros(n - 2)
            const = 0.0
            if k < n - 2:
                a[k] = 2.0
            elif k == n - 2:
                const = 2.0
            rows.append(a), rhs.append(F2[k] - const), scale.append(tol2[k])
    M, y, w = np.array(rows), np.array(rhs, float), 1.0 / np.array(scale)
    sol = np.linalg.lstsq(M * w[:, None], y * w, rcond=None)[0]
    q = np.r_[sol, 1.0]
    poles = np.roots(q[::-1])
    return poles[np.argsort(poles.real)], q, (M @ sol - y) * w


def fit_gain_difference_form(S, dK, tol):
    """The best ``g`` with ``S ≈ −(ΔKᵀg + gᵀΔK)``: whether a printed Algorithm II matrix can
    come from a printed pair of gains at all.

    With ``A1 = A − BK1``, ``A2 = A − BK2`` and ``A1ᵀT0 + T0A1 = −CᵀC``, Algorithm II's
    ``S = −(A2ᵀT0 + T0A2 + CᵀC) = −(ΔKᵀg + gᵀΔK)`` with ``ΔK = K1 − K2`` and ``g = BᵀT0``,
    whatever A, B, the output C and hence T0 are. If no ``g`` reproduces the printed S, the
    printed S was not computed from these two gains.

    Parameters
    ----------
    S : array_like (n x n)
        Printed switching matrix.
    dK : array_like (m x n)
        ``K1 − K2``.
    tol : array_like (n x n) or float
        Tolerances of the printed entries.

    Returns
    -------
    g : ndarray (m x n)
    residual : ndarray (n x n)
        ``(fitted − printed) / tol``, entry by entry.
    """
    S, dK = np.asarray(S, float), np.atleast_2d(np.asarray(dK, float))
    tol = np.broadcast_to(np.asarray(tol, float), S.shape)
    m, n = dK.shape
    iu = np.triu_indices(n)

    def form(g):
        g = g.reshape(m, n)
        return -(dK.T @ g + g.T @ dK)

    # linear in g: build the matrix column by column, fit the upper triangle
    M = np.array([form(e)[iu] for e in np.eye(m * n)]).T / tol[iu][:, None]
    g = np.linalg.lstsq(M, S[iu] / tol[iu], rcond=None)[0]
    return g.reshape(m, n), (form(g) - S) / tol


def fit_master_gain(A, B, K2, outputs, printed, tol, K_start):
    """The master gain K1 whose Algorithm II matrices come closest to printed ones.

    Least squares over the entries of K1 (in units of each entry's tolerance) for one
    alternate gain K2 and several outputs, each with its printed S. Evidence of what the
    printed S matrices imply about the (unprinted) master loop; a fit, not a reading.

    Returns
    -------
    K1 : ndarray (m x n)
    residual : list of ndarray
        ``(S(K1) − printed) / tol`` per output.
    """
    from scipy.optimize import least_squares

    A, B = np.asarray(A, float), np.atleast_2d(np.asarray(B, float))
    K2, K0 = np.atleast_2d(K2), np.atleast_2d(np.asarray(K_start, float))
    printed = [np.asarray(p, float) for p in printed]
    tol = [np.broadcast_to(np.asarray(t, float), p.shape) for t, p in zip(tol, printed)]

    def residual(k):
        K1 = k.reshape(K0.shape)
        return [(switching_matrix(A - B @ K1, A - B @ K2, C)[0] - p) / t
                for C, p, t in zip(outputs, printed, tol)]

    scale = np.maximum(np.abs(K0.ravel()), 1e-12)
    sol = least_squares(lambda k: np.concatenate([r.ravel() for r in residual(k)]),
                        K0.ravel(), x_scale=scale, diff_step=1e-8, xtol=1e-15, ftol=1e-15,
                        gtol=1e-15, max_nfev=2000)
    return sol.x.reshape(K0.shape), residual(sol.x)
