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

__all__ = ["Fault", "FeedbackLaw", "NonlinearRun", "ClearingTime", "simulate",
           "critical_clearing_time", "loop_eigenvalue", "convergence", "dc_link_power",
           "CRITERION", "RETURN_CRITERION"]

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

    def samples(self, step):
        """``(k_on, k_off)``: the fault acts on the controller steps ``k_on <= k < k_off``
        (whole samples: ``t_on`` and ``duration`` rounded to multiples of ``step``, so a
        50 ms fault sampled every 1 ms lasts exactly 50 steps; comparing floats,
        ``0.1 + 0.05 = 0.15000000000000002`` took a 51st)."""
        k_on = int(round(self.t_on / step))
        return k_on, k_on + int(round(self.duration / step))

    def active_at(self, k, step):
        """Whether the fault acts on controller step ``k`` (see :meth:`samples`)."""
        k_on, k_off = self.samples(step)
        return k_on <= k < k_off

    def clearing(self, step):
        """The clearing instant on the sampling grid (s)."""
        return self.samples(step)[1] * step


@dataclass(frozen=True)
class FeedbackLaw:
    """State feedback on the deviation from the operating point.

    ``gains``: one (m × 4) gain per mode; ``inputs``: the plant inputs they drive (names of
    ``physics.UPFC_INPUTS`` or ``"PSS"``); ``S``: the switching matrix (None: one mode);
    ``limits``: ``{input: (low, high)}`` bounds of each input's deviation.

    A switched law may have a ``hysteresis`` band (relative, as :data:`MODE_DEAD_BAND`: the
    mode changes from 1 to 2 only where ``g > h |dx|² max|S|`` and back only where
    ``g ≤ −h |dx|² max|S|``) and a minimum ``dwell`` time (s: no change of mode sooner than
    ``dwell`` after the last one, counted in whole samples). Both 0: the plain law.
    """

    gains: tuple
    inputs: tuple
    S: np.ndarray | None = None
    limits: dict | None = None
    hysteresis: float = 0.0
    dwell: float = 0.0

    def mode(self, dx, previous=1):
        """σ = 1 where ``dxᵀS dx`` is ≤ 0 or within rounding of 0 (:data:`MODE_DEAD_BAND`
        relative to ``|dx|² max|S|``), and at the operating point itself
        (``|dx| ≤`` :data:`AT_OPERATING_POINT`): there the master loop acts. With a
        :attr:`hysteresis` band the threshold depends on the ``previous`` mode."""
        if self.S is None:
            return 1
        g, size = float(dx @ self.S @ dx), float(dx @ dx)
        if size <= AT_OPERATING_POINT ** 2:
            return 1
        h = self.hysteresis if previous == 2 else -self.hysteresis
        return 1 if g <= (MODE_DEAD_BAND - h) * size * np.abs(self.S).max() else 2

    def dwell_samples(self, step):
        """The minimum dwell in controller samples (0: none)."""
        return int(math.ceil(self.dwell / step - 1e-9)) if self.dwell > 0 else 0

    def action(self, dx, mode):
        du = -(self.gains[mode - 1] @ dx)
        if self.limits:
            for k, name in enumerate(self.inputs):
                low, high = self.limits.get(name, (-math.inf, math.inf))
                du[k] = min(max(du[k], low), high)
        return du


POLE_SLIP = math.pi          # rad: |Δδ| beyond this from the post-fault equilibrium is a pole slip
RETURN_WINDOW = 2.0          # s: the end of the horizon over which a return is judged
CENTRE_TOL = 0.02            # rad: the centre of the last swing this close to the equilibrium
CENTRE_SHARE = 0.25          #      (or within this share of the swing: large swings are lopsided)
SETTLED = 1e-3               # rad: a last swing this small has settled
RETURN_CRITERION = (f"no pole slip (|Δδ| < π rad from the post-fault equilibrium throughout), "
                    f"the centre ½(max + min) of Δδ over the last {RETURN_WINDOW:g} s within "
                    f"{CENTRE_TOL:g} rad (or {CENTRE_SHARE:g} of the swing there) of the "
                    f"post-fault equilibrium, and that swing (max − min) below {SETTLED:g} rad "
                    f"or below the swing of the first {RETURN_WINDOW:g} s after clearing (on "
                    "a shorter horizon, windows of half the time after clearing)")
