"""Compiled kernels (numba) of the exact switched simulator :mod:`pipeline.control.simulate`.

The loops that dominate a switched run, compiled once per fresh clone (``cache=True``: the
cache sits beside this module; about 20 s of CPU the first time, then a fraction of a second
to load):

* :func:`first_exit` — the event scanner: the first time ``g = xᵀSx`` leaves a mode's region,
  with the grid, Hermite dip screen and ``brentq`` refinement of the Python reference
  (``simulate._Scanner``) step by step, and a Padé expm of its own (:func:`expm`).
* :func:`slide` — a Filippov sliding motion, integrated by scipy's DOP853 (its tableau, error
  estimator, step-size rules and dense output) on ``z = [x, J]``; exits are located by
  ``brentq`` on the dense output of the exit functions, like scipy's terminal events. Where
  it departs from ``solve_ivp(method="DOP853")``, on purpose: γ is not clipped inside a step
  (:func:`weight`), the state is put back on its level of g after each step, and atol
  follows |x| (comments at each). It also stops where the direction has stopped turning
  (a candidate for the closed-form tail, ``simulate.fixed_direction``).
* :func:`output_energy_matrix` — ``simulate.output_energy_matrix``'s algorithm, per mode piece.
* :func:`fixed_step` — the Simulink-like frozen-mode loop.

The tolerances live in :mod:`pipeline.control.tolerances` (compiled code reads them as
constants; :mod:`pipeline.control.simulate` imports them from there without importing numba).
"""
from __future__ import annotations

import math

import numpy as np

from pipeline.runtime.jit_cache import ensure_cache

_CACHE = ensure_cache(__file__)    # False: no writable cache folder (said in one line)

from numba import njit, vectorize  # noqa: E402  (after ensure_cache sets NUMBA_CACHE_DIR)
# scipy's own DOP853 tableau (the lock pins scipy): the kernel must step exactly like it
from scipy.integrate._ivp import dop853_coefficients as _dop

from pipeline.control.tolerances import (STEP_FRACTION, MAX_STEP, BLOCK, LIVE, DEAD_BAND,
                                         DIP_LEVEL, MAX_EIGVEC_COND, MODAL_FLOOR,
                                         REFINE_POINTS, REFINE_XTOL, TINY, PUSH_TOL,
                                         ON_SURFACE, MIN_PIECE, SLIDING_ATOL, DIRECTION_TOL,
                                         SETTLE_WINDOW, OFFSET_GROWTH, MAX_SLIDE_STEPS,
                                         EXIT_PROBES, REACHED_END, EXIT_TO_MODE1,
                                         EXIT_TO_MODE2, DIRECTION_SETTLED, STEP_TOO_SMALL,
                                         TOO_MANY_STEPS)  # noqa: F401

# compiled once per clone (cached beside this module); float division as in C and numpy
# (x/0 is ±inf or NaN, as scipy's C brentq expects), not Python's ZeroDivisionError
_jit = njit(cache=_CACHE, error_model="numpy")

# DOP853 (Hairer's) as scipy.integrate.DOP853; the field is autonomous, so no stage times
_NS = _dop.N_STAGES
_A = np.ascontiguousarray(_dop.A[:_NS, :_NS])
_B = np.ascontiguousarray(_dop.B)
_E3 = np.ascontiguousarray(_dop.E3)
_E5 = np.ascontiguousarray(_dop.E5)
_D = np.ascontiguousarray(_dop.D)
_A_EXTRA = np.ascontiguousarray(_dop.A[_NS + 1:])
_NSE = _dop.N_STAGES_EXTENDED
_POWER = _dop.INTERPOLATOR_POWER
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0      # scipy's rk.py
ERROR_EXPONENT = -1.0 / (7 + 1)                      # DOP853's error estimator is order 7
EPS = np.finfo(float).eps



@_jit
def weight(d1, d2, clip):
    """Filippov's γ from ``dᵢ = xᵀS Aᵢ x`` (half of dg/dt under mode i): the one formula.

    ``γ = d1 / (d1 − d2)`` makes ``xᵀS((1−γ)A1 + γA2)x = 0``, so the equivalent field
    ``(1−γ)A1 x + γA2 x`` stays on ``g = 0``; 1/2 where the fields do not both push in
    (``d1 ≤ d2``). While sliding, d1 > 0 > d2 and γ is inside (0, 1). ``clip`` clips it to
    [0, 1] (σ, the reference integrator); unclipped it is the smooth continuation past an
    exit, which the compiled integrator's stages need: a kink at the exit would spoil the
    very step on whose dense output the exit is located.
    """
    den = d1 - d2
    if den > 0.0:
        g = d1 / den
        return min(max(g, 0.0), 1.0) if clip else g
    return 0.5


@vectorize(["float64(float64, float64)"], cache=_CACHE)
def filippov_weight(d1, d2):
    """Filippov's γ in [0, 1] (:func:`weight` clipped); a ufunc, for scalars or arrays."""
    return weight(d1, d2, True)


