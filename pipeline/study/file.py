"""A study written as data: the TOML study file → :class:`pipeline.study.Study`.

Schema (``data/README.md`` has it in full; ``data/studies/two_points.toml`` is an example)::

    schema = 1
    name = "two_points"            # names the outputs (default: the file name)
    title = "…"
    horizon = 20.0                 # s
    states = [...]; inputs = [...] # defaults for every point
    [points.NAME]   A, B, optional states, inputs, location
    [loops.NAME]    point, input or inputs, method = lqr | lqg | place | multistage | gain,
                    and rule, Q, R, output (lqr); those and measure, W, V (lqg: Kalman
                    filter on the measured states, noise W·BᵀB and V·CCᵀ, defaults 10, 0.1);
                    poles (place); stages, growth (multistage); K
    [law]           algorithm = "II" (output) | "I" (partner) | "min" (output: min-switching)
                    | "lm" (output: Lyapunov–Metzler) | "dp" (output, h: the DP law)
    [[pairs]]       master, alternate, optional name, optional [pairs.law]
    [[experiments]] name, output, x0 (table or list), optional disturbance =
                    {kind = "impulse" | "step", input | state, size}
    max_events = 5000              # switching events of one switched run, at most

Every problem is a :class:`DataError` naming the file and the key.
"""
from __future__ import annotations

import hashlib
import math
from pathlib import Path

from pipeline.errors import DataError
from pipeline.io.values import entries as _list, number as _number, numbers as _numbers, \
    positive as _positive, safe_name, text as _text
from pipeline.io.model_file import parse_models
from pipeline.io.values import read_toml
from pipeline.study.check import validate_study
from pipeline.study.spec import (MAX_EVENTS, AlgorithmI, AlgorithmII, Disturbance, Experiment, Gain, Loop,
                                 Lqg, Lqr, Multistage, Pair, Place, Study)
from pipeline.study.spec import LyapunovMetzler, MinSwitching, ValueIteration

METHODS = ("lqr", "lqg", "place", "multistage", "gain")
KNOWN = {"top": {"schema", "name", "title", "horizon", "states", "inputs", "points",
                 "loops", "law", "pairs", "experiments", "max_events", "grid",
                 "devices", "units", "faults", "nonlinear"},
         "loop": {"point", "input", "inputs", "method", "rule", "Q", "R", "output", "poles",
                  "stages", "growth", "K", "measure", "W", "V"},
         "law": {"algorithm", "output", "partner", "h"},
         "pair": {"master", "alternate", "name", "law"},
         "experiment": {"name", "output", "x0", "disturbance"},
         "disturbance": {"kind", "input", "state", "size"}}


def _units(spec, path):
    """``units = {angle = "rad", speed = "pu"}``: the unit of each state or output, shown
    on the figures' axes."""
    if not isinstance(spec, dict) or not all(isinstance(v, str) for v in spec.values()):
        raise DataError(path, "units", "expected a table of strings, e.g. "
                                       'units = {angle = "rad", speed = "pu"}')
    return {str(k): v for k, v in spec.items()}


def parse_study(doc, path):
    """Turn a parsed study file into a :class:`Study` (names checked against each other)."""
    if doc.get("schema") != 1:
        raise DataError(path, "schema", "missing or unsupported (expected 1)")
    _known(doc, "top", path, "")
    plan = None
    if "faults" in doc or "nonlinear" in doc:    # checked before the grid is linearized
        _state_feedback_only(doc, path)
        from pipeline.physics.grid.study import fault_plan
        plan = fault_plan(doc, path)
    points = {}
    if "grid" in doc:                  # points from a grid case (pipeline.physics.grid.study)
        from pipeline.physics.grid.study import grid_points
        points.update(grid_points(doc, path))
    if "points" in doc or not points:
        points.update(parse_models(doc, path, "points"))
    loops = doc.get("loops")
    if not isinstance(loops, dict) or not loops:
        raise DataError(path, "loops", "missing: the file defines no [loops.NAME] table")
    study = Study(
        name=safe_name(doc.get("name", path.stem), path, "name"),
        title=_text(doc.get("title", ""), path, "title"),
        units=_units(doc.get("units", {}), path),
        points=points,
        loops=[_loop(name, spec, path) for name, spec in loops.items()],
        pairs=[_pair(i, spec, path) for i, spec in enumerate(doc.get("pairs", []))],
        law=_law(doc.get("law", {}), path, "law"),
        experiments=[_experiment(i, spec, path)
                     for i, spec in enumerate(_list(doc, "experiments", path))],
        horizon=_positive(doc.get("horizon", 30.0), path, "horizon"),
        source=str(path), max_events=_max_events(doc, path))
    names = [e.name for e in study.experiments]
    if len(set(names)) != len(names):
        raise DataError(path, "experiments", "experiment names must be unique")
    labels = [p.label for p in study.pairs]
    if len(set(labels)) != len(labels):
        raise DataError(path, "pairs", "pair names must be unique (give each a name)")
    validate_study(study)
    if plan is not None:
        study.grid_faults = plan      # run by pipeline.study.grid_faults after the study
    return study