CRITERION = ("return to the post-fault equilibrium within the horizon (" + RETURN_CRITERION +
             "), in a loop whose post-fault equilibrium is asymptotically stable")
CONVERGENCE_TOL = {"d_delta": 1e-3, "J": 1e-3}    # rad (max over the run), relative
CHATTER = 0.02               # s: holds of σ shorter than this count as one sliding episode


@dataclass
class NonlinearRun:
    """Samples of a nonlinear run: ``t``, states ``x``, mode ``sigma``, input deviations
    ``du`` (at the controller's sampling instants); ``step`` the sampling period, ``n_sub``
    the RK4 substeps per sample, ``which`` the plant input (0–3 UPFC, 4 PSS) of each
    column of ``du``."""

    t: np.ndarray
    x: np.ndarray
    sigma: np.ndarray
    du: np.ndarray
    op: physics.OperatingPoint
    fault: Fault
    step: float = 1e-3
    n_sub: int = 1
    which: tuple = ()

    def deviation(self):
        return self.x - self.op.x

    @property
    def k_clear(self):
        """The sample at which the fault is cleared."""
        return self.fault.samples(self.step)[1]

    def pole_slip(self):
        """|Δδ| reached :data:`POLE_SLIP` (or the run blew up) within the horizon."""
        dd = np.abs(self.deviation()[:, 0])
        return bool(not np.all(np.isfinite(dd)) or dd.max() >= POLE_SLIP)

    def end_state(self, window=RETURN_WINDOW):
        """Where the run ends up: the centre ½(max + min) of Δδ over the last ``window`` s,
        the swing (max − min) there, and the mean Δω."""
        tail = self.deviation()[self.t >= self.t[-1] - window]
        return {"end Δδ centre (rad)": float(0.5 * (tail[:, 0].max() + tail[:, 0].min())),
                "end Δδ swing (rad)": float(np.ptp(tail[:, 0])),
                "end Δω (pu)": float(tail[:, 1].mean())}

    def returned(self, window=RETURN_WINDOW):
        """Back at (or returning to) the post-fault equilibrium (the pre-fault point: the
        network is restored) by :data:`RETURN_CRITERION`. On a horizon shorter than two
        windows after clearing, the window is half of what is left (the two never overlap)."""
        if self.pole_slip():
            return False
        dd = self.deviation()[:, 0]
        cleared = self.k_clear * self.step
        window = min(window, 0.5 * (self.t[-1] - cleared))
        end = self.end_state(window)
        first = dd[(self.t >= cleared) & (self.t < cleared + window)]
        swing, centre = end["end Δδ swing (rad)"], end["end Δδ centre (rad)"]
        centred = abs(centre) <= max(CENTRE_TOL, CENTRE_SHARE * swing)
        dying = swing <= SETTLED or bool(first.size and swing < np.ptp(first))
        return bool(centred and dying)

    def stable(self):
        """Stable by :data:`RETURN_CRITERION` (:meth:`returned`)."""
        return self.returned()

    def decaying(self, window=1.0):
        """The angle swing of the last ``window`` seconds is below that of the first
        ``window`` after clearing (small-signal damping, beside :meth:`stable`)."""
        dd = np.abs(self.deviation()[:, 0])
        cleared = self.k_clear * self.step
        first = dd[(self.t >= cleared) & (self.t < cleared + window)]
        last = dd[self.t >= self.t[-1] - window]
        return bool(not self.pole_slip() and first.size and last.max() < first.max())

    def n_switches(self, after=0.0):
        """Changes of σ of the sampled controller (each sample that picks the other mode)."""
        s = self.sigma[self.t >= after]
        return int(np.count_nonzero(np.diff(s)))

    def motion_changes(self, after=0.0, chatter=CHATTER):
        """Changes of the motion counted as the exact switched solution counts them (a mode
        change, an entry into or exit from sliding): a stretch in which σ alternates with
        holds shorter than ``chatter`` s is one sliding episode."""
        s = self.sigma[self.t >= after]
        cuts = np.flatnonzero(np.diff(s)) + 1
        kinds = []
        for a, b in zip(np.r_[0, cuts], np.r_[cuts, s.size]):
            kind = int(s[a]) if (b - a) * self.step >= chatter else 0     # 0: sliding
            if not kinds or kinds[-1] != kind:
                kinds.append(kind)
        return len(kinds) - 1


