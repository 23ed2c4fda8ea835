"""Sweeps: where does switching help? Many independent studies over operating points,
plant parameters, inputs, design pairs and faults, run on Dask.

A sweep (:class:`Sweep`, usually read from a sweep file by :func:`load_sweep`) is a grid of
plant and operating-point parameters. Each grid point × input × design pair is one task
(:func:`evaluate`): build the plant from the physics (``pipeline.physics.plant``; the UPFC at its
idle settings), linearize, design the two loops, compute Algorithm II's S, run both loops
and the switched loop on the linear model (J, Mp, Ts, switches, share of time sliding)
and, when asked, the nonlinear plant through faults (J for each clearing time, and the
critical clearing time of each controller).

:func:`run_sweep` sends the tasks in batches to a Dask cluster (a ``LocalCluster`` on this
machine's cores by default, or an existing scheduler), caches each finished task by a hash
of its inputs (an interrupted sweep resumes where it stopped), and returns one table with
every input parameter as a column, in task order: the same table whatever the number of
workers.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.errors import DataError, PipelineError
from pipeline.io.values import entries, number, positive, safe_name

__all__ = ["Design", "PairSpec", "Sweep", "load_sweep", "tasks", "evaluate", "run_sweep",
           "task_key", "GRID_PARAMETERS"]

CACHE_VERSION = "sweep-1"          # change when evaluate() changes its numbers
MAX_BATCH = 8                      # tasks per Dask call, at most
CCT_UPPER = 1.0                    # s, longest fault duration the CCT search tries
GRID_PARAMETERS = {
    "P": "operating point", "Vt": "operating point", "Q": "operating point",
    "xtE": "network", "xE": "network", "xB": "network", "xBV": "network", "Vb": "network",
    "xd": "machine", "xd1": "machine", "xq": "machine", "Td0": "machine", "M": "machine",
    "D": "machine", "KA": "exciter", "TA": "exciter", "mB": "upfc", "Vdc": "upfc"}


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


def _spec(sweep, plant, point, inp, pair):
    """Everything a task's numbers depend on (the cache key is its hash); the plant goes
    in as its data, so workers need no files."""
    return {"version": CACHE_VERSION, "plant": repr((plant.machine, plant.exciter,
                                                      plant.network, plant.upfc,
                                                      plant.nominal)),
            "point": list(point), "input": inp,
            "pair": asdict(pair), "output": sweep.output, "x0": list(sweep.x0),
            "horizon": sweep.horizon, "clearing": list(sweep.clearing), "bus": sweep.bus,
            "cct": sweep.cct, "fault_horizon": sweep.fault_horizon,
            "limits": {k: list(v) for k, v in sorted(sweep.limits.items())}}


def task_key(spec):
    """SHA-256 of a task's canonical JSON."""
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


# -- one task ----------------------------------------------------------------------------
def _plant_at(plant, point):
    """The plant with the grid's parameters, and its operating point (idle UPFC)."""
    from dataclasses import replace
    from pipeline.physics import plant as physics
    values = dict(point)
    parts = {"machine": {}, "network": {}, "exciter": {}, "upfc": {}}
    for name, value in values.items():
        part = GRID_PARAMETERS[name]
        if part != "operating point":
            parts[part][name] = value
    plant = replace(plant, machine=replace(plant.machine, **parts["machine"]),
                    network=replace(plant.network, **parts["network"]),
                    exciter=replace(plant.exciter, **parts["exciter"]),
                    upfc=replace(plant.upfc, **parts["upfc"]) if plant.upfc else None)
    op_args = {k: values.get(k, plant.nominal.get(k)) for k in ("P", "Vt", "Q")}
    if "Vt" in values:
        op_args["Q"] = None
    elif "Q" in values:
        op_args["Vt"] = None
    if plant.upfc is not None:
        return physics.idle_upfc(plant, **op_args)
    return plant, physics.operating_point(plant, **op_args)


def _gain(base, design, point, inp):
    from pipeline.physics import plant as physics
    from pipeline.study import Lqr, design_loop
    where = dict(point)
    where.update(dict(design["at"]))
    plant, op = _plant_at(base, tuple(where.items()))
    model = physics.linearize(plant, op).to_model("design")
    return design_loop(model, inp, Lqr("custom", *_weights(design))).K


def _weights(design):
    Q = np.eye(4) if design["Q"] is None else np.array(design["Q"], float)
    R = np.eye(1) if design["R"] is None else np.atleast_2d(np.array(design["R"], float))
    return Q, R


