"""The sampled switched state-feedback controller as an ANDES model (``SWCTRL``), run by
ANDES's own time-domain simulation and driving a UPFC's inputs.

One ``SWCTRL`` device sits on one UPFC. Every ``Ts`` seconds it samples the deviation
``Δx = x − x0`` of the states it was given (ANDES's state vector at their addresses, ``x0``
the initialized operating point), picks the loop ``σ`` by the sign of ``ΔxᵀSΔx``
(Algorithm II: the master loop 1 where it is ≤ 0, the alternate 2 where it is > 0) and holds
``Δu = −K_σ Δx`` until the next sample. The held values go through one ANDES ``Limiter``
per input (``|Δu| ≤ l``, parameters ``lmE, ldE, lmB, ldB``) and are added to the UPFC's
set-points (``u = u0 + Δu``).

Tunables that keep the switching from chattering (named parameters of the model):

* ``band`` — a relative hysteresis band: from loop 1 to loop 2 only when
  ``ΔxᵀSΔx > band·ΔxᵀΔx``, back only when ``ΔxᵀSΔx < −band·ΔxᵀΔx`` (0: the plain sign);
* ``dwell`` — the minimum dwell time (s): no switch sooner than ``dwell`` after the last.

Converter currents: with ``IEmax`` / ``IBmax`` > 0, a sample that finds the UPFC's shunt
(series) current above its limit holds that converter's ``Δu`` at 0 (``mE, dE``; ``mB, dB``)
for that sample: the converter backs off to its operating-point setting; the sample is
counted as a limit hit. The largest currents are recorded either way.

Why a discrete block of our own rather than symbolic equations: a full-state gain over
Kundur's 52 states would need 52 external states from five models in the symbolic
definition, and the held value of a sampled controller has no derivative with respect to
the present states anyway. So the sampling, the choice of ``σ`` and ``−K_σΔx`` are numeric
code in :class:`SampledSwitchedFeedback` (an ANDES ``Discrete``: its held outputs enter the
equations as constants, as ANDES's own ``Sampling`` does), the limits and the injection
into the UPFC are ANDES blocks and equations. ANDES's ``Sampling`` samples one variable and
its ``Switcher`` selects by a fixed parameter, so neither fits a state-dependent
``σ(t)``. The sample taken at a step uses the states of the previous converged step (one
step of computational delay).

The gains, ``S`` and the state addresses are set after ``ss.setup()`` with :func:`configure`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["build", "Law", "configure", "MODES", "INPUTS"]

INPUTS = ("mE", "dE", "mB", "dB")
MODES = ("switched", "master", "alternate", "off")


@dataclass
class Law:
    """What one SWCTRL device computes (numeric, set by :func:`configure`)."""

    addr: np.ndarray               # addresses of the sampled states in ANDES's x
    x0: np.ndarray                 # their operating-point values
    K: np.ndarray                  # (2, 4, n): loop 1's and loop 2's gains on the 4 inputs
    S: np.ndarray                  # (n, n): Algorithm II's switching matrix
    mode: str = "switched"
    iaddr: tuple = ()              # y addresses of the UPFC's iE2, iB2
    log: list = field(default_factory=list)   # (t, σ, z, Δu[4], iE2, iB2, hit) per sample


def _discrete_class():
    from andes.core.discrete import Discrete

    class SampledSwitchedFeedback(Discrete):
        """Sample Δx every ``Ts``, choose σ by ΔxᵀSΔx (``band``, ``dwell``), hold −K_σΔx.
        Exports ``umE, udE, umB, udB`` (the held Δu) and ``sig`` (σ = 1 or 2)."""

        FLAGS = ("umE", "udE", "umB", "udB", "sig")

        def __init__(self, Ts, band, dwell, IEmax, IBmax, name=None, tex_name=None,
                     info=None):
            Discrete.__init__(self, name=name, tex_name=tex_name, info=info)
            self.Ts, self.band, self.dwell = Ts, band, dwell
            self.IEmax, self.IBmax = IEmax, IBmax
            self.export_flags = list(self.FLAGS)
            self.export_flags_tex = list(self.FLAGS)
            for f in self.FLAGS:
                setattr(self, f, np.array([0.0]))
            self.has_check_var = True
            self.laws = {}                 # device position -> Law
            self._next = {}
            self._last_switch = {}

        def list2array(self, n):
            super().list2array(n)
            self.sig[:] = 1.0

        def reset(self):
            for f in self.FLAGS:
                getattr(self, f)[:] = 1.0 if f == "sig" else 0.0
            self._next = {i: 0.0 for i in self.laws}
            self._last_switch = {i: -np.inf for i in self.laws}
            for law in self.laws.values():
                law.log.clear()

        def check_var(self, dae_t=None, *args, **kwargs):
            if dae_t is None or not self.laws:
                return
            dae_t = float(dae_t)           # ANDES passes its (mutable) 0-d time array
            if dae_t == 0:
                self.reset()
            x = self.owner.system.dae.x
            y = self.owner.system.dae.y
            for i, law in self.laws.items():
                if law.log and dae_t < law.log[-1][0]:
                    self._rewind(i, law, dae_t)
                if dae_t + 1e-9 < self._next[i] or (law.log and dae_t == law.log[-1][0]):
                    continue
                self._sample(i, law, dae_t, x[law.addr] - law.x0, y)
                self._next[i] += self.Ts.v[i] * max(1.0, np.floor(
                    (dae_t + 1e-9 - self._next[i]) / self.Ts.v[i]) + 1.0)

        def _sample(self, i, law, t, dx, y):
            z = float(dx @ law.S @ dx)
            sig = int(self.sig[i])
            if law.mode == "switched":
                gap = self.band.v[i] * float(dx @ dx)
                want = 2 if z > gap else (1 if z < -gap else sig)
                if want != sig and t - self._last_switch[i] >= self.dwell.v[i]:
                    sig, self._last_switch[i] = want, t
            else:
                sig = 2 if law.mode == "alternate" else 1
            du = np.zeros(4) if law.mode == "off" else -(law.K[sig - 1] @ dx)
            iE2, iB2 = (float(y[law.iaddr[0]]), float(y[law.iaddr[1]])) if law.iaddr \
                else (np.nan, np.nan)
            hitE = self.IEmax.v[i] > 0 and iE2 > self.IEmax.v[i] ** 2
            hitB = self.IBmax.v[i] > 0 and iB2 > self.IBmax.v[i] ** 2
            if hitE:                       # the shunt converter backs off (mE, dE)
                du[:2] = 0.0
            if hitB:                       # the series converter backs off (mB, dB)
                du[2:] = 0.0
            hit = hitE or hitB
            for k, f in enumerate(self.FLAGS[:4]):
                getattr(self, f)[i] = du[k]
            self.sig[i] = sig
            law.log.append((t, sig, z, *du, iE2, iB2, bool(hit)))

        def _rewind(self, i, law, t):
            """A step retried at an earlier time: forget samples after it."""
            while law.log and law.log[-1][0] > t:
                law.log.pop()
            prev = law.log[-1] if law.log else (0.0, 1, 0.0, 0, 0, 0, 0)
            self.sig[i] = prev[1]
            for k, f in enumerate(self.FLAGS[:4]):
                getattr(self, f)[i] = prev[3 + k]
            self._next[i] = prev[0] + self.Ts.v[i] if law.log else 0.0

    return SampledSwitchedFeedback


def build():
    """The ANDES model class ``SWCTRL`` (ANDES imported here)."""
    from andes.core import ModelData, IdxParam, NumParam, Algeb, ExtAlgeb, Model
    from andes.core.discrete import Limiter
    Feedback = _discrete_class()

    class SWCTRL(ModelData, Model):
        """Sampled switched state feedback on a UPFC's inputs (see the module's notes)."""

        def __init__(self, system=None, config=None):
            ModelData.__init__(self)
            self.upfc = IdxParam(model="UPFC", mandatory=True, info="the UPFC it drives")
            self.Ts = NumParam(default=0.01, non_zero=True, non_negative=True,
                               info="sampling period", unit="s")
            self.band = NumParam(default=0.0, non_negative=True,
                                 info="relative hysteresis band of x'Sx (times x'x)")
            self.dwell = NumParam(default=0.0, non_negative=True,
                                  info="minimum dwell time between switches", unit="s")
            self.IEmax = NumParam(default=0.0, non_negative=True,
                                  info="shunt converter current limit (0: none)", unit="p.u.")
            self.IBmax = NumParam(default=0.0, non_negative=True,
                                  info="series converter current limit (0: none)", unit="p.u.")
            for v in INPUTS:
                setattr(self, f"l{v}", NumParam(default=1.0, non_negative=True,
                                                info=f"limit of |Δ{v}|"))
            Model.__init__(self, system, config)
            self.group = "Undefined"
            self.flags.tds = True
            self.law = Feedback(self.Ts, self.band, self.dwell, self.IEmax, self.IBmax,
                                info="sampled switched feedback")
            for v in INPUTS:
                raw = Algeb(v_str="0", e_str=f"law_u{v} - r{v}", info=f"held Δ{v}")
                setattr(self, f"r{v}", raw)
                lim = getattr(self, f"l{v}")
                setattr(self, f"lim{v}", Limiter(u=raw, lower=lim, upper=lim, sign_lower=-1,
                                                 info=f"|Δ{v}| limit"))
                z = f"lim{v}"
                setattr(self, v, ExtAlgeb(
                    model="UPFC", src=v, indexer=self.upfc,
                    e_str=f"u * (r{v} * {z}_zi - l{v} * {z}_zl + l{v} * {z}_zu)"))

    return {"SWCTRL": SWCTRL}


def configure(ss, idx, states, K1, K2, S, inputs, mode="switched", inputs2=None):
    """Give the SWCTRL ``idx`` of the set-up, initialized case ``ss`` its law.

    Parameters
    ----------
    states : sequence of str
        ANDES state names (``"GENROU GENROU_1 omega"``, as
        :func:`pipeline.physics.grid.linear.state_names`), the columns of K and S.
    K1, K2 : array (len(inputs), len(states))
        The master's and the alternate's gains (``u = −K x``).
    S : array (len(states), len(states))
    inputs : sequence of str
        The UPFC inputs the rows of K1 drive (``"mB"`` or ``"UPFC_1 mB"``); ``inputs2``
        those of K2 (default: the same).
    mode : one of :data:`MODES`
        ``master`` / ``alternate``: that loop alone; ``off``: no control.
    """
    from pipeline.physics.grid.errors import GridError
    from pipeline.physics.grid.linear import state_names
    if mode not in MODES:
        raise GridError(f"SWCTRL mode {mode!r} (one of {', '.join(MODES)})")
    names = state_names(ss)
    missing = [s for s in states if s not in names]
    if missing:
        raise GridError(f"SWCTRL {idx}: the case has no state {missing[0]!r}")
    addr = np.array([names.index(s) for s in states], dtype=int)
    n = len(states)
    K = np.zeros((2, 4, n))
    for loop, (gain, names_) in enumerate(((K1, inputs), (K2, inputs2 or inputs))):
        for j, inp in enumerate(names_):
            var = inp.rsplit(" ", 1)[-1]
            if var not in INPUTS:
                raise GridError(f"SWCTRL {idx}: unknown UPFC input {inp!r}")
            K[loop, INPUTS.index(var)] = np.asarray(gain, float)[j]
    ctl = ss.SWCTRL
    i = ctl.idx.v.index(idx)
    up = ss.UPFC
    k = up.idx.v.index(ctl.upfc.v[i])
    law = Law(addr, np.array(ss.dae.x, float)[addr], K, np.asarray(S, float), mode,
              (int(up.iE2.a[k]), int(up.iB2.a[k])))
    ctl.law.laws[i] = law
    ctl.law.reset()
    return law