def _split_inputs(law, u0):
    """Index map: which UPFC input (0–3) or PSS (4) each law input drives."""
    names = physics.UPFC_INPUTS + ("PSS",)
    return [names.index(n) for n in law.inputs]


def simulate(plant, op, law, fault, t_end, step=1e-3, fast_rate=None, compiled=True, refine=1):
    """Run the nonlinear plant through ``fault`` under ``law`` from the operating point.

    Parameters
    ----------
    plant : physics.Plant
    op : physics.OperatingPoint
        Pre-fault (and post-fault) equilibrium.
    law : FeedbackLaw or None
        None: inputs held at the operating point (open loop).
    fault : Fault
        Applied on whole controller samples (:meth:`Fault.samples`).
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
    refine : int
        Multiplies the number of RK4 substeps (2: the convergence check of
        :func:`convergence`).

    The field voltage is limited without windup: its rate is zeroed at a limit when it
    pushes outward, and the state is clamped to the limits after every RK4 substep (an RK4
    step may otherwise carry it past: 6.24 against a ceiling of 6).

    Returns
    -------
    NonlinearRun
    """
    healthy = physics.network_inverse(plant)
    faulted = physics.network_inverse(plant, fault.x_f) if fault.bus == "E" else None
    which = _split_inputs(law, op.u) if law else []
    if fast_rate is None:
        fast_rate = _fastest_rate(plant, op, law, which)
    n_sub = max(1, math.ceil(step * fast_rate / RK_STABILITY)) * int(refine)
    h = step / n_sub
    n = int(round(t_end / step))
    t = np.arange(n + 1) * step
    k_on, k_off = fault.samples(step)
    if compiled:
        X, sig, DU = _compiled(plant, op, law, fault, which, healthy, faulted, n, step, n_sub)
        return NonlinearRun(t, X, sig, DU, op, fault, step, n_sub, tuple(which))
    e = plant.exciter
    X = np.empty((n + 1, 4))
    sig = np.ones(n + 1, dtype=int)
    DU = np.zeros((n + 1, len(which)))
    x = op.x.astype(float).copy()
    X[0] = x
    previous, last, dwell = 1, -10 ** 9, law.dwell_samples(step) if law else 0
    for k in range(n):
        dx = x - op.x
        mode = law.mode(dx, previous) if law else 1
        if mode != previous and k - last < dwell:
            mode = previous
        if mode != previous:
            last = k
        previous = mode
        du = law.action(dx, mode) if law else np.zeros(0)
        u, pss = op.u.copy(), 0.0
        for j, idx in enumerate(which):
            if idx == 4:
                pss += du[j]
            else:
                u[idx] += du[j]
        on = k_on <= k < k_off
        N_inv = faulted if (on and faulted is not None) else healthy
        terminal = on and fault.bus == "terminal"
        for _ in range(n_sub):
            x = _rk4(plant, x, u, op, pss, N_inv, terminal, h)
            x[3] = min(max(x[3], e.Efd_min), e.Efd_max)
        X[k + 1], sig[k], DU[k] = x, mode, du
    sig[n], DU[n] = sig[n - 1], DU[n - 1]
    return NonlinearRun(t, X, sig, DU, op, fault, step, n_sub, tuple(which))


