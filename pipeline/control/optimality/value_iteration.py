"""The numerically optimal switching law: value iteration over a minimum of quadratics.

**Problem.** Loops ``dx/dt = Aᵢx`` (i = 1…N), ``J = ∫₀^∞ yᵀy dt``, σ free but held over
stretches whose lengths are multiples of a step h (sampled switching; as h → 0 its optimum
tends to J*, Filippov sliding being the limit of fast switching).

**Homogeneity.** J*(λx) = λ²J*(x), and the value of the sampled problem is a minimum of
quadratics: ``V(x) = min_{P∈H} xᵀPx``, each P the *exact* cost of one concrete schedule (a
chain of stretches, each one mode for τ, ending in a Hurwitz loop kept for ever). So V lives
on the unit sphere and needs no interpolation: a set of directions only decides which
quadratics to keep.

**Value iteration.** H₀ = {Pᵢ} (each Hurwitz loop kept for ever, ``AᵢᵀPᵢ + PᵢAᵢ = −CᵀC``).
A Bellman step maps a quadratic P to ``Wᵢ(τ) + Φᵢ(τ)ᵀPΦᵢ(τ)`` (mode i for τ, then P), with
``Φᵢ(τ) = e^{Aᵢτ}`` and ``Wᵢ(τ) = ∫₀^τ e^{Aᵢᵀt}CᵀCe^{Aᵢt} dt`` exact (Van Loan), for every
mode i and τ in {h, 2h, 4h, …, 2ᴷh} (the long stretches make the iteration converge in a
few tens of steps instead of T/h; they do not change the fixed point, a stretch of 2τ being
two of τ). Each step maps only the quadratics kept at the previous step (the others' images
were tried before), and keeps an image when it lowers V by more than ``tol`` (relative) at
some direction of the set: a seeded quasi-uniform set on the sphere ``xᵀP̄x = 1`` (P̄ the
loops' mean cost matrix, so the directions are spread where the cost is) and the directions
along the motions from the given x₀. The residual of step k is ``max (V_{k−1} − V_k)/V_k``
over the set; it stops when nothing improves. Nothing is ever removed from H, so the tail of
every kept schedule is in H.

**What V(x₀) is.** An achievable cost (the schedule of the minimising quadratic), so
``J* ≤ V(x₀)`` always, V decreasing with every step; with the certified lower bound it
brackets J*.

**The law** (:class:`DPLaw`): at a decision instant take ``P* = argmin_{P∈H} xᵀPx``, apply its
first stretch (mode i for τ), decide again; a base quadratic Pᵢ keeps loop i for ever. As
``P* = Wᵢ(τ) + ΦᵀP′Φ`` with P′ in H, ``V(x(t+τ)) ≤ V(x(t)) − ∫ₜ^{t+τ} yᵀy``: V is a Lyapunov
value of the law's own motion, so its J over [0, ∞) is at most V(x₀), with equality while it
follows its first plan. :func:`dp_run` simulates it exactly (matrix exponentials).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.control.accuracy import Accuracy
from pipeline.control.optimality.bound import hurwitz_cost_matrices
from pipeline.control.simulate import SLIDING, ModePiece, Run, output_energy_matrix
from pipeline.errors import SwitchingError

__all__ = ["DPLaw", "dp_law", "dp_run", "DPRun", "sphere_directions", "H_STEP", "DIRECTIONS",
           "SEED", "relaxed_modes", "dp_infinite"]

H_STEP = 0.01          # s, the switching step h (the law's time resolution)
DOUBLINGS = 10         # stretches h, 2h, …, 2¹⁰h (≈ 10 s at h = 10 ms)
DIRECTIONS = 12        # directions per state on the sphere (n = 2: 48 angles over π)
SEED = 20              # the seed of the directions for n ≥ 3 (recorded in the law)
EXACT_ESTIMATE = 1e-13  # J of a stretch by Van Loan's exponential: rounding only
TOL = 1e-7             # relative improvement that keeps a new quadratic
MAX_STEPS = 400        # value-iteration steps, at most
MAX_QUADRATICS = 20000 # a runaway store is an error, not a hang
MOTION_POINTS = 16     # directions along each mode's motion from x₀
RELAXED = (0.5,)       # Filippov combinations among the modes (the limit of fast switching)


@dataclass
class DPLaw:
    """A value-iteration law: ``V(x) = min_k xᵀP_k x``; quadratic k's first stretch is
    ``modes[k]`` for ``taus[k]`` (inf: loop kept for ever) followed by ``parents[k]``.

    ``residuals``: one dict per step (step, quadratics, new, residual); ``h``; ``seed``.
    """

    Ps: np.ndarray
    modes: np.ndarray
    taus: np.ndarray
    parents: np.ndarray
    h: float
    residuals: list
    n_directions: int
    seed: int
    mode_info: list         # per mode (a, b, γ): the loop a (γ = 0) or (1 − γ)A_a + γA_b
    _prop: dict = field(default_factory=dict, repr=False)

    def value(self, x):
        """``V(x) = min_k xᵀP_k x``."""
        x = np.asarray(x, float)
        return float(np.min(np.einsum("i,kij,j->k", x, self.Ps, x)))

    def decide(self, x):
        """Index of the minimising quadratic at x (ties: the earliest kept)."""
        x = np.asarray(x, float)
        return int(np.argmin(np.einsum("i,kij,j->k", x, self.Ps, x)))

    @property
    def converged(self):
        return bool(self.residuals) and self.residuals[-1]["new"] == 0

    def describe(self):
        gs = sorted({g for _, _, g in self.mode_info if g > 0})
        relax = (", Filippov combinations γ = " + ", ".join(f"{g:g}" for g in gs)) if gs else ""
        return (f"value iteration over quadratics (h = {self.h * 1e3:g} ms, "
                f"{self.n_directions} directions{relax}; {len(self.Ps)} quadratics, "
                f"{len(self.residuals)} steps)")


def sphere_directions(P_ref, count, seed=SEED):
    """``count`` directions with ``xᵀP_ref x = 1``: for n = 2 evenly spaced angles over
    [0, π) (V(−x) = V(x)), else normalised seeded Gaussian vectors."""
    n = P_ref.shape[0]
    R = np.linalg.cholesky(P_ref).T            # P_ref = RᵀR, x = R⁻¹z with |z| = 1
    if n == 2:
        th = np.pi * np.arange(count) / count
        Z = np.column_stack([np.cos(th), np.sin(th)])
    else:
        Z = np.random.default_rng(seed).normal(size=(count, n))
        Z /= np.linalg.norm(Z, axis=1)[:, None]
    return np.linalg.solve(R, Z.T).T


def _features(X):
    """Rows ``x_i x_j`` (i ≤ j, off-diagonal doubled): ``xᵀPx = features · vech(P)``."""
    n = X.shape[1]
    iu = np.triu_indices(n)
    F = X[:, iu[0]] * X[:, iu[1]]
    F[:, iu[0] != iu[1]] *= 2.0
    return F, iu


def _propagators(As, Q, h, doublings):
    out = {}
    for i, A in enumerate(As):
        W, Phi = output_energy_matrix(A, Q, h)
        for j in range(doublings + 1):
            out[(i, j)] = (W, Phi)
            W, Phi = W + Phi.T @ W @ Phi, Phi @ Phi       # exact doubling of the stretch
    return out


def _reference(As, Ps):
    """The mean of the loops' cost matrices, nudged to positive definite."""
    P = sum(Ps.values()) / len(Ps)
    P = (P + P.T) / 2
    return P + 1e-9 * np.trace(P) / P.shape[0] * np.eye(P.shape[0])


