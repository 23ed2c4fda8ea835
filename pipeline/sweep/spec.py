"""Sweep files: what a sweep runs (:class:`Sweep`, read by :func:`load_sweep`), its points
(:func:`points`: a grid, or seeded random draws) and its tasks (:func:`tasks`: point ×
input × pair, in a fixed order).

A task's numbers are computed in :mod:`pipeline.sweep.task`; :mod:`pipeline.sweep.run` runs
the tasks on Dask with a cache.
"""
from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import DataError
from pipeline.io.values import entries, grid_samples, number, positive, safe_name
from pipeline.errors import PipelineWarning

__all__ = ["Design", "PairSpec", "Sweep", "load_sweep", "points", "tasks", "GRID_PARAMETERS",
           "CCT_UPPER"]

CCT_UPPER = 1.0                    # s, longest fault duration the CCT search tries
GRID_PARAMETERS = {
    "P": "operating point", "Vt": "operating point", "Q": "operating point",
    "xtE": "network", "xE": "network", "xB": "network", "xBV": "network", "Vb": "network",
    "xd": "machine", "xd1": "machine", "xq": "machine", "Td0": "machine", "M": "machine",
    "D": "machine", "KA": "exciter", "TA": "exciter", "mB": "upfc", "Vdc": "upfc"}
MAX_TASKS = 1_000_000             # tasks of one sweep, at most (counted before any is built)
REACTANCES = ("xtE", "xE", "xB", "xBV", "xd", "xd1", "xq")
NON_NEGATIVE = ("P", "Vt", "Vb", "Td0", "M", "TA", "Vdc")   # physical: never below 0
KNOWN_KEYS = {"schema", "name", "plant", "grid", "inputs", "pairs", "output", "x0",
              "horizon", "faults", "limits", "sample"}


@dataclass(frozen=True)
class Design:
    """An LQR design (``Q``, ``R``; None: identity), made at the task's own operating point
    or, with ``at``, at another one (``(("P", 0.8),)``: a gain scheduled for that load)."""

    Q: tuple | None = None
    R: tuple | None = None
    at: tuple = ()


@dataclass(frozen=True)
class PairSpec:
    """Two designs to switch between: ``master`` is Algorithm II's A1."""

    name: str
    master: Design
    alternate: Design


@dataclass
class Sweep:
    """A grid of parameters × inputs × pairs, and what to run at each point."""

    name: str
    plant_file: str
    plant: str
    grid: dict
    inputs: tuple
    pairs: tuple
    output: str = "d_omega"
    x0: tuple = (0.0, 1e-3, 0.0, 0.0)
    horizon: float = 10.0
    clearing: tuple = ()                  # fault durations (s); empty: linear only
    bus: str = "E"
    cct: bool = False
    fault_horizon: float = 5.0
    limits: dict = field(default_factory=dict)
    sample: dict | None = None            # {"n", "seed", "ranges": {parameter: (lo, hi)}}
    source: str = ""
    sha256: str = ""


def points(sweep):
    """The sweep's points, each a tuple of ``(parameter, value)``: the grid's combinations,
    or, with ``sample``, random points uniform in each range, drawn with
    ``numpy.random.default_rng(seed)`` (the same points on every run), the grid's single
    values fixing the other parameters."""
    names = list(sweep.grid)
    if not sweep.sample:
        return [tuple(zip(names, (float(v) for v in values)))
                for values in itertools.product(*(sweep.grid[n] for n in names))]
    out = []
    if sweep.sample:
        rng = np.random.default_rng(sweep.sample["seed"])
        ranges = sweep.sample["ranges"]
        draws = rng.uniform([lo for lo, _ in ranges.values()], [hi for _, hi in ranges.values()],
                            size=(sweep.sample["n"], len(ranges)))
        fixed = tuple(zip(names, (float(sweep.grid[n][0]) for n in names)))
        out += [fixed + tuple(zip(ranges, map(float, row))) for row in draws]
    return out


def tasks(sweep):
    """Every task of a sweep, in a fixed order: ``(index, point, input, pair)``."""
    out = []
    for point in points(sweep):
        for inp in sweep.inputs:
            for pair in sweep.pairs:
                out.append((len(out), point, inp, pair))
    return out


