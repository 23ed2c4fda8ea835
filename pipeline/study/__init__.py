"""Studies of switched control on your own system.

A study names operating points (linearized plants ``dx/dt = A x + B u`` with any state and
input names), the closed loops to design on them, the pairs of loops to switch between, the
switching law and the experiments; :func:`run_study` designs, switches, simulates and
measures, and returns a :class:`StudyResult` whose tables are pandas frames. The same
functions serve the thesis's chapters (``pipeline.replication.chapter``) and a study file
(:func:`load_study`, ``python -m pipeline study FILE.toml``).

Conventions: ``u = −K x``; a loop is ``A − B K``; the master loop of a pair is the one
Algorithm II keeps where ``xᵀSx ≤ 0``; ``J = ∫₀^T y² dt`` with ``y = C x`` the experiment's
output.

Examples
--------
Two operating points with inputs ``u1``, ``u2``, an LQR loop on ``u1`` at each, switched by
Algorithm II on the first state:

>>> import numpy as np
>>> from pipeline.study import (Model, Loop, Lqr, Pair, AlgorithmII, Experiment, Study,
...                             run_study)
>>> A = np.array([[0.0, 1.0], [-1.0, -0.1]])
>>> B = np.array([[0.0, 0.0], [1.0, 0.5]])
>>> points = {"peak": Model("peak", A, B, ("x1", "x2"), ("u1", "u2")),
...           "night": Model("night", 2 * A, B, ("x1", "x2"), ("u1", "u2"))}
>>> study = Study("demo", points,
...               loops=[Loop("peak_u1", "peak", ("u1",), Lqr()),
...                      Loop("night_u1", "night", ("u1",), Lqr(R=[[0.1]]))],
...               pairs=[Pair("peak_u1", "night_u1")],
...               law=AlgorithmII(),
...               experiments=[Experiment("kick", x0={"x1": 1.0}, output="x1")],
...               horizon=10.0)
>>> result = run_study(study)
>>> perf = result.performance()
>>> bool(perf.loc[perf.system == "peak_u1/night_u1", "J"].iloc[0]
...      <= perf.loc[perf.system == "peak_u1", "J"].iloc[0])
True
"""
# Lazy (PEP 562): reading and checking a study file (``load_study``) must not import the
# numeric stack (python-control, scipy, matplotlib): a bad file is refused in a fraction
# of a second.
_WHERE = {"Model": "pipeline.control.model",
          **dict.fromkeys(("load_study", "parse_study"), "pipeline.study.file"),
          **dict.fromkeys(("StudyResult", "switching_events"), "pipeline.study.result"),
          **dict.fromkeys(("Design", "Response", "design_loop", "grid", "measure", "run_study",
                           "single_response", "switched_responses"), "pipeline.study.run"),
          **dict.fromkeys(("AlgorithmI", "AlgorithmII", "Disturbance", "Experiment", "Gain",
                           "Loop", "Lqr", "Lqg", "MinSwitching", "LyapunovMetzler", "ValueIteration", "Multistage",
                           "Pair", "Place", "RunKey",
                           "Study"),
                          "pipeline.study.spec"),
          "validate_study": "pipeline.study.check"}

__all__ = ["Model", "Lqr", "Lqg", "Place", "Multistage", "Gain", "Loop", "Pair", "AlgorithmI",
           "AlgorithmII", "MinSwitching", "LyapunovMetzler", "ValueIteration", "Disturbance",
           "Experiment", "Study", "Design",
           "Response",
           "RunKey", "StudyResult", "design_loop", "grid", "measure", "single_response",
           "switched_responses", "switching_events", "run_study", "load_study", "parse_study",
           "validate_study"]


def __getattr__(name):
    if name in _WHERE:
        import importlib
        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pipeline.study' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