def _motion_directions(As, Ps, x0s, horizon, count):
    """Directions along each Hurwitz loop's motion from each x₀ (where V matters)."""
    from scipy.linalg import expm
    out = []
    for x0 in x0s:
        x0 = np.asarray(x0, float)
        out.append(x0)
        for i in Ps:
            step = expm(As[i] * horizon / count)
            x = x0.copy()
            for _ in range(count):
                x = step @ x
                out.append(x)
    X = np.array(out)
    return X / np.sqrt(np.maximum(np.einsum("ki,ij,kj->k", X, _reference(As, Ps), X), 1e-300))[:, None]


def relaxed_modes(As, relaxed=RELAXED):
    """The loops followed by the Filippov combinations ``(1 − γ)A_a + γA_b`` of every pair
    a < b and γ in ``relaxed``; returns (matrices, [(a, b, γ)] per mode, γ = 0 a loop)."""
    modes = [(i, i, 0.0) for i in range(len(As))]
    modes += [(a, b, float(g)) for a in range(len(As)) for b in range(a + 1, len(As))
              for g in relaxed]
    return [(1 - g) * As[a] + g * As[b] for a, b, g in modes], modes


def dp_law(As, C, x0s=(), horizon=10.0, h=H_STEP, directions=None, seed=SEED, tol=TOL,
           doublings=DOUBLINGS, max_steps=MAX_STEPS, relaxed=RELAXED,
           motion_points=MOTION_POINTS):
    """Value iteration for the optimal sampled switching among the loops ``As``.

    Parameters
    ----------
    As : sequence of (n, n) arrays
        Closed loops (at least one Hurwitz; the others may be used for finite stretches).
    C : (p, n) array
    x0s : sequence of (n,) arrays
        Starts whose motions add directions to the set (the value there is then resolved).
    horizon : float
        How far along those motions (s).
    h : float
        The switching step (s).
    directions : int
        Directions on the sphere (default ``DIRECTIONS`` per state).
    relaxed : sequence of float
        The Filippov combinations γ of every pair of loops added as modes.
    motion_points : int
        Directions per Hurwitz mode along its motion from each x₀ over ``horizon``.

    Returns
    -------
    DPLaw
    """
    loops = [np.asarray(A, float) for A in As]
    As, mode_info = relaxed_modes(loops, relaxed)
    C = np.atleast_2d(np.asarray(C, float))
    Q = C.T @ C
    Ps = hurwitz_cost_matrices(As, C)
    if not Ps:
        raise SwitchingError("value iteration needs at least one Hurwitz loop")
    n = As[0].shape[0]
    count = (2 if n == 2 else 1) * DIRECTIONS * n if directions is None else directions
    X = sphere_directions(_reference(As, Ps), count, seed)
    if len(x0s):
        X = np.vstack([X, _motion_directions(As, Ps, x0s, horizon, motion_points)])
    F, iu = _features(X)
    prop = _propagators(As, Q, h, doublings)
    store = [(P, i, np.inf, -1) for i, P in Ps.items()]
    vech = np.array([P[iu] for P, *_ in store])
    V = (vech @ F.T).min(axis=0)
    frontier, residuals = list(range(len(store))), []
    for step in range(1, max_steps + 1):
        cand, meta = [], []
        for (i, j), (W, Phi) in prop.items():
            Pf = np.array([store[k][0] for k in frontier])
            cand.append(W[None] + np.einsum("ba,kbc,cd->kad", Phi, Pf, Phi))
            meta += [(i, h * 2 ** j, k) for k in frontier]
        cand = np.concatenate(cand)
        vals = cand[:, iu[0], iu[1]] @ F.T                        # (candidates, directions)
        gain = (V[None, :] - vals) / np.maximum(np.abs(V), 1e-300)[None, :]
        best_per_dir = np.argmax(gain, axis=0)
        keep = sorted({int(c) for c, d in zip(best_per_dir, range(F.shape[0]))
                       if gain[c, d] > tol})
        V_old = V
        frontier = []
        for c in keep:
            P = (cand[c] + cand[c].T) / 2
            store.append((P, *meta[c]))
            frontier.append(len(store) - 1)
            V = np.minimum(V, vals[c])
        residuals.append({"step": step, "quadratics": len(store), "new": len(keep),
                          "residual": float(np.max((V_old - V) / np.maximum(V, 1e-300)))})
        if not keep:
            break
        if len(store) > MAX_QUADRATICS:
            raise SwitchingError(f"value iteration kept more than {MAX_QUADRATICS} quadratics")
    return DPLaw(np.array([s[0] for s in store]), np.array([s[1] for s in store]),
                 np.array([s[2] for s in store]), np.array([s[3] for s in store]), h,
                 residuals, F.shape[0], seed, mode_info, {"prop": prop, "As": As, "Q": Q, "Ps": Ps, "C": C})