# -- sweep files -------------------------------------------------------------------------
def load_sweep(path):
    """Read a sweep file (schema in ``data/README.md``; example ``data/sweeps/default.toml``).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Sweep

    Raises
    ------
    DataError
        One line naming the file and the key (the first problem found, in the order of
        the steps below).
    """
    from pipeline.io.values import read_toml
    path = Path(path)
    doc = read_toml(path)
    _check_keys(path, doc)
    plant_file, plant = _plant(path, doc)
    sample = _sample(path, doc.get("sample"))
    grid = _grid(path, doc.get("grid", {}), sample)
    inputs = _inputs(path, doc)
    pairs = tuple(_pair(path, i, spec) for i, spec in enumerate(entries(doc, "pairs", path)))
    output = _output(path, doc)
    x0 = _x0(path, doc)
    faults, clearing = _faults(path, doc)
    limits = _limits(path, doc)
    _unique_names(path, pairs)
    horizon_f = _fault_horizon(path, faults, clearing)
    horizon = positive(doc.get("horizon", 10.0), path, "horizon")
    grid_samples(horizon, 1e-3, path, "horizon")
    grid_samples(horizon_f, 1e-3, path, "faults.horizon")
    _size(path, grid, sample, inputs, pairs)
    _physical(path, grid, sample)
    return Sweep(name=safe_name(doc.get("name", path.stem), path, "name"),
                 plant_file=str(plant_file),
                 plant=plant, grid={k: list(v) for k, v in grid.items()},
                 inputs=tuple(inputs), pairs=pairs, output=output,
                 x0=tuple(float(v) for v in x0),
                 horizon=horizon,
                 clearing=tuple(float(v) for v in clearing), bus=faults.get("bus", "E"),
                 cct=bool(faults.get("cct", False)),
                 fault_horizon=horizon_f,
                 limits={k: tuple(map(float, v)) for k, v in limits.items()},
                 sample=sample, source=str(path),
                 sha256=hashlib.sha256(path.read_bytes()).hexdigest())


def _check_keys(path, doc):
    if doc.get("schema") != 1:
        raise DataError(path, "schema", "missing or unsupported (expected 1)")
    for key in doc:
        if key not in KNOWN_KEYS:
            raise DataError(path, key, f"unknown key (known: {', '.join(sorted(KNOWN_KEYS))})")


def _plant(path, doc):
    """The plant's file (relative to the sweep file) and name; the plant is loaded here so
    that a bad one fails early, naming its file."""
    from pipeline.physics.plant import load_plant
    plant = doc.get("plant")
    if not isinstance(plant, dict) or set(plant) != {"file", "name"}:
        raise DataError(path, "plant", "must be a table { file = ..., name = ... }")
    plant_file = (path.parent / plant["file"]) if not Path(plant["file"]).is_absolute() \
        else Path(plant["file"])
    if load_plant(plant_file, plant["name"]).upfc is None:
        raise DataError(path, "plant", f"{plant['name']} has no UPFC: a sweep designs with "
                                       "the UPFC's inputs")
    return plant_file, plant["name"]


def _grid(path, grid, sample):
    """The grid ``{parameter: [values]}``; with ``[sample]``, single values that fix the
    parameters not drawn."""
    if not isinstance(grid, dict) or (not grid and sample is None):
        raise DataError(path, "grid", "missing: a table of parameter = [values] (or a "
                                      "[sample])")
    for name, values in grid.items():
        if name not in GRID_PARAMETERS:
            raise DataError(path, f"grid.{name}", "unknown parameter (known: "
                                                  f"{', '.join(GRID_PARAMETERS)})")
        if not isinstance(values, list) or not values or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in values):
            raise DataError(path, f"grid.{name}", "must be a non-empty list of finite numbers")
    if "Vt" in grid and "Q" in grid:
        raise DataError(path, "grid", "give Vt or Q, not both")
    if sample and any(len(v) > 1 for v in grid.values()):
        raise DataError(path, "grid", "with [sample], the grid fixes parameters: one value "
                                      "each")
    if sample and set(sample["ranges"]) & set(grid):
        raise DataError(path, "sample.ranges", "a parameter is in the grid too: "
                        f"{sorted(set(sample['ranges']) & set(grid))[0]}")
    return grid


