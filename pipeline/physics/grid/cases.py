"""Cases on ANDES with our UPFC: the SMIB + UPFC of :mod:`pipeline.physics.plant` rebuilt
in ANDES (the validation), and the bundled cases (Kundur's two-area system, IEEE 14/39)
with a UPFC on a chosen line.

Every function returns an ``andes.System`` whose power flow has been run and whose dynamic
model has been initialized (``TDS.init``), ready for :func:`pipeline.physics.grid.linear.linear_model`.
"""
from __future__ import annotations

import math
import os

import numpy as np

from pipeline.physics.andes_smib import add_one_axis_machine
from pipeline.physics.grid.errors import GridError
from pipeline.physics.grid.upfc_model import new_system

__all__ = ["GridError", "BUNDLED", "smib_upfc_case", "smib_constants", "bundled_case",
           "add_upfc", "solve",
           "idle_settings"]

# name -> (raw or single file, dyr or None), paths inside andes.get_case
BUNDLED = {
    "kundur_full": ("kundur/kundur.raw", "kundur/kundur_full.dyr"),
    "kundur": ("kundur/kundur_full.xlsx", None),
    "ieee14": ("ieee14/ieee14.raw", "ieee14/ieee14.dyr"),
    "ieee14_full": ("ieee14/ieee14_full.xlsx", None),
    "ieee39_full": ("ieee39/ieee39_full.xlsx", None),
}


ANDES_EPS = 1e-8        # what ANDES's Line adds to r and x


def solve(ss, where="case", tol=1e-11):
    """Power flow (to ``tol``: ANDES's default of 1e-6 would move the operating point by
    about as much), then the dynamic initialization."""
    ss.PFlow.config.tol = tol
    if not ss.PFlow.run():
        raise GridError(f"{where}: ANDES power flow did not converge")
    up = ss.models.get("UPFC")
    if up is not None and up.n:        # dE solved by the power flow (dcpf): now the input
        solved = up.dcpf.v != 0
        up.dE0.v[solved] = up.dE.v[solved]
    ss.TDS.init()
    if not getattr(ss.TDS, "initialized", True):
        raise GridError(f"{where}: ANDES could not initialize the dynamic model")
    return ss


def smib_upfc_case(plant, op, *, fast_time_constant=1e-6, f=60.0, rotor_frame=True,
                   Cdc=None, fault=None):
    """The SMIB + UPFC of ``plant`` at ``op`` in ANDES, power flow run and initialized.

    Buses: 1 the machine's terminal (PV: ``P``, ``Vt`` of ``op``), 2 bus E, 3 the infinite
    bus (Slack, no machine). Lines ``x_tE`` (1–2) and ``x_B + x_BV`` (2–3, the UPFC's line),
    no resistance or charging (ANDES's 1e-8 offsets taken
    off). GENROU with negligible sub-transient and q-axis constants +
    SEXS, as :mod:`pipeline.physics.andes_smib`. The UPFC's network angles are the plant's
    rotor-frame angles turned by ``δ0 − π/2`` (the rotor angle of ``op``); with
    ``rotor_frame`` (the SMIB's choice) they then turn with the rotor (model ``UPFCR``).
    ``Cdc``: a DC-link capacitor (model ``UPFCDC``) instead of the held ``Vdc``; the settings
    must then exchange no power (e.g. :func:`pipeline.physics.plant.idle_upfc`'s).
    ``fault``: a :class:`pipeline.physics.nonlinear.Fault` at bus E, as an ANDES ``Fault``
    (for a time-domain run, ``ss.TDS``). The exciter's limits are the plant's.
    """
    if plant.upfc is None:
        raise GridError("smib_upfc_case needs a plant with a UPFC")
    e, n, up = plant.exciter, plant.network, plant.upfc
    ss = new_system()
    ss.add("Bus", dict(idx=1, name="gen", Vn=110.0))
    ss.add("Bus", dict(idx=2, name="E", Vn=110.0))
    ss.add("Bus", dict(idx=3, name="inf", Vn=110.0))
    # ANDES's Line adds 1e-8 to r and x (1/(r + 1e-8 + j(x + 1e-8))): taken off here
    ss.add("Line", dict(idx="LtE", bus1=1, bus2=2, r=-ANDES_EPS, x=n.xtE - ANDES_EPS, b=0.0,
                        fn=f))
    ss.add("Line", dict(idx="LB", bus1=2, bus2=3, r=-ANDES_EPS, x=n.xB + n.xBV - ANDES_EPS,
                        b=0.0, fn=f))
    ss.add("Slack", dict(idx="S3", bus=3, v0=n.Vb, a0=0.0))
    ss.add("PV", dict(idx="PV1", bus=1, p0=float(op.P), v0=float(op.Vt)))
    add_one_axis_machine(ss, plant, f, fast_time_constant,
                         limits=(max(e.Efd_min, -999.0), min(e.Efd_max, 999.0)))
    if fault is not None:
        if fault.bus != "E":
            raise GridError("smib_upfc_case: only faults at bus E")
        ss.add("Fault", dict(idx="F1", bus=2, tf=fault.t_on, tc=fault.t_on + fault.duration,
                             xf=fault.x_f, rf=0.0))
    turn = float(op.x[0]) - math.pi / 2
    dev = dict(idx="U1", line="LB", xE=n.xE, Vdc=up.Vdc, mE0=float(op.u[0]),
               dE0=float(op.u[1]) + turn, mB0=float(op.u[2]), dB0=float(op.u[3]) + turn)
    ss.add("UPFC", dev)
    if rotor_frame:
        ss.add("UPFCR", dict(idx="U1R", upfc="U1", syn="G1"))
    if Cdc is not None:
        ss.add("UPFCDC", dict(idx="U1DC", upfc="U1", Cdc=Cdc))
    ss.setup()
    return solve(ss, plant.source or plant.name or "SMIB")