@dataclass
class DPPiece(ModePiece):
    """A stretch of the value-iteration law: a loop (σ = its number) or a Filippov
    combination of loops a, b (a sliding piece, σ = a + 1 + γ)."""

    level: float = 1.0

    def sigma(self, t):
        return np.full(np.size(t), float(self.level))


@dataclass
class DPRun:
    """The law's motion from x₀: ``J`` over [0, t_end], ``tail`` its Lyapunov bound V(x(t_end))
    (0 when it has settled in a loop kept for ever: then ``J_inf`` is exact), ``run`` a
    :class:`pipeline.control.simulate.Run` of mode pieces, ``decisions`` made."""

    J: float
    J_inf: float
    tail: float
    run: object
    decisions: int
    exact: bool


def dp_run(law, x0, t_end, label="", C=None):
    """Simulate the law exactly from x₀ over [0, t_end] (each stretch ``e^{Aᵢτ}``, its cost
    ``Wᵢ(τ)``); J over [0, ∞) is exact once the law keeps a loop for ever, else J over
    [0, t_end] plus the tail bound ``V(x(t_end))``. A Filippov combination's stretch is a
    sliding piece (σ = 1 + γ between loops 1 and 2), realised by switching fast enough.
    ``C``: measure J on this output instead of the law's own (the motion is the law's)."""
    if C is not None and not np.array_equal(np.atleast_2d(C), law._prop["C"]):
        return _measured_on(dp_run(law, x0, t_end, label), np.atleast_2d(np.asarray(C, float)))
    As, Q, Ps, prop = law._prop["As"], law._prop["Q"], law._prop["Ps"], law._prop["prop"]
    C = law._prop["C"]
    x, t, J, pieces, decisions = np.asarray(x0, float).copy(), 0.0, 0.0, [], 0
    while t < t_end * (1 - 1e-12):
        k = law.decide(x)
        decisions += 1
        i, tau = int(law.modes[k]), float(law.taus[k])
        forever = not np.isfinite(tau)
        if forever or t + tau > t_end:
            tau = t_end - t
            W, Phi = output_energy_matrix(As[i], Q, tau)
        else:
            W, Phi = prop[(i, int(round(np.log2(tau / law.h))))]
        cost = float(x @ W @ x)
        _append(pieces, law.mode_info[i], As[i], t, t + tau, x, cost)
        J += cost
        if forever:                                 # a loop kept for ever: exact to ∞
            return DPRun(J, J - cost + float(x @ Ps[i] @ x), 0.0, _run(pieces, t_end, C, label),
                         decisions, True)
        x, t = Phi @ x, t + tau
    tail = law.value(x)
    return DPRun(J, J + tail, tail, _run(pieces, t_end, C, label), decisions, False)