def _compiled(plant, op, law, fault, which, healthy, faulted, n, step, n_sub):
    from pipeline.physics import nonlinear_kernel as kern
    return kern.run(*_kernel_args(plant, op, law, fault, which, healthy, faulted, n, step,
                                  n_sub))


def _kernel_args(plant, op, law, fault, which, healthy, faulted, n, step, n_sub):
    """The arguments of :func:`pipeline.physics.nonlinear_kernel.run`."""
    from pipeline.physics import nonlinear_kernel as kern
    m = len(which)
    gains = np.zeros((2, m, 4))
    low, high = np.full(m, -math.inf), np.full(m, math.inf)
    S, has_S, band, hyst, dwell = np.zeros((4, 4)), False, 0.0, 0.0, 0
    if law:
        for mode, K in enumerate(law.gains):
            gains[mode] = K
        if law.S is not None:
            S, has_S = np.asarray(law.S, float), True
            band = MODE_DEAD_BAND * np.abs(S).max()
            hyst = law.hysteresis * np.abs(S).max()
            dwell = law.dwell_samples(step)
        for k, name in enumerate(law.inputs):
            low[k], high[k] = (law.limits or {}).get(name, (-math.inf, math.inf))
    rows_f = kern.current_rows(faulted) if faulted is not None else np.zeros((2, 8))
    kind = {"E": 1, "terminal": 2}[fault.bus]
    k_on, k_off = fault.samples(step)
    return (kern.parameters(plant, op), kern.current_rows(healthy), rows_f, kind,
            k_on, k_off, op.x.astype(float),
            op.u.astype(float), gains, S, has_S, band, hyst, dwell,
            AT_OPERATING_POINT ** 2, np.array(which, dtype=np.int64),
            low, high, n, step, n_sub)


class _ClearingRuns:
    """The runs of :func:`critical_clearing_time`, each continued from the stored fault-on
    motion: the pre-fault and fault-on samples are the same for every clearing time, so one
    run with the fault on for the longest duration tried gives them all, and a run with
    the fault cleared after ``k`` samples starts at sample ``k_on + k`` of it, with the
    controller's mode and last change of mode there. A run stops at the first sample past
    :data:`POLE_SLIP` (unstable by :data:`RETURN_CRITERION` whatever follows). The samples
    are those :func:`simulate` gives (same arithmetic, same order: the tests compare them)."""

    def __init__(self, plant, op, law, t_on, top, bus, x_f, step, fast):
        from pipeline.physics import nonlinear_kernel as kern
        self.kern, self.plant, self.op, self.law = kern, plant, op, law
        self.t_on, self.bus, self.x_f, self.step = t_on, bus, x_f, step
        self.healthy = physics.network_inverse(plant)
        self.faulted = physics.network_inverse(plant, x_f) if bus == "E" else None
        self.which = _split_inputs(law, op.u) if law else []
        self.n_sub = max(1, math.ceil(step * fast / RK_STABILITY))
        fault = Fault(t_on, top * step, bus, x_f)
        self.k_on, k_off = fault.samples(step)
        self.X, self.sig, self.DU = kern.run(*self._args(fault, k_off))
        dd = np.abs(self.X[:, 0] - op.x[0])
        slipped = ~(dd < POLE_SLIP)
        self.first_slip = int(np.argmax(slipped)) if slipped.any() else self.X.shape[0]
        changed = self.sig[:k_off] != np.r_[1, self.sig[:k_off - 1]]
        self.changes = np.flatnonzero(changed) if law is not None and law.S is not None \
            else np.zeros(0, dtype=int)

    def _args(self, fault, n):
        return _kernel_args(self.plant, self.op, self.law, fault, self.which, self.healthy,
                            self.faulted, n, self.step, self.n_sub)

    def stable(self, k, horizon):
        """Whether the run with the fault cleared after ``k`` samples is stable over
        ``horizon`` s (:meth:`NonlinearRun.stable`)."""
        fault = Fault(self.t_on, k * self.step, self.bus, self.x_f)
        k_s = fault.samples(self.step)[1]
        if self.first_slip <= k_s:
            return False                 # slipped a pole while the fault was on
        n = int(round(horizon / self.step))
        m = len(self.which)
        X = np.empty((n + 1, 4))
        sig = np.ones(n + 1, dtype=np.int64)
        DU = np.zeros((n + 1, m))
        X[:k_s + 1], sig[:k_s], DU[:k_s] = self.X[:k_s + 1], self.sig[:k_s], self.DU[:k_s]
        before = self.changes[self.changes < k_s]
        previous = int(self.sig[k_s - 1])        # 1 throughout without a switching matrix
        last = int(before[-1]) if before.size else -1000000000
        filled = self.kern.run_from(*self._args(fault, n), X, sig, DU, k_s, previous, last,
                                    POLE_SLIP)
        if filled < n + 1:
            return False                 # a pole slip: unstable whatever follows
        t = np.arange(n + 1) * self.step
        return NonlinearRun(t, X, sig, DU, self.op, fault, self.step, self.n_sub,
                            tuple(self.which)).stable()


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