def bundled_case(name, *, addfile=None, setup=True):
    """A case loaded (with our models registered), not yet solved: one of :data:`BUNDLED`
    by name, or a file ANDES reads (PSS/E raw with ``addfile`` its dyr, xlsx, json,
    MATPOWER ``.m``)."""
    import andes
    if name in BUNDLED:
        raw, dyr = BUNDLED[name]
        raw, addfile = andes.get_case(raw), (andes.get_case(dyr) if dyr else None)
    elif os.path.isfile(str(name)):
        raw = str(name)
    else:
        raise GridError(f"unknown case {name!r} (a file, or one of: {', '.join(BUNDLED)})")
    kw = dict(addfile=str(addfile)) if addfile else {}
    ss = new_system(raw, setup=setup, **kw)
    if ss is None:
        raise GridError(f"ANDES could not read {raw}")
    return ss


def idle_settings(ss, line, mB=0.05, Vdc=2.0):
    """Converter settings that leave a UPFC on ``line`` nearly idle at ``ss``'s solved power
    flow (without the UPFC): the shunt converter floats on the sending bus (``V_Et = V1``),
    the series voltage ``mB Vdc/2`` lags the line current by 90° (no real power, capacitive
    compensation). With a UPFC on the line already, its series voltage is taken into the
    line current (one step of the fixed point that :func:`add_upfc` iterates for a DC-link
    capacitor). Returns ``(mE0, dE0, mB0, dB0)`` in the network frame."""
    k = ss.Line.idx.v.index(line)
    b1, b2 = ss.Line.bus1.v[k], ss.Line.bus2.v[k]
    i1, i2 = ss.Bus.idx.v.index(b1), ss.Bus.idx.v.index(b2)
    V = ss.Bus.v.v * np.exp(1j * ss.Bus.a.v)
    y = ss.Line.ghk.v[k] + 1j * ss.Line.bhk.v[k]
    i_line = (V[i1] - V[i2]) * y
    up = ss.models.get("UPFC")
    for j in range(up.n if up is not None else 0):      # a UPFC already on the line
        if up.line.v[j] == line and up.u.v[j]:
            i_line -= up.se.v[j] * up.mB.v[j] * up.vdc.v[j] / 2 * np.exp(1j * up.thB.v[j]) * y
    return (2 * abs(V[i1]) / Vdc, float(np.angle(V[i1])), mB,
            float(np.angle(i_line) - math.pi / 2))