# ---- linear algebra ---------------------------------------------------------------------
_PADE13 = np.array([64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                    1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
                    33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0])
_THETA13 = 5.371920351148152


@_jit
def _mm(A, B):
    """A @ B by loops: for these small matrices faster than a BLAS call."""
    n, m, p = A.shape[0], A.shape[1], B.shape[1]
    C = np.zeros((n, p))
    for i in range(n):
        for k in range(m):
            a = A[i, k]
            if a != 0.0:
                for j in range(p):
                    C[i, j] += a * B[k, j]
    return C


@_jit
def _solve(M, B):
    """M⁻¹ B by Gaussian elimination with partial pivoting (M square, small)."""
    n = M.shape[0]
    M = M.copy()
    X = B.copy()
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        if p != c:
            for j in range(n):
                M[c, j], M[p, j] = M[p, j], M[c, j]
            for j in range(X.shape[1]):
                X[c, j], X[p, j] = X[p, j], X[c, j]
        for r in range(c + 1, n):
            f = M[r, c] / M[c, c]
            if f != 0.0:
                for j in range(c, n):
                    M[r, j] -= f * M[c, j]
                for j in range(X.shape[1]):
                    X[r, j] -= f * X[c, j]
    for c in range(n - 1, -1, -1):
        for j in range(X.shape[1]):
            s = X[c, j]
            for k in range(c + 1, n):
                s -= M[c, k] * X[k, j]
            X[c, j] = s / M[c, c]
    return X


@_jit
def expm(A):
    """``e^A`` by Padé-13 scaling and squaring (Higham 2005): to rounding, like scipy's expm."""
    n = A.shape[0]
    norm = 0.0
    for j in range(n):
        s = 0.0
        for i in range(n):
            s += abs(A[i, j])
        norm = max(norm, s)
    sq = 0
    if norm > _THETA13:
        sq = int(math.ceil(math.log2(norm / _THETA13)))
    X = A / 2.0 ** sq
    b = _PADE13
    X2 = _mm(X, X)
    X4 = _mm(X2, X2)
    X6 = _mm(X4, X2)
    # loops rather than array expressions: same sums, far quicker to compile
    U1 = np.empty((n, n))
    V1 = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            U1[i, j] = b[13] * X6[i, j] + b[11] * X4[i, j] + b[9] * X2[i, j]
            V1[i, j] = b[12] * X6[i, j] + b[10] * X4[i, j] + b[8] * X2[i, j]
    U2 = _mm(X6, U1)
    V2 = _mm(X6, V1)
    for i in range(n):
        for j in range(n):
            U2[i, j] += b[7] * X6[i, j] + b[5] * X4[i, j] + b[3] * X2[i, j]
            V2[i, j] += b[6] * X6[i, j] + b[4] * X4[i, j] + b[2] * X2[i, j]
        U2[i, i] += b[1]
        V2[i, i] += b[0]
    U = _mm(X, U2)
    P = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            P[i, j] = V2[i, j] + U[i, j]
            V2[i, j] -= U[i, j]
    R = _solve(V2, P)
    for _ in range(sq):
        R = _mm(R, R)
    return R


@_jit
def output_energy_matrix(A, Q, tau):
    """``W(τ) = ∫₀^τ e^{Aᵀt} Q e^{At} dt`` and ``e^{Aτ}``: simulate.output_energy_matrix's
    algorithm (Van Loan's block exponential on τ/2^k, then k doublings)."""
    n = A.shape[0]
    norm = 0.0
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += abs(A[i, j])
        norm = max(norm, s)
    norm *= tau
    k = max(0, int(math.ceil(math.log2(norm)))) if norm > 1 else 0
    delta = tau / 2 ** k
    M = np.zeros((2 * n, 2 * n))
    for i in range(n):
        for j in range(n):
            M[i, j] = -A[j, i]
            M[i, n + j] = Q[i, j]
            M[n + i, n + j] = A[i, j]
    F = expm(M * delta)
    Phi = F[n:, n:].copy()
    W = _mm(Phi.T.copy(), F[:n, n:].copy())
    for _ in range(k):
        W = W + _mm(_mm(Phi.T.copy(), W), Phi)
        Phi = _mm(Phi, Phi)
    return (W + W.T) / 2, Phi


@_jit
def _quad(x, M):
    """``xᵀ M x``."""
    n = x.size
    s = 0.0
    for i in range(n):
        r = 0.0
        for j in range(n):
            r += M[i, j] * x[j]
        s += x[i] * r
    return s


@_jit
def _copy(dst, src):
    """``dst[:] = src`` (1-D) by a loop: numba's slice assignment is slow to compile."""
    for i in range(src.size):
        dst[i] = src[i]


