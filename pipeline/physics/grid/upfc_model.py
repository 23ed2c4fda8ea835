"""A UPFC as an ANDES model (ANDES 2.0 ships no FACTS device), registered at run time.

Wang's parameterization: a shunt converter behind ``xE`` at the sending bus of a line
(``V_Et = mE Vdc/2 ∠θE``) and a series voltage source in that line (``V_Bt = mB Vdc/2 ∠θB``,
a drop in the direction of the line current, as in :mod:`pipeline.physics.plant`)::

    bus1 ──┬── V_Bt ── (the Line's r + jx, its charging) ── bus2
           x_E
           V_Et

The series source enters by its power-injection equivalent (Norton): the ANDES ``Line``
keeps carrying ``(V1 − V2)/z`` and the UPFC adds ``−V_Bt/z`` at bus1 and ``+V_Bt/z`` at bus2
(``1/z`` the Line's own series admittance ``ghk + j bhk``; the line must not be a transformer with a tap or phase shift).
The shunt converter draws ``i_E = (V1 − V_Et)/(j xE)`` from bus1.

Inputs are algebraic variables ``mE, dE, mB, dB`` with equations ``u0 − u = 0``, so an
input's column of B is ``−f_y g_y⁻¹ e_u`` from ANDES's own Jacobians
(:mod:`pipeline.physics.grid.linear`). Angles:

* ``UPFC``: in the network frame, ``θE = dE``, ``θB = dB``;
* ``UPFCR``: in the rotor frame of a machine ``syn`` (the SMIB's choice),
  ``θ = d + δ − δ0`` with ``δ0`` the rotor angle at initialization: the converters turn
  with the rotor; ``d`` is then the network angle at the operating point;
* ``UPFCP``: in the frame of a PLL (ANDES's ``PLL1``/``PLL2`` on a bus): ``θ = d + am − am0``.

``Vdc`` is held constant (the large-capacitor limit), or, with a ``UPFCDC`` on the UPFC, the
voltage of a capacitor charged by the two converters' real power (``pdc``, an algebraic
variable of the UPFC). ``sh`` / ``se`` (1 or 0) switch the shunt / series converter in or
out: ``se = 0`` is a STATCOM, ``sh = 0`` an SSSC (both with Vdc held).
The squared converter currents ``iE2``, ``iB2`` are algebraic variables, as outputs for
a controller that must respect limits; no limit is enforced in the model itself.

ANDES is imported only by :func:`register` and the model classes, which are built on first
use (:func:`model_classes`).
"""
from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import sys
import tempfile
import types

__all__ = ["MODULE", "MODEL_NAMES", "register", "registered", "pycode_path", "model_classes",
           "new_system"]

MODULE = "pipeline_grid_upfc"          # the name our models' module has under andes.models
MODEL_NAMES = ("UPFC", "UPFCR", "UPFCP", "UPFCDC", "SWCTRL")   # SWCTRL: controller_model
_CLASSES = None
_PYCODE = None


