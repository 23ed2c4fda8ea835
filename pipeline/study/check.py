"""Checks of a whole study before anything is computed (light: numpy only), so that a bad
study file is refused in one line, naming the TOML key (``experiments[0].x0.theta``,
``pairs[1].alternate``), before any design, progress line or output folder."""
from __future__ import annotations

import numpy as np

from pipeline.errors import DataError
from pipeline.study.spec import (SAMPLE_STEP, AlgorithmII, Experiment, Lqg, LyapunovMetzler,
                                 MinSwitching, ValueIteration)

__all__ = ["validate_study"]


def _exp_key(study, exp):
    for i, e in enumerate(study.experiments):
        if e is exp:
            return f"experiments[{i}]"
    return f"experiment {exp.name}"


def _pair_key(study, pair):
    for i, p in enumerate(study.pairs):
        if p is pair:
            return f"pairs[{i}]"
    return f"pair {pair.label}"


def validate_study(study):
    """Check the whole study (names, each experiment's x0, output and disturbance on every
    point it meets, each law's output, the horizon) before anything is computed: a bad
    study stops with one :class:`DataError` naming the TOML key, and nothing is printed."""
    from pipeline.io.values import grid_samples, unique_entities
    _check_names(study)
    grid_samples(study.horizon, SAMPLE_STEP, study.source, "horizon")
    unique_entities([p.label for p in study.pairs], study.source,
                    lambda i: f"pairs[{i}]", "pair")
    unique_entities([e.name for e in study.experiments], study.source,
                    lambda i: f"experiments[{i}]", "experiment")
    by_name = {l.name: l for l in study.loops}
    for exp in study.experiments:
        for loop in study.loops:
            point = study.points[loop.point]
            _state_vector(study, exp, point)
            _output_row(study, exp, point)
            if exp.disturbance is not None:
                _disturbance_column(study, exp, point)
    for pair in study.pairs:
        law = pair.law or study.law
        if isinstance(law, ValueIteration):
            steps = [e.name for e in study.experiments
                     if e.disturbance is not None and e.disturbance.kind == "step"]
            if steps:
                key = f"{_pair_key(study, pair)}.law" if pair.law else "law"
                raise DataError(study.source, f"{key}.algorithm",
                                "the DP law needs every motion to tend to 0; experiment "
                                f"{steps[0]!r} has a step disturbance")
        if isinstance(law, (AlgorithmII, MinSwitching, LyapunovMetzler, ValueIteration)) \
                and law.output is not None:
            point = study.points[by_name[pair.master].point]
            key = f"{_pair_key(study, pair)}.law" if pair.law else "law"
            try:
                _law_output(study, law, point)
            except DataError as exc:
                raise DataError(study.source, f"{key}.output", exc.problem) from None


def _check_names(study):
    loops = {l.name for l in study.loops}
    for loop in study.loops:
        if loop.point not in study.points:
            raise DataError(study.source, f"loops.{loop.name}.point",
                            f"no operating point {loop.point!r} "
                            f"(points: {', '.join(study.points)})")
    by_name = {l.name: l for l in study.loops}
    for i, pair in enumerate(study.pairs):
        for role in ("master", "alternate"):
            if getattr(pair, role) not in loops:
                raise DataError(study.source, f"pairs[{i}].{role}",
                                f"no loop {getattr(pair, role)!r} (loops: "
                                f"{', '.join(sorted(loops))})")
        if pair.master == pair.alternate:
            raise DataError(study.source, f"pairs[{i}].alternate",
                            f"the same loop as the master ({pair.master!r}): a pair switches "
                            "between two different loops")
        kinds = [isinstance(by_name[getattr(pair, r)].method, Lqg)
                 for r in ("master", "alternate")]
        if kinds[0] != kinds[1]:
            raise DataError(study.source, f"pairs[{i}]", "pairs an LQG loop with a "
                            "state-feedback loop: their state spaces differ ([x; x̂] and x), "
                            "a switched loop needs one state vector")
        states = [study.points[by_name[getattr(pair, r)].point].states
                  for r in ("master", "alternate")]
        if states[0] != states[1]:
            raise DataError(study.source, f"pairs[{i}]", "the two loops' points have "
                            f"different states ({', '.join(states[0])} / "
                            f"{', '.join(states[1])}): a switched loop needs one state vector")
    if not study.experiments:
        raise DataError(study.source, "experiments", "the study has no experiment")
    for loop in study.loops:
        if isinstance(loop.method, Lqg):
            _check_measure(study, loop)


def _check_measure(study, loop):
    """An LQG loop's measured states exist on its point, once each."""
    states, key = study.points[loop.point].states, f"loops.{loop.name}.measure"
    if not loop.method.measure or len(set(loop.method.measure)) != len(loop.method.measure):
        raise DataError(study.source, key, "must name one or more different states")
    for name in loop.method.measure:
        if name not in states:
            raise DataError(study.source, key, f"no state {name!r} on point {loop.point} "
                            f"(states: {', '.join(states)})")


def _state_vector(study, exp, point):
    n = len(point.states)
    where = f"{_exp_key(study, exp)}.x0"
    if exp.x0 is None:
        return np.zeros(n)
    if isinstance(exp.x0, dict):
        x0 = np.zeros(n)
        for name, value in exp.x0.items():
            if name not in point.states:
                raise DataError(study.source, f"{where}.{name}",
                                f"no state {name!r} (states: {', '.join(point.states)})")
            x0[point.states.index(name)] = float(value)
        return x0
    x0 = np.asarray(exp.x0, float)
    if x0.shape != (n,):
        raise DataError(study.source, where, f"has {x0.size} entries, the states are {n}")
    return x0


def _output_row(study, exp, point):
    out = exp.output
    where = f"{_exp_key(study, exp)}.output"
    if out is None:
        raise DataError(study.source, where, "missing (a state name or a row of numbers)")
    if isinstance(out, str):
        if out not in point.states:
            raise DataError(study.source, where,
                            f"no state {out!r} (states: {', '.join(point.states)})")
        return point.output_row(out)
    C = np.atleast_2d(np.asarray(out, float))
    if C.shape != (1, len(point.states)):
        raise DataError(study.source, where, f"must be one row of {len(point.states)} numbers")
    return C


def _disturbance_column(study, exp, point):
    d = exp.disturbance
    where = f"{_exp_key(study, exp)}.disturbance"
    if (d.input is None) == (d.state is None):
        raise DataError(study.source, where, "give exactly one of input or state")
    if d.input is not None:
        if d.input not in point.inputs:
            raise DataError(study.source, f"{where}.input",
                            f"point {point.name} has no input {d.input!r}")
        return d.size * point.input_columns((d.input,))[:, 0]
    if d.state not in point.states:
        raise DataError(study.source, f"{where}.state", f"no state {d.state!r}")
    return d.size * np.eye(len(point.states))[point.states.index(d.state)]


def _law_output(study, law, point):
    return _output_row(study, Experiment("law", output=law.output), point)
