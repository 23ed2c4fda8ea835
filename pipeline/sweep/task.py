"""One sweep task: the linear (and, if asked, nonlinear) results at one point, for one
input and one pair of designs (:func:`evaluate`), from a JSON-ready description of the task
(:func:`task_spec`) whose hash (:func:`task_key`) names its cached result.

The physics and the study layer are imported inside the functions: a Dask worker imports
them when it first runs a task.
"""
from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from pipeline.errors import PipelineError
from pipeline.sweep.spec import CCT_UPPER, GRID_PARAMETERS

__all__ = ["CACHE_VERSION", "code_version", "task_spec", "task_key", "evaluate",
           "evaluate_batch"]

CACHE_VERSION = "sweep-2"          # change when evaluate() changes its numbers
PACKAGE = Path(__file__).resolve().parents[1]
CODE = ("sweep/task.py", "sweep/spec.py", "control", "physics")   # what computes a row


@functools.lru_cache(maxsize=None)
def code_version(package=PACKAGE):
    """SHA-256 (16 hex digits) of the source of the modules that compute a row (this module,
    the sweep file's reader, :mod:`pipeline.control` and :mod:`pipeline.physics`): a change to
    any of them gives new cache keys, so a resumed sweep never mixes rows of two versions."""
    h = hashlib.sha256()
    for part in CODE:
        path = Path(package) / part
        for f in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            h.update(f.relative_to(package).as_posix().encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def task_spec(sweep, plant, point, inp, pair):
    """Everything a task's numbers depend on (the cache key is its hash); the plant goes
    in as its data, so workers need no files.

    Parameters
    ----------
    sweep : Sweep
    plant : pipeline.physics.plant.Plant
        The sweep's plant, as loaded (the task applies ``point`` to it).
    point, inp, pair
        One task of :func:`pipeline.sweep.spec.tasks`.

    Returns
    -------
    dict
        JSON-ready: the input of :func:`evaluate`.
    """
    return {"version": CACHE_VERSION, "code": code_version(), "plant": repr((plant.machine, plant.exciter,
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


def _gain(base, design, point, inp, here=None):
    """The design's gain at its own point: ``point`` with the design's ``at``; ``here``
    (the linearization at ``point``, if given) when that is the same point, so the
    operating point is solved once per task, not once per design."""
    from pipeline.physics import plant as physics
    from pipeline.study import Lqr, design_loop
    where = dict(point)
    where.update(dict(design["at"]))
    where = tuple(where.items())
    if here is not None and where == tuple(point):
        lin = here
    else:
        lin = physics.linearize(*_plant_at(base, where))
    return design_loop(lin.to_model("design"), inp, Lqr("custom", *_weights(design))).K


def _weights(design):
    Q = np.eye(4) if design["Q"] is None else np.array(design["Q"], float)
    R = np.eye(1) if design["R"] is None else np.atleast_2d(np.array(design["R"], float))
    return Q, R


def task_loops(spec, base):
    """The task's plant and operating point, input, the pair's gains and closed loops and
    the output row: ``(plant, op, input, K1, K2, A1, A2, C)``."""
    from pipeline.physics import plant as physics
    point, inp, pair = tuple(map(tuple, spec["point"])), spec["input"], spec["pair"]
    plant, op = _plant_at(base, point)
    lin = physics.linearize(plant, op)
    model = lin.to_model("here")
    B = model.input_column(inp)
    k1 = _gain(base, pair["master"], point, inp, lin)
    k2 = _gain(base, pair["alternate"], point, inp, lin)
    return plant, op, inp, k1, k2, model.A - B @ k1, model.A - B @ k2, \
        model.output_row(spec["output"])


def evaluate(spec, base):
    """One task: the linear (and, if asked, nonlinear) results at one point of ``base``
    (a :class:`pipeline.physics.plant.Plant`).

    Returns a dict of results; a point where the physics or a design fails gets its
    one-line reason in ``error`` and NaN elsewhere (the sweep goes on).
    """
    from pipeline.control import metrics
    from pipeline.control.simulate import simulate_linear, simulate_switched
    from pipeline.control.switching import switching_matrix
    try:
        plant, op, inp, k1, k2, A1, A2, C = task_loops(spec, base)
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
            out[f"J nl {name} @{d:g}s"] = nonlinear.output_energy(run, spec["output"],
                                                                   run.k_clear)
            out[f"stable {name} @{d:g}s"] = run.stable()
    if spec["cct"]:
        # The physics report's CCT (pipeline.physics.nonlinear.critical_clearing_time): its
        # criterion, horizon and check at twice the horizon beside every value; NaN where
        # the loop has no stable post-fault equilibrium.
        out["cct_horizon_s"], out["cct_criterion"] = T, nonlinear.CRITERION
        for name, law in laws.items():
            c = nonlinear.critical_clearing_time(plant, op, law, t_end=T, bus=spec["bus"],
                                                 upper=CCT_UPPER, resolution=2e-3)
            out[f"CCT {name}"], out[f"CCT {name} status"] = c.cct, c.status
            out[f"CCT {name} holds at 2x horizon"] = c.confirmed
        out["CCT gain"] = out["CCT switched"] - max(out["CCT master"], out["CCT alternate"])
    return out


def evaluate_batch(specs, base):
    """Several tasks in one worker call (keeps the scheduler's per-task cost small)."""
    return [evaluate(s, base) for s in specs]