def _build():
    from andes.core import (ModelData, IdxParam, NumParam, ExtParam, ExtAlgeb, ExtState,
                            Algeb, State, ConstService, ExtService, Model)

    class UPFCData(ModelData):
        def __init__(self):
            super().__init__()
            self.line = IdxParam(model="ACLine", mandatory=True,
                                 info="idx of the Line the series converter sits in "
                                      "(the shunt converter is at its bus1)")
            self.xE = NumParam(default=0.1, non_zero=True, info="shunt transformer reactance",
                               unit="p.u.")
            self.Vdc = NumParam(default=2.0, non_zero=True, info="DC-link voltage (held)",
                                unit="p.u.")
            self.mE0 = NumParam(default=0.0, info="shunt modulation ratio")
            self.dE0 = NumParam(default=0.0, info="shunt converter angle", unit="rad")
            self.mB0 = NumParam(default=0.0, info="series modulation ratio")
            self.dB0 = NumParam(default=0.0, info="series converter angle", unit="rad")
            self.sh = NumParam(default=1.0, info="1: shunt converter in (0: SSSC)")
            self.se = NumParam(default=1.0, info="1: series converter in (0: STATCOM)")
            self.dcpf = NumParam(default=0.0, info="1: the power flow solves dE for pdc = 0 "
                                                   "(then set dE0 to it: cases.solve does)")

    class UPFC(UPFCData, Model):
        """UPFC, converter angles in the network frame (a ``UPFCR`` on it turns them
        with a rotor)."""

        def __init__(self, system=None, config=None):
            UPFCData.__init__(self)
            Model.__init__(self, system, config)
            self.group = "Undefined"
            self.flags.pflow = True
            self.flags.tds = True

            self.bus1 = ExtParam(model="ACLine", src="bus1", indexer=self.line, vtype=str,
                                 export=False, info="sending bus")
            self.bus2 = ExtParam(model="ACLine", src="bus2", indexer=self.line, vtype=str,
                                 export=False, info="receiving bus")
            # the line's series admittance as the Line computes it (1/(r + 1e-8 + j(x + 1e-8)))
            self.gl = ExtService(model="ACLine", src="ghk", indexer=self.line,
                                 info="line series conductance")
            self.bl = ExtService(model="ACLine", src="bhk", indexer=self.line,
                                 info="line series susceptance")
            self.a1 = ExtAlgeb(model="Bus", src="a", indexer=self.bus1)
            self.v1 = ExtAlgeb(model="Bus", src="v", indexer=self.bus1)
            self.a2 = ExtAlgeb(model="Bus", src="a", indexer=self.bus2)
            self.v2 = ExtAlgeb(model="Bus", src="v", indexer=self.bus2)

            self.mE = Algeb(v_str="mE0", e_str="mE0 - mE", info="shunt modulation ratio")
            self.dE = Algeb(v_str="dE0", info="shunt converter angle",
                            e_str="(1 - dcpf * Indicator(dae_t < 0)) * (dE0 - dE)"
                                  " + dcpf * Indicator(dae_t < 0) * pdc")
            self.mB = Algeb(v_str="mB0", e_str="mB0 - mB", info="series modulation ratio")
            self.dB = Algeb(v_str="dB0", e_str="dB0 - dB", info="series converter angle")
            # network angles of the converter voltages (a UPFCR adds its rotor's turn)
            self.thE = Algeb(v_str="dE0", e_str="dE - thE", info="shunt voltage angle")
            self.thB = Algeb(v_str="dB0", e_str="dB - thB", info="series voltage angle")

            # DC-link voltage: held at Vdc (a UPFCDC on this UPFC makes it a capacitor's)
            self.vdc = Algeb(v_str="Vdc", e_str="Vdc - vdc", info="DC-link voltage")
            kE, kB = "(sh * mE * vdc / 2)", "(se * mB * vdc / 2)"
            p1, p2 = "(a1 - thB)", "(a2 - thB)"
            # real power the converters take from the AC side (into the DC link): shunt
            # Re(V_Et conj(i_E)), series Re(V_Bt conj(i_B)), i_B = (V1 − V2 − V_Bt)(gl + j bl)
            pB = (f"{kB} * (gl * (v1 * cos(a1 - thB) - v2 * cos(a2 - thB) - {kB})"
                  f" - bl * (v1 * sin(a1 - thB) - v2 * sin(a2 - thB)))")
            # squared converter currents (smooth at zero current, for limits and outputs):
            # |i_E|² = |V1 − V_Et|² / xE², |i_B|² = |V1 − V2 − V_Bt|² |y|²
            iE2 = f"sh * (v1**2 + {kE}**2 - 2 * v1 * {kE} * cos(a1 - thE)) / xE**2"
            self.iE2 = Algeb(info="shunt converter current squared", v_str=iE2,
                             e_str=f"{iE2} - iE2")
            wr = f"(v1 * cos(a1) - v2 * cos(a2) - {kB} * cos(thB))"
            wi = f"(v1 * sin(a1) - v2 * sin(a2) - {kB} * sin(thB))"
            iB2 = f"({wr}**2 + {wi}**2) * (gl**2 + bl**2)"
            self.iB2 = Algeb(info="series converter (line) current squared", v_str=iB2,
                             e_str=f"{iB2} - iB2")
            pE = f"sh * v1 * {kE} * sin(a1 - thE) / xE"
            self.pdc = Algeb(v_str=f"{pE} + {pB}", e_str=f"{pE} + {pB} - pdc",
                             info="real power into the DC link")
            # power drawn from each bus (ANDES's sign for bus equations)
            self.a1.e_str = (f"u * (sh * v1 * {kE} * sin(a1 - thE) / xE"
                             f" - v1 * {kB} * (gl * cos{p1} + bl * sin{p1}))")
            self.v1.e_str = (f"u * (sh * (v1**2 - v1 * {kE} * cos(a1 - thE)) / xE"
                             f" - v1 * {kB} * (gl * sin{p1} - bl * cos{p1}))")
            self.a2.e_str = f"u * v2 * {kB} * (gl * cos{p2} + bl * sin{p2})"
            self.v2.e_str = f"u * v2 * {kB} * (gl * sin{p2} - bl * cos{p2})"

    class UPFCR(ModelData, Model):
        """Turns a UPFC's converter angles with the rotor of machine ``syn`` (the SMIB's
        rotor frame): ``θ = d + δ − δ0``. Dynamic only: the power flow sees the UPFC's
        network angles, which the UPFC keeps at initialization (δ = δ0)."""

        def __init__(self, system=None, config=None):
            ModelData.__init__(self)
            self.upfc = IdxParam(model="UPFC", mandatory=True, info="the UPFC")
            self.syn = IdxParam(model="SynGen", mandatory=True,
                                info="machine whose rotor frame the converter angles use")
            Model.__init__(self, system, config)
            self.group = "Undefined"
            self.flags.tds = True
            self.delta = ExtState(model="SynGen", src="delta", indexer=self.syn,
                                  info="rotor angle of syn")
            self.delta0 = ConstService(v_str="delta", info="rotor angle at initialization")
            self.thE = ExtAlgeb(model="UPFC", src="thE", indexer=self.upfc,
                                e_str="u * (delta - delta0)")
            self.thB = ExtAlgeb(model="UPFC", src="thB", indexer=self.upfc,
                                e_str="u * (delta - delta0)")

    class UPFCP(ModelData, Model):
        """Turns a UPFC's converter angles with the angle a PLL measures (``PLL1``/``PLL2``
        ``am``, e.g. of the sending bus): ``θ = d + am − am0``. Dynamic only."""

        def __init__(self, system=None, config=None):
            ModelData.__init__(self)
            self.upfc = IdxParam(model="UPFC", mandatory=True, info="the UPFC")
            self.pll = IdxParam(model="PLL", mandatory=True, info="the PLL giving the frame")
            Model.__init__(self, system, config)
            self.group = "Undefined"
            self.flags.tds = True
            self.am = ExtState(model="PLL", src="am", indexer=self.pll,
                               info="measured angle")
            self.am0 = ConstService(v_str="am", info="measured angle at initialization")
            self.thE = ExtAlgeb(model="UPFC", src="thE", indexer=self.upfc,
                                e_str="u * (am - am0)")
            self.thB = ExtAlgeb(model="UPFC", src="thB", indexer=self.upfc,
                                e_str="u * (am - am0)")

    class UPFCDC(ModelData, Model):
        """Makes a UPFC's DC link a capacitor: ``Cdc vdc dvdc/dt = pdc`` (per-unit energy
        constant ``Cdc`` in s; Wang's ``Cdc`` is 1.5 times it). ``Cdc → ∞`` is the UPFC's
        held ``Vdc``. Dynamic only; the operating point must exchange no net power
        (``pdc = 0``), else it is no equilibrium."""

        def __init__(self, system=None, config=None):
            ModelData.__init__(self)
            self.upfc = IdxParam(model="UPFC", mandatory=True, info="the UPFC")
            self.Cdc = NumParam(default=1.0, non_zero=True, non_negative=True,
                                info="DC capacitor (per-unit energy constant)", unit="s")
            Model.__init__(self, system, config)
            self.group = "Undefined"
            self.flags.tds = True
            self.Vdc = ExtParam(model="UPFC", src="Vdc", indexer=self.upfc, export=False)
            self.pdc = ExtAlgeb(model="UPFC", src="pdc", indexer=self.upfc)
            self.vc = State(v_str="Vdc", e_str="u * pdc / vc", t_const=self.Cdc,
                            info="capacitor voltage")
            self.vdc = ExtAlgeb(model="UPFC", src="vdc", indexer=self.upfc,
                                e_str="u * (vc - Vdc)")

    from pipeline.physics.grid import controller_model
    return {"UPFC": UPFC, "UPFCR": UPFCR, "UPFCP": UPFCP, "UPFCDC": UPFCDC,
            **controller_model.build()}


