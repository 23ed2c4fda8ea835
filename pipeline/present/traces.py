"""What a switched run's recording shows, as plain arrays (:class:`SwitchedTrace`), built
from an exact switched run (:func:`exact_trace`) or from a sampled one
(:func:`sampled_trace`). Every smooth curve is evaluated once on a fine grid and thinned
(:func:`decimate`): the kept samples draw it, by straight lines, to within
:data:`TOLERANCE` of its range at every fine sample, and every switching instant is kept;
σ's changes are exact event times. :mod:`pipeline.present.record` draws these traces.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RECORD_STEP", "FINE_STEP", "TOLERANCE", "SLIDING", "SwitchedTrace", "exact_trace",
           "sampled_trace", "record_grid", "decimate", "running_energy"]

RECORD_STEP = 0.01   # s, sampling of single loops' outputs and of 1 + γ while sliding
FINE_STEP = 2e-3     # s, the grid a switched run's curves are evaluated on before thinning
TOLERANCE = 1e-3     # a thinned curve stays within this fraction of its range (< 1 px)
SLIDING = 0          # segment kind of a sliding motion (pipeline.control.simulate.SLIDING)


@dataclass
class SwitchedTrace:
    """The arrays a switched run's tab shows (no simulator objects: a sampled nonlinear run
    fills it as well as an exact one).

    Attributes
    ----------
    t : array
        Recording grid (the switching instants included).
    y : array, len(t) × k
        Output of the loop of σ = 1 alone, of the loop of σ = 2 alone (NaN after a loop's
        own horizon) and, last (drawn on top), of the switched run.
    labels : list of str
        Names of the k columns of ``y``: loop of σ = 1, loop of σ = 2, ``"switched"``.
    t_energy, energy : array, array (len(t_energy) × k)
        The running ``J(t) = ∫₀ᵗ y² dt`` of the same runs, sampled where it grows.
    changes : tuple of arrays
        ``(times, kinds)``: the start of every stretch of the motion, kind 1, 2 or 0
        (sliding). Consecutive kinds differ: one entry per switch after the first.
    sliding : tuple of arrays
        ``(t, 1 + γ)`` sampled inside the sliding intervals, NaN between two intervals.
    t_states : array
        Grid of the states and ``xᵀSx`` (coarser, the switching instants included).
    X : array, len(t_states) × n
        States of the switched run.
    state_names : list of str
    g : array or None
        ``xᵀSx`` of the switched run on ``t_states``.
    t_end : float
        Horizon.
    energy_title : str
        What the running J integrates (the title of its view).
    output : str or None
        Name of the state that is the output y (its unit labels y and J), if known.
    """

    t: np.ndarray
    y: np.ndarray
    labels: list
    t_energy: np.ndarray
    energy: np.ndarray
    changes: tuple
    sliding: tuple
    t_states: np.ndarray
    X: np.ndarray
    state_names: list
    g: np.ndarray | None
    t_end: float
    energy_title: str = "running J = ∫₀ᵗ y² dt"
    output: str | None = None

    @property
    def n_switches(self):
        return len(self.changes[0]) - 1

    @property
    def sliding_time(self):
        t, kinds = self.changes
        ends = np.append(t[1:], self.t_end)
        return float(np.sum((ends - t)[kinds == SLIDING]))


def record_grid(t_end, extra=(), step=RECORD_STEP):
    """The recording grid of ``[0, t_end]`` with the times ``extra`` merged in."""
    t = np.linspace(0.0, t_end, int(round(t_end / step)) + 1)
    return np.union1d(t, np.asarray(extra, float)) if len(extra) else t


def running_energy(t, y):
    """``∫₀ᵗ y² dt`` on the samples ``t`` (trapezoid)."""
    y2 = np.asarray(y, float) ** 2
    return np.concatenate([[0.0], np.cumsum(np.diff(t) * (y2[1:] + y2[:-1]) / 2)])


def decimate(t, Y, tol=TOLERANCE, keep=(), stride=8):
    """Indices of the samples of ``Y`` (columns on the sorted times ``t``) that draw every
    column, by straight lines between them, to within ``tol`` × its range at every sample.

    Ramer–Douglas–Peucker on all columns at once (a stretch between two kept samples is
    split at its worst sample until none is off by more than its column's tolerance), run
    on every ``stride``-th sample first, then checked at every sample and run again, on
    all samples, in the stretches that miss. The first and last samples, ``keep`` (e.g.
    the switching instants) and the ends of every stretch where a column is NaN (a run
    past its horizon) are always kept.
    """
    t = np.asarray(t, float)
    Y = np.asarray(Y, float).reshape(t.size, -1)
    finite = np.isfinite(Y)
    size = (np.max(np.where(finite, Y, -np.inf), axis=0) -
            np.min(np.where(finite, Y, np.inf), axis=0))      # -inf for an all-NaN column
    scale = 1.0 / (tol * np.where(np.isfinite(size) & (size > 0), size, 1.0))
    edges = np.nonzero(np.any(np.diff(finite, axis=0), axis=1))[0]
    must = np.unique(np.concatenate([[0, t.size - 1], edges, edges + 1,
                                     np.asarray(keep, int)])).astype(int)
    coarse = np.union1d(np.arange(0, t.size, stride), must)
    kept = coarse[_rdp(t[coarse], Y[coarse], scale, np.searchsorted(coarse, must))]
    extra = [a + _rdp(t[a:b + 1], Y[a:b + 1], scale, [0, b - a])
             for a, b in _missed(t, Y, scale, kept)]
    return np.unique(np.concatenate([kept, *extra])).astype(int)


def _rdp(t, Y, scale, must):
    """Ramer–Douglas–Peucker on the samples ``Y`` (errors times ``scale`` must stay ≤ 1)
    between the kept indices ``must`` (sorted, the first and last included)."""
    must = np.asarray(must, int)
    chosen, stack = [must], list(zip(must[:-1], must[1:]))
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        w = (t[a + 1:b] - t[a]) / (t[b] - t[a])
        err = np.abs(Y[a + 1:b] - (Y[a] + w[:, None] * (Y[b] - Y[a]))) * scale
        worst = np.max(np.where(np.isfinite(err), err, 0.0), axis=1)
        k = int(np.argmax(worst))
        if worst[k] > 1.0:
            chosen.append([a + 1 + k])
            stack += [(a, a + 1 + k), (a + 1 + k, b)]
    return np.unique(np.concatenate(chosen)).astype(int)


def _missed(t, Y, scale, kept):
    """``(a, b)`` of the stretches between kept samples where the straight line misses a
    sample by more than its tolerance."""
    seg = np.clip(np.searchsorted(kept, np.arange(t.size), side="right") - 1, 0,
                  kept.size - 2)
    a, b = kept[seg], kept[seg + 1]
    w = (t - t[a]) / (t[b] - t[a])
    err = np.abs(Y - (Y[a] + w[:, None] * (Y[b] - Y[a]))) * scale
    bad = np.unique(seg[np.max(np.where(np.isfinite(err), err, 0.0), axis=1) > 1.0])
    return [(int(kept[i]), int(kept[i + 1])) for i in bad]


def _output_state(C, names):
    """The state name that ``C`` (one row) reads, when it reads exactly one state."""
    C = np.atleast_2d(np.asarray(C, float))
    hit = np.nonzero(C[0])[0]
    if C.shape[0] == 1 and hit.size == 1 and C[0, hit[0]] == 1.0 and hit[0] < len(names):
        return names[hit[0]]
    return None


def exact_trace(resp, loops, S=None, state_names=(), fine_step=FINE_STEP, tol=TOLERANCE):
    """The :class:`SwitchedTrace` of an exact switched run (``pipeline.control.simulate.Run``).

    Parameters
    ----------
    resp : object with ``.run`` (and optionally ``.n_states``)
        The switched response (``pipeline.study.Response``).
    loops : dict
        ``label -> response`` of the loop of σ = 1 and the loop of σ = 2 run alone.
    S : array, optional
        The switching matrix of the rule; ``xᵀSx`` is recorded when given.
    state_names : sequence of str
    fine_step, tol : float
        Every curve is evaluated once on a ``fine_step`` grid with the switching instants
        merged in (the running J is integrated on it, trapezoid), then thinned by
        :func:`decimate` to ``tol`` × its range, every switching instant kept.

    Uses only the run's public API: ``segments()``, ``switch_times``, ``sigma``,
    ``states``, ``outputs``, ``C``, ``t_end``.
    """
    run = resp.run
    segments = run.segments()
    starts = np.array([s[1] for s in segments], float)
    kinds = np.array([s[0] for s in segments], int)
    fine = record_grid(run.t_end, run.switch_times, fine_step)
    at_switch = np.searchsorted(fine, run.switch_times)
    X_all = run.states(fine)          # once: y, J, xᵀSx and the states all come from it
    Y = np.full((fine.size, len(loops) + 1), np.nan)
    uniform = record_grid(run.t_end, (), fine_step)
    for k, r in enumerate(loops.values()):
        # on the uniform grid (the switching instants would cut it into two exponentials
        # each), linear between its samples at the switching instants (≪ the tolerance);
        # a loop alone may run over a shorter horizon than the switched run (unstable)
        on = uniform[uniform <= r.run.t_end]
        inside = fine <= on[-1]
        Y[inside, k] = np.interp(fine[inside], on, r.run.outputs(on)[:, 0])
    Y[:, -1] = X_all @ np.asarray(run.C, float)[0]
    J = np.full(Y.shape, np.nan)
    for k in range(Y.shape[1]):
        ok = np.isfinite(Y[:, k])
        J[ok, k] = running_energy(fine[ok], Y[ok, k])
    X = X_all[:, :getattr(resp, "n_states", 0) or X_all.shape[1]]
    g = None
    if S is not None:
        S = np.asarray(S, float)
        Xs = X_all[:, :S.shape[0]]    # a step disturbance's extra state: S is 0 there
        g = np.einsum("ij,jk,ik->i", Xs, S, Xs)
    names = list(state_names) or [f"x{j + 1}" for j in range(X.shape[1])]
    ky = decimate(fine, Y, tol, at_switch)
    kj = decimate(fine, J, tol, at_switch)
    kx = decimate(fine, X if g is None else np.column_stack([X, g]), tol, at_switch)
    return SwitchedTrace(fine[ky], Y[ky], [*loops, "switched"], fine[kj], J[kj],
                         (starts, kinds), _sliding_samples(run, segments, RECORD_STEP),
                         fine[kx], X[kx], names, None if g is None else g[kx],
                         float(run.t_end), output=_output_state(run.C, names))


def sampled_trace(t, outputs, sigma, X, state_names, S=None, energy_from=0.0,
                  tol=TOLERANCE, output=None):
    """The :class:`SwitchedTrace` of a sampled run (a nonlinear plant under a controller
    that picks its mode at each sample): σ changes only at samples, so its changes are
    exact for that controller. Curves are thinned by :func:`decimate`, keeping every
    sample where σ changes; J is integrated on every sample from ``energy_from`` on (NaN
    before).

    ``outputs``: ``label -> y`` on ``t``, the loops alone first, the switched run last.
    """
    t, sigma, X = np.asarray(t, float), np.asarray(sigma), np.asarray(X, float)
    change = np.concatenate([[0], np.nonzero(np.diff(sigma))[0] + 1])
    Y = np.column_stack([np.asarray(y, float) for y in outputs.values()])
    J = np.full(Y.shape, np.nan)
    k0 = int(np.searchsorted(t, energy_from))
    for k in range(Y.shape[1]):
        J[k0:, k] = running_energy(t[k0:], Y[k0:, k])
    g = None
    if S is not None:
        g = np.einsum("ij,jk,ik->i", X, np.asarray(S, float), X)
    ky, kj = decimate(t, Y, tol, change), decimate(t, J, tol, change)
    kx = decimate(t, X if g is None else np.column_stack([X, g]), tol, change)
    return SwitchedTrace(t[ky], Y[ky], list(outputs), t[kj], J[kj],
                         (t[change], sigma[change].astype(int)), (np.empty(0), np.empty(0)),
                         t[kx], X[kx], list(state_names), None if g is None else g[kx],
                         float(t[-1]), output=output)


def _sliding_samples(run, segments, step, tol=TOLERANCE):
    """``1 + γ`` inside each sliding interval, evaluated on the grid and at the interval's
    two ends and thinned (:func:`decimate`, the ends kept), NaN between intervals (so the
    viewer does not join them)."""
    ts, vs = [], []
    for (kind, a, b) in segments:
        if kind != SLIDING:
            continue
        inside = np.arange(np.ceil(a / step) * step, b, step)
        tt = np.unique(np.concatenate([[a], inside[inside > a], [np.nextafter(b, a)]]))
        if ts:
            ts.append([tt[0]])
            vs.append([np.nan])
        ts.append(tt)
        vs.append(run.sigma(tt))
    if not ts:
        return np.empty(0), np.empty(0)
    t, v = np.concatenate(ts), np.concatenate(vs)
    kept = decimate(t, v, tol)
    return t[kept], v[kept]