def add_upfc(name, line, *, xE=0.1, Vdc=2.0, mB=0.05, settings=None, idx="UPFC_1",
             addfile=None, sh=1.0, se=1.0, Cdc=None, rotor=None, prepare=None, pll=None,
             before_setup=None):
    """Case ``name`` (bundled or a file) with a UPFC on ``line``, solved and initialized.

    ``settings`` = ``(mE0, dE0, mB0, dB0)``; by default :func:`idle_settings` of the case's
    own power flow (the series source then shifts the flows a little). ``sh``/``se``: 0 to
    leave the shunt (an SSSC) or series converter (a STATCOM) out; ``Cdc``: a DC-link
    capacitor (``UPFCDC``); ``rotor``: a machine idx whose rotor frame the angles use
    (``UPFCR``), or ``"pll"``: the frame of a PLL (ANDES's ``PLL1``, parameters ``pll``) on
    the sending bus (``UPFCP``); else the network frame; ``prepare(ss)``: called on the set-up case before
    each power flow (e.g. :func:`pipeline.physics.grid.study.scale`). With ``Cdc`` the power
    flow also solves the shunt angle ``dE`` for no power into the DC link (``dcpf = 1``):
    only then is the point an equilibrium. ``before_setup(ss)``: called once the UPFC is
    added, before set-up (to add a fault, a controller: :mod:`pipeline.physics.grid.faults`).

    The case is loaded twice: its own power flow gives the idle settings, then the case
    with the UPFC is solved. (Solving one system again after switching the UPFC on crashes
    ANDES 2.0's KLU solver: the Jacobian's sparsity pattern is fixed at set-up.)
    """
    if settings is None:
        base = bundled_case(name, addfile=addfile)
        if prepare is not None:
            prepare(base)
        base = solve(base, str(name))
        if line not in base.Line.idx.v:
            raise GridError(f"{name}: no line {line!r} (lines: {', '.join(map(str, base.Line.idx.v))})")
        settings = idle_settings(base, line, mB=mB, Vdc=Vdc)
    ss = bundled_case(name, addfile=addfile, setup=False)
    mE0, dE0, mB0, dB0 = settings
    ss.add("UPFC", dict(idx=idx, line=line, xE=xE, Vdc=Vdc, mE0=mE0, dE0=dE0, mB0=mB0,
                        dB0=dB0, sh=sh, se=se, dcpf=0.0 if Cdc is None else 1.0))
    if rotor == "pll":
        k = ss.Line.idx.v.index(line)
        ss.add("PLL1", dict(idx=f"{idx}_PLL", bus=ss.Line.bus1.v[k], **(pll or {})))
        ss.add("UPFCP", dict(idx=f"{idx}_P", upfc=idx, pll=f"{idx}_PLL"))
    elif rotor is not None:
        ss.add("UPFCR", dict(idx=f"{idx}_R", upfc=idx, syn=rotor))
    if Cdc is not None:
        ss.add("UPFCDC", dict(idx=f"{idx}_DC", upfc=idx, Cdc=Cdc))
    if before_setup is not None:
        before_setup(ss)
    ss.setup()
    if prepare is not None:
        prepare(ss)
    return solve(ss, str(name))



SMIB_STATES = ("GENROU G1 delta", "GENROU G1 omega", "GENROU G1 e1q", "SEXS E1 LAW_y")


def smib_constants(model, plant):
    """The Heffron–Phillips constants K1…K6 and kp*/kq*/kv* (``linearize``'s names and
    meaning) read off the ANDES SMIB's linear model (:func:`smib_upfc_case`), its fast
    states eliminated first (:func:`pipeline.physics.grid.linear.eliminate`)."""
    from pipeline.physics.grid.linear import eliminate
    red = eliminate(model, SMIB_STATES)
    A, B = red.A, red.B
    m, e = plant.machine, plant.exciter
    K = {"K1": -m.M * A[1, 0], "K2": -m.M * A[1, 2], "K3": -1.0 / (m.Td0 * A[2, 2]),
         "K4": -m.Td0 * A[2, 0], "K5": -e.TA * A[3, 0] / e.KA, "K6": -e.TA * A[3, 2] / e.KA}
    for j, tag in enumerate(("e", "de", "b", "db")):
        K[f"kp{tag}"] = -m.M * B[1, j]
        K[f"kq{tag}"] = -m.Td0 * B[2, j]
        K[f"kv{tag}"] = -e.TA * B[3, j] / e.KA
    return K