def _state_feedback_only(doc, path):
    """Fault runs (``[[faults]]``) host u = −Kx on the grid's states: no LQG loop."""
    loops = doc.get("loops")
    for name, spec in (loops.items() if isinstance(loops, dict) else ()):
        if isinstance(spec, dict) and spec.get("method") == "lqg":
            raise DataError(path, f"loops.{name}.method", "fault runs take state-feedback "
                                                          "loops only (not lqg)")


def _max_events(doc, path):
    value = doc.get("max_events", MAX_EVENTS)
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 10 ** 7:
        raise DataError(path, "max_events", "must be an integer from 1 to 10000000 (switching "
                                            "events of one switched run, at most)")
    return value


def _known(spec, kind, path, key):
    if not isinstance(spec, dict):
        raise DataError(path, key, "must be a table")
    unknown = sorted(set(spec) - KNOWN[kind])
    if unknown:
        raise DataError(path, f"{key}.{unknown[0]}" if key else unknown[0],
                        f"unknown key (known: {', '.join(sorted(KNOWN[kind]))})")


def _matrix(value, path, key):
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [[_number(value, path, key)]]
    if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
        raise DataError(path, key, "must be a list of rows (or one number)")
    rows = [_numbers(r, path, f"{key}[{i}]") for i, r in enumerate(value)]
    if len({len(r) for r in rows}) != 1:
        raise DataError(path, key, "rows have different lengths")
    return rows


def _loop(name, spec, path):
    key = f"loops.{name}"
    _known(spec, "loop", path, key)
    if "point" not in spec:
        raise DataError(path, f"{key}.point", "missing")
    if ("input" in spec) == ("inputs" in spec):
        raise DataError(path, key, "give exactly one of input or inputs")
    inputs = [spec["input"]] if "input" in spec else spec["inputs"]
    if not isinstance(inputs, list) or not inputs or not all(isinstance(i, str) for i in inputs):
        raise DataError(path, f"{key}.inputs", "must be a non-empty list of input names")
    method = spec.get("method", "lqr")
    if method not in METHODS:
        raise DataError(path, f"{key}.method", f"unknown method {method!r} "
                                               f"({', '.join(METHODS)})")
    return Loop(name, _text(spec["point"], path, f"{key}.point"), tuple(inputs),
                _method(method, spec, path, key))


def _method(method, spec, path, key):
    if method != "lqg":
        extra = sorted({"measure", "W", "V"} & set(spec))
        if extra:
            raise DataError(path, f"{key}.{extra[0]}", f"only for method = \"lqg\" "
                                                       f"(this loop's method is {method!r})")
    if method == "lqg":
        return _lqg(_lqr(spec, path, key), spec, path, key)
    if method == "lqr":
        return _lqr(spec, path, key)
    if method == "place":
        if "poles" not in spec or not isinstance(spec["poles"], list):
            raise DataError(path, f"{key}.poles", "missing (a list of numbers or strings "
                                                  "such as \"-1+2j\")")
        return Place(tuple(_pole(p, path, f"{key}.poles[{i}]")
                           for i, p in enumerate(spec["poles"])))
    if method == "multistage":
        stages = spec.get("stages", 4)
        if isinstance(stages, bool) or not isinstance(stages, int) or stages < 1:
            raise DataError(path, f"{key}.stages", "must be a positive integer")
        return Multistage(stages, _positive(spec.get("growth", 10.0), path, f"{key}.growth"))
    if "K" not in spec:
        raise DataError(path, f"{key}.K", "missing (the gain, one row per input)")
    return Gain(_matrix(spec["K"], path, f"{key}.K"))


def _lqr(spec, path, key):
    """LQR weights by a rule (bryson, boudarel) or given (custom)."""
    rule = spec.get("rule", "custom" if ("Q" in spec or "R" in spec) else "bryson")
    if rule not in ("bryson", "boudarel", "custom"):
        raise DataError(path, f"{key}.rule", f"unknown rule {rule!r} "
                                             "(bryson, boudarel, custom)")
    if rule == "boudarel" and "output" not in spec:
        raise DataError(path, f"{key}.output", "missing (Boudarel's rule needs C)")
    Q = _matrix(spec["Q"], path, f"{key}.Q") if "Q" in spec else None
    R = _matrix(spec["R"], path, f"{key}.R") if "R" in spec else None
    return Lqr(rule, Q, R, spec.get("output"))