def _inputs(path, doc):
    from pipeline.physics.plant import UPFC_INPUTS
    inputs = doc.get("inputs", ["mB", "deltaB", "mE", "deltaE"])
    if not isinstance(inputs, list) or not inputs or any(i not in UPFC_INPUTS for i in inputs):
        raise DataError(path, "inputs", f"must be a list of {', '.join(UPFC_INPUTS)}")
    return inputs


def _output(path, doc):
    from pipeline.physics.plant import STATES
    output = doc.get("output", "d_omega")
    if output not in STATES:
        raise DataError(path, "output", f"must be one of {', '.join(STATES)}")
    return output


def _x0(path, doc):
    x0 = doc.get("x0", [0.0, 1e-3, 0.0, 0.0])
    if not isinstance(x0, list) or len(x0) != 4 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in x0):
        raise DataError(path, "x0", "must be 4 numbers (deviations of d_delta, d_omega, "
                                    "d_Eq, d_Efd)")
    return x0


def _faults(path, doc):
    """The ``[faults]`` table and its clearing times (the horizon is checked later, by
    :func:`_fault_horizon`)."""
    faults = doc.get("faults", {})
    if not isinstance(faults, dict) or set(faults) - {"clearing", "bus", "cct", "horizon"}:
        raise DataError(path, "faults", "a table of clearing, bus, cct, horizon")
    clearing = faults.get("clearing", [])
    if not isinstance(clearing, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in clearing):
        raise DataError(path, "faults.clearing", "must be a list of positive durations (s)")
    if faults.get("bus", "E") not in ("E", "terminal"):
        raise DataError(path, "faults.bus", "must be \"E\" or \"terminal\"")
    return faults, clearing


def _limits(path, doc):
    """``{input: [low, high]}``, each range holding the operating point."""
    from pipeline.physics.plant import UPFC_INPUTS
    limits = doc.get("limits", {})
    if not isinstance(limits, dict):
        raise DataError(path, "limits", "a table of input = [low, high]")
    for k, v in limits.items():
        if k not in UPFC_INPUTS or not isinstance(v, list) or len(v) != 2:
            raise DataError(path, f"limits.{k}", "must be [low, high] for a UPFC input")
        low, high = (number(b, path, f"limits.{k}") for b in v)
        if not low <= 0.0 <= high or low == high:
            raise DataError(path, f"limits.{k}", "must hold 0 (the operating point): "
                                                 "low ≤ 0 ≤ high, low < high")
    return limits


def _size(path, grid, sample, inputs, pairs):
    """Refuse a sweep of more than :data:`MAX_TASKS` tasks before its points are built."""
    n = sample["n"] if sample else math.prod(len(v) for v in grid.values())
    total = n * len(inputs) * len(pairs)
    if total > MAX_TASKS:
        key = "sample.n" if sample else "grid"
        raise DataError(path, key, f"{n:.3g} points × {len(inputs)} inputs × {len(pairs)} "
                                   f"pairs = {total:.3g} tasks: at most {MAX_TASKS:.0e} "
                                   "(split the sweep)")


def _physical(path, grid, sample):
    """Refuse values no plant has (negative P, …); warn of a negative reactance (a series
    capacitor is possible, but it is more often a sign slip)."""
    ranges = (sample or {}).get("ranges", {})
    for name in NON_NEGATIVE:
        lows = [(f"grid.{name}", v) for v in grid.get(name, [])]
        if name in ranges:
            lows.append((f"sample.ranges.{name}", ranges[name][0]))
        for key, v in lows:
            if v < 0:
                raise DataError(path, key, f"{v:g}: must not be negative")
    for name in REACTANCES:
        lows = [(f"grid.{name}", v) for v in grid.get(name, [])]
        if name in ranges:
            lows.append((f"sample.ranges.{name}", ranges[name][0]))
        for key, v in lows:
            if v < 0:
                import warnings
                warnings.warn(f"{path}: {key}: a negative reactance ({v:g}): a series "
                              "capacitor? (the sweep runs it)", PipelineWarning, stacklevel=3)
                break


