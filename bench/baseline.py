"""The benchmark's peer: the switched system as a careful scipy user would simulate it.

Everything here is its own code path: nothing from ``pipeline.control.simulate`` is used.

* Modes: ``solve_ivp`` on ``z = [x, J]`` with ``dx/dt = A_σ x`` and ``dJ/dt = xᵀQx``
  (``Q = CᵀC``), an analytic Jacobian (used by Radau, BDF and LSODA), and a terminal event
  that ends the mode where σ must change.
* Events: on ``g = xᵀSx`` with a direction (mode 1 lives where ``g ≤ 0`` and ends on an up
  crossing, mode 2 the other way), or — when S has rank 2 and is indefinite, so that
  ``S = ½(a bᵀ + b aᵀ)`` and ``g = (aᵀx)(bᵀx)`` — on each factor, which turns the two close
  crossings of g that one step can hide into two separate sign changes.
* Sliding (Filippov): where both fields push into ``g = 0`` (``ġ₁ > 0 > ġ₂``) the motion
  is ``((1−γ)A1 + γA2)x`` with ``γ = ġ₁/(ġ₁ − ġ₂)``, which makes ``d/dt(xᵀSx) = 0``. It
  ends at the exits γ = 0 (``ġ₁`` falls to 0: mode 1 takes over) and γ = 1 (``ġ₂`` rises
  to 0: mode 2), found as events on ``ġ₁`` and ``ġ₂``, the numerators of γ and 1 − γ
  (smooth where γ is not). Its end state is put back on the surface by one Newton step.

A :class:`Config` names one solver set-up (method, rtol, max_step, kind of event); the
absolute tolerance is ``rtol`` times the size of each segment's start state (the motion is
homogeneous in x, so errors are relative to |x|).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["Config", "BaselineRun", "Segment", "TooSlow", "factorize", "simulate"]

MODE1, MODE2, SLIDING = 1, 2, 0
RANK_TOL = 1e-12           # an eigenvalue of S below this × the largest counts as zero
ON_ZERO = 1e-9             # a factor this small relative to |a||x| is on its zero line
BAND = 16 * np.finfo(float).eps   # g must pass this × |x||Sx| beyond 0 to cross (a factor:
                                  # × ‖f‖|x|): a few roundings of the state, no more
DECIDE_TOL = 1e-12         # ġ counts as zero below this × |x|²‖S‖‖A‖
MIN_SEGMENT = 1e-12        # s (relative to max(1, t)): a shorter mode is a graze, no segment


@dataclass(frozen=True)
class Config:
    """One solver set-up of the baseline.

    Attributes
    ----------
    method : str
        ``solve_ivp`` method: RK45, DOP853, LSODA, Radau or BDF.
    rtol : float
        Relative tolerance (the absolute one is ``rtol`` × the segment's start size).
    max_step : float or None
        Largest step (s); None leaves solve_ivp's default (unbounded).
    events : str
        ``"quadratic"`` (events on xᵀSx) or ``"factors"`` (on aᵀx and bᵀx; rank-2 S only).
    atol_scale : float
        ``atol = atol_scale × rtol × ‖x‖∞`` with x the state at each segment's start.
    """

    method: str
    rtol: float
    max_step: float | None = None
    events: str = "quadratic"
    atol_scale: float = 1.0

    def describe(self):
        """The set-up in words: ``LSODA, rtol 1e-11, atol 1e-11·‖x‖∞, no max_step, ...``."""
        step = "no max_step" if self.max_step is None else f"max_step {self.max_step:g} s"
        ev = "events on xᵀSx" if self.events == "quadratic" else "events on the factors of xᵀSx"
        atol = self.atol_scale * self.rtol
        return f"{self.method}, rtol {self.rtol:.0e}, atol {atol:.0e}·‖x‖∞, {step}, {ev}"


class TooSlow(Exception):
    """Raised when a run passes its CPU-time deadline (the search gives such set-ups up)."""


@dataclass(frozen=True)
class Segment:
    """One motion: kind 1 or 2 (a mode) or 0 (sliding), from ``t0`` (state x0) to ``t1`` (x1)."""

    kind: int
    t0: float
    t1: float
    x0: np.ndarray
    x1: np.ndarray


@dataclass
class BaselineRun:
    """Result of :func:`simulate`.

    Attributes
    ----------
    J : float
        ``∫₀^t_end yᵀy dt`` (the integrated extra state, summed over segments).
    segments : list of Segment
        In time order, consecutive segments of one kind merged (a graze splits none).
    nfev : int
        Right-hand-side evaluations over all segments.
    """

    J: float
    segments: list
    nfev: int

    @property
    def switch_times(self):
        return [s.t0 for s in self.segments[1:]]

    @property
    def switch_norms(self):
        """|x| at each switch (to tell the switches that matter from those near x = 0)."""
        return [float(np.linalg.norm(s.x0)) for s in self.segments[1:]]

    @property
    def n_switches(self):
        return len(self.segments) - 1

    @property
    def sliding_intervals(self):
        return [(s.t0, s.t1) for s in self.segments if s.kind == SLIDING]

    def norm_at(self, t):
        """|x(t)|, interpolated geometrically between the ends of the segment holding t."""
        for s in self.segments:
            if s.t0 <= t <= s.t1:
                n0, n1 = float(np.linalg.norm(s.x0)), float(np.linalg.norm(s.x1))
                if s.t1 == s.t0 or n0 == 0 or n1 == 0:
                    return n0
                return n0 * (n1 / n0) ** ((t - s.t0) / (s.t1 - s.t0))
        raise ValueError(f"t = {t} is outside the run")


def factorize(S):
    """``(a, b)`` with ``S = ½(a bᵀ + b aᵀ)`` if S is rank 2 and indefinite, else None."""
    w, V = np.linalg.eigh(S)
    big = np.abs(w) > RANK_TOL * np.abs(w).max()
    if big.sum() != 2 or not (w[big].min() < 0 < w[big].max()):
        return None
    lo, hi = int(np.argmin(w)), int(np.argmax(w))
    u, v = np.sqrt(w[hi]) * V[:, hi], np.sqrt(-w[lo]) * V[:, lo]
    return u - v, u + v        # (uᵀx)² − (vᵀx)² = ((u − v)ᵀx)((u + v)ᵀx)


class _System:
    """The matrices every segment needs, computed once per run."""

    def __init__(self, A1, A2, S, C):
        self.A = {MODE1: np.asarray(A1, float), MODE2: np.asarray(A2, float)}
        self.S = np.asarray(S, float)
        C = np.atleast_2d(np.asarray(C, float))
        self.Q = C.T @ C
        self.n = self.S.shape[0]
        self.SA1, self.SA2 = self.S @ self.A[MODE1], self.S @ self.A[MODE2]
        self.M1, self.M2 = self.SA1 + self.SA1.T, self.SA2 + self.SA2.T   # ∇(xᵀSA x) = M x
        self.D = self.A[MODE2] - self.A[MODE1]
        self.scale = np.abs(self.S).max() * max(np.abs(A1).max(), np.abs(A2).max())
        self.qnorm = np.linalg.norm(self.Q, 2)

    def rates(self, x):
        """Half of dg/dt under mode 1 and under mode 2."""
        return float(x @ self.SA1 @ x), float(x @ self.SA2 @ x)

    def next_motion(self, came_from, x):
        """The motion that follows a state on g = 0 reached in mode ``came_from``."""
        d1, d2 = self.rates(x)
        tol = DECIDE_TOL * float(x @ x) * self.scale
        if d1 > tol and d2 < -tol:
            return SLIDING                          # both fields push into the surface
        if came_from == MODE1:                      # g rose to 0 under mode 1
            return MODE2 if d2 >= -tol else MODE1   # mode 2 pushes back: only a graze
        return MODE1 if d1 <= tol else MODE2

    def start_motion(self, x):
        g = float(x @ self.S @ x)
        if abs(g) > 1e-14 * float(x @ x) * np.abs(self.S).max():
            return MODE1 if g <= 0 else MODE2
        d1, d2 = self.rates(x)
        tol = DECIDE_TOL * float(x @ x) * self.scale
        if d1 > tol and d2 < -tol:
            return SLIDING
        return MODE2 if d1 > tol else MODE1

    def onto_surface(self, x):
        """One Newton step along ∇g back onto xᵀSx = 0 (removes the integrator's drift)."""
        Sx = self.S @ x
        grad2 = 4.0 * float(Sx @ Sx)
        return x - (2.0 * float(x @ Sx) / grad2) * Sx if grad2 > 0 else x


def _guard(fun, deadline):
    """``fun`` that raises TooSlow once the process has used its CPU-time budget."""
    if deadline is None:
        return fun

    def guarded(t, z):
        if time.process_time() > deadline:
            raise TooSlow
        return fun(t, z)
    return guarded


def _event(value, direction, t0):
    """A terminal solve_ivp event of ``value(x)`` for a segment that starts at ``t0``.

    A segment starts on a zero of its own event (g = 0 after a switch, ġ₁ = 0 at a slide's
    end). At ``t0`` the event reports the side it starts from (−direction), so the state's
    rounding there cannot pass for a crossing: LSODA's dense output does not reproduce the
    step's start exactly, and brentq would then see no sign change and fail.
    """
    inside = -float(direction)

    def event(t, z):
        v = value(z)
        return inside * abs(v) if t - t0 <= 1e-12 * max(1.0, abs(t0)) else v
    event.terminal, event.direction = True, float(direction)
    return event


def _tolerances(system, x, cfg):
    """Absolute tolerances of [x, J] relative to the segment's start (the motion is linear)."""
    size = float(np.abs(x).max())
    atol = np.full(system.n + 1, cfg.atol_scale * cfg.rtol * size)
    atol[-1] *= size * system.qnorm
    return atol


def _mode_segment(system, kind, x, t, t_end, cfg, factors, deadline):
    A, Q, n = system.A[kind], system.Q, system.n

    def rhs(_, z):
        x_ = z[:n]
        out = np.empty(n + 1)
        out[:n] = A @ x_
        out[n] = x_ @ Q @ x_
        return out

    jac_m = np.zeros((n + 1, n + 1))
    jac_m[:n, :n] = A

    def jac(_, z):
        jac_m[n, :n] = 2.0 * (Q @ z[:n])
        return jac_m

    up = +1 if kind == MODE1 else -1     # the direction in which g leaves this mode's region
    if factors is None:

        S = system.S

        def g(z):   # past a rounding band: g's noise along a tangent start is no crossing
            x_ = z[:n]
            Sx = S @ x_
            return x_ @ Sx - up * BAND * np.sqrt((x_ @ x_) * (Sx @ Sx))
        events = [_event(g, up, t)]
    else:
        events = []
        fx = [float(f @ x) for f in factors]
        for i, f in enumerate(factors):
            other = fx[1 - i]
            if abs(fx[i]) <= ON_ZERO * np.linalg.norm(f) * np.linalg.norm(x):
                direction = up * np.sign(other)   # on its zero line: g = fᵢ·other must rise/fall
            else:
                direction = -np.sign(fx[i])       # any crossing of its zero line flips g
            band = direction * BAND * np.linalg.norm(f)
            events.append(_event(lambda z, f=f, b=band: f @ z[:n] - b * np.linalg.norm(z[:n]),
                                 direction, t))

    kw = {} if cfg.max_step is None else {"max_step": cfg.max_step}
    if cfg.method in ("Radau", "BDF", "LSODA"):
        kw["jac"] = jac
    sol = solve_ivp(_guard(rhs, deadline), (t, t_end), np.append(x, 0.0), method=cfg.method,
                    rtol=cfg.rtol, atol=_tolerances(system, x, cfg), events=events, **kw)
    if sol.status == -1:
        raise RuntimeError(f"solve_ivp {cfg.method} failed in mode {kind} at t = {t:.6g} s: "
                           f"{sol.message}")
    hit = sol.status == 1 and sol.t[-1] < t_end
    return float(sol.t[-1]), sol.y[:n, -1].copy(), float(sol.y[n, -1]), hit, sol.nfev


def _sliding_segment(system, x, t, t_end, cfg, deadline):
    A1, SA1, SA2, M1, M2 = system.A[MODE1], system.SA1, system.SA2, system.M1, system.M2
    D, Q, n = system.D, system.Q, system.n

    def weight(x_):
        d1, d2 = x_ @ SA1 @ x_, x_ @ SA2 @ x_
        den = d1 - d2
        return (min(max(d1 / den, 0.0), 1.0) if den > 0 else 0.5), d1, d2, den

    def rhs(_, z):
        x_ = z[:n]
        gam = weight(x_)[0]
        out = np.empty(n + 1)
        out[:n] = A1 @ x_ + gam * (D @ x_)
        out[n] = x_ @ Q @ x_
        return out

    def jac(_, z):
        x_ = z[:n]
        gam, d1, d2, den = weight(x_)
        J = np.zeros((n + 1, n + 1))
        J[:n, :n] = A1 + gam * D
        if den > 0 and 0.0 < d1 / den < 1.0:          # ∇γ = (d1 ∇d2 − d2 ∇d1) / den²
            grad = (d1 * (M2 @ x_) - d2 * (M1 @ x_)) / (den * den)
            J[:n, :n] += np.outer(D @ x_, grad)
        J[n, :n] = 2.0 * (Q @ x_)
        return J

    exit_to_mode1 = _event(lambda z: z[:n] @ SA1 @ z[:n], -1, t)  # γ = 0: ġ₁ falls to 0
    exit_to_mode2 = _event(lambda z: z[:n] @ SA2 @ z[:n], +1, t)  # γ = 1: ġ₂ rises to 0

    kw = {} if cfg.max_step is None else {"max_step": cfg.max_step}
    if cfg.method in ("Radau", "BDF", "LSODA"):
        kw["jac"] = jac
    sol = solve_ivp(_guard(rhs, deadline), (t, t_end), np.append(x, 0.0), method=cfg.method,
                    rtol=cfg.rtol, atol=_tolerances(system, x, cfg),
                    events=[exit_to_mode1, exit_to_mode2], **kw)
    if sol.status == -1:
        raise RuntimeError(f"solve_ivp {cfg.method} failed while sliding at t = {t:.6g} s: "
                           f"{sol.message}")
    nxt = MODE1 if sol.t_events[0].size else MODE2     # which exit ended the slide
    return float(sol.t[-1]), system.onto_surface(sol.y[:n, -1]), float(sol.y[n, -1]), nxt, sol.nfev


def simulate(A1, A2, S, C, x0, t_end, config, max_events=5000, deadline=None):
    """Simulate ``dx/dt = A_σ x``, σ = 1 where xᵀSx ≤ 0 else 2, with Filippov sliding.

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
    config : Config
        Solver set-up.
    max_events : int
        Cap on solver calls (a runaway raises RuntimeError).
    deadline : float, optional
        ``time.process_time()`` value after which :class:`TooSlow` is raised.

    Returns
    -------
    BaselineRun
    """
    system = _System(A1, A2, S, C)
    factors = None
    if config.events == "factors":
        factors = factorize(system.S)
        if factors is None:
            raise ValueError("events on the factors need a rank-2 indefinite S")
    x, t = np.asarray(x0, float).copy(), 0.0
    kind = system.start_motion(x)
    J, nfev, segments, steps = 0.0, 0, [], 0
    while t < t_end:
        steps += 1                     # zero-length grazes count too: a runaway is an error
        if steps > max_events:
            raise RuntimeError(f"more than {max_events} segments before t = {t:.6g} s")
        t0, x_start = t, x
        if kind == SLIDING:
            t, x, dJ, after_slide, nf = _sliding_segment(system, x, t, t_end, config, deadline)
            hit = False
        else:
            t, x, dJ, hit, nf = _mode_segment(system, kind, x, t, t_end, config, factors, deadline)
        J, nfev = J + dJ, nfev + nf
        if t - t0 > MIN_SEGMENT * max(1.0, t0) or kind == SLIDING:
            if segments and segments[-1].kind == kind:      # a graze splits one motion in two
                segments[-1] = Segment(kind, segments[-1].t0, t, segments[-1].x0, x)
            else:
                segments.append(Segment(kind, t0, t, x_start, x))
        if kind == SLIDING:
            kind = after_slide
        elif hit:
            kind = system.next_motion(kind, x)
    return BaselineRun(J, segments, nfev)