@_jit
def _dot(x, y):
    """xᵀy by a loop (numba's BLAS dot is slow to compile)."""
    s = 0.0
    for i in range(x.size):
        s += x[i] * y[i]
    return s


@_jit
def _matvec(M, x):
    n = x.size
    out = np.empty(M.shape[0])
    for i in range(M.shape[0]):
        r = 0.0
        for j in range(n):
            r += M[i, j] * x[j]
        out[i] = r
    return out


# ---- brentq, as scipy's C brentq (scipy/optimize/Zeros/brentq.c) -------------------------
# Reverse communication (the caller evaluates the function), so one implementation serves
# every objective without passing functions around (which numba cannot cache).
# state = [xpre, xcur, xblk, fpre, fcur, fblk, spre, scur]
@_jit
def _brent_start(xa, xb, fa, fb):
    return np.array([xa, xb, 0.0, fa, fb, 0.0, 0.0, 0.0])


@_jit
def _brent_next(st, xtol, rtol):
    """One brentq iteration on ``st`` after ``st[4] = f(st[1])``: (done, x to evaluate next)."""
    xpre, xcur, xblk, fpre, fcur, fblk, spre, scur = st
    if fpre == 0.0:
        return True, xpre
    if fcur == 0.0:
        return True, xcur
    if (fpre < 0.0) != (fcur < 0.0):
        xblk, fblk = xpre, fpre
        spre = scur = xcur - xpre
    if abs(fblk) < abs(fcur):
        xpre, xcur, xblk = xcur, xblk, xcur
        fpre, fcur, fblk = fcur, fblk, fcur
    delta = (xtol + rtol * abs(xcur)) / 2.0
    sbis = (xblk - xcur) / 2.0
    if fcur == 0.0 or abs(sbis) < delta:
        return True, xcur
    if abs(spre) > delta and abs(fcur) < abs(fpre):
        if xpre == xblk:
            stry = -fcur * (xcur - xpre) / (fcur - fpre)              # interpolate
        else:
            dpre = (fpre - fcur) / (xpre - xcur)                      # extrapolate
            dblk = (fblk - fcur) / (xblk - xcur)
            stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
        if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):
            spre, scur = scur, stry                                   # good short step
        else:
            spre, scur = sbis, sbis                                   # bisect
    else:
        spre, scur = sbis, sbis
    xpre, fpre = xcur, fcur
    if abs(scur) > delta:
        xcur += scur
    else:
        xcur += delta if sbis > 0 else -delta
    st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7] = \
        xpre, xcur, xblk, fpre, fcur, fblk, spre, scur
    return False, xcur


# ---- event scanner ------------------------------------------------------------------------
@_jit
def _side_g_along(A, S, xa, side, s):
    """side · g(e^{A s} xa): its root is a crossing."""
    return side * _quad(_matvec(expm(A * s), xa), S)


@_jit
def _refine(A, S, xa, hit, side, t_a):
    """The crossing in (0, hit] from xa, by brentq on the exact trajectory (NaN: no bracket)."""
    lo = 0.0
    step = hit / REFINE_POINTS
    for i in range(REFINE_POINTS - 1, 0, -1):
        s = i * step
        if _side_g_along(A, S, xa, side, s) > 0.0:
            lo = s
            break
    f_lo = _side_g_along(A, S, xa, side, lo)
    on_surface = lo == 0.0 and not f_lo > 0.0
    if on_surface:
        f_lo = 1e-300          # the start sits on the surface: count it as just inside
    f_hi = _side_g_along(A, S, xa, side, hit)
    if f_lo * f_hi > 0.0:
        return np.nan
    st = _brent_start(lo, hit, f_lo, f_hi)
    xtol = REFINE_XTOL * max(1.0, t_a)
    for _ in range(200):
        done, s = _brent_next(st, xtol, 4 * EPS)
        if done:
            return s
        st[4] = 1e-300 if (on_surface and s == 0.0) else _side_g_along(A, S, xa, side, s)
    return st[1]


@_jit
def _hermite(fa, dfa, fb, dfb, h):
    """Coefficients c2, c3 of ``p(s) = fa + dfa s + c2 s² + c3 s³`` on [0, h]."""
    c2 = (3 * (fb - fa) / h - 2 * dfa - dfb) / h
    c3 = (dfa + dfb - 2 * (fb - fa) / h) / h ** 2
    return c2, c3


@_jit
def _may_dip(fa, dfa, fb, dfb, h):
    """Screen: may the cubic Hermite interpolant reach 0 inside? (generous on purpose)."""
    if dfa < 0 < dfb:
        return True
    c2, c3 = _hermite(fa, dfa, fb, dfb, h)
    a2, a1, a0 = 3 * c3, 2 * c2, dfa
    disc = a1 * a1 - 4 * a2 * a0
    if not disc >= 0:
        return False
    sq = math.sqrt(disc)
    level = DIP_LEVEL * max(abs(fa), abs(fb))
    for k in range(2):
        if abs(a2) > TINY:
            r = (-a1 - sq) / (2 * a2) if k == 0 else (-a1 + sq) / (2 * a2)
        elif k == 0 and a1 != 0.0:
            r = -a0 / a1
        else:
            continue
        if r > 0 and r < h and 6 * c3 * r + 2 * c2 >= 0:
            if fa + dfa * r + c2 * r * r + c3 * r ** 3 < level:
                return True
    return False