def _lqg(lqr, spec, path, key):
    """An LQG loop: ``lqr``'s gain, a Kalman filter on ``measure`` with noise W, V."""
    measure = spec.get("measure")
    if not isinstance(measure, list) or not measure \
            or not all(isinstance(m, str) for m in measure):
        raise DataError(path, f"{key}.measure", "missing or not a non-empty list of state "
                                                "names (the measured outputs)")
    W, V = (_positive(spec.get(k, d), path, f"{key}.{k}") for k, d in (("W", 10.0), ("V", 0.1)))
    return Lqg(tuple(measure), lqr.rule, lqr.Q, lqr.R, lqr.output, W, V)


def _pole(value, path, key):
    if isinstance(value, str):
        try:
            z = complex(value.replace(" ", "").replace("i", "j"))
        except ValueError:
            raise DataError(path, key, f"not a number: {value!r}") from None
        if not (math.isfinite(z.real) and math.isfinite(z.imag)):
            raise DataError(path, key, f"not finite: {value!r}")
        return z
    return _number(value, path, key)


def _law(spec, path, key):
    _known(spec, "law", path, key)
    algorithm = str(spec.get("algorithm", "II"))
    if algorithm == "II":
        out = spec.get("output")
        if out is not None and not isinstance(out, str):
            out = tuple(_numbers(out, path, f"{key}.output"))
        return AlgorithmII(out)
    if algorithm == "I":
        return AlgorithmI(_number(spec.get("partner", -1.0), path, f"{key}.partner"))
    if algorithm in ("min", "lm", "dp"):
        out = spec.get("output")
        if out is not None and not isinstance(out, str):
            out = tuple(_numbers(out, path, f"{key}.output"))
        if algorithm == "dp":
            h = _number(spec.get("h", 0.01), path, f"{key}.h")
            if not h > 0:
                raise DataError(path, f"{key}.h", f"must be a positive step in s, not {h!r}")
            return ValueIteration(out, h)
        return MinSwitching(out) if algorithm == "min" else LyapunovMetzler(out)
    raise DataError(path, f"{key}.algorithm",
                    f"unknown algorithm {algorithm!r} (I, II, min, lm, dp)")


def _pair(i, spec, path):
    key = f"pairs[{i}]"
    _known(spec, "pair", path, key)
    for role in ("master", "alternate"):
        if role not in spec:
            raise DataError(path, f"{key}.{role}", "missing (a loop name)")
    law = _law(spec["law"], path, f"{key}.law") if "law" in spec else None
    name = _text(spec["name"], path, f"{key}.name") if "name" in spec else None
    return Pair(_text(spec["master"], path, f"{key}.master"),
                _text(spec["alternate"], path, f"{key}.alternate"), name, law)


def _experiment(i, spec, path):
    key = f"experiments[{i}]"
    _known(spec, "experiment", path, key)
    if "name" not in spec:
        raise DataError(path, f"{key}.name", "missing")
    name = _text(spec["name"], path, f"{key}.name")
    if "output" not in spec:
        raise DataError(path, f"{key}.output", "missing (a state name or a row of numbers)")
    out = spec["output"]
    if not isinstance(out, str):
        out = tuple(_numbers(out, path, f"{key}.output"))
    x0 = spec.get("x0")
    if isinstance(x0, dict):
        x0 = {s: _number(v, path, f"{key}.x0.{s}") for s, v in x0.items()}
    elif x0 is not None:
        x0 = tuple(_numbers(x0, path, f"{key}.x0"))
    dist = None
    if "disturbance" in spec:
        d = spec["disturbance"]
        _known(d, "disturbance", path, f"{key}.disturbance")
        kind = d.get("kind")
        if kind not in ("impulse", "step"):
            raise DataError(path, f"{key}.disturbance.kind",
                            f"must be \"impulse\" or \"step\", not {kind!r}")
        dist = Disturbance(kind, _number(d.get("size", 1.0), path, f"{key}.disturbance.size"),
                           d.get("input"), d.get("state"))
        if (dist.input is None) == (dist.state is None):
            raise DataError(path, f"{key}.disturbance", "give exactly one of input or state")
    if x0 is None and dist is None:
        raise DataError(path, key, "give x0, a disturbance, or both")
    return Experiment(name, x0, out, dist)


def load_study(path):
    """Read a study file (TOML; schema in ``data/README.md``, example
    ``data/studies/two_points.toml``).

    Raises
    ------
    DataError
        One line naming the file and the key.
    """
    path = Path(path)
    raw = _read_bytes(path)
    doc = read_toml(path)
    study = parse_study(doc, path)
    study.sha256 = hashlib.sha256(raw).hexdigest()
    return study


def _read_bytes(path):
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise DataError(path, "", "file not found") from None
    except OSError as exc:
        raise DataError(path, "", f"cannot read ({exc.strerror})") from None
