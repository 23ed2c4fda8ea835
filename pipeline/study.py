"""Studies of switched control on your own system.

A study names operating points (linearized plants ``dx/dt = A x + B u`` with any state and
input names), the closed loops to design on them, the pairs of loops to switch between, the
switching law and the experiments; :func:`run_study` designs, switches, simulates and
measures, and returns a :class:`StudyResult` whose tables are pandas frames. The same
functions serve the thesis's chapters (``pipeline.chapter``) and a study file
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
from __future__ import annotations

import hashlib
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from . import metrics
from .design import lqr_gain, multistage_lqr_gains, place_gain, weights
from .errors import DataError, DesignError, PipelineError, SimulationError, SwitchingError
from .model import Model, parse_models, read_toml
from .parallel import in_parallel
from .simulate import simulate_linear, simulate_switched
from .switching import santarelli_matrix, santarelli_vectors, switching_matrix

__all__ = ["Model", "Lqr", "Place", "Multistage", "Gain", "Loop", "Pair", "AlgorithmI",
           "AlgorithmII", "Disturbance", "Experiment", "Study", "Design", "Response",
           "RunKey", "StudyResult", "design_loop", "measure", "single_response",
           "switched_responses", "switching_events", "run_study", "load_study"]

SAMPLE_STEP = 1e-3          # s, uniform grid of Mp, Ts and the figures
CSV_FLOAT = "%.10g"


# -- what to design ----------------------------------------------------------------------
@dataclass(frozen=True)
class Lqr:
    """LQR of ``∫ xᵀQx + uᵀRu dt``.

    ``rule``: ``"bryson"`` (Q = I, R = I; the thesis's name for identity weights),
    ``"boudarel"`` (Q = CᵀC with C the row of state ``output``, R = BᵀB), or ``"custom"``
    (the given ``Q`` and ``R``). Giving ``Q`` or ``R`` alone keeps the other at I.
    """

    rule: str = "bryson"
    Q: object = None
    R: object = None
    output: str | None = None

    def describe(self):
        given = [n for n, v in (("Q", self.Q), ("R", self.R)) if v is not None]
        text = f"LQR ({self.rule})" + (f", C = {self.output}" if self.output else "")
        return text + (f", {' and '.join(given)} given" if given else "")


@dataclass(frozen=True)
class Place:
    """Pole placement: ``eig(A − BK) = poles`` (complex poles in conjugate pairs)."""

    poles: tuple

    def describe(self):
        return "place " + ", ".join(_pole_text(complex(p)) for p in self.poles)


def _pole_text(z):
    return f"{z.real:.4g}" if z.imag == 0 else f"{z.real:.4g}{z.imag:+.4g}j"


@dataclass(frozen=True)
class Multistage:
    """Multistage LQR (``pipeline.design.multistage_lqr_gains``); the last stage's gain."""

    stages: int = 4
    growth: float = 10.0

    def describe(self):
        return f"multistage LQR, stage {self.stages}"


@dataclass(frozen=True)
class Gain:
    """A given gain ``K`` (m × n), e.g. one printed in a paper."""

    K: object

    def describe(self):
        return "given gain"


@dataclass(frozen=True)
class Loop:
    """A closed loop to design: an operating point, the input(s) it uses, the method."""

    name: str
    point: str
    inputs: tuple
    method: object = field(default_factory=Lqr)


# -- what to switch, and how -------------------------------------------------------------
@dataclass(frozen=True)
class Pair:
    """Two loops to switch between; ``master`` is Algorithm II's A1 (must be stable)."""

    master: str
    alternate: str
    name: str | None = None
    law: object = None          # overrides the study's law for this pair

    @property
    def label(self):
        return self.name or f"{self.master}/{self.alternate}"


@dataclass(frozen=True)
class AlgorithmII:
    """σ = 1 where ``xᵀSx ≤ 0``, S = −(A2ᵀT0 + T0A2 + CᵀC), A1ᵀT0 + T0A1 = −CᵀC.

    ``output``: the state whose row is C, or a row of n numbers; None takes each
    experiment's output (as the thesis does: S for Δδ with the Δδ experiment).
    """

    output: object = None

    def describe(self):
        return "Algorithm II" + (f" on {self.output}" if self.output is not None else "")


@dataclass(frozen=True)
class AlgorithmI:
    """Santarelli's law with F1, F2 of the alternate loop (``switching.santarelli_vectors``);
    ``partner`` is the stable mirror of the alternate loop's unstable eigenvalue."""

    partner: float = -1.0

    def describe(self):
        return f"Algorithm I (partner {self.partner:g})"


# -- what to run -------------------------------------------------------------------------
@dataclass(frozen=True)
class Disturbance:
    """An impulse or a step of ``size`` on an input or on a state.

    An impulse sets the state just after t = 0: ``x(0+) = x0 + size·b`` (b: the master
    point's column of that input, or the unit vector of that state). A step adds
    ``size·b`` to dx/dt for all t ≥ 0 (b: each loop's own point's column); it is simulated
    exactly by one extra constant state equal to ``size`` (the run is then homogeneous in
    (x0, size): J/size² does not depend on the size), and Mp and Ts are then measured on
    ``y − y(T)``. The switching law acts on the plant states only, and the simulator's
    tolerances scale with them, not with the constant.
    """

    kind: str                     # "impulse" | "step"
    size: float = 1.0
    input: str | None = None
    state: str | None = None

    def describe(self):
        return f"{self.kind} {self.size:g} on {self.input or self.state}"


@dataclass(frozen=True)
class Experiment:
    """An initial state and/or a disturbance, and the output y whose energy J measures.

    ``x0``: a dict ``{state: value}`` or a full vector (default 0); ``output``: a state name
    or a row of n numbers.
    """

    name: str
    x0: object = None
    output: object = None
    disturbance: Disturbance | None = None


@dataclass
class Study:
    """Everything a study runs: points, loops, pairs, law, experiments, horizon (s)."""

    name: str
    points: dict
    loops: list
    pairs: list
    law: object = field(default_factory=AlgorithmII)
    experiments: list = field(default_factory=list)
    horizon: float = 30.0
    title: str = ""
    source: str = ""              # the study file, if any (named in every error)
    sha256: str = ""


# -- results -----------------------------------------------------------------------------
@dataclass
class Design:
    """One designed loop: gain ``K`` (u = −Kx), closed loop ``A_cl`` and what it came from."""

    name: str
    point: Model
    inputs: tuple
    method: object
    K: np.ndarray
    A_cl: np.ndarray

    @property
    def B(self):
        return self.point.input_columns(self.inputs)


@dataclass
class Response:
    """A simulated run sampled on the uniform grid, with its metrics."""

    key: object
    run: object
    t: np.ndarray
    y: np.ndarray
    metrics: dict
    n_states: int = 0             # plant states (a step disturbance adds one)

    def states(self, t):
        X = self.run.states(t)
        return X[:, :self.n_states] if self.n_states else X


@dataclass(frozen=True)
class RunKey:
    """Which run: ``system`` is a loop name (single loop) or a pair label (switched).

    ``pair``: for a single loop run as one of a pair's two loops, from that pair's start
    (the master point's x(0+) and output, as the switched run): these are the runs the
    switched one is compared with. Without it, the loop from its own point's start.
    """

    system: str
    experiment: str
    switched: bool = False
    pair: str = ""


# -- design ------------------------------------------------------------------------------
def design_loop(point, inputs, method, name="", where=""):
    """Design one closed loop on one operating point.

    Parameters
    ----------
    point : Model
    inputs : str or tuple of str
        The input(s) the loop uses (columns of ``point.B``).
    method : Lqr, Place, Multistage or Gain
    name : str
        Name of the loop, for the result and for error messages.
    where : str
        Where the loop is declared (file and key), prefixed to any error.

    Returns
    -------
    Design

    Raises
    ------
    DesignError
        One line naming ``where``, the point and the inputs, and what failed.
    """
    inputs = (inputs,) if isinstance(inputs, str) else tuple(inputs)
    B = point.input_columns(inputs)
    context = where or (f"{point.source}: models.{point.name}" if point.source else point.name)
    context += f" (point {point.name}, input {'+'.join(inputs)})"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            K = _gain(point, B, method)
    except DataError:
        raise
    except (PipelineError, np.linalg.LinAlgError, ValueError, RuntimeWarning) as exc:
        raise DesignError(f"{context}: {_message(exc)}") from None
    if K.shape != (len(inputs), point.A.shape[0]) or not np.all(np.isfinite(K)):
        raise DesignError(f"{context}: the gain is not a finite {len(inputs)} x "
                          f"{point.A.shape[0]} matrix")
    return Design(name or f"{point.name}/{'+'.join(inputs)}", point, inputs, method, K,
                  point.A - B @ K)


def _gain(point, B, method):
    A = point.A
    if isinstance(method, Lqr):
        C = point.output_row(method.output) if method.output else None
        if method.rule == "custom":
            Q0, R0 = np.eye(A.shape[0]), np.eye(B.shape[1])
        else:
            Q0, R0 = weights(method.rule, A, B, C)
        # a given Q or R replaces the rule's own; the other keeps the rule's
        Q, R = weights("custom", A, B, Q=Q0 if method.Q is None else method.Q,
                       R=R0 if method.R is None else method.R)
        return lqr_gain(A, B, Q, R)[0]
    if isinstance(method, Place):
        return place_gain(A, B, np.array([complex(p) for p in method.poles]))
    if isinstance(method, Multistage):
        if B.shape[1] != 1:
            raise DesignError("multistage LQR needs one input")
        return multistage_lqr_gains(A, B, method.stages, method.growth)[-1]
    if isinstance(method, Gain):
        return np.atleast_2d(np.asarray(method.K, float))
    raise DesignError(f"unknown design method {method!r}")


def _message(exc):
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


# -- simulation --------------------------------------------------------------------------
def grid(t_end, step=SAMPLE_STEP):
    """The uniform sampling grid of ``[0, t_end]``."""
    return np.linspace(0.0, t_end, int(round(t_end / step)) + 1)


def measure(key, run, n_states=0, about_final=False):
    """Sample a run on the uniform grid and compute Mp, Ts (2 %, 5 %) and J.

    ``about_final``: measure Mp and Ts on ``y − y(T)`` (a step disturbance's response
    settles away from 0).
    """
    t = grid(run.t_end)
    y = run.outputs(t)[:, 0]
    shifted = y - y[-1] if about_final else y
    m = {"Mp": metrics.peak_overshoot(t, shifted),
         "Ts2": metrics.settling_time(t, shifted, 0.02),
         "Ts5": metrics.settling_time(t, shifted, 0.05),
         "J": run.J}
    return Response(key, run, t, y, m, n_states)


def _switched_response(key, spec, n_states=0, about_final=False):
    # module level: worker processes run it
    try:
        # the tolerances measure the plant's states, not a step's constant one
        run = simulate_switched(*spec, label=str(key), plant_states=n_states or None)
    except SimulationError as exc:
        raise SimulationError(f"{_run_name(key)}: {exc}") from None
    return measure(key, run, n_states, about_final)


def _run_name(key):
    if isinstance(key, RunKey):
        return f"pairs.{key.system}, experiment {key.experiment!r}"
    return "run " + ("/".join(map(str, key)) if isinstance(key, tuple) else str(key))


def single_response(key, A, C, x0, t_end):
    """One closed loop ``dx/dt = A x`` from ``x0``, simulated exactly and measured."""
    return measure(key, simulate_linear(A, C, x0, t_end, label=str(key)))


def switched_responses(specs, n_states=None, about_final=None):
    """Several switched runs ``{key: (A1, A2, S, C, x0, t_end)}`` on every core, in order.

    Each run is exactly what ``simulate_switched`` gives; only where it runs differs.
    """
    n_states, about_final = n_states or {}, about_final or {}
    args = [(k, v, n_states.get(k, 0), about_final.get(k, False)) for k, v in specs.items()]
    return dict(zip(specs, in_parallel(_switched_response, args, what="switched runs")))


# -- a whole study -----------------------------------------------------------------------
def run_study(study, progress=False):
    """Design every loop, compute each pair's switching law, run every experiment.

    Parameters
    ----------
    study : Study
    progress : bool
        Print one line per stage to stderr.

    Returns
    -------
    StudyResult
    """
    say = (lambda msg: print(f"[{study.name}] {msg}", file=sys.stderr, flush=True)) \
        if progress else (lambda msg: None)
    if progress:
        from . import progress as bars
        bars.set_context(study.name)        # the switched runs' bar names the study too
    _check_names(study)
    designs = {}
    for loop in study.loops:
        designs[loop.name] = design_loop(study.points[loop.point], loop.inputs, loop.method,
                                         loop.name, _where(study, f"loops.{loop.name}"))
    say(f"designed {len(designs)} loops")
    laws, singles, specs, shape = {}, {}, {}, {}
    for exp in study.experiments:
        for loop in study.loops:
            d = designs[loop.name]
            A, C, x0, aug = _plant_run(study, exp, d, d)
            key = RunKey(loop.name, exp.name)
            singles[key] = measure(key, simulate_linear(A, C, x0, study.horizon, str(key)),
                                   d.A_cl.shape[0], aug)
        for pair in study.pairs:
            d1, d2 = designs[pair.master], designs[pair.alternate]
            law = pair.law or study.law
            S = _law_matrix(study, pair, law, d1, d2, _output_row(study, exp, d1.point))
            laws[(pair.label, exp.name)] = S
            A1, C, x0, aug = _plant_run(study, exp, d1, d1)
            A2, _, _, _ = _plant_run(study, exp, d2, d1)
            for d, A in ((d1, A1), (d2, A2)):     # each loop alone, from the pair's start
                key = RunKey(d.name, exp.name, pair=pair.label)
                singles[key] = measure(key, simulate_linear(A, C, x0, study.horizon,
                                                            str(key)), d.A_cl.shape[0], aug)
            if aug:
                S = _pad(S)
            key = RunKey(pair.label, exp.name, switched=True)
            specs[key] = (A1, A2, S, C, x0, study.horizon)
            shape[key] = (d1.A_cl.shape[0], aug)
    say(f"ran {len(singles)} single loops; running {len(specs)} switched runs")
    try:
        switched = switched_responses(specs, {k: v[0] for k, v in shape.items()},
                                {k: v[1] for k, v in shape.items()})
    except SimulationError as exc:
        raise SimulationError(f"{study.source}: {exc}" if study.source else str(exc)) from None
    say("done")
    return StudyResult(study, designs, laws, {**singles, **switched})


def _where(study, key):
    return f"{study.source}: {key}" if study.source else key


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
        states = [study.points[by_name[getattr(pair, r)].point].states
                  for r in ("master", "alternate")]
        if states[0] != states[1]:
            raise DataError(study.source, f"pairs[{i}]", "the two loops' points have "
                            f"different states ({', '.join(states[0])} / "
                            f"{', '.join(states[1])}): a switched loop needs one state vector")
    if not study.experiments:
        raise DataError(study.source, "experiments", "the study has no experiment")


def _state_vector(study, exp, point):
    n = len(point.states)
    where = f"experiments.{exp.name}.x0"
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
    where = f"experiments.{exp.name}.output"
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
    where = f"experiments.{exp.name}.disturbance"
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


def _plant_run(study, exp, design, master):
    """(A, C, x0, augmented) of one loop under one experiment (``master``'s point sets
    x0, C and an impulse's column; a step enters through the loop's own point)."""
    x0 = _state_vector(study, exp, master.point)
    C = _output_row(study, exp, master.point)
    A = design.A_cl
    d = exp.disturbance
    if d is None:
        return A, C, x0, False
    if d.kind == "impulse":
        return A, C, x0 + _disturbance_column(study, exp, master.point), False
    if d.kind != "step":
        raise DataError(study.source, f"experiments.{exp.name}.disturbance.kind",
                        f"unknown kind {d.kind!r} (impulse, step)")
    n = A.shape[0]
    b = _disturbance_column(study, exp, design.point)
    # the constant state is the size and its column the unit step's: the augmented motion
    # is then linear in (x0, size), as the loops are (a constant 1 would not scale with them)
    w0 = float(d.size)
    A_aug = np.zeros((n + 1, n + 1))
    A_aug[:n, :n], A_aug[:n, n] = A, (b / w0 if w0 != 0.0 else 0.0 * b)
    return A_aug, np.hstack([C, [[0.0]]]), np.append(x0, w0), True


def _pad(S):
    n = S.shape[0]
    out = np.zeros((n + 1, n + 1))
    out[:n, :n] = S
    return out


def _law_matrix(study, pair, law, d1, d2, C_exp):
    where = _where(study, f"pairs.{pair.label}")
    try:
        if isinstance(law, AlgorithmII):
            C = C_exp if law.output is None else _law_output(study, law, d1.point)
            return switching_matrix(d1.A_cl, d2.A_cl, C)[0]
        if isinstance(law, AlgorithmI):
            return santarelli_matrix(*santarelli_vectors(d2.A_cl, partner=law.partner))
    except SwitchingError as exc:
        raise SwitchingError(f"{where} ({law.describe()}): {exc}") from None
    raise DataError(study.source, f"pairs.{pair.label}.law", f"unknown law {law!r}")


def _law_output(study, law, point):
    return _output_row(study, Experiment("law", output=law.output), point)


class StudyResult:
    """Designs, switching matrices and runs of a study, with tables as pandas frames.

    Attributes
    ----------
    study : Study
    designs : dict of str to Design
    laws : dict of (pair label, experiment name) to ndarray
        The switching matrix used (Algorithm I: ``−sym(F1ᵀF2)``).
    runs : dict of RunKey to Response
    """

    def __init__(self, study, designs, laws, runs):
        self.study, self.designs, self.laws, self.runs = study, designs, laws, runs

    def gains(self):
        """One row per loop and input: the gain entries, named by state."""
        rows = []
        for d in self.designs.values():
            for i, inp in enumerate(d.inputs):
                rows.append({"loop": d.name, "point": d.point.name, "input": inp,
                             "method": d.method.describe(),
                             **{f"k_{s}": d.K[i, j] for j, s in enumerate(d.point.states)}})
        return pd.DataFrame(rows)

    def eigenvalues(self):
        """Closed-loop eigenvalues of every loop (sorted by real part)."""
        rows = []
        for d in self.designs.values():
            lam = np.linalg.eigvals(d.A_cl)
            for k, z in enumerate(sorted(lam, key=lambda z: (z.real, z.imag))):
                rows.append({"loop": d.name, "k": k + 1, "real": z.real, "imag": z.imag})
        return pd.DataFrame(rows)

    def switching_matrices(self):
        """Each pair's switching matrix per experiment, one row per matrix row."""
        rows = []
        for (pair, exp), S in self.laws.items():
            states = self.designs[self._pair(pair).master].point.states
            for i, s in enumerate(states):
                rows.append({"pair": pair, "experiment": exp, "row": s,
                             **{c: S[i, j] for j, c in enumerate(states)}})
        return pd.DataFrame(rows)

    def performance(self):
        """J, Mp, Ts of every run; for switched runs also switches and sliding time, and J
        relative to the better of its two loops run alone from the same start (the master
        point's x(0+)): below 1, switching helped."""
        rows = []
        for key, r in self.runs.items():
            if key.pair:                 # the comparison runs of a pair: in the ratio below
                continue
            row = {"system": key.system, "experiment": key.experiment,
                   "kind": "switched" if key.switched else "single", **r.metrics}
            if key.switched:
                pair = self._pair(key.system)
                best = min(self.runs[RunKey(loop, key.experiment, pair=pair.label)]
                           .metrics["J"] for loop in (pair.master, pair.alternate))
                row.update(switching_events(r))
                row["J / best loop"] = r.metrics["J"] / best if best > 0 else np.nan
            rows.append(row)
        return pd.DataFrame(rows)

    def to_pandas(self):
        """The performance table (:meth:`performance`)."""
        return self.performance()

    def _pair(self, label):
        return next(p for p in self.study.pairs if p.label == label)

    def write(self, out, script="python -m pipeline study"):
        """Write tables, figures, a recording and a report into ``out`` (a folder path or
        an ``outputs.OutputDir``), replacing it only when it is the pipeline's own."""
        from .study_report import write_study
        write_study(self, out, script)


def switching_events(resp):
    """Switches and sliding of one switched run.

    ``switches_above_1e-6`` counts only the switches while |x| > 10⁻⁶ |x(0)|: once the state
    has decayed that far, long sliding motions leave and re-enter the surface at instants
    set by rounding (J does not change in 12 digits).
    """
    run = resp.run
    slides = run.sliding_intervals
    times = np.array(run.switch_times)
    size = np.linalg.norm(resp.states(times), axis=1) if times.size else times
    x0 = np.linalg.norm(resp.states(np.zeros(1))[0])
    return {"switches": run.n_switches,
            "switches_above_1e-6": int(np.count_nonzero(size > 1e-6 * x0)),
            "sliding_intervals": len(slides),
            "sliding_time_s": float(sum(b - a for a, b in slides))}


# -- study files -------------------------------------------------------------------------
def load_study(path):
    """Read a study file (TOML; schema in ``data/README.md``, example
    ``data/studies/two_points.toml``).

    Raises
    ------
    DataError
        One line naming the file and the key.
    """
    from .study_file import parse_study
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