def model_classes():
    """The ANDES model classes ``{"UPFC": ..., "UPFCR": ...}`` (built on first call)."""
    global _CLASSES
    if _CLASSES is None:
        _CLASSES = _build()
    return _CLASSES


def _module():
    mod = sys.modules.get("andes.models." + MODULE)
    if mod is None:
        mod = types.ModuleType("andes.models." + MODULE)
        mod.__dict__.update(model_classes())
        sys.modules["andes.models." + MODULE] = mod
    return mod


@contextlib.contextmanager
def registered():
    """Our models in ``andes.models.file_classes`` while the block runs (a System made
    inside has them); the installed ANDES is not touched."""
    from andes.models import file_classes
    _module()
    entry = (MODULE, list(MODEL_NAMES))
    added = entry not in file_classes
    if added:
        file_classes.append(entry)
    try:
        yield
    finally:
        if added:
            file_classes.remove(entry)


def register():
    """Add our models to ``andes.models.file_classes`` for good (systems made later in this
    process have them)."""
    from andes.models import file_classes
    _module()
    entry = (MODULE, list(MODEL_NAMES))
    if entry not in file_classes:
        file_classes.append(entry)


def _source_tag():
    from pipeline.physics.grid import controller_model
    digest = hashlib.md5()
    for path in (__file__, controller_model.__file__):     # both define models
        with open(path, "rb") as fh:
            digest.update(fh.read())
    return digest.hexdigest()[:10]


