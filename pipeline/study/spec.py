"""What a study declares: the loops to design, the pairs to switch and their law, the
experiments to run. Plain frozen dataclasses; :mod:`pipeline.study.run` computes them."""
from __future__ import annotations

from dataclasses import dataclass, field

SAMPLE_STEP = 1e-3          # s, uniform grid of Mp, Ts and the figures
MAX_EVENTS = 5000           # switching events of one switched run, at most (``max_events``)

__all__ = ["Lqr", "Lqg", "Place", "Multistage", "Gain", "Loop", "Pair", "AlgorithmII", "AlgorithmI",
           "MinSwitching", "LyapunovMetzler", "ValueIteration",
           "Disturbance", "Experiment", "Study", "RunKey"]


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
class Lqg:
    """LQG: the LQR gain K by the rules of :class:`Lqr` (``rule``, ``Q``, ``R``, ``output``)
    and a steady-state Kalman filter on the measured states ``measure`` (C: their rows of
    the identity), with process noise entering through the loop's input columns B,
    intensity ``W·BᵀB``, and measurement noise ``V·CCᵀ`` (the thesis's chapter 5:
    W = 10, V = 0.1, the defaults). The loop is ``u = −K x̂`` on the 2n states
    ``[x; x̂]`` (:func:`pipeline.control.design.lqg_loop`); experiments start with x̂(0) = 0.
    """

    measure: tuple
    rule: str = "bryson"
    Q: object = None
    R: object = None
    output: str | None = None
    W: float = 10.0
    V: float = 0.1

    @property
    def lqr(self):
        """The state-feedback part, as an :class:`Lqr`."""
        return Lqr(self.rule, self.Q, self.R, self.output)

    def describe(self):
        return (f"LQG: {self.lqr.describe()}; Kalman filter on {', '.join(self.measure)}, "
                f"W = {self.W:g}·BᵀB, V = {self.V:g}·CCᵀ")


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
    """Multistage LQR (``pipeline.control.design.multistage_lqr_gains``); the last stage's gain."""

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


@dataclass(frozen=True)
class MinSwitching:
    """Min-switching: σ = argminᵢ xᵀPᵢx, ``AᵢᵀPᵢ + PᵢAᵢ = −CᵀC`` (both loops
    Hurwitz); S = P₁ − P₂. Never worse than the better loop alone over [0, ∞)
    (``pipeline.control.optimality``). ``output`` as for :class:`AlgorithmII`."""

    output: object = None

    def describe(self):
        return "min-switching" + (f" on {self.output}" if self.output is not None else "")


@dataclass(frozen=True)
class LyapunovMetzler:
    """The Lyapunov–Metzler law (Geromel & Colaneri): Pᵢ ≻ 0 with
    ``AᵢᵀPᵢ + PᵢAᵢ + γ(Pⱼ − Pᵢ) + CᵀC ⪯ 0``, σ = argminᵢ xᵀPᵢx (S = P₁ − P₂), γ by a line search
    minimising the guaranteed cost ``minᵢ x₀ᵀPᵢx₀`` from each experiment's start, which the
    study reports (``pipeline.control.optimality.lyapunov_metzler``). ``output`` as for
    :class:`AlgorithmII`."""

    output: object = None

    def describe(self):
        return "Lyapunov–Metzler" + (f" on {self.output}" if self.output is not None else "")


@dataclass(frozen=True)
class ValueIteration:
    """The numerically optimal law: value iteration over a minimum of quadratics
    (``pipeline.control.optimality.value_iteration``), switching on a grid of ``h`` seconds
    between the two loops and their Filippov midpoint, simulated exactly by its own
    stretches. Needs both motions to tend to 0 (no step disturbance). ``output`` as for
    :class:`AlgorithmII`."""

    output: object = None
    h: float = 0.01

    def describe(self):
        return (f"DP law (value iteration, h = {self.h * 1e3:g} ms)"
                + (f" on {self.output}" if self.output is not None else ""))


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
    max_events: int = MAX_EVENTS  # switching events of one switched run, at most
    units: dict = field(default_factory=dict)   # {state or output: unit} for the axes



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