def loop_eigenvalue(plant, op, law):
    """The largest real part of the loop's eigenvalues at the post-fault equilibrium: the
    plant's A with no law, ``A − B K`` with one gain, the master loop ``A − B K₁`` of a
    switched law (the mode at the equilibrium itself)."""
    lin = physics.linearize(plant, op)
    A = lin.A
    if law:
        A = A - lin.B[:, _split_inputs(law, op.u)] @ law.gains[0]
    return float(np.linalg.eigvals(A).real.max())


@dataclass(frozen=True)
class ClearingTime:
    """A critical clearing time with what it means.

    ``cct``: the longest fault duration (s, whole samples) whose run meets
    :data:`CRITERION` (:meth:`NonlinearRun.stable`) over ``horizon`` s (NaN when none is reported); ``status``:
    ``"bracketed"``, ``"stable at upper"`` (``cct`` = the longest tried),
    ``"unstable at shortest"`` (``cct`` = 0) or ``"no stable equilibrium"`` (the loop at
    the post-fault equilibrium has an eigenvalue with real part ``loop_eigenvalue`` ≥ 0:
    no CCT); ``confirmed``: the run at ``cct`` meets the criterion over twice the horizon
    too (None when there is no such run).
    """

    cct: float
    horizon: float
    status: str
    confirmed: bool | None
    loop_eigenvalue: float
    criterion: str = CRITERION

    def columns(self, prefix="CCT"):
        """Table columns: the CCT with its horizon, status, check and criterion."""
        return {f"{prefix} (s)": self.cct, "cct_horizon_s": self.horizon,
                f"{prefix} status": self.status, f"{prefix} holds at 2× horizon": self.confirmed,
                "cct_criterion": self.criterion}


