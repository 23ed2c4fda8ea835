"""Grids in study files: ``[grid]`` and ``[[devices]]`` → the study's points, each the
linear model (:mod:`pipeline.physics.grid.linear`) of the case at one load scaling::

    [grid]
    case = "kundur_full"          # a bundled case (pipeline.physics.grid.cases.BUNDLED) or a
                                  # file ANDES reads (PSS/E raw + addfile = dyr, xlsx, json, .m)
    [grid.points.heavy]
    load = 1.0                    # every PQ load's P and Q times this
    generation = 1.0              # every PV generator's P times this (default: = load)
    [grid.points.light]
    load = 0.9

    [[devices]]                   # one UPFC for now
    kind = "upfc"                 # or "sssc" (series only), "statcom" (shunt only)
    line = "Line_5"               # its line; the shunt converter sits at the line's bus1
    xE = 0.1                      # shunt transformer reactance (pu), optional
    Vdc = 2.0                     # optional
    mB = 0.05                     # the series voltage (pu of Vdc/2) at the operating point
    frame = "network"             # or "pll" (a PLL on the sending bus), or a machine idx:
                                  # the converter angles turn with its rotor
    Cdc = 1.0                     # optional: a DC-link capacitor instead of the held Vdc

    [[faults]]                    # optional: runs through faults on the nonlinear grid
    bus = 8                       # a three-phase fault (ANDES Fault) at this bus
    t_clear = 0.1                 # its duration (s); t_fault = 1.0, xf = 1e-4, rf = 0 optional
    [nonlinear]                   # optional settings of the fault runs
    points = ["heavy"]            # the points they start from (default: the first)
    horizon = 10.0                # s; step = 0.01 (ANDES's fixed step)
    machines = ["GENROU_1", "GENROU_3"]   # output y = their speed difference
    cct = true                    # the CCT by bisection: cct_horizon = 5.0 s after the
                                  # fault, cct_resolution = 0.005 s, cct_max = 0.5 s
    [nonlinear.controller]        # SWCTRL (pipeline.physics.grid.controller_model)
    Ts = 0.01                     # sampling period (s)
    dwell = 0.05                  # minimum dwell time (s); band = 0.0 (hysteresis)
    limits = { mB = 0.1 }         # |Δu| per UPFC input; IEmax, IBmax: current limits (pu)

The converters are set idle at each point (:func:`pipeline.physics.grid.cases.idle_settings`:
the shunt converter floats on its bus, the series voltage lags the line current by 90°).
The points' states are ANDES's (``"GENROU GENROU_1 omega"`` …), their inputs
``"<device> mE"``, ``"<device> dE"``, ``"<device> mB"``, ``"<device> dB"`` (``UPFC_1`` …).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from pipeline.errors import DataError
from pipeline.physics.grid.scaling import scale

__all__ = ["grid_points", "GRID_KEYS", "DEVICE_KEYS", "POINT_KEYS", "scale", "FaultPlan",
           "fault_plan"]

GRID_KEYS = {"case", "addfile", "points"}
POINT_KEYS = {"load", "generation"}
DEVICE_KEYS = {"kind", "line", "xE", "Vdc", "mB", "frame", "Cdc", "name"}
KINDS = {"upfc": (1.0, 1.0), "sssc": (0.0, 1.0), "statcom": (1.0, 0.0)}


def _num(value, path, key, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or (positive and value <= 0):
        raise DataError(path, key, "must be a " + ("positive" if positive else "finite")
                        + " number")
    return float(value)


def _known(spec, known, path, key):
    if not isinstance(spec, dict):
        raise DataError(path, key, "must be a table")
    unknown = sorted(set(spec) - known)
    if unknown:
        raise DataError(path, f"{key}.{unknown[0]}",
                        f"unknown key (known: {', '.join(sorted(known))})")


def _device(spec, i, path):
    key = f"devices[{i}]"
    _known(spec, DEVICE_KEYS, path, key)
    kind = spec.get("kind")
    if kind not in KINDS:
        raise DataError(path, f"{key}.kind", f"must be one of {', '.join(KINDS)}, not {kind!r}")
    if not isinstance(spec.get("line"), str):
        raise DataError(path, f"{key}.line", "missing (the idx of a Line of the case)")
    sh, se = KINDS[kind]
    frame = spec.get("frame", "network")
    if not isinstance(frame, str):
        raise DataError(path, f"{key}.frame", "must be \"network\" or a machine idx")
    opts = dict(sh=sh, se=se, idx=spec.get("name", f"UPFC_{i + 1}"),
                rotor=None if frame == "network" else frame)
    for k, positive in (("xE", True), ("Vdc", True), ("mB", False), ("Cdc", True)):
        if k in spec:
            opts[k] = _num(spec[k], path, f"{key}.{k}", positive)
    if kind == "statcom":
        opts["mB"] = 0.0
    return spec["line"], opts


def _case_files(grid, path):
    """``[grid]``'s case and addfile, checked, relative to the study file's folder when
    they are files there."""
    _known(grid, GRID_KEYS, path, "grid")
    case = grid.get("case")
    if not isinstance(case, str):
        raise DataError(path, "grid.case", "missing (a bundled case name or a file)")
    addfile = grid.get("addfile")
    if addfile is not None and not isinstance(addfile, str):
        raise DataError(path, "grid.addfile", "must be a file name")
    base = getattr(path, "parent", None)

    def resolve(name):
        if base is not None and name and (base / name).is_file():
            return str(base / name)
        return name
    return resolve(case), resolve(addfile) if addfile else None


def grid_points(doc, path):
    """The points of a study file's ``[grid]`` (``{name: Model}``, section ``points``).

    Raises
    ------
    DataError
        For a malformed section, an unknown case or line, or a case ANDES cannot solve.
    """
    from pipeline.physics.grid.cases import GridError, add_upfc
    from pipeline.physics.grid.linear import linearize_case

    grid = doc.get("grid")
    case, addfile = _case_files(grid, path)
    devices = doc.get("devices")
    if not isinstance(devices, list) or len(devices) != 1:
        raise DataError(path, "devices", "give exactly one [[devices]] table (one UPFC, "
                                         "SSSC or STATCOM)")
    line, opts = _device(devices[0], 0, path)
    points = grid.get("points")
    if not isinstance(points, dict) or not points:
        raise DataError(path, "grid.points", "missing: define [grid.points.NAME] with load = …")
    out = {}
    for name, spec in points.items():
        key = f"grid.points.{name}"
        _known(spec, POINT_KEYS, path, key)
        load = _num(spec.get("load", 1.0), path, f"{key}.load", True)
        gen = _num(spec.get("generation", load), path, f"{key}.generation", True)
        try:
            ss = add_upfc(case, line, addfile=addfile,
                          prepare=lambda s, load=load, gen=gen: scale(s, load, gen), **opts)
            lin = linearize_case(ss, name=name, buses=[], speeds=False,
                                 location=f"{case} at load x{load:g}, generation x{gen:g}, "
                                          f"{devices[0]['kind']} on {line} (ANDES)")
        except GridError as exc:
            raise DataError(path, key, str(exc)) from None
        m = lin.model
        out[name] = type(m)(name, m.A, m.B, m.states, m.inputs, m.location, (), str(path),
                            "points")
    return out


# -- fault runs on the nonlinear grid ([[faults]], [nonlinear]) ---------------------------
FAULT_KEYS = {"bus", "t_clear", "t_fault", "xf", "rf", "name"}
NONLINEAR_KEYS = {"points", "horizon", "step", "machines", "cct", "cct_horizon",
                  "cct_resolution", "cct_max", "controller"}
CONTROLLER_KEYS = {"Ts", "band", "dwell", "IEmax", "IBmax", "limits"}
INPUT_NAMES = ("mE", "dE", "mB", "dB")


@dataclass(frozen=True)
class FaultPlan:
    """What a study file's ``[[faults]]`` and ``[nonlinear]`` ask for, checked.

    Fault runs (:mod:`pipeline.study.grid_faults`) start from each of ``points`` (names of
    ``[grid.points]``: ``loads[name] = (load, generation)``), each fault with no control,
    each pair's two loops alone and switched (the SWCTRL model, ``controller``)."""

    case: str
    addfile: object
    line: str
    device: dict
    kind: str
    loads: dict
    faults: tuple
    points: tuple
    horizon: float = 10.0
    step: float = 0.01
    machines: tuple = ("GENROU_1", "GENROU_3")
    cct: bool = True
    cct_horizon: float = 5.0
    cct_resolution: float = 0.005
    cct_max: float = 0.5
    controller: object = None