def _use_pycode(path):
    """ANDES imports generated code as the top-level module ``pycode`` and reloads whatever
    ``pycode`` is already imported: forget one from another folder."""
    mod = sys.modules.get("pycode")
    if mod is not None and os.path.dirname(getattr(mod, "__file__", "") or "") != path:
        for name in [n for n in sys.modules if n == "pycode" or n.startswith("pycode.")]:
            del sys.modules[name]


def pycode_path():
    """Our folder of ANDES's generated code (all models + ours), made once per ANDES version
    and version of this file, under the temp dir (about 10–20 s the first time)."""
    global _PYCODE
    if _PYCODE is None:
        import andes
        import fcntl

        root = os.path.join(tempfile.gettempdir(),
                            f"andes-pycode-{andes.__version__}-grid-{_source_tag()}")
        path = os.path.join(root, "pycode")
        os.makedirs(root, exist_ok=True)
        with open(os.path.join(root, "lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not os.path.isfile(os.path.join(path, "__init__.py")):
                _use_pycode(path)
                with registered():
                    andes.System(pycode_path=path, no_output=True, default_config=True,
                                 no_undill=True).prepare(quick=True, nomp=True)
        _PYCODE = path
    return _PYCODE


def new_system(case=None, **kwargs):
    """An ``andes.System`` with our models (optionally loading ``case`` via ``andes.load``,
    not set up when ``setup=False`` is passed)."""
    import andes
    andes.config_logger(stream_level=logging.ERROR, file=False,
                        log_path=tempfile.gettempdir())
    path = pycode_path()
    _use_pycode(path)
    opts = dict(pycode_path=path, no_output=True, default_config=True)
    opts.update(kwargs)
    with registered():
        if case is None:
            return andes.System(**opts)
        return andes.load(case, **opts)