def critical_clearing_time(plant, op, law, t_end=5.0, bus="E", t_on=0.1, upper=1.0,
                           resolution=1e-3, step=1e-3, x_f=0.0, confirm=True):
    """The longest fault duration after which the run meets :data:`CRITERION`
    (:meth:`NonlinearRun.stable` over ``t_end``), by bisection over whole samples
    on ``[0, upper]`` to ``resolution`` seconds (assumes one stable interval starting at 0),
    and the run at that duration judged again over ``2 t_end`` (``confirm``).

    Where the loop at the post-fault equilibrium is not asymptotically stable
    (:func:`loop_eigenvalue` ≥ 0) there is no CCT: a run that does not slip a pole within the
    horizon would slip later. Returns a :class:`ClearingTime`.

    Raises
    ------
    ValueError
        If the horizon leaves less than 1 s after the longest fault tried.
    """
    if t_end < t_on + upper + 1.0:
        raise ValueError(f"critical_clearing_time: t_end = {t_end:g} s leaves less than 1 s "
                         f"after a fault on from {t_on:g} s for up to {upper:g} s")
    worst = loop_eigenvalue(plant, op, law)
    if not worst < 0.0:
        return ClearingTime(math.nan, t_end, "no stable equilibrium", None, worst)
    fast = _fastest_rate(plant, op, law, _split_inputs(law, op.u) if law else [])

    top, res = int(round(upper / step)), max(1, int(round(resolution / step)))
    runs = _ClearingRuns(plant, op, law, t_on, top, bus, x_f, step, fast)

    def stable(k, horizon=t_end):
        return runs.stable(k, horizon)

    if stable(top):
        lo, status = top, "stable at upper"
    elif not stable(1):
        return ClearingTime(0.0, t_end, "unstable at shortest", None, worst)
    else:
        lo, hi, status = 1, top, "bracketed"
        while hi - lo > res:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    confirmed = stable(lo, 2.0 * t_end) if confirm else None
    return ClearingTime(lo * step, t_end, status, confirmed, worst)


def linear_prediction(plant, op, law, run, output, t_end=None):
    """What the linearization at ``op`` predicts after the fault has cleared.

    Starts the linear closed loop(s) (``A − B K_σ`` with the same switching matrix) from the
    nonlinear run's deviation at the clearing instant (sample :attr:`NonlinearRun.k_clear`),
    and returns the linear run and the index of that sample. ``output`` names the state
    whose row is C.
    """
    from pipeline.control.simulate import simulate_linear, simulate_switched
    lin = physics.linearize(plant, op)
    B = lin.B[:, _split_inputs(law, op.u)]
    k0 = run.k_clear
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


def convergence(run, fine, output, tol=None):
    """Whether ``run`` and ``fine`` (the same run with twice the RK4 substeps) agree:
    Δδ to ``tol["d_delta"]`` rad everywhere and J (from clearing) to ``tol["J"]``
    relative (default :data:`CONVERGENCE_TOL`)."""
    tol = tol or CONVERGENCE_TOL
    k0 = run.k_clear
    gap = float(np.abs(run.x[:, 0] - fine.x[:, 0]).max())
    J, Jf = output_energy(run, output, k0), output_energy(fine, output, k0)
    rel = abs(J - Jf) / max(abs(Jf), 1e-300)
    return {"converged": bool(np.isfinite(gap) and gap <= tol["d_delta"] and rel <= tol["J"]),
            "max |δ − δ(2× substeps)| (rad)": gap, "J rel. change (2× substeps)": rel,
            "switches (2× substeps)": fine.n_switches(after=fine.t[k0])}


def dc_link_power(plant, run):
    """The real power the converters take from the network, ``v_Etᵀ i_E + v_Btᵀ i_B`` (pu),
    at every sample of a fault at bus E: with Vdc held, the DC link supplies it (an idle
    UPFC: 0 at the operating point)."""
    if plant.upfc is None:
        return np.zeros(run.t.size)
    if run.fault.bus != "E":
        raise ValueError("dc_link_power: only for a fault at bus E")
    healthy = physics.network_inverse(plant)
    faulted = physics.network_inverse(plant, run.fault.x_f)
    k_on, k_off = run.fault.samples(run.step)
    half = plant.upfc.Vdc / 2.0
    u = np.tile(run.op.u.astype(float), (run.t.size, 1))      # every sample at once
    for j, idx in enumerate(run.which):
        if idx != 4:
            u[:, idx] += run.du[:, j]
    delta, Eq = run.x[:, 0], run.x[:, 2]
    r = np.zeros((run.t.size, 8))                               # physics._sources, per row
    r[:, 1] = -Eq
    r[:, 2], r[:, 3] = u[:, 0] * half * np.cos(u[:, 1]), u[:, 0] * half * np.sin(u[:, 1])
    r[:, 4], r[:, 5] = u[:, 2] * half * np.cos(u[:, 3]), u[:, 2] * half * np.sin(u[:, 3])
    r[:, 4] += plant.network.Vb * np.sin(delta)
    r[:, 5] += plant.network.Vb * np.cos(delta)
    z = r @ healthy.T
    on = slice(min(k_on, run.t.size), min(k_off, run.t.size))
    z[on] = r[on] @ faulted.T
    vBt_d, vBt_q = u[:, 2] * half * np.cos(u[:, 3]), u[:, 2] * half * np.sin(u[:, 3])
    return r[:, 2] * z[:, 2] + r[:, 3] * z[:, 3] + vBt_d * z[:, 4] + vBt_q * z[:, 5]


