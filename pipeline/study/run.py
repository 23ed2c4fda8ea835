"""Running a study: design every loop, compute each pair's switching law, simulate and
measure every experiment (:func:`run_study`); the same functions serve the thesis's
chapters."""
from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass

import numpy as np

from pipeline.control import accuracy, metrics
from pipeline.control.design import (check_magnitudes, kalman_gain, lqg_loop, lqr_gain,
                                     multistage_lqr_gains, place_gain, weights)
from pipeline.control.model import Model
from pipeline.control.simulate import simulate_linear, simulate_switched
from pipeline.control.switching import santarelli_matrix, santarelli_vectors, switching_matrix
from pipeline.errors import DataError, DesignError, PipelineError, SimulationError, SwitchingError
from pipeline.runtime.parallel import in_parallel
from pipeline.study.result import StudyResult
from pipeline.study.check import (_disturbance_column, _exp_key, _law_output, _output_row,
                                  _pair_key, _state_vector, validate_study)
from pipeline.study.spec import (AlgorithmI, AlgorithmII, Gain, Lqg, Lqr, LyapunovMetzler,
                                 MinSwitching, Multistage, Place, RunKey, ValueIteration)

__all__ = ["Design", "Response", "design_loop", "grid", "measure", "single_response",
           "switched_responses", "run_study"]

from pipeline.study.spec import SAMPLE_STEP  # noqa: E402,F401  (s, the uniform grid)


@dataclass
class Design:
    """One designed loop: gain ``K`` (u = −Kx), closed loop ``A_cl`` and what it came from.

    An LQG loop (``method`` an :class:`~pipeline.study.spec.Lqg`) also has the Kalman gain
    ``L`` (n x p); its ``A_cl`` is the 2n x 2n loop on ``[x; x̂]`` and u = −K x̂.
    """

    name: str
    point: Model
    inputs: tuple
    method: object
    K: np.ndarray
    A_cl: np.ndarray
    L: np.ndarray | None = None

    @property
    def B(self):
        return self.point.input_columns(self.inputs)

    @property
    def states(self):
        """Names of the closed loop's states: the point's, then ``x̂ s`` for an LQG loop."""
        own = tuple(self.point.states)
        return own + tuple(f"{s}_hat" for s in own) if self.L is not None else own

    def lift(self, v):
        """A plant vector or row (n entries) on the loop's states: zeros for x̂ (x̂(0) = 0;
        outputs and disturbances see the plant only)."""
        v = np.asarray(v, float)
        extra = self.A_cl.shape[0] - v.shape[-1]
        return v if extra == 0 else np.concatenate([v, np.zeros(v.shape[:-1] + (extra,))],
                                                   axis=-1)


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


