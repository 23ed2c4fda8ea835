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

The converters are set idle at each point (:func:`pipeline.physics.grid.cases.idle_settings`:
the shunt converter floats on its bus, the series voltage lags the line current by 90°).
The points' states are ANDES's (``"GENROU GENROU_1 omega"`` …), their inputs
``"<device> mE"``, ``"<device> dE"``, ``"<device> mB"``, ``"<device> dB"`` (``UPFC_1`` …).
"""
from __future__ import annotations

import math

from pipeline.errors import DataError

__all__ = ["grid_points", "GRID_KEYS", "DEVICE_KEYS", "POINT_KEYS", "scale"]

GRID_KEYS = {"case", "addfile", "points"}
POINT_KEYS = {"load", "generation"}
DEVICE_KEYS = {"kind", "line", "xE", "Vdc", "mB", "frame", "Cdc", "name"}
KINDS = {"upfc": (1.0, 1.0), "sssc": (0.0, 1.0), "statcom": (1.0, 0.0)}


def scale(ss, load=1.0, generation=None):
    """Scale a set-up (not yet solved) case: PQ loads' ``p0, q0`` by ``load``, PV
    generators' ``p0`` by ``generation`` (default ``load``)."""
    generation = load if generation is None else generation
    if ss.PQ.n:
        ss.PQ.p0.v[:] = ss.PQ.p0.v * load
        ss.PQ.q0.v[:] = ss.PQ.q0.v * load
    if ss.PV.n:
        ss.PV.p0.v[:] = ss.PV.p0.v * generation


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
    case, addfile = resolve(case), resolve(addfile) if addfile else None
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
