"""Fault runs on the nonlinear grid: a case with a UPFC, the sampled switched controller
(``SWCTRL``, :mod:`pipeline.physics.grid.controller_model`) and a three-phase bus fault
(ANDES ``Fault``), run by ANDES's time-domain simulation; what each run measures.

Per run (:func:`run_fault`): the output ``y = ω_a − ω_b`` (the speed difference of two
machines in different areas: the inter-area swing), ``J = ∫ y² dt`` from the fault to the
end, the inter-area mode's damping from the logarithmic decrement of ``y``'s swing
(:func:`decrement`) and from a one-mode least-squares fit (:func:`fit_mode`), σ's switch
count, the largest converter currents and the samples that hit a current limit.
:func:`critical_clearing_time` bisects the fault duration for the CCT.

Stability criterion: ANDES's own (``[TDS].criteria``): the run is unstable when the spread
of the machines' rotor angles exceeds ``ddelta_limit`` (180°) before the horizon, or the
simulation fails to converge.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from pipeline.physics.grid.errors import GridError

__all__ = ["GridFault", "Controller", "FaultRun", "fault_case", "run_fault", "fit_mode",
           "critical_clearing_time", "speed_difference_row", "point_settings", "decrement"]


@dataclass(frozen=True)
class GridFault:
    """A three-phase fault at ``bus`` from ``t_fault`` for ``duration`` s (ANDES ``Fault``,
    reactance ``xf``, resistance ``rf`` in pu)."""

    bus: object
    duration: float = 0.1
    t_fault: float = 1.0
    xf: float = 1e-4
    rf: float = 0.0

    def describe(self):
        return (f"three-phase fault at bus {self.bus}, t = {self.t_fault:g} s, cleared "
                f"after {self.duration * 1e3:g} ms (xf = {self.xf:g} pu)")


@dataclass(frozen=True)
class Controller:
    """SWCTRL's tunables (see :mod:`pipeline.physics.grid.controller_model`)."""

    Ts: float = 0.01
    band: float = 0.0
    dwell: float = 0.05
    IEmax: float = 0.0
    IBmax: float = 0.0
    limits: dict = field(default_factory=lambda: {"mB": 0.1})   # |Δu| per UPFC input

    def params(self, upfc):
        p = dict(idx="SW_1", upfc=upfc, Ts=self.Ts, band=self.band, dwell=self.dwell,
                 IEmax=self.IEmax, IBmax=self.IBmax)
        p.update({f"l{k}": float(v) for k, v in self.limits.items()})
        return p


@dataclass
class FaultRun:
    """One time-domain run through a fault."""

    mode: str
    stable: bool
    t_reached: float
    t: np.ndarray
    y: np.ndarray                  # ω_a − ω_b (pu)
    J: float
    switches: int
    max_iE: float
    max_iB: float
    limit_hits: int
    sigma: np.ndarray              # (sample time, σ) rows
    mode_fit: dict
    cpu_s: float
    wall_s: float
    du_max: float = 0.0            # largest |Δu| asked for (before the limiter)
    saturated: int = 0             # samples where some |Δu| was limited
    decay: dict = field(default_factory=dict)   # decrement(): the swing's log decrement


def fault_case(case, line, device, fault, *, controller=Controller(), settings=None,
               prepare=None, addfile=None):
    """Case ``case`` with the UPFC ``device`` (options of
    :func:`pipeline.physics.grid.cases.add_upfc`) on ``line``, a ``SWCTRL`` on it and
    ``fault`` (or None), solved and initialized; the case's own line trips (``Toggle``) are
    switched off, so the fault is the only event."""
    from pipeline.physics.grid.cases import add_upfc
    idx = device.get("idx", "UPFC_1")

    def extra(ss):
        if fault is not None:
            ss.add("Fault", dict(idx="F_1", bus=fault.bus, tf=fault.t_fault,
                                 tc=fault.t_fault + fault.duration, xf=fault.xf,
                                 rf=fault.rf))
        ss.add("SWCTRL", controller.params(idx))
    if fault is not None and settings is None:
        raise GridError("fault_case: pass the UPFC's settings (idle_settings of the case)")
    ss = add_upfc(case, line, settings=settings, prepare=prepare, addfile=addfile,
                  before_setup=extra, **device)
    if fault is not None and fault.bus not in ss.Bus.idx.v:
        raise GridError(f"{case}: no bus {fault.bus!r} for the fault")
    if "Toggle" in ss.models and ss.Toggle.n:
        ss.Toggle.u.v[:] = 0
    return ss


def speed_difference_row(states, a, b):
    """The row of C for ``ω_a − ω_b`` on ``states`` (machine idx ``a``, ``b``)."""
    row = np.zeros(len(states))
    row[list(states).index(f"GENROU {a} omega")] = 1.0
    row[list(states).index(f"GENROU {b} omega")] = -1.0
    return row