def _int_or_str(value, path, key):
    if isinstance(value, bool) or not isinstance(value, (int, str)):
        raise DataError(path, key, "must be a bus idx (an integer or a string)")
    return value


def _fault(spec, i, path):
    from pipeline.physics.grid.faults import GridFault
    key = f"faults[{i}]"
    _known(spec, FAULT_KEYS, path, key)
    if "bus" not in spec:
        raise DataError(path, f"{key}.bus", "missing (the faulted bus's idx)")
    if "t_clear" not in spec:
        raise DataError(path, f"{key}.t_clear", "missing (the fault's duration, s)")
    t_clear = _num(spec["t_clear"], path, f"{key}.t_clear", True)
    t_fault = _num(spec.get("t_fault", 1.0), path, f"{key}.t_fault", True)
    xf = _num(spec.get("xf", 1e-4), path, f"{key}.xf", True)
    rf = _num(spec.get("rf", 0.0), path, f"{key}.rf")
    if rf < 0:
        raise DataError(path, f"{key}.rf", "must not be negative")
    name = spec.get("name", f"bus {spec['bus']}, {t_clear * 1e3:g} ms")
    if not isinstance(name, str) or not name:
        raise DataError(path, f"{key}.name", "must be a non-empty string")
    return name, GridFault(_int_or_str(spec["bus"], path, f"{key}.bus"), t_clear, t_fault,
                           xf, rf)