@_jit
def _dip_candidates(fa, dfa, fb, dfb, h):
    """Interior times where the Hermite interpolant has a minimum (sorted), as in Python."""
    out = np.empty(3)
    m = 0
    if dfa >= 0 and dfb <= 0:
        return out[:0]
    c2, c3 = _hermite(fa, dfa, fb, dfb, h)
    a2, a1, a0 = 3 * c3, 2 * c2, dfa
    roots = np.empty(2)
    nr = 0
    if abs(a2) > TINY:
        disc = a1 * a1 - 4 * a2 * a0
        if disc >= 0:
            roots[0] = (-a1 - math.sqrt(disc)) / (2 * a2)
            roots[1] = (-a1 + math.sqrt(disc)) / (2 * a2)
            nr = 2
    elif abs(a1) > TINY:
        roots[0] = -a0 / a1
        nr = 1
    for i in range(nr):
        r = roots[i]
        if 0 < r < h and 6 * c3 * r + 2 * c2 >= 0:
            out[m] = r
            m += 1
    if m == 0 and dfa < 0 < dfb:
        out[0] = h * dfa / (dfa - dfb)
        m = 1
    if m == 2 and out[1] < out[0]:
        out[0], out[1] = out[1], out[0]
    return out[:m]


@_jit
def _wdot(x, w):
    """``Σ wᵢ xᵢ²``: |x|² over the states the tolerances measure (w: 1 or 0 per state)."""
    s = 0.0
    for i in range(x.size):
        s += w[i] * x[i] * x[i]
    return s


@_jit
def _interval_hit(A, S, xa, fa, dfa, fb, dfb, h, xb, side, s_max, w):
    """Offset in (0, h] where side·g is below the dead band, or −1."""
    if fb < -DEAD_BAND * _wdot(xb, w) * s_max:
        return h
    for tc in _dip_candidates(fa, dfa, fb, dfb, h):
        xc = _matvec(expm(A * tc), xa)
        if side * _quad(xc, S) < -DEAD_BAND * _wdot(xc, w) * s_max:
            return tc
    return -1.0


@_jit
def _step_level(x, abs_rates, Vinv, VSV, floor, modal):
    """Grid level k (step ``MAX_STEP/2**k``) from the fastest live term of g at x.

    Scalar loops (not complex array expressions): the same arithmetic, compiled much faster.
    """
    n = x.size
    fastest = 0.0
    if not modal:
        for i in range(n):
            for j in range(n):
                fastest = max(fastest, abs_rates[i, j])
    else:
        c = np.zeros(n, np.complex128)
        cmax = 0.0
        for i in range(n):
            for j in range(n):
                c[i] += Vinv[i, j] * x[j]
            cmax = max(cmax, abs(c[i]))
        for i in range(n):
            if abs(c[i]) <= floor * cmax:
                c[i] = 0.0
        wmax = 0.0
        for i in range(n):
            for j in range(n):
                wmax = max(wmax, abs(c[i] * c[j] * VSV[i, j]))
        for i in range(n):
            for j in range(n):
                if wmax <= 0 or abs(c[i] * c[j] * VSV[i, j]) >= LIVE * wmax:
                    fastest = max(fastest, abs_rates[i, j])
    h = STEP_FRACTION / fastest if fastest > 0 else MAX_STEP
    if h < MAX_STEP:
        return max(0, int(math.ceil(math.log2(MAX_STEP / h))))
    return 0


@_jit
def scanner_powers(A, levels):
    """``P[k, i] = Φ_k^{i+1}`` with ``Φ_k = e^{A·MAX_STEP/2^k}``, for k < levels, i < BLOCK."""
    n = A.shape[0]
    P = np.empty((levels, BLOCK, n, n))
    for k in range(levels):
        phi = expm(A * (MAX_STEP / 2 ** k))
        acc = np.eye(n)
        for i in range(BLOCK):
            acc = _mm(phi, acc)
            for r in range(n):
                _copy(P[k, i, r], acc[r])
    return P