def _unique_names(path, pairs):
    names = [p.name for p in pairs]
    if len(set(names)) != len(names):
        raise DataError(path, "pairs", "pair names must be unique")


def _fault_horizon(path, faults, clearing):
    """The nonlinear runs' horizon: at least 1 s after the last clearing, and after the
    longest fault the CCT search tries."""
    last = 0.1 + max(clearing, default=0.0)
    horizon_f = positive(faults.get("horizon", 5.0), path, "faults.horizon")
    if clearing and horizon_f < last + 1.0:
        raise DataError(path, "faults.horizon", f"must leave at least 1 s after the last "
                                                f"clearing (the fault is on at 0.1 s): ≥ {last + 1.0:g}")
    if faults.get("cct") and horizon_f < 0.1 + CCT_UPPER + 1.0:
        raise DataError(path, "faults.horizon", "with cct, must be ≥ "
                        f"{0.1 + CCT_UPPER + 1.0:g} s (clearing times are searched up to "
                        f"{CCT_UPPER:g} s)")
    if faults.get("cct") and not clearing:
        raise DataError(path, "faults.clearing", "cct needs the faults: give clearing times")
    return horizon_f


def _sample(path, spec):
    if spec is None:
        return None
    if not isinstance(spec, dict) or set(spec) != {"n", "seed", "ranges"}:
        raise DataError(path, "sample", "a table of n, seed and ranges = { parameter = "
                                        "[low, high] }")
    n, seed, ranges = spec["n"], spec["seed"], spec["ranges"]
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise DataError(path, "sample.n", "must be a positive integer")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise DataError(path, "sample.seed", "must be a non-negative integer")
    if not isinstance(ranges, dict) or not ranges:
        raise DataError(path, "sample.ranges", "a table of parameter = [low, high]")
    out = {}
    for name, r in ranges.items():
        if name not in GRID_PARAMETERS:
            raise DataError(path, f"sample.ranges.{name}", "unknown parameter")
        if not isinstance(r, list) or len(r) != 2 or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in r) or \
                not r[0] < r[1]:
            raise DataError(path, f"sample.ranges.{name}", "must be [low, high], low < high")
        out[name] = (float(r[0]), float(r[1]))
    return {"n": n, "seed": seed, "ranges": out}


def _pair(path, i, spec):
    key = f"pairs[{i}]"
    if not isinstance(spec, dict) or set(spec) - {"name", "master", "alternate"} or \
            not {"master", "alternate"} <= set(spec):
        raise DataError(path, key, "needs master and alternate (and an optional name)")
    return PairSpec(str(spec.get("name", f"pair{i + 1}")),
                    _design(path, f"{key}.master", spec["master"]),
                    _design(path, f"{key}.alternate", spec["alternate"]))


def _design(path, key, spec):
    if not isinstance(spec, dict) or set(spec) - {"Q", "R", "at"}:
        raise DataError(path, key, "a table of Q, R and at (LQR weights; the design point)")

    def matrix(name, shape):
        if name not in spec:
            return None
        M = spec[name]
        M = [[M]] if isinstance(M, (int, float)) and not isinstance(M, bool) else M
        arr = np.array(M, dtype=float) if isinstance(M, list) else None
        if arr is None or arr.shape != shape or not np.all(np.isfinite(arr)):
            raise DataError(path, f"{key}.{name}", f"must be a finite {shape[0]} x {shape[1]}"
                                                   " matrix")
        return tuple(map(tuple, arr.tolist()))
    at = spec.get("at", {})
    if not isinstance(at, dict) or any(k not in GRID_PARAMETERS for k in at):
        raise DataError(path, f"{key}.at", "a table of grid parameters (e.g. { P = 0.8 })")
    return Design(matrix("Q", (4, 4)), matrix("R", (1, 1)),
                  tuple(sorted((k, float(v)) for k, v in at.items())))
