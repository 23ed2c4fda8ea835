"""What a switched run's tab shows, as plain arrays (:class:`SwitchedTrace`), built from an
exact switched run (:func:`exact_trace`) or from a sampled one (:func:`sampled_trace`), on
the recording grids (:func:`record_grid`); the running J is kept only where it grows
(:func:`energy_samples`). :mod:`pipeline.present.record` draws these traces.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RECORD_STEP", "STATE_STEP", "ENERGY_STEP", "ENERGY_LEVELS", "SLIDING",
           "SwitchedTrace", "exact_trace", "sampled_trace", "record_grid", "energy_samples",
           "running_energy"]

RECORD_STEP = 0.01   # s, sampling of the recorded trajectories
STATE_STEP = 0.02    # s, sampling of the recorded states and xᵀSx (switching instants added)
ENERGY_STEP = 0.25   # s, longest gap between two recorded samples of the running J
ENERGY_LEVELS = 200  # J is recorded each time it has grown by 1/200 of its final value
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


def exact_trace(resp, loops, S=None, state_names=(), step=RECORD_STEP,
                state_step=STATE_STEP, energy_step=ENERGY_STEP, fine_step=RECORD_STEP / 10):
    """The :class:`SwitchedTrace` of an exact switched run (``pipeline.control.simulate.Run``).

    Parameters
    ----------
    resp : object with ``.run`` (and optionally ``.states(t)``)
        The switched response (``pipeline.study.Response``).
    loops : dict
        ``label -> response`` of the loop of σ = 1 and the loop of σ = 2 run alone.
    S : array, optional
        The switching matrix of the rule; ``xᵀSx`` is recorded when given.
    state_names : sequence of str
    step, state_step : float
        Recording steps of the outputs and of the states and ``xᵀSx``; every switching
        instant is added to both grids.
    energy_step, fine_step : float
        The running J is integrated (trapezoid) on a ``fine_step`` grid with the
        switching instants, and recorded where it has grown by 1/:data:`ENERGY_LEVELS` of
        its final value, and at least every ``energy_step`` (:func:`energy_samples`).

    Uses only the run's public API: ``segments()``, ``switch_times``, ``sigma``,
    ``states``, ``outputs``, ``t_end``.
    """
    run = resp.run
    segments = run.segments()
    starts = np.array([s[1] for s in segments], float)
    kinds = np.array([s[0] for s in segments], int)
    t = record_grid(run.t_end, run.switch_times, step)
    fine = record_grid(run.t_end, run.switch_times, fine_step)
    runs = {**loops, "switched": resp}
    Y = np.full((t.size, len(runs)), np.nan)
    J = np.full((fine.size, len(runs)), np.nan)
    for k, r in enumerate(runs.values()):
        # a loop alone may run over a shorter horizon than the switched run (an unstable one)
        end = r.run.t_end
        Y[t <= end, k] = r.run.outputs(t[t <= end])[:, 0]
        J[fine <= end, k] = running_energy(fine[fine <= end],
                                           r.run.outputs(fine[fine <= end])[:, 0])
    keep = energy_samples(fine, J, energy_step)
    t_x = record_grid(run.t_end, run.switch_times, state_step)
    X = resp.states(t_x) if hasattr(resp, "states") else run.states(t_x)
    g = None
    if S is not None:
        S = np.asarray(S, float)
        Xs = run.states(t_x)[:, :S.shape[0]]    # a step disturbance's extra state: S is 0 there
        g = np.einsum("ij,jk,ik->i", Xs, S, Xs)
    names = list(state_names) or [f"x{j + 1}" for j in range(X.shape[1])]
    return SwitchedTrace(t, Y, list(runs), fine[keep], J[keep], (starts, kinds),
                         _sliding_samples(run, segments, step), t_x, X, names, g,
                         float(run.t_end))


def sampled_trace(t, outputs, sigma, X, state_names, S=None, energy_from=0.0,
                  step=RECORD_STEP):
    """The :class:`SwitchedTrace` of a sampled run (a nonlinear plant under a controller
    that picks its mode at each sample): σ changes only at samples, so its changes are
    exact for that controller. Curves are thinned to ``step``, keeping every sample where σ
    changes; J is integrated on every sample from ``energy_from`` on (NaN before).

    ``outputs``: ``label -> y`` on ``t``, the loops alone first, the switched run last.
    """
    t, sigma, X = np.asarray(t, float), np.asarray(sigma), np.asarray(X, float)
    change = np.concatenate([[0], np.nonzero(np.diff(sigma))[0] + 1])
    every = max(1, int(round(step / np.median(np.diff(t)))))
    keep = np.union1d(np.arange(0, t.size, every), np.append(change, t.size - 1))
    Y = np.column_stack([np.asarray(y, float) for y in outputs.values()])
    J = np.full(Y.shape, np.nan)
    k0 = int(np.searchsorted(t, energy_from))
    for k in range(Y.shape[1]):
        J[k0:, k] = running_energy(t[k0:], Y[k0:, k])
    g = None
    if S is not None:
        g = np.einsum("ij,jk,ik->i", X[keep], np.asarray(S, float), X[keep])
    return SwitchedTrace(t[keep], Y[keep], list(outputs), t[keep], J[keep],
                         (t[change], sigma[change].astype(int)), (np.empty(0), np.empty(0)),
                         t[keep], X[keep], list(state_names), g, float(t[-1]))


def energy_samples(t, J, longest=ENERGY_STEP, levels=ENERGY_LEVELS):
    """Indices of the samples of the running J (columns of ``J`` on ``t``, NaN past a
    run's end) worth recording: J is monotone, so a sample each time a column has grown by
    ``1/levels`` of its final value, at least one every ``longest`` s, and each column's
    last sample draw it to within ``1/levels``."""
    keep = [np.array([0, t.size - 1]),
            np.searchsorted(t, np.arange(0.0, t[-1], longest))]
    for col in J.T:
        finite = np.nonzero(np.isfinite(col))[0]
        if finite.size == 0:
            continue
        last = finite[-1]
        keep.append([last])
        if col[last] > 0:
            level = np.floor(col[:last + 1] * levels / col[last])
            keep.append(np.nonzero(np.diff(level))[0] + 1)
    return np.unique(np.concatenate(keep).astype(int))


def _sliding_samples(run, segments, step):
    """``1 + γ`` on the grid inside each sliding interval and at its two ends, NaN between
    intervals (so the viewer does not join them)."""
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
    return np.concatenate(ts), np.concatenate(vs)