@dataclass
class FaultResponse:
    """One controller through one fault: the nonlinear run, the linear prediction from the
    post-fault state, the critical clearing time, and the run repeated with twice the RK4
    substeps (``fine``)."""

    run: NonlinearRun
    linear: object
    k0: int
    cct: ClearingTime | None
    output: str
    fine: NonlinearRun | None = None

    def metrics(self):
        """J (∫ y² dt after clearing), Mp, Ts (2 %) and peak |y| of the deviation from
        clearing on, the counts of switching — nonlinear and linear —, where the run ends
        up and whether it is stable by :data:`RETURN_CRITERION`, its convergence check, and the
        CCT with its horizon."""
        j = physics.STATES.index(self.output)
        y = self.run.deviation()[self.k0:, j]
        t_lin = self.run.t[self.k0:] - self.run.t[self.k0]
        y_lin = self.linear.outputs(t_lin)[:, 0]
        t = self.run.t[self.k0:] - self.run.t[self.k0]
        after = self.run.t[self.k0]
        out = {"J nonlinear": output_energy(self.run, self.output, self.k0),
               "J linear": self.linear.J,
               "Mp nonlinear": metrics.peak_overshoot(t, y),
               "Mp linear": metrics.peak_overshoot(t, y_lin),
               "Ts2 nonlinear": metrics.settling_time(t, y, 0.02),
               "Ts2 linear": metrics.settling_time(t, y_lin, 0.02),
               "max |y| nonlinear": float(np.abs(y).max()),
               "max |y| linear": float(np.abs(y_lin).max()),
               "σ changes, sampled": self.run.n_switches(after=after),
               "motion changes, sampled": self.run.motion_changes(after=after),
               "motion changes, linear": self.linear.n_switches,
               "pole slip": self.run.pole_slip(), "stable": self.run.stable(),
               **self.run.end_state()}
        if self.fine is not None:
            out.update(convergence(self.run, self.fine, self.output))
        if self.cct is not None:
            out.update(self.cct.columns())
        return out


def fault_response(plant, op, law, fault, t_end, step, output, cct_resolution=2e-3,
                   cct=True, check=True):
    """:func:`simulate`, :func:`linear_prediction`, :func:`critical_clearing_time` (``cct``)
    and the run with twice the substeps (``check``) of one controller (a module-level
    function, so that worker processes can run it)."""
    run = simulate(plant, op, law, fault, t_end, step)
    lin, k0 = linear_prediction(plant, op, law, run, output)
    fine = simulate(plant, op, law, fault, t_end, step, refine=2) if check else None
    clearing = critical_clearing_time(
        plant, op, law, t_end=t_end, bus=fault.bus, t_on=fault.t_on,
        upper=min(1.0, t_end - fault.t_on - 1.0), resolution=cct_resolution, step=step,
        x_f=fault.x_f) if cct else None
    return FaultResponse(run, lin, k0, clearing, output, fine)
