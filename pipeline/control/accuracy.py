"""How accurate the "exact" simulator's numbers are, and a route that stays accurate.

"Exact" in :mod:`pipeline.control.simulate` means: no time discretization (each mode is
``e^{Aτ}x`` and its output energy Van Loan's integral), not "correct to every printed digit".
In floating point the default route — Van Loan's block exponential on ``τ/2^k`` followed by k
doublings ``W ← W + ΦᵀWΦ``, ``Φ ← Φ²`` (:func:`pipeline.control.simulate.output_energy_matrix`) —
loses accuracy when the loop is strongly non-normal: squaring ``Φ(t)`` into ``Φ(2t)`` commits
an error of about ``eps·‖Φ(t)‖²``, which is enormous relative to ``‖Φ(2t)‖`` when ``e^{At}``
has a large transient hump (high-gain loops, near-Jordan structure). Measured on the cases of
``tests/data/accuracy_cases.npz``: the J of a rotated 8-state Jordan-like block comes out
2.6e24 times too large; high-gain LQR loops lose 6 to 10 digits.

What this module adds, per mode piece (and per single-loop run):

* **An a-priori screen** ``G = eps · cond(V) · max(1, ‖A‖₁ τ)`` (V: eigenvectors; cond and
  ‖A‖₁ computed once per mode matrix). Where ``G ≤ CHECK_GATE`` (1e-7) the default route
  stands and ``G`` is the reported estimate (it bounds the true error on every stored case
  that passes the screen). Most thesis pieces pass; the few that do not (chapters 4 and 5:
  about 8 each, the 4-state loops with an eigenvalue near −1e4 over 30–40 s) cost a few
  milliseconds more in all.
* **Above the screen, three evaluations** (:func:`assess_energy`): the default V, and the
  *stepped* route twice — the matrix balanced by an exact power-of-two diagonal similarity,
  Van Loan on a step ``τ/(3·2^m)`` (S3) or ``τ/(5·2^m)`` (S5), then the state stepped
  ``x ← Φ_h x`` and ``J += xᵀW_h x`` step by step, no squaring beyond the step (different
  bases, so the rounding errors differ). The pair whose J agree best gives the estimate
  ``ESTIMATE_SAFETY × d`` (d their relative difference; at least
  ``ESTIMATE_SAFETY·n·eps·(1 + squarings)``; ``inf`` from :data:`NO_DIGITS` on). V is reported when it is in that pair, or
  agrees with S3 within that estimate while the sum stays at or below the threshold (an
  accurate default is never replaced: plain Jordan blocks, where the balanced stepped
  routes are the worse ones); otherwise S3 (``route = "stepped"``), whose states
  :meth:`ModePiece.states` then also steps (:func:`propagate_stepped`).
* **A flag**, exactly: a run is flagged if and only if its J estimate is above
  :data:`FLAG_THRESHOLD` (1e-6) or not a number (``Run.accuracy.flagged``;
  :func:`warn_if_flagged` prints one line). A run's J estimate is its pieces' estimates
  weighted by their |J| (integrated sliding pieces: :data:`SLIDING_ESTIMATE`); errors of the
  state handed from one piece to the next are not propagated into it.
* **No impossible numbers** (:func:`check_run`): a negative or non-finite J, a non-finite
  state, a sliding share of the horizon or a Filippov weight outside [0, 1] raise
  :class:`pipeline.errors.SimulationError` naming the run.

On the 45 stored cases (``bench/accuracy_table.py``) the estimate bounds the true error of J
and of the state at the horizon on every case, the reported J is never further from the
reference than the default's, and one case is flagged with a true error below the threshold
(``lqr n=30 R=0.0001``: 4.8e-7, estimate 2.2e-6).
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np
from scipy.linalg import matrix_balance

from pipeline.errors import SimulationError

__all__ = ["FLAG_THRESHOLD", "CHECK_GATE", "ESTIMATE_SAFETY", "ROUTES", "Accuracy",
           "screen", "stepped_energy", "assess_energy", "EnergyRoute", "run_accuracy",
           "check_run", "warn_if_flagged", "propagate_stepped", "mode_screen_data"]

EPS = np.finfo(float).eps
FLAG_THRESHOLD = 1e-6     # a reported relative error estimate above this flags the run
CHECK_GATE = 1e-7         # screen G below this: well conditioned, the default route stands
ESTIMATE_SAFETY = 10.0    # × the best-agreeing pair's difference: the reported error is below it
STEP_LEVELS = 6           # the stepped route takes 3·2^m steps, m ≤ this (≤ 192 steps)
NO_DIGITS = 0.1           # an estimate this large: no digit is trusted, reported as inf
ROUTES = ("vanloan", "stepped", "dop853", "ray")


@dataclass(slots=True)
class Accuracy:
    """The accuracy of one reported number (or of a whole run).

    Attributes
    ----------
    rel_error_estimate : float
        Estimated relative error of J.
    state_error_estimate : float
        Estimated relative error of the propagated state (piece end; the run: the worst).
    route : str
        Which route produced the value (:data:`ROUTES`; a run joins its pieces' with ``+``).
    how : str
        ``"screen"`` (a-priori, well conditioned), ``"three routes"`` (independent
        evaluations compared, :func:`assess_energy`) or ``"tolerance"`` (integrated sliding: the ODE tolerance).
    screen : float
        The a-priori screen G.
    """

    rel_error_estimate: float
    state_error_estimate: float
    route: str
    how: str
    screen: float = 0.0

    @property
    def flagged(self):
        """J's estimate exceeds :data:`FLAG_THRESHOLD` (or is not a number): the rule, exactly."""
        return not self.rel_error_estimate <= FLAG_THRESHOLD

    def describe(self):
        return (f"J rel. error ≤ ~{self.rel_error_estimate:.1e} (route {self.route}, "
                f"{self.how})" + (" FLAGGED" if self.flagged else ""))


def condition(A):
    """``cond(V)`` of A's eigenvectors (inf when defective to rounding)."""
    try:
        _, V = np.linalg.eig(A)
        c = float(np.linalg.cond(V))
    except np.linalg.LinAlgError:
        return np.inf
    return c if np.isfinite(c) else np.inf


def screen(A, tau, cond=None, norm=None):
    """The a-priori screen ``G = eps · cond(V) · max(1, ‖A‖₁ τ)`` (cond, ‖A‖₁: given or
    computed)."""
    cond = condition(A) if cond is None else cond
    norm = float(np.abs(A).sum(axis=0).max()) if norm is None else norm
    return float(EPS * cond * max(1.0, norm * tau))


def _steps(A, tau, base=3):
    norm = float(np.abs(A).sum(axis=1).max()) * tau
    k = max(0, int(np.ceil(np.log2(norm)))) if norm > 1 else 0
    return base * 2 ** min(k, STEP_LEVELS)


def _balance(A):
    """``Â = D⁻¹AD`` with D an exact power-of-two diagonal: returns Â and diag(D)."""
    Ab, (s, _) = matrix_balance(A, permute=False, separate=True)
    return Ab, s


def stepped_energy(A, Q, tau, x0, energy, base=3):
    """The stepped route: J and the state at τ from x0 (see the module's docstring)."""
    Ab, s = _balance(np.asarray(A, float))
    Qb = Q * s[:, None] * s[None, :]
    steps = _steps(Ab, tau, base)
    W, P = energy(np.ascontiguousarray(Ab), np.ascontiguousarray(Qb), tau / steps)
    x = x0 / s
    J = 0.0
    for _ in range(steps):
        J += float(x @ W @ x)
        x = P @ x
    return J, x * s


def propagate_stepped(A, x0, offsets, tau):
    """``e^{Aτ}x0`` at sorted offsets in a piece of length ``tau``, the stepped route's way:
    in balanced coordinates, never a propagation over more than the route's step
    ``h_max = τ/(3·2^m)`` in one matrix (no squaring beyond the step).

    The offsets are split into runs of equal spacing h (a sampling grid, broken by the
    switching instants a recording inserts). Within a run with ``h ≤ h_max``: the first
    ``b = ⌊h_max/h⌋`` (at most 256) states one matrix-vector product apart, then block after
    block by ``e^{A·bh}`` (a step ``bh ≤ h_max``) as one matrix product; gaps longer than
    h_max in equal sub-steps no longer than it.
    """
    from scipy.linalg import expm
    offsets = np.asarray(offsets, float)
    n = x0.size
    X = np.empty((offsets.size, n))
    if offsets.size == 0:
        return X
    Ab, s = _balance(np.asarray(A, float))
    h_max = tau / _steps(Ab, tau) if tau > 0 else np.inf

    def cross(x, gap):                          # x after ``gap``, sub-stepped
        if gap <= 0.0:
            return x
        m = max(1, int(np.ceil(gap / h_max * (1 - 1e-12))))
        P = expm(Ab * (gap / m))
        for _ in range(m):
            x = P @ x
        return x

    d = np.diff(offsets)
    change = np.nonzero(~np.isclose(d[1:], d[:-1], rtol=1e-9, atol=1e-15))[0] + 1
    bounds = np.concatenate([[0], change, [d.size]]).astype(int)
    x, last = x0 / s, 0.0
    for a, b in zip(bounds[:-1], bounds[1:]):  # offsets a..b equally spaced
        x = cross(x, offsets[a] - last)
        X[a] = x
        count = b - a + 1
        h = (offsets[b] - offsets[a]) / (b - a) if b > a else 0.0
        if count > 1 and h > h_max:
            for i in range(a + 1, b + 1):
                X[i] = cross(X[i - 1], offsets[i] - offsets[i - 1])
        elif count > 1:
            P = expm(Ab * h)
            blk = int(min(count, 256, max(1, h_max // h)))
            for i in range(a + 1, a + blk):
                X[i] = P @ X[i - 1]
            if count > blk:
                Pb = expm(Ab * (h * blk)).T
                for j in range(a + blk, b + 1, blk):
                    k = min(blk, b + 1 - j)
                    X[j:j + k] = X[j - blk:j - blk + k] @ Pb
        x, last = X[b], offsets[b]
    return X * s


def _estimate(difference, floor):
    """A route's relative error from two routes' relative difference: × the safety factor,
    at least ``floor`` (the rounding of one evaluation, ``ESTIMATE_SAFETY·n·eps·(1 + k)``
    with k = log2(max(1, ‖A‖₁τ)) the squarings: two evaluations may agree to better than
    either is right); inf once it reaches
    NO_DIGITS (then no route has a correct digit and the difference says nothing)."""
    e = max(ESTIMATE_SAFETY * difference, floor)
    return e if e < NO_DIGITS else np.inf


def _rel(a, b):
    """Relative difference of two values (scalars or vectors), inf if either is not finite."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return np.inf
    return float(np.linalg.norm(a - b)) / max(float(np.linalg.norm(b)), np.finfo(float).tiny)


def assess_energy(A, Q, tau, x0, W, Phi, cond=None, energy=None, norm=None):
    """Accuracy of ``J = x0ᵀWx0`` and ``Φx0`` from the default route, and the value to report.

    Returns ``(J, x1, Accuracy)``. Where the screen passes, the default route's values with
    the screen as their estimate. Otherwise three evaluations — the default V, the stepped
    route on ``τ/(3·2^m)`` (S3) and on ``τ/(5·2^m)`` (S5) — and the rule:

    1. the pair of the three whose J agree best (smallest relative difference d) sets the
       estimate ``e = ESTIMATE_SAFETY · d`` of its first member (V before S3 before S5);
    2. if that member is V, V is reported. If it is S3, V is still reported when it is
       within e of S3 (J and state) and its estimate ``e + |V − S3|/|S3|`` (the triangle
       inequality) stays at or below :data:`FLAG_THRESHOLD` — an accurate default is kept
       (plain Jordan blocks, where the balanced stepped routes are the worse ones), and a
       value never moves by less than its stated accuracy; otherwise S3 is reported
       (``route="stepped"``);
    3. the state at the piece end is reported from the same route, its estimate from the
       same pair's state difference.

    ``energy`` is the ``(A, Q, τ) → (W, Φ)`` function of the default route (the simulator's
    ``output_energy_matrix``, or its compiled twin).
    """
    J = float(x0 @ W @ x0)
    x1 = Phi @ x0
    G = screen(A, tau, cond, norm)
    if G <= CHECK_GATE:
        return J, x1, Accuracy(G, G, "vanloan", "screen", G)
    J3, x3 = stepped_energy(A, Q, tau, x0, energy)
    J5, x5 = stepped_energy(A, Q, tau, x0, energy, base=5)
    values = {"vanloan": (J, x1), "stepped": (J3, x3), "stepped5": (J5, x5)}
    pairs = [("vanloan", "stepped"), ("vanloan", "stepped5"), ("stepped", "stepped5")]
    d = [_rel(values[a][0], values[b][0]) for a, b in pairs]
    best = int(np.argmin(d))                   # ties: the earlier pair (V first)
    first, second = pairs[best]
    n = x0.size
    squarings = np.log2(max(1.0, float(np.abs(A).sum(axis=0).max()) * tau))
    floor = ESTIMATE_SAFETY * n * EPS * (1.0 + squarings)
    eJ = _estimate(d[best], floor)
    ex = _estimate(_rel(values[first][1], values[second][1]), floor)
    route = first
    if first != "vanloan":                     # the stepped pair agrees best
        dJ, dx = _rel(J, values[first][0]), _rel(x1, values[first][1])
        if dJ <= eJ and dx <= ex and eJ + dJ <= FLAG_THRESHOLD:
            route, eJ, ex = "vanloan", eJ + dJ, ex + dx    # the default agrees: kept
    Jr, xr = values[route]
    if not (np.isfinite(Jr) and np.all(np.isfinite(xr))):
        return J, x1, Accuracy(np.inf, np.inf, "vanloan", "three routes", G)
    return Jr, xr, Accuracy(eJ, ex, route, "three routes", G)


_CONDITIONS = {}            # (shape, bytes) of a mode matrix → (cond(V), ‖A‖₁); few loops
CONDITIONS_KEPT = 512       # matrices per process (a chapter's loops: tens)


def mode_screen_data(A):
    """``(cond(V), ‖A‖₁)`` of a mode matrix, computed once per matrix and process (the
    thesis simulates the same loops many times: the eigenvectors are the screen's cost)."""
    key = (A.shape, A.tobytes())
    hit = _CONDITIONS.get(key)
    if hit is None:
        if len(_CONDITIONS) >= CONDITIONS_KEPT:
            _CONDITIONS.clear()
        hit = _CONDITIONS[key] = (condition(A), float(np.abs(A).sum(axis=0).max()))
    return hit


class EnergyRoute:
    """The switched loop's mode pieces, assessed: ``route.piece(A, Q, τ, x)`` gives
    ``(J, x1, Accuracy)`` — the default route's ``output_energy_matrix`` (``energy``) and,
    for modes whose screen fails, the three-evaluation rule of :func:`assess_energy`.

    The screen's data (cond(V), ‖A‖₁) are computed once per mode matrix; only pieces of
    modes that fail it pay for the further evaluations.
    """

    def __init__(self, energy):
        self.energy = energy
        self._data = {}                         # id(A) → (A, cond, norm): A kept alive

    def piece(self, A, Q, tau, x):
        W, Phi = self.energy(A, Q, tau)
        hit = self._data.get(id(A))
        if hit is None:
            hit = self._data[id(A)] = (A,) + mode_screen_data(A)
        _, cond, norm = hit
        G = EPS * cond * max(1.0, norm * tau)
        if G <= CHECK_GATE:                     # the common case, without further calls
            return float(x @ W @ x), Phi @ x, Accuracy(G, G, "vanloan", "screen", G)
        return assess_energy(A, Q, tau, x, W, Phi, cond, self.energy, norm)


SLIDING_KIND = 0          # a piece's kind while sliding (pipeline.control.simulate.SLIDING)
SLIDING_ESTIMATE = 1e-8   # integrated sliding: relative error of J, by its rtol (1e-11) × 1e3


def run_accuracy(pieces):
    """The run's Accuracy from its pieces' (J-weighted; the state: the worst)."""
    total = sum(abs(p.J) for p in pieces) or 1.0
    eJ, ex, routes, hows = 0.0, 0.0, [], []
    for p in pieces:
        acc = getattr(p, "accuracy", None)
        if acc is None:                       # sliding: the integrator's tolerance
            acc = Accuracy(SLIDING_ESTIMATE, SLIDING_ESTIMATE,
                           "ray" if hasattr(p, "direction") else "dop853", "tolerance")
        eJ += abs(p.J) * acc.rel_error_estimate / total
        ex = max(ex, acc.state_error_estimate)
        if acc.route not in routes:
            routes.append(acc.route)
        if acc.how not in hows:
            hows.append(acc.how)
    G = max([getattr(getattr(p, "accuracy", None), "screen", 0.0) for p in pieces] or [0.0])
    return Accuracy(float(eJ), float(ex), "+".join(routes), ", ".join(hows), G)


def check_run(run):
    """Raise SimulationError naming the run for an impossible number in it: a non-finite or
    negative J, a non-finite state, a Filippov weight or a sliding share of the horizon
    outside [0, 1]. (Cheap: a few array operations per run, not per piece.)"""
    name = f"run {run.label!r}" if run.label else "a run"
    pieces = run.pieces
    J = float(sum(p.J for p in pieces))
    X = pieces[0].x0 if len(pieces) == 1 else np.array([p.x0 for p in pieces])
    if not (math.isfinite(J) and np.isfinite(X).all()):
        p = next((p for p in pieces if not (math.isfinite(p.J) and np.isfinite(p.x0).all())),
                 None)
        where = f" (a non-finite state or J on [{p.t0:.6g}, {p.t1:.6g}] s)" if p else ""
        raise SimulationError(f"{name}: J = {J} is not finite{where}")
    if J < 0.0:
        raise SimulationError(f"{name}: J = {J:.6g} < 0, impossible for ∫ y² dt "
                              f"(the propagation lost its accuracy)")
    sliding = 0.0
    for p in pieces:
        if p.kind == SLIDING_KIND:
            sliding += p.t1 - p.t0
            gamma = getattr(getattr(p, "direction", None), "gamma", None)
            if gamma is not None and not 0.0 <= gamma <= 1.0:
                raise SimulationError(f"{name}: Filippov weight {gamma:.6g} outside [0, 1] "
                                      f"on [{p.t0:.6g}, {p.t1:.6g}] s")
    if run.t_end > 0:
        share = sliding / run.t_end
        if not 0.0 <= share <= 1.0 + 1e-12:
            raise SimulationError(f"{name}: sliding share {share:.6g} outside [0, 1]")


def warn_if_flagged(run, stream=None):
    """One line on stderr when the run's estimate exceeds the threshold; True if flagged."""
    acc = run.accuracy
    if acc.flagged:
        print(f"accuracy: {run.label or 'run'}: {acc.describe()} > {FLAG_THRESHOLD:g}",
              file=stream or sys.stderr)
    return acc.flagged