def evaluate(spec, base):
    """One task: the linear (and, if asked, nonlinear) results at one point of ``base``
    (a :class:`pipeline.physics.plant.Plant`).

    Returns a dict of results; a point where the physics or a design fails gets its
    one-line reason in ``error`` and NaN elsewhere (the sweep goes on).
    """
    from pipeline.control import metrics
    from pipeline.physics import nonlinear
    from pipeline.physics import plant as physics
    from pipeline.control.simulate import simulate_linear, simulate_switched
    from pipeline.control.switching import switching_matrix
    point, inp, pair = tuple(map(tuple, spec["point"])), spec["input"], spec["pair"]
    try:
        plant, op = _plant_at(base, point)
        lin = physics.linearize(plant, op)
        model = lin.to_model("here")
        B = model.input_column(inp)
        k1 = _gain(base, pair["master"], point, inp)
        k2 = _gain(base, pair["alternate"], point, inp)
        A1, A2 = model.A - B @ k1, model.A - B @ k2
        C = model.output_row(spec["output"])
        S = switching_matrix(A1, A2, C)[0]
    except (PipelineError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        return {"error": (str(exc).splitlines() or [type(exc).__name__])[0]}
    x0, T = np.array(spec["x0"]), spec["horizon"]
    t = np.linspace(0.0, T, int(round(T / 1e-3)) + 1)
    # "at point": computed, beside the grid's own columns of the same names
    row = {"error": "", "P at point": op.P, "Q at point": op.Q, "Vt at point": op.Vt,
           "max_real_eig_A1": float(np.linalg.eigvals(A1).real.max()),
           "max_real_eig_A2": float(np.linalg.eigvals(A2).real.max())}
    runs = {"master": simulate_linear(A1, C, x0, T), "alternate": simulate_linear(A2, C, x0, T)}
    try:
        runs["switched"] = simulate_switched(A1, A2, S, C, x0, T)
    except PipelineError as exc:
        return {**row, "error": f"switched run: {exc}"}
    for name, run in runs.items():
        y = run.outputs(t)[:, 0]
        row.update({f"J {name}": run.J, f"Mp {name}": metrics.peak_overshoot(t, y),
                    f"Ts2 {name}": metrics.settling_time(t, y, 0.02)})
    sw = runs["switched"]
    row["switches"] = sw.n_switches
    row["sliding share"] = sum(b - a for a, b in sw.sliding_intervals) / T
    best = min(row["J master"], row["J alternate"])
    row["J switched / best loop"] = row["J switched"] / best if best > 0 else math.nan
    if spec["clearing"]:
        row.update(_faults(spec, plant, op, inp, k1, k2, S))
    return row


def _faults(spec, plant, op, inp, k1, k2, S):
    from pipeline.physics import nonlinear
    lim = {inp: tuple(spec["limits"][inp])} if inp in spec["limits"] else None
    laws = {"master": nonlinear.FeedbackLaw((k1,), (inp,), None, lim),
            "alternate": nonlinear.FeedbackLaw((k2,), (inp,), None, lim),
            "switched": nonlinear.FeedbackLaw((k1, k2), (inp,), S, lim)}
    out, j = {}, ["d_delta", "d_omega", "d_Eq", "d_Efd"].index(spec["output"])
    T = spec["fault_horizon"]
    for d in spec["clearing"]:
        fault = nonlinear.Fault(0.1, d, spec["bus"])
        for name, law in laws.items():
            run = nonlinear.simulate(plant, op, law, fault, T)
            k0 = int(np.searchsorted(run.t, fault.t_on + d - 1e-12))
            out[f"J nl {name} @{d:g}s"] = nonlinear.output_energy(run, spec["output"], k0)
            out[f"stable {name} @{d:g}s"] = run.stable()
    if spec["cct"]:
        for name, law in laws.items():
            out[f"CCT {name}"] = nonlinear.critical_clearing_time(
                plant, op, law, t_end=T, bus=spec["bus"], upper=CCT_UPPER, resolution=2e-3)
        out["CCT gain"] = out["CCT switched"] - max(out["CCT master"], out["CCT alternate"])
    return out


def evaluate_batch(specs, base):
    """Several tasks in one worker call (keeps the scheduler's per-task cost small)."""
    return [evaluate(s, base) for s in specs]


# -- running -----------------------------------------------------------------------------
def run_sweep(sweep, scheduler=None, workers=2, cache=None, progress=False, batch=None,
              client=None):
    """Run every task of ``sweep``; returns ``(table, stats)``.

    Parameters
    ----------
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``); default: a
        ``LocalCluster`` of ``workers`` processes (one thread each) on this machine.
    workers : int
        Worker processes of the local cluster; 0 runs a plain loop in this process.
    cache : str or Path, optional
        Folder of finished tasks (one JSON file per task, named by :func:`task_key`):
        tasks found there are not run again.
    progress : bool
        One progress line (tasks done, rate, time left) on stderr as batches finish.
    batch : int, optional
        Tasks per Dask call (default: about 4 batches per worker, at most
        :data:`MAX_BATCH`).
    client : distributed.Client, optional
        Use this client (and leave it open).

    Returns
    -------
    table : pandas.DataFrame
        One row per task in task order: the grid parameters, ``input``, ``pair``, then the
        results of :func:`evaluate`.
    stats : dict
        ``tasks``, ``computed``, ``cached``, ``seconds``, ``tasks_per_second``.
    """
    from pipeline.physics.plant import load_plant
    started = time.perf_counter()
    base = load_plant(sweep.plant_file, sweep.plant)
    todo_all = tasks(sweep)
    specs = [_spec(sweep, base, point, inp, pair) for _, point, inp, pair in todo_all]
    keys = [task_key(s) for s in specs]
    cache = Path(cache) if cache else None
    results = {}
    if cache:
        cache.mkdir(parents=True, exist_ok=True)
        for k in keys:
            f = cache / f"{k}.json"
            if f.exists():
                results[k] = json.loads(f.read_text())
    todo = list({k: s for k, s in zip(keys, specs) if k not in results}.items())
    report = _Progress(len(todo), progress)
    if todo:
        if workers == 0 and scheduler is None and client is None:
            for k, s in todo:
                results[k] = _store(cache, k, evaluate(s, base))
                report.done(1)
        else:
            _on_dask(todo, base, results, cache, scheduler, workers, batch, client, report)
    table = _table(sweep, todo_all, keys, results)
    seconds = time.perf_counter() - started
    return table, {"tasks": len(keys), "computed": len(todo), "cached": len(keys) - len(todo),
                   "seconds": seconds,
                   "tasks_per_second": len(todo) / seconds if todo and seconds else math.nan}


def _on_dask(todo, base, results, cache, scheduler, workers, batch, client, report):
    from distributed import Client, LocalCluster
    from pipeline.runtime.outputs import scratch_dir
    # about 4 batches per worker, at most MAX_BATCH tasks each: few scheduler calls, and
    # an interrupted sweep loses little (the cache is written batch by batch)
    size = batch or max(1, min(MAX_BATCH, math.ceil(len(todo) / (4 * max(1, workers)))))
    batches = [todo[i:i + size] for i in range(0, len(todo), size)]
    import dask
    # Dask's scratch space (the scheduler's, the nannies' and the workers') is ours, and
    # goes with the run: nothing is left under the system's temp folder.
    with scratch_dir("sweep-dask-") as scratch, \
            dask.config.set({"temporary-directory": str(scratch)}):
        own = None
        if client is None:
            if scheduler:
                try:
                    own = client = Client(scheduler, timeout="10s")
                except (OSError, TimeoutError) as exc:
                    raise PipelineError(f"--scheduler {scheduler}: cannot connect "
                                        f"({type(exc).__name__}: {exc})") from None
            else:
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                       processes=True, dashboard_address=None,
                                       local_directory=str(scratch))
                own = client = Client(cluster)
        _gather(client, own, base, batches, results, cache, report)


