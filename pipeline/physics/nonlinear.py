"""Linear designs on the nonlinear plant: a three-phase fault, applied and cleared, with
state feedback (single or switched) acting through limited inputs.

The controller is digital: every ``step`` seconds it reads the state, picks its mode
(σ = 1 where ``(x − x₀)ᵀS(x − x₀) ≤ 0``, as Algorithm II) and holds
``u = u₀ − K_σ (x − x₀)``, clipped to the input limits, until the next sample. Between
samples the plant is integrated with classical Runge–Kutta on substeps short enough for its
fastest mode. Where the exact switched linear motion slides, this controller chatters at
its sampling rate, as a real one would.

Faults (:class:`Fault`): a bolted (or reactance ``x_f``) three-phase fault at bus E, or a
bolted fault at the machine terminal (``v_t = 0``: no electrical power, ``i_d = E'q/x'_d``),
applied at ``t_on`` and cleared ``duration`` later with the network restored.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.control import metrics
from pipeline.physics import plant as physics

__all__ = ["Fault", "FeedbackLaw", "NonlinearRun", "simulate", "critical_clearing_time"]

RK_STABILITY = 2.5          # |λ h| kept below this per RK4 substep (its limit is 2.78)
MODE_DEAD_BAND = 1e-12      # |g| this small (relative) counts as g = 0: rounding, not a side
AT_OPERATING_POINT = 1e-12  # |x − x₀| this small is the operating point (drift by rounding)


@dataclass(frozen=True)
class Fault:
    """A three-phase fault at ``bus`` ("E" or "terminal"), on at ``t_on`` for ``duration`` s."""

    t_on: float = 0.1
    duration: float = 0.05
    bus: str = "E"
    x_f: float = 0.0

    def active(self, t):
        return self.t_on <= t < self.t_on + self.duration


@dataclass(frozen=True)
class FeedbackLaw:
    """State feedback on the deviation from the operating point.

    ``gains``: one (m × 4) gain per mode; ``inputs``: the plant inputs they drive (names of
    ``physics.UPFC_INPUTS`` or ``"PSS"``); ``S``: the switching matrix (None: one mode);
    ``limits``: ``{input: (low, high)}`` bounds of each input's deviation.
    """

    gains: tuple
    inputs: tuple
    S: np.ndarray | None = None
    limits: dict | None = None

    def mode(self, dx):
        """σ = 1 where ``dxᵀS dx`` is ≤ 0 or within rounding of 0 (:data:`MODE_DEAD_BAND`
        relative to ``|dx|² max|S|``), and at the operating point itself
        (``|dx| ≤`` :data:`AT_OPERATING_POINT`): there the master loop acts."""
        if self.S is None:
            return 1
        g, size = float(dx @ self.S @ dx), float(dx @ dx)
        if size <= AT_OPERATING_POINT ** 2:
            return 1
        return 1 if g <= MODE_DEAD_BAND * size * np.abs(self.S).max() else 2

    def action(self, dx, mode):
        du = -(self.gains[mode - 1] @ dx)
        if self.limits:
            for k, name in enumerate(self.inputs):
                low, high = self.limits.get(name, (-math.inf, math.inf))
                du[k] = min(max(du[k], low), high)
        return du


@dataclass
class NonlinearRun:
    """Samples of a nonlinear run: ``t``, states ``x``, mode ``sigma``, input deviations
    ``du`` (at the controller's sampling instants)."""

    t: np.ndarray
    x: np.ndarray
    sigma: np.ndarray
    du: np.ndarray
    op: physics.OperatingPoint
    fault: Fault

    def deviation(self):
        return self.x - self.op.x

    def stable(self):
        """Transiently stable over the horizon: no pole slip (|Δδ| < π throughout)."""
        dd = np.abs(self.deviation()[:, 0])
        return bool(np.all(np.isfinite(dd)) and dd.max() < math.pi)

    def decaying(self, window=1.0):
        """The angle swing of the last ``window`` seconds is below that of the first
        ``window`` after clearing (small-signal damping, beside :meth:`stable`)."""
        dd = np.abs(self.deviation()[:, 0])
        cleared = self.fault.t_on + self.fault.duration
        first = dd[(self.t >= cleared) & (self.t < cleared + window)]
        last = dd[self.t >= self.t[-1] - window]
        return bool(self.stable() and first.size and last.max() < first.max())

    def n_switches(self, after=0.0):
        s = self.sigma[self.t >= after]
        return int(np.count_nonzero(np.diff(s)))


def _split_inputs(law, u0):
    """Index map: which UPFC input (0–3) or PSS (4) each law input drives."""
    names = physics.UPFC_INPUTS + ("PSS",)
    return [names.index(n) for n in law.inputs]


def simulate(plant, op, law, fault, t_end, step=1e-3, fast_rate=None, compiled=True):
    """Run the nonlinear plant through ``fault`` under ``law`` from the operating point.

    Parameters
    ----------
    plant : physics.Plant
    op : physics.OperatingPoint
        Pre-fault (and post-fault) equilibrium.
    law : FeedbackLaw or None
        None: inputs held at the operating point (open loop).
    fault : Fault
    t_end : float
        Horizon (s).
    step : float
        Controller sampling period (s).
    fast_rate : float, optional
        Largest |eigenvalue| of the closed loops (sets the RK4 substep); default from the
        plant's linearization at ``op`` and the law's gains.
    compiled : bool
        Run the compiled loop (:mod:`pipeline.physics.nonlinear_kernel`); False runs the Python
        reference, which gives the same numbers more slowly.

    Returns
    -------
    NonlinearRun
    """
    healthy = physics.network_inverse(plant)
    faulted = physics.network_inverse(plant, fault.x_f) if fault.bus == "E" else None
    which = _split_inputs(law, op.u) if law else []
    if fast_rate is None:
        fast_rate = _fastest_rate(plant, op, law, which)
    n_sub = max(1, math.ceil(step * fast_rate / RK_STABILITY))
    h = step / n_sub
    n = int(round(t_end / step))
    t = np.arange(n + 1) * step
    if compiled:
        X, sig, DU = _compiled(plant, op, law, fault, which, healthy, faulted, n, step, n_sub)
        return NonlinearRun(t, X, sig, DU, op, fault)
    X = np.empty((n + 1, 4))
    sig = np.ones(n + 1, dtype=int)
    DU = np.zeros((n + 1, len(which)))
    x = op.x.astype(float).copy()
    X[0] = x
    for k in range(n):
        tk = t[k]
        dx = x - op.x
        mode = law.mode(dx) if law else 1
        du = law.action(dx, mode) if law else np.zeros(0)
        u, pss = op.u.copy(), 0.0
        for j, idx in enumerate(which):
            if idx == 4:
                pss += du[j]
            else:
                u[idx] += du[j]
        on = fault.active(tk)
        N_inv = faulted if (on and faulted is not None) else healthy
        terminal = on and fault.bus == "terminal"
        for _ in range(n_sub):
            x = _rk4(plant, x, u, op, pss, N_inv, terminal, h)
        X[k + 1], sig[k], DU[k] = x, mode, du
    sig[n], DU[n] = sig[n - 1], DU[n - 1]
    return NonlinearRun(t, X, sig, DU, op, fault)


def _compiled(plant, op, law, fault, which, healthy, faulted, n, step, n_sub):
    from pipeline.physics import nonlinear_kernel as kern
    m = len(which)
    gains = np.zeros((2, m, 4))
    low, high = np.full(m, -math.inf), np.full(m, math.inf)
    S, has_S, band = np.zeros((4, 4)), False, 0.0
    if law:
        for mode, K in enumerate(law.gains):
            gains[mode] = K
        if law.S is not None:
            S, has_S = np.asarray(law.S, float), True
            band = MODE_DEAD_BAND * np.abs(S).max()
        for k, name in enumerate(law.inputs):
            low[k], high[k] = (law.limits or {}).get(name, (-math.inf, math.inf))
    rows_f = kern.current_rows(faulted) if faulted is not None else np.zeros((2, 8))
    kind = {"E": 1, "terminal": 2}[fault.bus]
    return kern.run(kern.parameters(plant, op), kern.current_rows(healthy), rows_f, kind,
                    fault.t_on, fault.t_on + fault.duration, op.x.astype(float),
                    op.u.astype(float), gains, S, has_S, band, AT_OPERATING_POINT ** 2,
                    np.array(which, dtype=np.int64),
                    low, high, n, step, n_sub)


def _fastest_rate(plant, op, law, which):
    lin = physics.linearize(plant, op)
    rates = [np.abs(np.linalg.eigvals(lin.A)).max()]
    if law:
        B = lin.B[:, which]
        rates += [np.abs(np.linalg.eigvals(lin.A - B @ K)).max() for K in law.gains]
    return float(max(rates))


def _rk4(plant, x, u, op, pss, N_inv, terminal, h):
    f = lambda y: _field(plant, y, u, op, pss, N_inv, terminal)
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def _field(plant, x, u, op, pss, N_inv, terminal):
    m, e = plant.machine, plant.exciter
    if terminal:                     # bolted fault at the terminal: v_t = 0
        Pe, Vt, i_d = 0.0, 0.0, x[2] / m.xd1
    else:
        Pe, Vt, i_d, _ = physics.electrical(plant, x, u, N_inv)
    efd = min(max(x[3], e.Efd_min), e.Efd_max)
    dEfd = (e.KA * (op.Vref - Vt + pss) - x[3]) / e.TA
    if (x[3] >= e.Efd_max and dEfd > 0) or (x[3] <= e.Efd_min and dEfd < 0):
        dEfd = 0.0                   # windup-free limit on the field voltage
    return np.array([m.omega0 * x[1],
                     (op.Pm - Pe - m.D * x[1]) / m.M,
                     (efd - x[2] - (m.xd - m.xd1) * i_d) / m.Td0,
                     dEfd])


def critical_clearing_time(plant, op, law, t_end=5.0, bus="E", t_on=0.1, upper=1.0,
                           resolution=1e-3, step=1e-3, x_f=0.0):
    """The longest fault duration after which the run is still :meth:`stable`, by
    bisection on ``[0, upper]`` to ``resolution`` seconds (assumes one stable interval
    starting at 0). Returns ``upper`` if even that is stable, 0.0 if nothing is.

    Raises
    ------
    ValueError
        If the horizon leaves less than 1 s after the longest fault tried.
    """
    if t_end < t_on + upper + 1.0:
        raise ValueError(f"critical_clearing_time: t_end = {t_end:g} s leaves less than 1 s "
                         f"after a fault on from {t_on:g} s for up to {upper:g} s")
    fast = _fastest_rate(plant, op, law, _split_inputs(law, op.u) if law else [])

    def ok(d):
        return simulate(plant, op, law, Fault(t_on, d, bus, x_f), t_end, step, fast).stable()

    if ok(upper):
        return upper
    lo, hi = 0.0, upper
    if not ok(resolution):
        return 0.0
    lo = resolution
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def linear_prediction(plant, op, law, run, output, t_end=None):
    """What the linearization at ``op`` predicts after the fault has cleared.

    Starts the linear closed loop(s) (``A − B K_σ`` with the same switching matrix) from the
    nonlinear run's deviation at the first sample after clearing, and returns the linear
    run and the index of that sample. ``output`` names the state whose row is C.
    """
    from pipeline.control.simulate import simulate_linear, simulate_switched
    lin = physics.linearize(plant, op)
    B = lin.B[:, _split_inputs(law, op.u)]
    k0 = int(np.searchsorted(run.t, run.fault.t_on + run.fault.duration - 1e-12))
    dx0 = run.deviation()[k0]
    C = np.eye(4)[[physics.STATES.index(output)]]
    horizon = (t_end or run.t[-1]) - run.t[k0]
    loops = [lin.A - B @ K for K in law.gains]
    if law.S is None:
        return simulate_linear(loops[0], C, dx0, horizon), k0
    return simulate_switched(loops[0], loops[1], law.S, C, dx0, horizon), k0


def output_energy(run, output, start=0):
    """``∫ y² dt`` of the deviation of one state from sample ``start`` on (trapezoid)."""
    y = run.deviation()[start:, physics.STATES.index(output)]
    return float(np.trapezoid(y * y, run.t[start:]))


@dataclass
class FaultResponse:
    """One controller through one fault: the nonlinear run, the linear prediction from the
    post-fault state, and the critical clearing time."""

    run: NonlinearRun
    linear: object
    k0: int
    cct: float
    output: str

    def metrics(self):
        """J (∫ y² dt after clearing), Mp, Ts (2 %) and peak |y| of the deviation from
        clearing on, switches — nonlinear and linear — and the CCT."""
        j = physics.STATES.index(self.output)
        y = self.run.deviation()[self.k0:, j]
        t_lin = self.run.t[self.k0:] - self.run.t[self.k0]
        y_lin = self.linear.outputs(t_lin)[:, 0]
        t = self.run.t[self.k0:] - self.run.t[self.k0]
        return {"J nonlinear": output_energy(self.run, self.output, self.k0),
                "J linear": self.linear.J,
                "Mp nonlinear": metrics.peak_overshoot(t, y),
                "Mp linear": metrics.peak_overshoot(t, y_lin),
                "Ts2 nonlinear": metrics.settling_time(t, y, 0.02),
                "Ts2 linear": metrics.settling_time(t, y_lin, 0.02),
                "max |y| nonlinear": float(np.abs(y).max()),
                "max |y| linear": float(np.abs(y_lin).max()),
                "switches nonlinear": self.run.n_switches(after=self.run.t[self.k0]),
                "switches linear": self.linear.n_switches,
                "stable": self.run.stable(), "decaying": self.run.decaying(),
                "CCT (s)": self.cct}


def fault_response(plant, op, law, fault, t_end, step, output, cct_resolution=2e-3):
    """:func:`simulate`, :func:`linear_prediction` and :func:`critical_clearing_time` of
    one controller (a module-level function, so that worker processes can run it)."""
    run = simulate(plant, op, law, fault, t_end, step)
    lin, k0 = linear_prediction(plant, op, law, run, output)
    cct = critical_clearing_time(plant, op, law, t_end=t_end, bus=fault.bus,
                                 t_on=fault.t_on, upper=min(1.0, t_end - fault.t_on - 1.0),
                                 resolution=cct_resolution, step=step, x_f=fault.x_f)
    return FaultResponse(run, lin, k0, cct, output)