@_jit
def first_exit(A, S, SA, powers, abs_rates, Vinv, VSV, floor, modal, x0, side, tau_max, w):
    """Smallest τ in (0, τ_max] where ``side·xᵀSx`` turns negative along ``e^{Aτ}x0``; −1: none.

    ``w`` (1 or 0 per state) picks the states whose |x|² scales the dead band: all of them,
    or the plant's where constant exogenous states (a step's) are appended.

    ``powers[k, i] = Φ_k^{i+1}`` with ``Φ_k = e^{A·MAX_STEP/2^k}`` (i < BLOCK). ``NaN`` means a
    crossing was seen but could not be bracketed (the caller raises). The algorithm is the
    Python reference's (``simulate._Scanner.first_exit``) step by step.
    """
    n = x0.size
    s_max = np.abs(S).max() + TINY
    tau, x = 0.0, x0.copy()
    fa, dfa = max(side * _quad(x, S), 0.0), side * 2.0 * _quad(x, SA)
    Xb = np.empty((BLOCK, n))
    fb = np.empty(BLOCK)
    dfb = np.empty(BLOCK)
    while tau < tau_max:
        k = min(_step_level(x, abs_rates, Vinv, VSV, floor, modal), powers.shape[0] - 1)
        h = MAX_STEP / 2 ** k
        m = min(BLOCK, int((tau_max - tau) / h * (1 - 1e-12)))
        if m == 0:                                   # the last, shorter step
            h = tau_max - tau
            xb = _matvec(expm(A * h), x)
            hit = _interval_hit(A, S, x, fa, dfa, side * _quad(xb, S),
                                side * 2.0 * _quad(xb, SA), h, xb, side, s_max, w)
            if hit < 0:
                return -1.0
            return tau + _refine(A, S, x, hit, side, tau)
        P = powers[k]
        for i in range(m):
            _copy(Xb[i], _matvec(P[i], x))
            fb[i] = side * _quad(Xb[i], S)
            dfb[i] = side * 2.0 * _quad(Xb[i], SA)
        for j in range(m):
            fa_j = fa if j == 0 else fb[j - 1]
            dfa_j = dfa if j == 0 else dfb[j - 1]
            crossed = fb[j] < -DEAD_BAND * _wdot(Xb[j], w) * s_max
            if crossed or _may_dip(fa_j, dfa_j, fb[j], dfb[j], h):
                xa = x if j == 0 else Xb[j - 1]
                hit = _interval_hit(A, S, xa, fa_j, dfa_j, fb[j], dfb[j], h, Xb[j], side,
                                    s_max, w)
                if hit >= 0:
                    t_a = tau + j * h
                    return t_a + _refine(A, S, xa, hit, side, t_a)
        tau, x, fa, dfa = tau + m * h, Xb[m - 1].copy(), fb[m - 1], dfb[m - 1]
    return -1.0


# ---- sliding: DOP853 on the Filippov field -----------------------------------------------
@_jit
def _filippov(A1, A2, S, Q, z, out, work):
    """dz/dt for z = [x, J]: ``x' = (1−γ)A1x + γA2x``, ``J' = xᵀQx`` (work: n floats)."""
    n = A1.shape[0]
    d1 = 0.0
    d2 = 0.0
    for i in range(n):
        y1 = 0.0
        y2 = 0.0
        sx = 0.0
        for j in range(n):
            y1 += A1[i, j] * z[j]
            y2 += A2[i, j] * z[j]
            sx += S[i, j] * z[j]
        d1 += sx * y1
        d2 += sx * y2
        out[i] = y1
        work[i] = y2
    g = weight(d1, d2, False)
    for i in range(n):
        out[i] = out[i] + g * (work[i] - out[i])
    out[n] = _quad(z[:n], Q)


@_jit
def _exits(A1, A2, S, z):
    """Half of dg/dt under each mode, ``dᵢ = xᵀS Aᵢx``: sliding lasts while d1 > 0 > d2."""
    n = A1.shape[0]
    d1 = 0.0
    d2 = 0.0
    for i in range(n):
        y1 = 0.0
        y2 = 0.0
        sx = 0.0
        for j in range(n):
            y1 += A1[i, j] * z[j]
            y2 += A2[i, j] * z[j]
            sx += S[i, j] * z[j]
        d1 += sx * y1
        d2 += sx * y2
    return d1, d2


@_jit
def _onto_level(S, z, level, work):
    """One Newton step of z[:n] onto ``xᵀSx = level`` in place (work: n floats); moved or not."""
    n = S.shape[0]
    g = 0.0
    s2 = 0.0
    for i in range(n):
        r = 0.0
        for j in range(n):
            r += S[i, j] * z[j]
        work[i] = r
        g += z[i] * r
        s2 += r * r
    if g == level or s2 == 0.0:
        return False
    c = (g - level) / (2.0 * s2)
    for i in range(n):
        z[i] -= c * work[i]
    return True


@_jit
def _rms(v):
    return math.sqrt(_dot(v, v) / v.size)


@_jit
def _initial_step(A1, A2, S, Q, t0, z0, t_bound, max_step, f0, rtol, atol):
    """scipy's select_initial_step for order 7."""
    interval = abs(t_bound - t0)
    if interval == 0.0:
        return 0.0
    scale = atol + np.abs(z0) * rtol
    d0 = _rms(z0 / scale)
    d1 = _rms(f0 / scale)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, interval)
    f1 = np.empty_like(z0)
    _filippov(A1, A2, S, Q, z0 + h0 * f0, f1, np.empty(z0.size))
    d2 = _rms((f1 - f0) / scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100 * h0, h1, interval, max_step)


