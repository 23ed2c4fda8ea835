"""Exact simulation of two linear closed loops switched by a quadratic rule.

The switched system is ``dx/dt = A_σ x`` with σ = 1 where ``g(x) = xᵀSx ≤ 0`` and σ = 2 where
``g(x) > 0`` (Algorithm II; Algorithm I is the same with ``S = −sym(F1ᵀF2)``).

How it stays exact:

* Between events the state is ``x(t) = expm(A_σ (t − t_k)) x_k``; nothing is integrated.
* Events: along a mode, ``g`` is a sum of exponentials with rates ``λ_i + λ_j``. It is scanned
  on a grid whose step is a fixed fraction of ``1 / |λ_i + λ_j|`` over the terms that still
  matter (the fast, decayed ones are dropped), and each interval is checked not only for a
  sign change of ``g`` but also for a dip between two close crossings (via ``dg/dt`` and its
  cubic Hermite interpolant). Crossings are refined with ``brentq``.
* Sliding: where both fields push into ``g = 0`` the motion follows Filippov's equivalent
  dynamics ``M(γ)x = ((1−γ)A1 + γA2) x`` with ``γ`` (:func:`filippov_weight`) keeping
  ``dg/dt = 0``; it ends when either field stops pushing in (exits on ``dg1/dt`` and
  ``dg2/dt``). This part is integrated.
* Long sliding: the Filippov field is homogeneous of degree one, so a direction ``u`` with
  ``M(γ(u)) u = μ u`` is a ray ``x(t) = e^{μt} x*`` of the motion. Once the motion has settled on
  such a ray and the ray provably attracts it with no exit possible (:func:`fixed_direction`,
  :class:`FixedDirection`), the rest is that closed form (compiled engine only).
* The output energy ``J = ∫ (Cx)ᵀ(Cx) dt`` is exact per mode (Van Loan's block exponential),
  an extra integrated state while sliding, and exact on a ray.
* A cap on the number of events turns a runaway into an error, never a hang.

Two engines compute the same motion: ``"compiled"`` (default; the scanner and a DOP853 sliding
integrator in :mod:`pipeline.control.simulate_kernel`, plus the closed-form tail) and ``"python"``
(the reference: the scanner in numpy and scipy's LSODA while sliding). The tests compare them.

:func:`simulate_fixed_step` is the Simulink-like alternative: the mode is frozen over each
step of length ``h`` (so it chatters where the exact motion slides).

Every tolerance is a named constant with its reason: those the compiled loops read in
:mod:`pipeline.control.simulate_kernel` (imported here), those of the ray test below.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

from pipeline.control import accuracy
from pipeline.control import tolerances as codes
from pipeline.control.tolerances import (BLOCK, DEAD_BAND, DIP_LEVEL, DIRECTION_TOL, LIVE,
                                         MAX_EIGVEC_COND, MAX_SLIDE_STEPS, MAX_STEP,
                                         MIN_PIECE, MODAL_FLOOR, ON_SURFACE, PUSH_TOL,
                                         REFINE_POINTS, REFINE_XTOL, SETTLE_WINDOW,
                                         SLIDING_ATOL, STEP_FRACTION, TINY)
from pipeline.errors import SimulationError


class _Kernels:
    """:mod:`pipeline.control.simulate_kernel`, imported at first use: numba and the cached
    kernels cost most of a second, which a script that only designs loops never pays."""

    def __getattr__(self, name):
        from pipeline.control import simulate_kernel
        value = getattr(simulate_kernel, name)
        setattr(self, name, value)
        return value


kernel = _Kernels()


def filippov_weight(d1, d2):
    """Filippov's γ in [0, 1] from ``dᵢ = xᵀS Aᵢ x``, for scalars or arrays (the compiled
    ufunc :func:`pipeline.control.simulate_kernel.filippov_weight`)."""
    return kernel.filippov_weight(d1, d2)

__all__ = ["MODE1", "MODE2", "SLIDING", "ENGINES", "Run", "ModePiece", "SlidingPiece",
           "RayPiece", "FixedDirection", "FixedStepRun", "Dop853Dense", "simulate_switched",
           "simulate_linear", "simulate_fixed_step", "output_energy_matrix", "sliding_motion",
           "fixed_direction", "motion_after_surface", "onto_surface", "filippov_weight",
           "SimulationError"]

MODE1, MODE2, SLIDING = 1, 2, 0
ENGINES = ("compiled", "python")
# the kernel stops sliding to test for a ray when the direction has moved less than this over
# SETTLE_WINDOW: the integrator's own noise in the direction is a few × its rtol
SETTLE_TOL = DIRECTION_TOL
NEWTON_STEPS = 40         # Newton steps for a fixed direction (quadratic: a handful suffice)
EIG_RESIDUAL = 1e-12      # |M(γ)u − μu| ≤ this × ‖M(γ)‖: u is a fixed direction to rounding
EXIT_MARGIN = 4.0         # d1, d2 must exceed this × (their change over the error ball)


def output_energy_matrix(A, Q, tau):
    """``W(τ) = ∫₀^τ e^{Aᵀt} Q e^{At} dt`` and ``e^{Aτ}``.

    Van Loan's block exponential on a short step ``δ = τ/2^k`` (``‖A‖δ ≤ 1``, so the
    ``e^{−Aᵀδ}`` block cannot overflow), then doubled k times with
    ``W(2δ) = W(δ) + e^{Aᵀδ} W(δ) e^{Aδ}``. Works for unstable A and for eigenvalues
    ``λ_i + λ_j = 0``, where the Lyapunov shortcut fails.
    """
    n = A.shape[0]
    norm = np.abs(A).sum(axis=1).max() * tau
    k = max(0, int(np.ceil(np.log2(norm)))) if norm > 1 else 0
    delta = tau / 2 ** k
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -A.T, Q, A
    F = expm(M * delta)
    Phi = F[n:, n:]
    W = Phi.T @ F[:n, n:]
    for _ in range(k):
        W = W + Phi.T @ W @ Phi
        Phi = Phi @ Phi
    return (W + W.T) / 2, Phi


# ---- pieces: one type per kind of motion, each knows its states and σ ----------------------
@dataclass
class ModePiece:
    """A stretch in one mode: ``x(t) = e^{A (t − t0)} x0`` exactly."""

    kind: int            # MODE1 or MODE2
    t0: float
    t1: float
    x0: np.ndarray
    J: float
    A: np.ndarray
    accuracy: object = None   # pipeline.control.accuracy.Accuracy of J and of the end state
    route: str = "vanloan"    # "stepped": J, the end state and states() by the stepped route

    def states(self, t):
        """States at the sorted times ``t`` (within the piece): shape ``(len(t), n)``."""
        if self.route == "stepped":
            return accuracy.propagate_stepped(self.A, self.x0, np.asarray(t, float) - self.t0,
                                              self.t1 - self.t0)
        return _propagate_on(self.A, self.x0, np.asarray(t, float) - self.t0)

    def sigma(self, t):
        """σ at ``t``: the mode."""
        return np.full(np.size(t), float(self.kind))


@dataclass
class SlidingPiece:
    """An integrated Filippov sliding motion on ``xᵀSx = 0``.

    ``dense(t)`` is the integrator's dense output of ``[x, J]`` (shape ``(n + 1, len(t))``);
    ``x1`` the state at ``t1``; σ is ``1 + γ(x)``.
    """

    t0: float
    t1: float
    x0: np.ndarray
    J: float
    dense: object
    x1: np.ndarray
    SA1: np.ndarray
    SA2: np.ndarray
    kind: int = field(default=SLIDING, init=False)

    def states(self, t):
        """States at the times ``t`` (within the piece): shape ``(len(t), n)``."""
        return np.asarray(self.dense(np.asarray(t, float)))[:self.x0.size].T

    def sigma(self, t):
        """``1 + γ(x(t))``, the Filippov weight as a position between the modes."""
        X = self.states(t)
        return 1.0 + filippov_weight(_rows_quad(X, self.SA1), _rows_quad(X, self.SA2))


@dataclass
class RayPiece:
    """A sliding motion along a fixed direction, in closed form: ``x(t) = e^{μ(t − t0)} x0``.

    ``x0`` lies on the ray of :attr:`direction`; γ is constant. ``J`` is exact:
    ``x0ᵀQx0 (e^{2μτ} − 1)/(2μ)``.
    """

    t0: float
    t1: float
    x0: np.ndarray
    J: float
    direction: "FixedDirection"
    kind: int = field(default=SLIDING, init=False)

    def states(self, t):
        """States at the times ``t``: shape ``(len(t), n)``."""
        tau = np.asarray(t, float) - self.t0
        return np.exp(self.direction.mu * tau)[:, None] * self.x0[None, :]

    def sigma(self, t):
        """``1 + γ*`` throughout."""
        return np.full(np.size(t), 1.0 + self.direction.gamma)


def _rows_quad(X, M):
    """``xᵀMx`` for each row x of X."""
    return np.einsum("ij,jk,ik->i", X, M, X)


@dataclass
class Run:
    """A simulated motion on ``[0, t_end]``.

    Attributes
    ----------
    pieces : list of ModePiece, SlidingPiece, RayPiece
        Modes and sliding motions in time order.
    J : float
        ``∫₀^t_end yᵀy dt``, exact for the modes and rays, to the ODE tolerance while sliding.
    t_end : float
        Horizon.
    engine : str
        Which engine computed it (:data:`ENGINES`).
    """

    pieces: list
    t_end: float
    C: np.ndarray
    label: str = ""
    engine: str = "compiled"

    @property
    def J(self):
        return float(sum(p.J for p in self.pieces))

    @property
    def accuracy(self):
        """Estimated relative error of J and of the states, and the routes used
        (:class:`pipeline.control.accuracy.Accuracy`; ``.flagged`` above its threshold)."""
        return accuracy.run_accuracy(self.pieces)

    @property
    def rel_error_estimate(self):
        return self.accuracy.rel_error_estimate

    @property
    def route(self):
        return self.accuracy.route

    def segments(self):
        """``(kind, start, end)`` with consecutive pieces of one kind merged.

        A sliding motion that grazes a point where one field is tangent to the surface (γ
        touches 0 or 1), or that ends on a ray in closed form, is several pieces; it is one
        sliding interval.
        """
        out = []
        for p in self.pieces:
            if out and out[-1][0] == p.kind:
                out[-1][2] = p.t1
            else:
                out.append([p.kind, p.t0, p.t1])
        return [tuple(s) for s in out]

    @property
    def switch_times(self):
        """Times at which the motion changes (mode change, sliding entry or exit)."""
        return [s[1] for s in self.segments()[1:]]

    @property
    def sliding_intervals(self):
        """``(start, end)`` of every sliding motion."""
        return [(a, b) for kind, a, b in self.segments() if kind == SLIDING]

    @property
    def n_switches(self):
        """Number of changes of σ, counting entry into and exit from sliding."""
        return len(self.segments()) - 1

    def _per_piece(self, t, width, what):
        t = np.asarray(t, float)
        out = np.empty((t.size, width)) if width else np.empty(t.size)
        starts = np.array([p.t0 for p in self.pieces])
        which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.pieces) - 1)
        for k, p in enumerate(self.pieces):
            idx = np.nonzero(which == k)[0]
            if idx.size:
                out[idx] = getattr(p, what)(t[idx])
        return out

    def states(self, t):
        """States on the (sorted) times ``t``: array of shape ``(len(t), n)``."""
        return self._per_piece(t, self.pieces[0].x0.size, "states")

    def outputs(self, t):
        """Output ``y = C x`` on the times ``t``: shape ``(len(t), p)``."""
        return self.states(t) @ self.C.T

    def sigma(self, t):
        """Switching signal on ``t``: 1 or 2, and ``1 + γ`` (Filippov weight) while sliding."""
        return self._per_piece(t, 0, "sigma")


def _propagate_on(A, x0, offsets):
    """``expm(A τ) x0`` for sorted offsets τ.

    The offsets are split into runs of equal spacing (a uniform grid, with the switching
    instants a recording inserts breaking it into a few runs); each run costs two
    exponentials (its start and its step), whatever its length.
    """
    offsets = np.asarray(offsets, float)
    if offsets.size == 0:
        return np.empty((0, x0.size))
    if offsets.size <= 2:
        return np.array([expm(A * tau) @ x0 for tau in offsets])
    d = np.diff(offsets)
    change = np.nonzero(~np.isclose(d[1:], d[:-1], rtol=1e-9, atol=1e-15))[0] + 1
    bounds = np.concatenate([[0], change, [d.size]])
    X = np.empty((offsets.size, x0.size))
    for a, b in zip(bounds[:-1], bounds[1:]):       # d[a:b] equal: offsets a..b
        X[a:b + 1] = _propagate_uniform(A, x0, offsets[a:b + 1])
    return X


def _propagate_uniform(A, x0, offsets):
    """:func:`_propagate_on` for equally spaced offsets (at least two): one exponential for
    the start, one for the step, then doubling."""
    X = np.empty((offsets.size, x0.size))
    X[0] = expm(A * offsets[0]) @ x0
    P = expm(A * (offsets[1] - offsets[0]))
    # Doubling: rows [k, 2k) = Phi^k applied to rows [0, k).
    k = 1
    while k < offsets.size:
        m = min(k, offsets.size - k)
        X[k:k + m] = X[:m] @ P.T
        P = P @ P
        k *= 2
    return X


# ---- event scanner ---------------------------------------------------------------------------
class _Scanner:
    """Finds the first time ``g = xᵀSx`` leaves the current mode's region.

    ``engine="compiled"`` runs :func:`pipeline.control.simulate_kernel.first_exit`; ``"python"``
    the methods below (the reference, same algorithm).
    """

    def __init__(self, A, S, engine, w=None):
        self.A, self.S, self.engine = A, S, engine
        # 1 or 0 per state: the states whose |x|² scales the dead band (all, by default)
        self.w = np.ones(A.shape[0]) if w is None else np.ascontiguousarray(w, float)
        self.SA = S @ A
        lam, V = np.linalg.eig(A)
        cond = np.linalg.cond(V)
        self.lam = lam
        self.V = V if cond < MAX_EIGVEC_COND else None
        self.rates = (lam[:, None] + lam[None, :])
        self.VSV = (V.T @ S @ V) if self.V is not None else None
        self.floor = MODAL_FLOOR * np.finfo(float).eps * (cond if self.V is not None else 1)
        self._phi, self._pow = {}, {}
        if engine == "compiled":
            modal = self.V is not None
            levels = 1 + _level_of(np.abs(self.rates).max())     # the finest level possible
            self._kernel_args = (
                A, S, self.SA, kernel.scanner_powers(A, levels), np.abs(self.rates),
                np.linalg.inv(V).astype(complex) if modal else np.zeros((1, 1), complex),
                self.VSV.astype(complex) if modal else np.zeros((1, 1), complex),
                float(self.floor), modal)

    def first_exit(self, x0, side, tau_max):
        """Smallest τ in (0, τ_max] where ``side·g`` becomes negative, or None.

        ``side`` is −1 in mode 1 (region g ≤ 0) and +1 in mode 2 (region g > 0); at τ = 0 the
        state is taken to be inside (it may sit on the surface after an event). The grid is
        walked BLOCK steps at a time; only intervals that cross or may dip are examined one
        by one.
        """
        if self.engine == "compiled":
            tau = kernel.first_exit(*self._kernel_args, np.ascontiguousarray(x0, float),
                                    float(side), float(tau_max), self.w)
            if np.isnan(tau):
                raise SimulationError("a crossing of xᵀSx = 0 could not be bracketed")
            return None if tau < 0 else float(tau)
        return self._first_exit_python(x0, side, tau_max)

    def phi(self, k):
        if k not in self._phi:
            self._phi[k] = expm(self.A * (MAX_STEP / 2 ** k))
        return self._phi[k]

    def step_level(self, x):
        """Grid level k (step ``MAX_STEP/2**k``) from the fastest live term of g at x."""
        if self.V is None:
            fastest = np.abs(self.rates).max()
        else:
            c = np.linalg.solve(self.V, x.astype(complex))
            # modal components at the rounding floor are no longer resolved: they are gone
            c[np.abs(c) <= self.floor * np.abs(c).max()] = 0.0
            w = np.abs(np.outer(c, c) * self.VSV)
            live = w >= LIVE * w.max() if w.max() > 0 else np.ones_like(w, bool)
            fastest = np.abs(self.rates[live]).max()
        return _level_of(fastest)

    def g(self, x):
        return float(x @ self.S @ x)

    def dg(self, x):
        return float(2.0 * x @ self.SA @ x)

    def powers(self, k):
        """``[Φ, Φ², …, Φ^BLOCK]`` for the step of level k, stacked."""
        if k not in self._pow:
            P, M, acc = np.empty((BLOCK,) + self.A.shape), self.phi(k), np.eye(self.A.shape[0])
            for i in range(BLOCK):
                acc = M @ acc
                P[i] = acc
            self._pow[k] = P
        return self._pow[k]

    def _first_exit_python(self, x0, side, tau_max):
        A, S, SA = self.A, self.S, self.SA
        s_max = np.abs(S).max() + TINY
        tau, x = 0.0, x0
        fa, dfa = max(side * self.g(x), 0.0), side * self.dg(x)
        while tau < tau_max:
            k = self.step_level(x)
            h = MAX_STEP / 2 ** k
            m = min(BLOCK, int((tau_max - tau) / h * (1 - 1e-12)))
            if m == 0:                                  # the last, shorter step
                h = tau_max - tau
                xb = expm(A * h) @ x
                hit = self._interval_hit(x, fa, dfa, side * self.g(xb), side * self.dg(xb),
                                         h, xb, side)
                return None if hit is None else tau + self._refine(x, hit, side, tau)
            Xb = np.einsum("ijk,k->ij", self.powers(k)[:m], x)
            fb = side * _rows_quad(Xb, S)
            dfb = side * 2.0 * _rows_quad(Xb, SA)
            F, D = np.concatenate([[fa], fb]), np.concatenate([[dfa], dfb])
            flagged = np.nonzero((fb < -DEAD_BAND * np.einsum("ij,ij,j->i", Xb, Xb, self.w) * s_max)
                                 | _may_dip(F[:-1], D[:-1], F[1:], D[1:], h))[0]
            for j in flagged:
                xa = x if j == 0 else Xb[j - 1]
                hit = self._interval_hit(xa, F[j], D[j], F[j + 1], D[j + 1], h, Xb[j], side)
                if hit is not None:
                    t_a = tau + j * h
                    return t_a + self._refine(xa, hit, side, t_a)
            tau, x, fa, dfa = tau + m * h, Xb[m - 1], fb[-1], dfb[-1]
        return None

    def _interval_hit(self, xa, fa, dfa, fb, dfb, h, xb, side):
        """Offset in (0, h] where side·g is below the dead band, or None."""
        s_max = np.abs(self.S).max() + TINY
        if fb < -DEAD_BAND * float(xb * xb @ self.w) * s_max:
            return h
        for tc in _dip_candidates(fa, dfa, fb, dfb, h):
            xc = expm(self.A * tc) @ xa
            if side * self.g(xc) < -DEAD_BAND * float(xc * xc @ self.w) * s_max:
                return tc
        return None

    def _refine(self, xa, hit, side, t_a):
        """The crossing in (0, hit] from xa, by brentq on the exact trajectory."""
        A = self.A
        f = lambda s: side * self.g(expm(A * s) @ xa)
        # bracket from the last point still inside (the start may sit on the surface)
        lo = 0.0
        for s in np.linspace(0.0, hit, REFINE_POINTS + 1)[1:-1][::-1]:
            if f(s) > 0.0:
                lo = s
                break
        if lo == 0.0 and not f(0.0) > 0.0:
            f0 = f
            f = lambda s: 1e-300 if s == 0.0 else f0(s)
        from scipy.optimize import brentq   # the Python reference only: imported there
        try:
            return brentq(f, lo, hit, xtol=REFINE_XTOL * max(1.0, t_a),
                          rtol=4 * np.finfo(float).eps, maxiter=200)
        except ValueError:      # as the compiled scanner's NaN: the simulator's failure
            raise SimulationError("a crossing of xᵀSx = 0 could not be bracketed") from None


def _level_of(fastest):
    """Grid level whose step is STEP_FRACTION / fastest rate (0: the coarsest, MAX_STEP)."""
    h = STEP_FRACTION / fastest if fastest > 0 else MAX_STEP
    return max(0, int(np.ceil(np.log2(MAX_STEP / h)))) if h < MAX_STEP else 0


def _may_dip(fa, dfa, fb, dfb, h):
    """Vectorized screen: intervals whose cubic Hermite interpolant may reach 0 inside.

    Generous on purpose (a minimum below DIP_LEVEL of the end values counts): flagged
    intervals are then checked on the exact trajectory.
    """
    c2 = (3 * (fb - fa) / h - 2 * dfa - dfb) / h
    c3 = (dfa + dfb - 2 * (fb - fa) / h) / h ** 2
    a2, a1, a0 = 3 * c3, 2 * c2, dfa
    flag = np.zeros(fa.shape, bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = a1 * a1 - 4 * a2 * a0
        sq = np.sqrt(np.where(disc >= 0, disc, 0.0))
        quad = np.abs(a2) > TINY
        roots = [np.where(quad, (-a1 - sq) / (2 * a2), -a0 / a1),
                 np.where(quad, (-a1 + sq) / (2 * a2), np.nan)]
        level = DIP_LEVEL * np.maximum(np.abs(fa), np.abs(fb))
        for r in roots:
            ok = (disc >= 0) & (r > 0) & (r < h) & (6 * c3 * r + 2 * c2 >= 0)
            p = fa + dfa * r + c2 * r * r + c3 * r ** 3
            flag |= ok & (p < level)
    return flag | ((dfa < 0) & (dfb > 0))


def _dip_candidates(fa, dfa, fb, dfb, h):
    """Interior times where a function with these end values and slopes may dip below 0.

    Uses the cubic Hermite interpolant: its interior critical points are returned when it
    is heading down somewhere inside the interval.
    """
    if dfa >= 0 and dfb <= 0:
        return []          # rises then falls (or monotone): any minimum is at an end
    # p(s) = fa + dfa s + c2 s^2 + c3 s^3 on [0, h]
    c2 = (3 * (fb - fa) / h - 2 * dfa - dfb) / h
    c3 = (dfa + dfb - 2 * (fb - fa) / h) / h ** 2
    a2, a1, a0 = 3 * c3, 2 * c2, dfa          # p'(s) = a2 s^2 + a1 s + a0
    if abs(a2) > TINY:
        disc = a1 * a1 - 4 * a2 * a0
        roots = [] if disc < 0 else [(-a1 - np.sqrt(disc)) / (2 * a2),
                                     (-a1 + np.sqrt(disc)) / (2 * a2)]
    else:
        roots = [-a0 / a1] if abs(a1) > TINY else []
    out = [r for r in roots if 0 < r < h and 6 * c3 * r + 2 * c2 >= 0]  # minima inside
    if not out and dfa < 0 < dfb:
        out.append(h * dfa / (dfa - dfb))
    return sorted(out)


# ---- the switched simulation ------------------------------------------------------------------
def simulate_linear(A, C, x0, t_end, label=""):
    """One closed loop ``dx/dt = A x`` from ``x0`` on ``[0, t_end]`` (exact)."""
    A, C, x0 = np.asarray(A, float), np.atleast_2d(C), np.asarray(x0, float)
    Q = C.T @ C
    W, Phi = output_energy_matrix(A, Q, t_end)
    cond, norm = accuracy.mode_screen_data(A)
    J, _, acc = accuracy.assess_energy(A, Q, t_end, x0, W, Phi, cond, output_energy_matrix, norm)
    piece = ModePiece(MODE1, 0.0, t_end, x0, J, A, acc, acc.route)
    run = Run([piece], t_end, C, label)
    accuracy.check_run(run)
    return run


def _check_engine(engine):
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, not {engine!r}")


def simulate_switched(A1, A2, S, C, x0, t_end, max_events=5000, label="",
                      sliding_rtol=1e-11, engine="compiled", plant_states=None):
    """Two closed loops switched by ``σ = 1 if xᵀSx ≤ 0 else 2``, exactly.

    Time always advances: a motion chosen at a surface state that advances no time there
    (the scanner finds its mode leaving its region at once: a grazing or tangency the
    first-derivative test of :func:`motion_after_surface` misjudged, a state at the cone's
    vertex or edge where ``Sx ≈ 0``, a slide that exits where it entered) is not chosen
    again at that state; the next candidate is decided by :func:`_next_untried`.

    Parameters
    ----------
    A1, A2 : array_like
        Closed-loop state matrices of modes 1 and 2.
    S : array_like
        Symmetric switching matrix.
    C : array_like
        Output matrix; ``J = ∫ yᵀy dt`` with ``y = C x``.
    x0 : array_like
        Initial state.
    t_end : float
        Horizon (s).
    max_events : int
        Cap on pieces; exceeding it raises :class:`SimulationError`.
    sliding_rtol : float
        Relative tolerance of the sliding-motion integration.
    engine : {"compiled", "python"}
        Compiled kernels with the closed-form tail on rays (default), or the pure-Python
        reference (numpy scanner, scipy LSODA while sliding, no tail).
    plant_states : int, optional
        The first ``plant_states`` entries of x are the plant's, the rest constant exogenous
        states (a step disturbance's): the tolerances (dead band, tangency, start on the
        surface) scale with |x|² and ‖A‖ of the plant part only, so they follow the motion
        and not the size of the constant. Default: every state is the plant's.

    Returns
    -------
    Run

    Raises
    ------
    SimulationError
        More than ``max_events`` events, a failed sliding integration, or a state from which
        no motion (either mode, sliding) advances time.

    Examples
    --------
    Switching between an LQR loop and the same loop with three times the gain lowers
    ``J = ∫ x₁² dt`` below the LQR loop's alone:

    >>> import numpy as np
    >>> from pipeline.control.design import lqr_gain, closed_loop
    >>> from pipeline.control.switching import switching_matrix
    >>> A = np.array([[0.0, 1.0], [-1.0, -0.1]])
    >>> B = np.array([[0.0], [1.0]])
    >>> C = np.array([[1.0, 0.0]])
    >>> K = lqr_gain(A, B, np.eye(2), np.eye(1))[0]
    >>> A1, A2 = closed_loop(A, B, K), closed_loop(A, B, 3 * K)
    >>> S = switching_matrix(A1, A2, C)[0]
    >>> run = simulate_switched(A1, A2, S, C, [1.0, 0.0], 20.0)
    >>> alone = simulate_linear(A1, C, [1.0, 0.0], 20.0)
    >>> round(run.J, 4), round(alone.J, 4)
    (0.7996, 0.8481)
    """
    _check_engine(engine)
    run = _Switching(A1, A2, S, C, x0, engine, plant_states, sliding_rtol)
    kind = run.first_motion()
    events = 0
    while run.t < t_end:
        events += 1
        if events > max_events:
            raise SimulationError(f"more than {max_events} switching events before "
                                  f"t = {run.t:.6g} s (of {t_end:g} s); raise max_events (a "
                                  "study file's top-level key, or this function's argument)")
        kind = run.slide(t_end) if kind == SLIDING else run.follow_mode(kind, t_end)
    out = Run(run.pieces, t_end, run.C, label, engine)
    accuracy.check_run(out)
    return out


class _Switching:
    """The state of one switched simulation (pieces so far, t, x, the motions tried in vain
    at the current state) and its steps: a mode until it leaves its region, a slide until it
    exits, and the choice of what follows a state on the surface."""

    def __init__(self, A1, A2, S, C, x0, engine, plant_states, sliding_rtol):
        # contiguous float arrays: the compiled kernels are compiled for exactly these
        A1, A2, S = (np.ascontiguousarray(v, float) for v in (A1, A2, S))
        self.A1, self.A2, self.S = A1, A2, S
        self.C = np.atleast_2d(np.asarray(C, float))
        self.x = np.ascontiguousarray(x0, float).copy()
        self.Q = np.ascontiguousarray(self.C.T @ self.C)
        self.engine, self.rtol = engine, sliding_rtol
        m = self.x.size if plant_states is None else int(plant_states)
        self.w = np.zeros(self.x.size)
        self.w[:m] = 1.0                        # the states the tolerances measure
        self.scanners = {MODE1: _Scanner(A1, S, engine, self.w),
                         MODE2: _Scanner(A2, S, engine, self.w)}
        self.A_of = {MODE1: A1, MODE2: A2}
        self.SA1, self.SA2 = S @ A1, S @ A2
        self.energy = accuracy.EnergyRoute(kernel.output_energy_matrix if engine == "compiled"
                                           else output_energy_matrix)
        self.push_scale = PUSH_TOL * (np.abs(S).max() * max(np.abs(A1[:m, :m]).max(),
                                                            np.abs(A2[:m, :m]).max()) + TINY)
        self.pieces, self.t, self.tried = [], 0.0, set()

    def _g(self):
        return float(self.x @ self.S @ self.x)

    def first_motion(self):
        """The mode of the side x0 is on, or the motion leaving the surface it starts on."""
        kind = MODE1 if self._g() <= 0.0 else MODE2
        if abs(self._g()) <= ON_SURFACE * float(self.x * self.x @ self.w) * np.abs(self.S).max():
            kind = self.after_surface(kind, start=True)
        return kind

    def after_surface(self, kind, start=False):
        """The motion after the surface state x, avoiding those tried there in vain."""
        x = self.x
        nxt = motion_after_surface(kind, float(2.0 * x @ self.SA1 @ x),
                                   float(2.0 * x @ self.SA2 @ x),
                                   self.push_scale * float(x * x @ self.w), start)
        return _next_untried(nxt, self.tried, self._g(), self.t)

    def slide(self, t_end):
        """Slide until an exit or t_end; the next motion."""
        motion, nxt = sliding_motion(self.A1, self.A2, self.S, self.Q, self.x, self.t,
                                     t_end, self.rtol, self.engine)
        if motion[-1].t1 - self.t > MIN_PIECE * max(1.0, self.t):
            self.pieces += motion
            self.t, self.tried = motion[-1].t1, set()
            if self.t < t_end:
                self.x = onto_surface(self.S, motion[-1].x1)
            return nxt
        self.tried.add(SLIDING)                 # exits where it entered: no piece
        return _next_untried(nxt, self.tried, self._g(), self.t)

    def follow_mode(self, kind, t_end):
        """Run mode ``kind`` until it leaves its region or t_end; the next motion."""
        A = self.A_of[kind]
        side = -1 if kind == MODE1 else +1
        tau = self.scanners[kind].first_exit(self.x, side, t_end - self.t)
        t1 = t_end if tau is None else self.t + tau
        if t1 - self.t > MIN_PIECE * max(1.0, self.t):  # a zero-length mode (grazing): none
            # the default route, or where it is not accurate the stepped one (accuracy)
            J, x1, acc = self.energy.piece(A, self.Q, t1 - self.t, self.x)
            self.pieces.append(ModePiece(kind, self.t, t1, self.x, J, A, acc, acc.route))
            self.x, self.t, self.tried = x1, t1, set()
        else:
            self.tried.add(kind)    # its motion leaves its region at once: not this mode here
        return kind if tau is None else self.after_surface(kind)


def _next_untried(nxt, tried, g, t):
    """``nxt`` unless it was tried at this state and advanced no time; then the next
    candidate by the direction of motion.

    A mode tried in vain leaves its own region at once: its trajectory (the scanner's, to
    all orders, not the first derivative) goes to the other side of the surface. If the
    other mode was not tried, it is next; if it too leaves its region at once, both
    trajectories cross into each other's region and the motion slides. A slide tried in
    vain gives way to the mode of the side the state is on, then the other. With all three
    tried the state is one no motion leaves: a simulator failure, never a silent stall.
    """
    if nxt not in tried:
        return nxt
    if nxt == SLIDING:
        order = (MODE1, MODE2) if g <= 0.0 else (MODE2, MODE1)
    else:
        order = (MODE2 if nxt == MODE1 else MODE1, SLIDING)
    for alt in order:
        if alt not in tried:
            return alt
    raise SimulationError(f"no motion advances from the state at t = {t:.9g} s: both "
                          f"modes leave their regions at once and sliding exits at once")


def onto_surface(S, x):
    """One Newton step from x back onto ``xᵀSx = 0`` (removes the integrator's drift)."""
    Sx = S @ x
    gx, grad2 = float(x @ Sx), float(4.0 * Sx @ Sx)
    return x - (2.0 * gx / grad2) * Sx if grad2 > 0 else x


def motion_after_surface(kind, dg1, dg2, tol, start=False):
    """Which motion follows a state on ``g = 0``: MODE1, MODE2 or SLIDING.

    Parameters
    ----------
    kind : int
        The mode that brought the state to the surface (ignored when ``start``).
    dg1, dg2 : float
        ``dg/dt`` under mode 1 and mode 2 at the state.
    tol : float
        Below this ``|dg/dt|`` a field is tangent to the surface, not pushing.
    start : bool
        The state starts on the surface (no mode brought it there).
    """
    if dg1 > tol and dg2 < -tol:
        return SLIDING                   # both fields push into the surface
    if start:
        return MODE2 if dg1 > tol else MODE1
    if kind == MODE1:
        return MODE2 if dg2 >= -tol else MODE1   # grazing: stay
    return MODE1 if dg1 <= tol else MODE2


# ---- sliding -----------------------------------------------------------------------------------
class Dop853Dense:
    """Dense output of :func:`pipeline.control.simulate_kernel.slide`: ``[x, J]`` at any times.

    Called like scipy's ``OdeSolution``: ``dense(t)`` has shape ``(n + 1, len(t))``.
    """

    def __init__(self, T, Y, F):
        self.T, self.Y, self.F = T, Y, F

    def __call__(self, t):
        t = np.asarray(t, float)
        out = kernel.dense_states(np.atleast_1d(t), self.T, self.Y, self.F).T
        return out[:, 0] if t.ndim == 0 else out


def sliding_motion(A1, A2, S, Q, x0, t0, t_end, rtol=1e-11, engine="compiled"):
    """The Filippov sliding motion on ``xᵀSx = 0`` from ``x0`` at ``t0``, until a field
    stops pushing in or ``t_end``.

    Parameters
    ----------
    A1, A2, S : ndarray
        The two closed loops and the switching matrix.
    Q : ndarray
        ``CᵀC``: the motion carries ``J = ∫ xᵀQx dt``.
    x0 : ndarray
        A state on the surface where both fields push in.
    t0, t_end : float
        Start and horizon.
    rtol : float
        Relative tolerance of the integration (atol: SLIDING_ATOL × max|x|).
    engine : {"compiled", "python"}
        DOP853 in :mod:`pipeline.control.simulate_kernel`, finished in closed form once on an
        attracting ray (:func:`fixed_direction`); or scipy's LSODA (the reference).

    Returns
    -------
    pieces : list of SlidingPiece and RayPiece
        The motion, in time order (a RayPiece only ever last).
    next_kind : int
        MODE1 or MODE2 after an exit (MODE1 when the horizon ends the motion).
    """
    _check_engine(engine)
    if engine == "python":
        atol = SLIDING_ATOL * float(np.abs(x0).max())
        piece, nxt = _slide_lsoda(A1, A2, S, Q, x0, t0, t_end, rtol, atol)
        return [piece], nxt
    SA1, SA2 = S @ A1, S @ A2
    z = np.concatenate([x0, [0.0]])
    t, check_from, parts, wait = t0, t0, [], SETTLE_WINDOW
    entry_g, entry_xx = float(x0 @ S @ x0), float(x0 @ x0)    # the level g is held on
    while True:
        status, t1, z1, T, Y, F = kernel.slide(A1, A2, S, Q, z, t, t_end, rtol, SLIDING_ATOL,
                                                MAX_STEP, check_from, SETTLE_WINDOW, SETTLE_TOL,
                                                entry_g, entry_xx)
        if status in (codes.STEP_TOO_SMALL, codes.TOO_MANY_STEPS):
            why = ("step size too small" if status == codes.STEP_TOO_SMALL else
                   f"more than {MAX_SLIDE_STEPS} steps")
            raise SimulationError(f"sliding integration failed at t = {t1:.6g} s "
                                  f"(started at {t0:.6g} s): {why}")
        if T.size > 1:
            parts.append((T, Y, F))
        t, z = float(t1), z1
        if status != codes.DIRECTION_SETTLED:
            break
        x = z[:-1]                  # the error bound is measured from the state itself
        ray = fixed_direction(A1, A2, S, x)
        if ray is not None and ray.holds_from(x):
            pieces = [_sliding_piece(parts, t0, t, x0, z, SA1, SA2)] if parts else []
            c = float(ray.u @ x)
            xr = c * ray.u
            tau = t_end - t
            two_mu = 2.0 * ray.mu
            growth = np.expm1(two_mu * tau) / two_mu if two_mu != 0.0 else tau
            pieces.append(RayPiece(t, t_end, xr, float(xr @ Q @ xr) * growth, ray))
            return pieces, MODE1
        # not (yet) a ray that provably holds: integrate on and test again, waiting twice as
        # long after each refusal (a bounded number of tests per slide)
        wait *= 2.0
        check_from = t + wait
    nxt = {codes.EXIT_TO_MODE1: MODE1, codes.EXIT_TO_MODE2: MODE2}.get(status, MODE1)
    return [_sliding_piece(parts, t0, t, x0, z, SA1, SA2)], nxt


def _sliding_piece(parts, t0, t1, x0, z1, SA1, SA2):
    """One SlidingPiece from the dense output of one or more kernel calls."""
    T = np.concatenate([parts[0][0]] + [p[0][1:] for p in parts[1:]])
    Y = np.concatenate([p[1] for p in parts])
    F = np.concatenate([p[2] for p in parts])
    n = x0.size
    return SlidingPiece(t0, t1, x0, float(z1[n]), Dop853Dense(T, Y, F), z1[:n].copy(),
                        SA1, SA2)


def _slide_lsoda(A1, A2, S, Q, x0, t0, t_end, rtol, atol):
    """The reference sliding motion: scipy's LSODA with events on the exits."""
    n = x0.size
    SA1, SA2 = S @ A1, S @ A2

    def rhs(_, z):
        x = z[:n]
        y1, y2, Sx = A1 @ x, A2 @ x, S @ x
        g = filippov_weight(Sx @ y1, Sx @ y2)       # d1, d2: half of dg/dt under each mode
        out = np.empty(n + 1)
        out[:n] = y1 + g * (y2 - y1)
        out[n] = x @ Q @ x
        return out

    def exit1(_, z):
        return float(2.0 * z[:n] @ SA1 @ z[:n])
    exit1.terminal, exit1.direction = True, -1

    def exit2(_, z):
        return float(2.0 * z[:n] @ SA2 @ z[:n])
    exit2.terminal, exit2.direction = True, +1

    from scipy.integrate import solve_ivp  # the Python reference only: imported there
    z0 = np.concatenate([x0, [0.0]])
    sol = solve_ivp(rhs, (t0, t_end), z0, method="LSODA", rtol=rtol, atol=atol,
                    dense_output=True, events=(exit1, exit2), max_step=MAX_STEP)
    if sol.status == -1:
        raise SimulationError(f"sliding integration failed at t = {t0:.6g} s: {sol.message}")
    t1 = float(sol.t[-1])
    if sol.status == 1:
        nxt = MODE1 if sol.t_events[0].size else MODE2
    else:
        nxt = MODE1
    piece = SlidingPiece(t0, t1, x0, float(sol.y[n, -1]), sol.sol, sol.sol(t1)[:n], SA1, SA2)
    return piece, nxt


# ---- rays of the sliding motion ----------------------------------------------------------------
@dataclass(frozen=True)
class FixedDirection:
    """A direction the sliding motion keeps: ``M(γ*) u = μ u`` on ``uᵀSu = 0``, ``|u| = 1``.

    Along it ``x(t) = e^{μt} c u`` exactly (the field is homogeneous of degree one and γ of
    degree zero). Nearby directions on the surface move relative to it by the ``n − 2``
    eigenvalues ``ν`` of the field's Jacobian on the surface modulo the ray.

    Attributes
    ----------
    u : ndarray
        Unit direction.
    mu : float
        Radial rate.
    gamma : float
        Filippov weight on the ray.
    gap : float
        ``μ − max Re ν``: > 0 means nearby directions converge to u at this rate.
    kappa : float
        Condition number of the eigenvectors of those ``n − 2`` modes: a direction error ε
        never exceeds ``κ ε`` later on (linear order).
    d1, d2 : float
        ``uᵀSA1u`` and ``uᵀSA2u`` (half of dg/dt under each mode): both fields push in
        when d1 > 0 > d2.
    d_slope : float
        ``max ‖SAᵢ + SAᵢᵀ‖``: a direction error e changes ``dᵢ`` by at most about this × e.
    """

    u: np.ndarray
    mu: float
    gamma: float
    gap: float
    kappa: float
    d1: float
    d2: float
    d_slope: float

    def error_bound(self, x):
        """``κ·ε``: a bound on the direction error of the motion from x for all later times."""
        v = x / np.linalg.norm(x)
        return self.kappa * float(np.linalg.norm(v - np.sign(v @ self.u) * self.u))

    def holds_from(self, x):
        """True when the motion from the surface state x provably stays on this ray's
        closed form to DIRECTION_TOL: it attracts (gap > 0), the direction error bound is
        within DIRECTION_TOL, and within that bound both fields keep pushing in (no exit,
        γ strictly inside (0, 1))."""
        if not (self.gap > 0.0 and np.isfinite(self.kappa)) or float(self.u @ x) <= 0.0:
            return False
        bound = self.error_bound(x)
        change = EXIT_MARGIN * self.d_slope * bound
        return bound <= DIRECTION_TOL and self.d1 > change and -self.d2 > change


def fixed_direction(A1, A2, S, x):
    """The fixed direction of the sliding motion nearest the direction of x, or None.

    Newton on ``M(γ(u)) u = μ u``, ``|u|² = 1`` (with ``γ(u) = d1/(d1 − d2)``,
    ``dᵢ = uᵀSAᵢu``) from ``u = x/|x|``. ``g(u) = 0`` follows: ``μ uᵀSu = uᵀS M(γ) u = 0``.
    Then the Jacobian ``D`` of the field at u: g is conserved by the field, so ``Su`` is a
    left eigenvector of D (eigenvalue −μ) and the tangent space T = (Su)⊥ is invariant; in
    an orthonormal basis [u, N] of T, ``D`` is block triangular and ``NᵀDN`` carries the
    ``n − 2`` modes of the direction (gap and κ of :class:`FixedDirection`).
    Returns None where Newton does not reach a fixed direction with ``d1 > d2``.
    """
    A1, A2, S, x = (np.asarray(v, float) for v in (A1, A2, S, x))
    n = x.size
    SA1, SA2 = S @ A1, S @ A2
    G1, G2 = SA1 + SA1.T, SA2 + SA2.T
    dA = A2 - A1
    u = x / np.linalg.norm(x)

    def field_and_jacobian(u):
        d1, d2 = float(u @ SA1 @ u), float(u @ SA2 @ u)
        den = d1 - d2
        if not den > 0.0:
            return None
        gam = d1 / den
        M = A1 + gam * dA
        grad = (d1 * (G2 @ u) - d2 * (G1 @ u)) / den ** 2
        return M @ u, M + np.outer(dA @ u, grad), gam, M, d1, d2

    fj = field_and_jacobian(u)
    if fj is None:
        return None
    mu = float(u @ fj[0])                     # the radial rate: the eigenvalue's first guess
    for _ in range(NEWTON_STEPS):
        fj = field_and_jacobian(u)
        if fj is None:
            return None
        f, D = fj[0], fj[1]
        res = np.concatenate([f - mu * u, [(u @ u - 1.0) / 2.0]])
        Jn = np.zeros((n + 1, n + 1))
        Jn[:n, :n], Jn[:n, n], Jn[n, :n] = D - mu * np.eye(n), -u, u
        try:
            step = np.linalg.solve(Jn, -res)
        except np.linalg.LinAlgError:
            return None
        u, mu = u + step[:n], mu + step[n]
        if np.linalg.norm(step) <= 4 * np.finfo(float).eps:
            break
    u = u / np.linalg.norm(u)
    fj = field_and_jacobian(u)
    if fj is None:
        return None
    f, D, gam, M, d1, d2 = fj
    mu = float(u @ f)
    if np.linalg.norm(f - mu * u) > EIG_RESIDUAL * np.linalg.norm(M, 2):
        return None
    # N: orthonormal basis of {v : (Su)ᵀv = 0, uᵀv = 0}
    N = np.linalg.svd(np.vstack([S @ u, u]))[2][2:].T
    if N.shape[1]:
        nu, V = np.linalg.eig(N.T @ D @ N)
        gap = mu - float(nu.real.max())
        kappa = float(np.linalg.cond(V)) if N.shape[1] > 1 else 1.0
    else:
        gap, kappa = np.inf, 1.0
    slope = max(np.linalg.norm(G1, 2), np.linalg.norm(G2, 2))
    return FixedDirection(u, mu, float(gam), float(gap), kappa, d1, d2, float(slope))


# ---- fixed step --------------------------------------------------------------------------------
def simulate_fixed_step(A1, A2, S, C, x0, t_end, h, label="", engine="compiled"):
    """Simulink-like switching: σ evaluated at each step start and frozen for ``h`` seconds.

    Each step is exact for its frozen mode (``expm``) and so is its contribution to ``J``;
    where the exact motion slides, this one chatters between the modes. ``engine`` picks the
    compiled loop (:func:`pipeline.control.simulate_kernel.fixed_step`) or the numpy one.
    """
    _check_engine(engine)
    A1, A2 = np.asarray(A1, float), np.asarray(A2, float)
    S, C, x = np.asarray(S, float), np.atleast_2d(C), np.asarray(x0, float).copy()
    Q = C.T @ C
    W1, P1 = output_energy_matrix(A1, Q, h)
    W2, P2 = output_energy_matrix(A2, Q, h)
    steps = int(round(t_end / h))
    if engine == "compiled":
        X, sig, J = kernel.fixed_step(W1, P1, W2, P2, S, x, steps)
        return FixedStepRun(np.arange(steps + 1) * h, X, sig, float(J), C, label, h)
    X = np.empty((steps + 1, x.size))
    sig = np.empty(steps + 1)
    J = 0.0
    for k in range(steps):
        X[k] = x
        if x @ S @ x <= 0.0:
            sig[k] = 1
            J += x @ W1 @ x
            x = P1 @ x
        else:
            sig[k] = 2
            J += x @ W2 @ x
            x = P2 @ x
    X[steps], sig[steps] = x, sig[steps - 1] if steps else 1
    return FixedStepRun(np.arange(steps + 1) * h, X, sig, float(J), C, label, h)


@dataclass
class FixedStepRun:
    """Result of :func:`simulate_fixed_step` on its own grid."""

    t: np.ndarray
    X: np.ndarray
    sig: np.ndarray
    J: float
    C: np.ndarray
    label: str
    h: float

    @property
    def n_switches(self):
        return int(np.count_nonzero(np.diff(self.sig[:-1])))

    def outputs(self):
        return self.X @ self.C.T