def run_fault(ss, law, mode, t_end, *, step=0.01, machines=("GENROU_1", "GENROU_3"),
              fit_from=None):
    """Run ``ss`` (a :func:`fault_case`) to ``t_end`` with the controller in ``mode``.

    ``law``: ``(states, K1, K2, S, inputs[, inputs2])`` for
    :func:`pipeline.physics.grid.controller_model.configure`. Fixed step ``step`` (ANDES's
    implicit trapezoid). ``fit_from``: the time the mode fit starts (None: no fit)."""
    from pipeline.physics.grid.controller_model import configure
    states, K1, K2, S, inputs, *inputs2 = law
    rec = configure(ss, "SW_1", states, K1, K2, S, inputs, mode, *inputs2)
    cfg = ss.TDS.config
    cfg.tf, cfg.fixt, cfg.tstep, cfg.shrinkt, cfg.no_tqdm, cfg.criteria = \
        float(t_end), 1, float(step), 0, 1, 1
    andes_log = logging.getLogger("andes")
    level = andes_log.level
    andes_log.setLevel(logging.CRITICAL)    # an unstable run is a result here, not an error
    c0, w0 = time.process_time(), time.perf_counter()
    try:
        ss.TDS.run()
    finally:
        andes_log.setLevel(level)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    t = np.asarray(ss.dae.ts.t, float)
    ia, ib = (ss.GENROU.idx.v.index(m) for m in machines)
    x = np.asarray(ss.dae.ts.x)
    y = x[:, int(ss.GENROU.omega.a[ia])] - x[:, int(ss.GENROU.omega.a[ib])]
    t_reached = float(t[-1])
    # ANDES stops early on its criterion (busted) or when the step cannot converge
    stable = t_reached >= t_end - 1e-6 and not getattr(ss.TDS, "busted", False)
    log = np.array([r[:9] for r in rec.log], float).reshape(-1, 9)
    hits = sum(1 for r in rec.log if r[9])
    lim = np.array([getattr(ss.SWCTRL, f"l{v}").v[0] for v in ("mE", "dE", "mB", "dB")])
    saturated = int(np.count_nonzero(np.any(np.abs(log[:, 3:7]) > lim, axis=1)))
    sig = log[:, [0, 1]]
    switches = int(np.count_nonzero(np.diff(sig[:, 1]))) if len(sig) > 1 else 0
    fit = fit_mode(t, y, fit_from) if (fit_from is not None and stable) else {}
    dec = decrement(t, y, fit_from) if (fit_from is not None and stable) else {}
    return FaultRun(mode, stable, t_reached, t, y, float(np.trapezoid(y ** 2, t)), switches,
                    float(np.sqrt(np.nanmax(log[:, 7]))) if len(log) else math.nan,
                    float(np.sqrt(np.nanmax(log[:, 8]))) if len(log) else math.nan,
                    hits, sig, fit, cpu, wall,
                    float(np.max(np.abs(log[:, 3:7]))) if len(log) else 0.0, saturated,
                    dec)


def point_settings(case, line, load=1.0, generation=None, *, mB=0.05, Vdc=2.0,
                   addfile=None):
    """The UPFC's idle settings on ``line`` at a load scaling (the case's own power flow,
    as :func:`pipeline.physics.grid.cases.add_upfc` computes them)."""
    from pipeline.physics.grid.cases import bundled_case, idle_settings, solve
    from pipeline.physics.grid.scaling import scale
    base = bundled_case(case, addfile=addfile)
    scale(base, load, generation)
    return idle_settings(solve(base, str(case)), line, mB=mB, Vdc=Vdc)


INTER_AREA_BAND = (0.4, 0.9)    # Hz: where the inter-area mode is sought (Kundur: 0.65 Hz)