@_jit
def _dense_at(t, t_old, h, y_old, F):
    """scipy's Dop853DenseOutput at one time (its Horner-like scheme, by loops)."""
    x = (t - t_old) / h
    y = np.zeros(y_old.size)
    for i in range(_POWER):
        w = x if i % 2 == 0 else 1 - x
        for j in range(y.size):
            y[j] = (y[j] + F[_POWER - 1 - i, j]) * w
    for j in range(y.size):
        y[j] += y_old[j]
    return y


@_jit
def dense_states(t, T, Y, F):
    """The dense output of :func:`slide` at the (any-order) times ``t``: shape (len(t), n+1)."""
    out = np.empty((t.size, Y.shape[1]))
    last = T.size - 2
    for q in range(t.size):
        i = np.searchsorted(T, t[q]) - 1
        i = min(max(i, 0), last)
        _copy(out[q], _dense_at(t[q], T[i], T[i + 1] - T[i], Y[i], F[i]))
    return out


@_jit
def _exit_on_dense(A1, A2, S, t_old, h, y_old, F, which, s):
    """Exit function ``which`` (1: d1, 2: d2) on the dense output of one step."""
    d1, d2 = _exits(A1, A2, S, _dense_at(s, t_old, h, y_old, F))
    return d1 if which == 1 else d2


@_jit
def _exit_root(A1, A2, S, t_old, t, y_old, F, which, f_old, f_new):
    """scipy's solve_event_equation: brentq (xtol = rtol = 4 eps) on the dense output."""
    return _exit_root_in(A1, A2, S, t_old, t - t_old, y_old, F, which, t_old, t, f_old, f_new)


@_jit
def _exit_root_in(A1, A2, S, t_old, h, y_old, F, which, a, b, f_a, f_b):
    """:func:`_exit_root` on the part ``[a, b]`` of the step from ``t_old`` of length h."""
    st = _brent_start(a, b, f_a, f_b)
    for _ in range(100):
        done, s = _brent_next(st, 4 * EPS, 4 * EPS)
        if done:
            return s
        st[4] = _exit_on_dense(A1, A2, S, t_old, h, y_old, F, which, s)
    return st[1]


@_jit
def _exit_inside(A1, A2, S, t_old, h, y_old, F, e1, e2):
    """The first exit inside a step seen at the EXIT_PROBES − 1 interior points of its dense
    output (d1 falling through 0: 1, d2 rising through 0: 2): (time, which); which = 0: none
    before the last part of the step (the step ends decide, as before)."""
    a, f1, f2 = t_old, e1, e2
    for q in range(1, EXIT_PROBES):
        b = t_old + h * q / EXIT_PROBES
        d1, d2 = _exits(A1, A2, S, _dense_at(b, t_old, h, y_old, F))
        down1 = f1 >= 0 and d1 <= 0
        up2 = f2 <= 0 and d2 >= 0
        if down1 or up2:
            root, which = np.inf, 0
            if down1:
                root, which = _exit_root_in(A1, A2, S, t_old, h, y_old, F, 1, a, b, f1, d1), 1
            if up2:
                r = _exit_root_in(A1, A2, S, t_old, h, y_old, F, 2, a, b, f2, d2)
                if r < root:
                    root, which = r, 2
            return root, which
        a, f1, f2 = b, d1, d2
    return 0.0, 0


@_jit
def _dop853_attempt(A1, A2, S, Q, z, f, h, atol, rtol, K, zs, z_new, f_new, work):
    """One DOP853 step of length h from ``z`` (slope ``f``): stages into K, the new state
    and slope into ``z_new``, ``f_new``; returns scipy's error norm of the step."""
    N = z.size
    _copy(K[0], f)
    for s in range(1, _NS):
        for i in range(N):
            acc = 0.0
            for j in range(s):
                acc += _A[s, j] * K[j, i]
            zs[i] = z[i] + acc * h
        _filippov(A1, A2, S, Q, zs, K[s], work)
    for i in range(N):
        acc = 0.0
        for j in range(_NS):
            acc += _B[j] * K[j, i]
        z_new[i] = z[i] + h * acc
    _filippov(A1, A2, S, Q, z_new, f_new, work)
    _copy(K[_NS], f_new)
    e5 = 0.0
    e3 = 0.0
    for i in range(N):
        scale = atol + max(abs(z[i]), abs(z_new[i])) * rtol
        a5 = 0.0
        a3 = 0.0
        for j in range(_NS + 1):
            a5 += _E5[j] * K[j, i]
            a3 += _E3[j] * K[j, i]
        e5 += (a5 / scale) ** 2
        e3 += (a3 / scale) ** 2
    if e5 == 0 and e3 == 0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * N)