def _controller(spec, path):
    from pipeline.physics.grid.faults import Controller
    key = "nonlinear.controller"
    _known(spec, CONTROLLER_KEYS, path, key)
    opts = {}
    for k, positive in (("Ts", True), ("band", False), ("dwell", False), ("IEmax", False),
                        ("IBmax", False)):
        if k in spec:
            opts[k] = _num(spec[k], path, f"{key}.{k}", positive)
            if opts[k] < 0:
                raise DataError(path, f"{key}.{k}", "must not be negative")
    limits = spec.get("limits", {"mB": 0.1})
    _known(limits, set(INPUT_NAMES), path, f"{key}.limits")
    opts["limits"] = {k: _num(v, path, f"{key}.limits.{k}", True) for k, v in limits.items()}
    return Controller(**opts)


def fault_plan(doc, path):
    """The checked fault runs of a study file (None without ``[[faults]]``).

    Raises
    ------
    DataError
        One line naming the file and the key.
    """
    faults = doc.get("faults")
    nonlinear = doc.get("nonlinear", {})
    if faults is None:
        if "nonlinear" in doc:
            raise DataError(path, "nonlinear", "given without [[faults]] to run")
        return None
    if not isinstance(doc.get("grid"), dict):
        raise DataError(path, "faults", "fault runs need a [grid] case")
    _case_files(doc["grid"], path)
    if not isinstance(faults, list) or not faults:
        raise DataError(path, "faults", "must be [[faults]] tables (bus = …, t_clear = …)")
    named = [_fault(spec, i, path) for i, spec in enumerate(faults)]
    names = [n for n, _ in named]
    if len(set(names)) != len(names):
        raise DataError(path, "faults", "fault names must be unique (give each a name)")
    _known(nonlinear, NONLINEAR_KEYS, path, "nonlinear")
    grid = doc["grid"]
    loads = {}
    for name, spec in (grid.get("points") or {}).items():
        load = spec.get("load", 1.0) if isinstance(spec, dict) else 1.0
        loads[name] = (float(load), float(spec.get("generation", load)))
    points = nonlinear.get("points", list(loads)[:1])
    if not isinstance(points, list) or not points or \
            not all(isinstance(p, str) for p in points):
        raise DataError(path, "nonlinear.points", "must be a list of [grid.points] names")
    for p in points:
        if p not in loads:
            raise DataError(path, "nonlinear.points", f"unknown point {p!r} "
                                                      f"(points: {', '.join(loads)})")
    machines = nonlinear.get("machines", ["GENROU_1", "GENROU_3"])
    if not isinstance(machines, list) or len(machines) != 2 or \
            not all(isinstance(m, str) for m in machines):
        raise DataError(path, "nonlinear.machines", "must be two machine idx (the output "
                                                    "is their speed difference)")
    cct = nonlinear.get("cct", True)
    if not isinstance(cct, bool):
        raise DataError(path, "nonlinear.cct", "must be true or false")
    opts = {k: _num(nonlinear[k], path, f"nonlinear.{k}", True)
            for k in ("horizon", "step", "cct_horizon", "cct_resolution", "cct_max")
            if k in nonlinear}
    horizon = opts.get("horizon", 10.0)
    for name, f in named:
        if f.t_fault + f.duration >= horizon:
            raise DataError(path, "nonlinear.horizon", f"{horizon:g} s ends before fault "
                                                       f"{name!r} is cleared")
    devices = doc.get("devices")
    if not isinstance(devices, list) or len(devices) != 1:
        raise DataError(path, "devices", "give exactly one [[devices]] table (one UPFC, "
                                         "SSSC or STATCOM)")
    line, dev = _device(devices[0], 0, path)
    case, addfile = _case_files(grid, path)
    return FaultPlan(case, addfile, line, dev,
                     doc["devices"][0]["kind"], loads, tuple(named), tuple(points),
                     machines=tuple(machines), cct=cct,
                     controller=_controller(nonlinear.get("controller", {}), path), **opts)