# -- design ------------------------------------------------------------------------------
def design_loop(point, inputs, method, name="", where=""):
    """Design one closed loop on one operating point.

    Parameters
    ----------
    point : Model
    inputs : str or tuple of str
        The input(s) the loop uses (columns of ``point.B``).
    method : Lqr, Lqg, Place, Multistage or Gain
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
            check_magnitudes(point.A, B)
            K = _gain(point, B, method.lqr if isinstance(method, Lqg) else method)
            L = _kalman(point, B, method) if isinstance(method, Lqg) else None
    except DataError:
        raise
    except (PipelineError, np.linalg.LinAlgError, ValueError, RuntimeWarning) as exc:
        raise DesignError(f"{context}: {_message(exc)}") from None
    if K.shape != (len(inputs), point.A.shape[0]) or not np.all(np.isfinite(K)):
        raise DesignError(f"{context}: the gain is not a finite {len(inputs)} x "
                          f"{point.A.shape[0]} matrix")
    name = name or f"{point.name}/{'+'.join(inputs)}"
    if L is None:
        return Design(name, point, inputs, method, K, point.A - B @ K)
    C = _measured(point, method)
    return Design(name, point, inputs, method, K, lqg_loop(point.A, B, C, B, K, L)[0], L)


def _measured(point, method):
    """C of an LQG loop's Kalman filter: the identity's rows of the measured states."""
    return np.vstack([point.output_row(s) for s in method.measure])


def _kalman(point, B, method):
    """The Kalman gain of an LQG loop: noise ``W·BᵀB`` through B, ``V·CCᵀ`` on y = Cx."""
    C = _measured(point, method)
    return kalman_gain(point.A, B, C, method.W * B.T @ B, method.V * C @ C.T)[0]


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


def _switched_response(key, spec, n_states=0, about_final=False, max_events=None,
                       name=None):
    # module level: worker processes run it
    try:
        # the tolerances measure the plant's states, not a step's constant one
        extra = {} if max_events is None else {"max_events": max_events}
        if isinstance(spec[2], _DPRule):          # the DP law: its own exact stretches
            from pipeline.control.optimality.value_iteration import dp_run
            run = dp_run(spec[2].law, spec[4], spec[5], str(key), spec[3]).run
        else:
            run = simulate_switched(*spec, label=str(key), plant_states=n_states or None,
                                    **extra)
    except SimulationError as exc:
        raise SimulationError(f"{name or _run_name(key)}: {exc}") from None
    return measure(key, run, n_states, about_final)


def _run_name(key):
    if isinstance(key, RunKey):
        return f"pair {key.system}, experiment {key.experiment}"
    return "run " + ("/".join(map(str, key)) if isinstance(key, tuple) else str(key))


def single_response(key, A, C, x0, t_end):
    """One closed loop ``dx/dt = A x`` from ``x0``, simulated exactly and measured."""
    return measure(key, simulate_linear(A, C, x0, t_end, label=str(key)))


def switched_responses(specs, n_states=None, about_final=None, max_events=None, names=None):
    """Several switched runs ``{key: (A1, A2, S, C, x0, t_end)}`` on every core, in order.

    Each run is exactly what ``simulate_switched`` gives; only where it runs differs.
    ``names``: ``{key: where}`` for error messages.
    """
    n_states, about_final, names = n_states or {}, about_final or {}, names or {}
    args = [(k, v, n_states.get(k, 0), about_final.get(k, False), max_events, names.get(k))
            for k, v in specs.items()]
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
        from pipeline.runtime import progress as bars
        bars.set_context(study.name)        # the switched runs' bar names the study too
    validate_study(study)           # the whole study, before anything is computed
    designs = {}
    for loop in study.loops:
        designs[loop.name] = design_loop(study.points[loop.point], loop.inputs, loop.method,
                                         loop.name, _where(study, f"loops.{loop.name}"))
    say(f"designed {len(designs)} loops")
    laws, singles, specs, shape, names = {}, {}, {}, {}, {}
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
            C_exp = d1.lift(_output_row(study, exp, d1.point))
            S = _law_matrix(study, pair, law, d1, d2, C_exp,
                            _plant_run(study, exp, d1, d1)[2][:d1.A_cl.shape[0]])
            names[RunKey(pair.label, exp.name, switched=True)] = \
                f"{_pair_key(study, pair)} ({pair.label}), {_exp_key(study, exp)} ({exp.name})"
            laws[(pair.label, exp.name)] = S if isinstance(S, np.ndarray) else S.matrix
            A1, C, x0, aug = _plant_run(study, exp, d1, d1)
            A2, _, _, _ = _plant_run(study, exp, d2, d1)
            for d, A in ((d1, A1), (d2, A2)):     # each loop alone, from the pair's start
                key = RunKey(d.name, exp.name, pair=pair.label)
                singles[key] = measure(key, simulate_linear(A, C, x0, study.horizon,
                                                            str(key)), d.A_cl.shape[0], aug)
            if aug and isinstance(S, np.ndarray):
                S = _pad(S)
            key = RunKey(pair.label, exp.name, switched=True)
            specs[key] = (A1, A2, S, C, x0, study.horizon)
            shape[key] = (d1.A_cl.shape[0], aug)
    say(f"ran {len(singles)} single loops; running {len(specs)} switched runs")
    try:
        switched = switched_responses(specs, {k: v[0] for k, v in shape.items()},
                                      {k: v[1] for k, v in shape.items()},
                                      getattr(study, "max_events", None), names)
    except SimulationError as exc:
        raise SimulationError(f"{study.source}: {exc}" if study.source else str(exc)) from None
    say("done")
    for r in {**singles, **switched}.values():   # one line on stderr per run above the
        accuracy.warn_if_flagged(r.run)          # accuracy threshold
    return StudyResult(study, designs, laws, {**singles, **switched})


def _where(study, key):
    return f"{study.source}: {key}" if study.source else key


def _plant_run(study, exp, design, master):
    """(A, C, x0, augmented) of one loop under one experiment (``master``'s point sets
    x0, C and an impulse's column; a step enters through the loop's own point)."""
    x0 = master.lift(_state_vector(study, exp, master.point))      # an LQG loop: x̂(0) = 0
    C = master.lift(_output_row(study, exp, master.point))
    A = design.A_cl
    d = exp.disturbance
    if d is None:
        return A, C, x0, False
    if d.kind == "impulse":
        return A, C, x0 + master.lift(_disturbance_column(study, exp, master.point)), False
    if d.kind != "step":
        raise DataError(study.source, f"{_exp_key(study, exp)}.disturbance.kind",
                        f"unknown kind {d.kind!r} (impulse, step)")
    n = A.shape[0]
    b = design.lift(_disturbance_column(study, exp, design.point))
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


@dataclass
class _DPRule:
    """A pair's DP law in a study: the law, and a NaN matrix where the others have S (it
    has no switching matrix; its regions are cones, not a quadric)."""

    law: object
    matrix: np.ndarray


def _lifted_output(study, law, design):
    return design.lift(_law_output(study, law, design.point))


def _law_matrix(study, pair, law, d1, d2, C_exp, x0=None):
    where = _where(study, _pair_key(study, pair))
    try:
        if isinstance(law, AlgorithmII):
            C = C_exp if law.output is None else _lifted_output(study, law, d1)
            return switching_matrix(d1.A_cl, d2.A_cl, C)[0]
        if isinstance(law, AlgorithmI):
            return santarelli_matrix(*santarelli_vectors(d2.A_cl, partner=law.partner))
        if isinstance(law, MinSwitching):
            from pipeline.control.optimality import min_switching_matrix
            C = C_exp if law.output is None else _lifted_output(study, law, d1)
            return min_switching_matrix(d1.A_cl, d2.A_cl, C)[0]
        if isinstance(law, LyapunovMetzler):
            from pipeline.control.optimality import lyapunov_metzler
            C = C_exp if law.output is None else _lifted_output(study, law, d1)
            return lyapunov_metzler(d1.A_cl, d2.A_cl, C, x0).S
        if isinstance(law, ValueIteration):
            from pipeline.control.optimality.value_iteration import dp_law
            C = C_exp if law.output is None else _lifted_output(study, law, d1)
            n = d1.A_cl.shape[0]
            return _DPRule(dp_law([d1.A_cl, d2.A_cl], C, [x0], study.horizon, h=law.h),
                           np.full((n, n), np.nan))
    except SwitchingError as exc:
        raise SwitchingError(f"{where} ({pair.label}, {law.describe()}): {exc}") from None
    raise DataError(study.source, f"{_pair_key(study, pair)}.law", f"unknown law {law!r}")