def dp_infinite(law, x0, t_start, rtol=1e-9, t_max=3000.0):
    """:func:`dp_run` with the horizon doubled from ``t_start`` until the tail bound is below
    ``rtol`` × J (or ``t_max``): J over [0, ∞) to that bracket."""
    T = float(t_start)
    while True:
        r = dp_run(law, x0, T)
        if r.exact or r.tail <= rtol * max(r.J, 1e-300) or T >= t_max:
            return r
        T *= 2


def _measured_on(r, C):
    """The same motion with every piece's J (and the run's) on the output C; the tail bound
    V(x(T)) belongs to the law's own output and is not carried over (NaN)."""
    Q = C.T @ C
    pieces = []
    for p in r.run.pieces:
        W, _ = output_energy_matrix(p.A, Q, p.t1 - p.t0)
        pieces.append(DPPiece(p.kind, p.t0, p.t1, p.x0, float(p.x0 @ W @ p.x0), p.A,
                              p.accuracy, level=p.level))
    J = float(sum(p.J for p in pieces))
    return DPRun(J, float("nan"), float("nan"), _run(pieces, r.run.t_end, C, r.run.label),
                 r.decisions, r.exact)


def _append(pieces, info, A, t0, t1, x, cost):
    """One more stretch; the same mode going on extends the last piece."""
    a, b, g = info
    kind = a + 1 if g == 0 else SLIDING
    if pieces and pieces[-1].kind == kind and pieces[-1].level == (a + 1 + g):
        p = pieces[-1]
        pieces[-1] = DPPiece(kind, p.t0, t1, p.x0, p.J + cost, A, p.accuracy, level=p.level)
        return
    acc = Accuracy(EXACT_ESTIMATE, EXACT_ESTIMATE, "vanloan", "screen")
    pieces.append(DPPiece(kind, t0, t1, x, cost, A, acc, level=a + 1 + g))


def _run(pieces, t_end, C, label):
    return Run(pieces, t_end, C, label)