def fit_mode(t, y, t_from, band=INTER_AREA_BAND):
    """The mode of ``y`` in ``band`` (Hz) on ``t ≥ t_from`` by least squares:
    ``y ≈ c0 + c1 t + a e^{σ t} cos(ω t + φ)`` with ω kept in ``band``, started from the
    periodogram's peak there and σ = 0 (four starting phases, the best kept). Returns
    ``{f_hz, sigma, zeta, r2}`` (``r2``: the share of y's variance about its linear trend
    that the fit explains: low where other modes or saturation shape y)."""
    from scipy.optimize import least_squares
    keep = t >= t_from
    tt, yy = t[keep] - t_from, y[keep]
    if len(tt) < 20:
        return {}
    tu = np.linspace(tt[0], tt[-1], len(tt))
    yu = np.interp(tu, tt, yy)
    freqs = np.fft.rfftfreq(len(tu), tu[1] - tu[0])
    spec = np.abs(np.fft.rfft(yu - np.polyval(np.polyfit(tu, yu, 1), tu)))
    inband = (freqs >= band[0]) & (freqs <= band[1])
    if not inband.any():
        return {}
    f0 = float(freqs[inband][np.argmax(spec[inband])])
    amp = float(np.max(np.abs(yu - yu.mean())))

    def resid(p):
        c0, c1, a, s, w, ph = p
        return c0 + c1 * tt + a * np.exp(s * tt) * np.cos(w * tt + ph) - yy
    w_lo, w_hi = 2 * math.pi * band[0], 2 * math.pi * band[1]
    lower = [-np.inf, -np.inf, 0.0, -10.0, w_lo, -2 * math.pi]
    upper = [np.inf, np.inf, np.inf, 10.0, w_hi, 4 * math.pi]
    best = None
    for ph in (0.0, math.pi / 2, math.pi, 3 * math.pi / 2):     # deterministic restarts
        start = [float(yy.mean()), 0.0, amp, 0.0, min(max(2 * math.pi * f0, w_lo), w_hi), ph]
        sol = least_squares(resid, start, bounds=(lower, upper), method="trf",
                            max_nfev=4000)
        if best is None or sol.cost < best.cost:
            best = sol
    c0, c1, a, s, w, _ = best.x
    trend = yy - (c0 + c1 * tt)
    var = float(np.sum((yy - np.polyval(np.polyfit(tt, yy, 1), tt)) ** 2))
    r2 = 1.0 - 2 * best.cost / var if var > 0 else math.nan
    w = abs(w)
    return {"f_hz": float(w / (2 * math.pi)), "sigma": float(s),
            "zeta": float(-s / math.hypot(s, w)), "r2": float(r2),
            "amplitude": float(abs(a)), "trend_rms": float(np.sqrt(np.mean(trend ** 2)))}


def decrement(t, y, t_from, band=INTER_AREA_BAND):
    """The damping of ``y``'s swing on ``t ≥ t_from`` by its logarithmic decrement: the
    extrema of ``y`` about its linear trend (at least half a period of ``band``'s upper
    frequency apart), a least-squares line through log|extremum| against time (slope σ),
    the frequency from their mean spacing (half a period). Returns ``{zeta, sigma, f_hz,
    r2, extrema}`` (``r2`` of the line; empty with fewer than 4 extrema)."""
    from scipy.signal import find_peaks
    keep = t >= t_from
    tt, yy = t[keep], y[keep]
    if len(tt) < 20:
        return {}
    tu = np.linspace(tt[0], tt[-1], len(tt))
    yu = np.interp(tu, tt, yy)
    yd = yu - np.polyval(np.polyfit(tu, yu, 1), tu)
    gap = max(1, int(0.5 / band[1] / (tu[1] - tu[0])))
    idx = np.sort(np.concatenate([find_peaks(yd, distance=gap)[0],
                                  find_peaks(-yd, distance=gap)[0]]))
    if len(idx) < 4:
        return {}
    te, amp = tu[idx], np.log(np.abs(yd[idx]))
    slope, icpt = np.polyfit(te, amp, 1)
    res = amp - (slope * te + icpt)
    var = float(np.sum((amp - amp.mean()) ** 2))
    w = math.pi / float(np.mean(np.diff(te)))
    return {"zeta": float(-slope / math.hypot(slope, w)), "sigma": float(slope),
            "f_hz": w / (2 * math.pi), "r2": 1.0 - float(np.sum(res ** 2)) / var
            if var > 0 else math.nan, "extrema": int(len(idx))}


def critical_clearing_time(make_case, law, mode, *, horizon=5.0, lo=0.0, hi=0.5,
                           resolution=0.005, step=0.01):
    """The CCT of the fault ``make_case(duration)`` builds, by bisection on the duration:
    stable at ``lo``, unstable at ``hi`` (else ``(hi, None)``: no CCT below ``hi``), to
    ``resolution`` s, each run judged over ``horizon`` s after the fault's start (the
    criterion of this module's notes). Returns ``(cct_lower, cct_upper, runs)``: the longest
    duration seen stable and the shortest seen unstable."""
    runs = 0

    def stable(d):
        nonlocal runs
        runs += 1
        ss, t_fault = make_case(d)
        return run_fault(ss, law, mode, t_fault + horizon, step=step).stable
    if not stable(hi):
        while hi - lo > resolution:
            mid = round(0.5 * (lo + hi), 9)
            if stable(mid):
                lo = mid
            else:
                hi = mid
        return lo, hi, runs
    return hi, None, runs