@_jit
def _accepted_step(A1, A2, S, Q, z, f, t, t_end, h_abs, max_step, rtol, atol, steps,
                   K, zs, z_new, f_new, work):
    """scipy's RungeKutta._step_impl: shrink h until a step is accepted.

    Returns (status, t_new, h, next h_abs): status REACHED_END when a step was accepted,
    else STEP_TOO_SMALL or TOO_MANY_STEPS."""
    min_step = 10 * abs(np.nextafter(t, np.inf) - t)
    if h_abs > max_step:
        h_abs = max_step
    elif h_abs < min_step:
        h_abs = min_step
    rejected = False
    while True:
        if h_abs < min_step or steps >= MAX_SLIDE_STEPS:
            return (STEP_TOO_SMALL if h_abs < min_step else TOO_MANY_STEPS), t, 0.0, h_abs
        t_new = min(t + h_abs, t_end)
        h = t_new - t
        h_abs = abs(h)
        error_norm = _dop853_attempt(A1, A2, S, Q, z, f, h, atol, rtol, K, zs, z_new,
                                     f_new, work)
        if error_norm < 1:
            factor = MAX_FACTOR if error_norm == 0 else \
                min(MAX_FACTOR, SAFETY * error_norm ** ERROR_EXPONENT)
            if rejected:
                factor = min(1.0, factor)
            return REACHED_END, t_new, h, h_abs * factor
        h_abs *= max(MIN_FACTOR, SAFETY * error_norm ** ERROR_EXPONENT)
        rejected = True


@_jit
def _dense_coefficients(A1, A2, S, Q, z, z_new, f_new, h, K, zs, work, F_row):
    """scipy's DOP853._dense_output_impl: the extra stages, then the step's coefficients."""
    N = z.size
    for s in range(_NS + 1, _NSE):
        for i in range(N):
            acc = 0.0
            for j in range(s):
                acc += _A_EXTRA[s - _NS - 1, j] * K[j, i]
            zs[i] = z[i] + acc * h
        _filippov(A1, A2, S, Q, zs, K[s], work)
    for i in range(N):
        dy = z_new[i] - z[i]
        F_row[0, i] = dy
        F_row[1, i] = h * K[0, i] - dy
        F_row[2, i] = 2 * dy - h * (f_new[i] + K[0, i])
    for r in range(_POWER - 3):
        for i in range(N):
            acc = 0.0
            for j in range(_NSE):
                acc += _D[r, j] * K[j, i]
            F_row[3 + r, i] = h * acc


@_jit
def _grown(T, Y, F, steps):
    """Twice the room for step ends, starts and dense coefficients (loops: numba compiles
    them faster than slice copies)."""
    cap = 2 * Y.shape[0]
    N = Y.shape[1]
    T2 = np.empty(cap + 1)
    _copy(T2, T[:steps + 1])
    Y2 = np.empty((cap, N))
    F2 = np.empty((cap, _POWER, N))
    for r in range(steps):
        _copy(Y2[r], Y[r])
        for q in range(_POWER):
            _copy(F2[r, q], F[r, q])
    return T2, Y2, F2


@_jit
def _exit_at_step_end(A1, A2, S, t_old, t, y_old, F_row, e1, e2, e1_new, e2_new):
    """scipy's terminal events: a sign change of d1 (falling) or d2 (rising) between the step
    ends, located by brentq on the dense output; (time, which), which = 0: none."""
    down1 = e1 >= 0 and e1_new <= 0
    up2 = e2 <= 0 and e2_new >= 0
    root, which = np.inf, 0
    if down1:
        root, which = _exit_root(A1, A2, S, t_old, t, y_old, F_row, 1, e1, e1_new), 1
    if up2:
        r = _exit_root(A1, A2, S, t_old, t, y_old, F_row, 2, e2, e2_new)
        if r < root:
            root, which = r, 2
    return root, which


@_jit
def _back_onto_level(A1, A2, S, Q, z, f, f_new, g0, xx0, work):
    """After a step, put z back on the level of g it started on (one Newton step), and f at
    the new z. The field conserves g, so an integration error in g would stay while |x|²
    decays like e^{2μt}; relative to |x|² it would grow until the motion exits for nothing.
    The start's own small g (the crossing's tolerance) is kept as the exact motion keeps it
    until |x|² has decayed OFFSET_GROWTH-fold; from there its share of |x|² is kept."""
    n = z.size - 1
    if _onto_level(S, z, g0 * min(1.0, OFFSET_GROWTH * (_dot(z[:n], z[:n])) / xx0), work):
        _filippov(A1, A2, S, Q, z, f, work)
    else:
        _copy(f, f_new)