def _gather(client, own, base, batches, results, cache, report):
    """Send the batches, store each result as it comes, close what we opened."""
    from distributed import as_completed
    try:
        base_future = client.scatter(base, broadcast=True)
        futures = {client.submit(evaluate_batch, [s for _, s in b], base_future, pure=False): b
                   for b in batches}
        for future in as_completed(futures):
            for (k, _), row in zip(futures[future], future.result()):
                results[k] = _store(cache, k, row)
            report.done(len(futures[future]))
    finally:
        if own is not None:
            cluster = getattr(own, "cluster", None)
            own.close()
            if cluster is not None:
                cluster.close()


def _store(cache, key, row):
    if cache:
        tmp = cache / f".{key}.{os.getpid()}.tmp"
        tmp.write_text(json.dumps(row))
        os.replace(tmp, cache / f"{key}.json")
    return row


def _table(sweep, todo_all, keys, results):
    rows = []
    for (index, point, inp, pair), k in zip(todo_all, keys):
        rows.append({"task": index, **dict(point), "input": inp, "pair": pair.name,
                     **results[k]})
    return pd.DataFrame(rows)


class _Progress:
    def __init__(self, total, on):
        self.total, self.on, self.count, self.t0 = total, on and total > 0, 0, time.perf_counter()
        self.next = 0

    def done(self, n):
        self.count += n
        if not self.on:
            return
        rate = self.count / max(time.perf_counter() - self.t0, 1e-9)
        left = (self.total - self.count) / rate if rate else math.inf
        line = f"[sweep] {self.count}/{self.total} tasks, {rate:.1f} tasks/s, {left:.0f} s left"
        if sys.stderr.isatty():            # one line, redrawn
            end = "\n" if self.count >= self.total else ""
            print("\r" + line, end=end, file=sys.stderr, flush=True)
        elif self.count >= self.total or self.count >= self.next:   # a log: every ~10 %
            self.next = self.count + max(1, self.total // 10)
            print(line, file=sys.stderr, flush=True)


# -- sweep files -------------------------------------------------------------------------
def load_sweep(path):
    """Read a sweep file (schema in ``data/README.md``; example ``data/sweeps/default.toml``).

    Raises
    ------
    DataError
        One line naming the file and the key.
    """
    from pipeline.io.values import read_toml
    path = Path(path)
    doc = read_toml(path)
    known = {"schema", "name", "plant", "grid", "inputs", "pairs", "output", "x0",
             "horizon", "faults", "limits", "sample"}
    if doc.get("schema") != 1:
        raise DataError(path, "schema", "missing or unsupported (expected 1)")
    for key in doc:
        if key not in known:
            raise DataError(path, key, f"unknown key (known: {', '.join(sorted(known))})")
    plant = doc.get("plant")
    if not isinstance(plant, dict) or set(plant) != {"file", "name"}:
        raise DataError(path, "plant", "must be a table { file = ..., name = ... }")
    plant_file = (path.parent / plant["file"]) if not Path(plant["file"]).is_absolute() \
        else Path(plant["file"])
    from pipeline.physics.plant import load_plant
    if load_plant(plant_file, plant["name"]).upfc is None:   # fails early, naming that file
        raise DataError(path, "plant", f"{plant['name']} has no UPFC: a sweep designs with "
                                       "the UPFC's inputs")
    grid = doc.get("grid", {})
    sample = _sample(path, doc.get("sample"))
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
    inputs = doc.get("inputs", ["mB", "deltaB", "mE", "deltaE"])
    from pipeline.physics.plant import UPFC_INPUTS, STATES
    if not isinstance(inputs, list) or not inputs or any(i not in UPFC_INPUTS for i in inputs):
        raise DataError(path, "inputs", f"must be a list of {', '.join(UPFC_INPUTS)}")
    pairs = tuple(_pair(path, i, spec) for i, spec in enumerate(entries(doc, "pairs", path)))
    output = doc.get("output", "d_omega")
    if output not in STATES:
        raise DataError(path, "output", f"must be one of {', '.join(STATES)}")
    x0 = doc.get("x0", [0.0, 1e-3, 0.0, 0.0])
    if not isinstance(x0, list) or len(x0) != 4 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in x0):
        raise DataError(path, "x0", "must be 4 numbers (deviations of d_delta, d_omega, "
                                    "d_Eq, d_Efd)")
    faults = doc.get("faults", {})
    if not isinstance(faults, dict) or set(faults) - {"clearing", "bus", "cct", "horizon"}:
        raise DataError(path, "faults", "a table of clearing, bus, cct, horizon")
    clearing = faults.get("clearing", [])
    if not isinstance(clearing, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in clearing):
        raise DataError(path, "faults.clearing", "must be a list of positive durations (s)")
    if faults.get("bus", "E") not in ("E", "terminal"):
        raise DataError(path, "faults.bus", "must be \"E\" or \"terminal\"")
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
    names = [p.name for p in pairs]
    if len(set(names)) != len(names):
        raise DataError(path, "pairs", "pair names must be unique")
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
    sweep = Sweep(name=safe_name(doc.get("name", path.stem), path, "name"),
                  plant_file=str(plant_file),
                  plant=plant["name"], grid={k: list(v) for k, v in grid.items()},
                  inputs=tuple(inputs), pairs=pairs, output=output,
                  x0=tuple(float(v) for v in x0),
                  horizon=positive(doc.get("horizon", 10.0), path, "horizon"),
                  clearing=tuple(float(v) for v in clearing), bus=faults.get("bus", "E"),
                  cct=bool(faults.get("cct", False)),
                  fault_horizon=horizon_f,
                  limits={k: tuple(map(float, v)) for k, v in limits.items()},
                  sample=sample, source=str(path), sha256=hashlib.sha256(path.read_bytes()).hexdigest())
    return sweep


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