@_jit
def slide(A1, A2, S, Q, z0, t0, t_end, rtol, atol_rel, max_step, check_from, settle_window,
          settle_tol, g0, xx0):
    """Integrate the Filippov sliding motion from ``z0 = [x0, J0]`` at t0 until an exit or t_end.

    DOP853 exactly as scipy's (tableau, error norm, step-size rules, dense output) on
    ``z = [x, J]``. Exits as scipy's terminal events: exit to mode 1 when ``d1`` falls through
    0, to mode 2 when ``d2`` rises through 0, located by brentq on the dense output (also
    looked for at EXIT_PROBES points inside each step). At each step end from
    ``check_from`` on, the motion stops with DIRECTION_SETTLED when its direction ``x/|x|``
    has moved less than ``settle_tol`` over ``settle_window`` seconds (the caller checks the
    fixed direction and finishes in closed form, or calls again). After each step the state
    is put back on the level of g it entered the slide with (``g0`` at ``|x|² = xx0``; see
    OFFSET_GROWTH), ``atol = atol_rel × max|x|``.

    Returns
    -------
    status, t_stop, z_stop, T (step ends, T[0] = t0), Y (z at step starts), F (dense
    coefficients per step, shape (steps, 7, n+1)).
    """
    N = z0.size
    n = N - 1
    z, f, work, zs = z0.copy(), np.empty(N), np.empty(N), np.empty(N)
    z_new, f_new, K = np.empty(N), np.empty(N), np.empty((_NSE, N))
    _filippov(A1, A2, S, Q, z, f, work)
    T, Y, F = np.empty(64 + 1), np.empty((64, N)), np.empty((64, _POWER, N))
    T[0] = t0
    steps = 0
    t = t0
    h_abs = _initial_step(A1, A2, S, Q, t0, z, t_end, max_step, f, rtol,
                          atol_rel * np.abs(z[:n]).max())
    e1, e2 = _exits(A1, A2, S, z)
    t_ref, u_ref = -1.0, np.zeros(n)
    while t < t_end:
        # atol follows |x|: a slide may decay by many orders, and its motion is homogeneous
        atol = atol_rel * np.abs(z[:n]).max()
        status, t_new, h, h_abs = _accepted_step(A1, A2, S, Q, z, f, t, t_end, h_abs,
                                                 max_step, rtol, atol, steps, K, zs, z_new,
                                                 f_new, work)
        if status != REACHED_END:
            return status, t, z, T[:steps + 1], Y[:steps], F[:steps]
        if steps == Y.shape[0]:
            T, Y, F = _grown(T, Y, F, steps)
        _dense_coefficients(A1, A2, S, Q, z, z_new, f_new, h, K, zs, work, F[steps])
        _copy(Y[steps], z)
        T[steps + 1] = t_new
        steps += 1
        t_old, t = t, t_new
        _copy(z, z_new)
        _back_onto_level(A1, A2, S, Q, z, f, f_new, g0, xx0, work)
        root, which = _exit_inside(A1, A2, S, t_old, h, Y[steps - 1], F[steps - 1], e1, e2)
        if which == 0:
            e1_new, e2_new = _exits(A1, A2, S, z)
            root, which = _exit_at_step_end(A1, A2, S, t_old, t, Y[steps - 1], F[steps - 1],
                                            e1, e2, e1_new, e2_new)
            e1, e2 = e1_new, e2_new
        if which != 0:
            z_stop = _dense_at(root, t_old, h, Y[steps - 1], F[steps - 1])
            return (EXIT_TO_MODE1 if which == 1 else EXIT_TO_MODE2), root, z_stop, \
                T[:steps + 1], Y[:steps], F[:steps]
        # has the direction stopped turning? (its change over the last window)
        if t >= check_from and t < t_end:
            u = z[:n] / math.sqrt(_dot(z[:n], z[:n]))      # a new array: u_ref may keep it
            if t_ref < 0.0:
                t_ref, u_ref = t, u
            elif t - t_ref >= settle_window:
                if math.sqrt(_dot(u - u_ref, u - u_ref)) <= settle_tol:
                    return DIRECTION_SETTLED, t, z, T[:steps + 1], Y[:steps], F[:steps]
                t_ref, u_ref = t, u
    return REACHED_END, t, z, T[:steps + 1], Y[:steps], F[:steps]


# ---- fixed step ---------------------------------------------------------------------------
@_jit
def fixed_step(W1, P1, W2, P2, S, x0, steps):
    """Frozen-mode steps: σ from the sign of xᵀSx at each step start; returns X, σ, J."""
    n = x0.size
    X = np.empty((steps + 1, n))
    sig = np.empty(steps + 1)
    x = x0.copy()
    J = 0.0
    for k in range(steps):
        _copy(X[k], x)
        if _quad(x, S) <= 0.0:
            sig[k] = 1
            J += _quad(x, W1)
            x = _matvec(P1, x)
        else:
            sig[k] = 2
            J += _quad(x, W2)
            x = _matvec(P2, x)
    _copy(X[steps], x)
    sig[steps] = sig[steps - 1] if steps else 1
    return X, sig, J
