"""What a printed result implies about the inputs it was computed from (forensics).

Two tools for the hard cases of the comparison, where a printed number is not reproduced:

* :func:`implied_gain_change` — Algorithm II's switching matrix is linear in the gain
  difference of the two loops: with ``A2 = A1 − B ΔK`` and ``A1ᵀT0 + T0A1 = −CᵀC``,
  ``S = −(A2ᵀT0 + T0A2 + CᵀC) = T0BΔK + ΔKᵀBᵀT0``. Given a printed S and a master loop we
  trust, least squares gives the ``ΔK`` (hence the alternate gain) the print implies; the
  residual says whether the print has this structure at all (it does when the residual is
  of the order of the print's rounding).
* :func:`closest_in_box` — the closest a computation gets to a printed vector when its
  inputs move within their own printed rounding (is a mismatch explained by rounded data?).

Nothing here produces a value of ours for the comparison; these are readings and evidence.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

__all__ = ["ImpliedGain", "implied_gain_change", "BoxFit", "closest_in_box",
           "matlab_display"]


@dataclass
class ImpliedGain:
    """Result of :func:`implied_gain_change`.

    Attributes
    ----------
    dK : ndarray (m, n)
        Gain difference ``K2 − K1`` (``A2 = A1 − B dK``).
    fitted : ndarray (n, n)
        ``T0 B dK + dKᵀ Bᵀ T0``, the switching matrix this ``dK`` gives.
    residual : float
        ``max |fitted − S|``.
    """

    dK: np.ndarray
    fitted: np.ndarray
    residual: float


def implied_gain_change(S, T0, B, tol=None):
    """The gain change ``dK`` a switching matrix implies, given the master's Gramian.

    Parameters
    ----------
    S : array_like (n, n)
        Switching matrix (as printed).
    T0 : array_like (n, n)
        Output Gramian of the master loop A1 (``pipeline.control.switching.output_gramian``).
    B : array_like (n, m)
        Input matrix through which the two loops differ.
    tol : array_like (n, n), optional
        Each entry's printed precision: the fit then minimizes ``Σ ((fitted − S) / tol)²``,
        so an entry printed to 4 decimals counts as much as one printed to 1.

    Returns
    -------
    ImpliedGain
        Least-squares ``dK`` over all n² entries of S.
    """
    S, T0, B = np.asarray(S, float), np.asarray(T0, float), np.atleast_2d(B)
    w = 1.0 / np.broadcast_to(np.asarray(1.0 if tol is None else tol, float), S.shape).ravel()
    n, m = B.shape
    U = T0 @ B                                        # S = U dK + dKᵀ Uᵀ
    design = np.empty((n * n, m * n))
    for a in range(m):
        for k in range(n):
            E = np.zeros((m, n))
            E[a, k] = 1.0
            design[:, a * n + k] = (U @ E + E.T @ U.T).ravel()
    coef = np.linalg.lstsq(design * w[:, None], S.ravel() * w, rcond=None)[0]
    dK = coef.reshape(m, n)
    fitted = U @ dK + dK.T @ U.T
    return ImpliedGain(dK, fitted, float(np.abs(fitted - S).max()))


@dataclass
class BoxFit:
    """Result of :func:`closest_in_box`: the inputs found, their output, and the worst
    ``|output − target| / tol`` (≤ 1 means every entry reproduced)."""

    x: np.ndarray
    value: np.ndarray
    worst: float


def closest_in_box(f, center, half_width, target, tol, starts=20, seed=0):
    """Minimize ``‖(f(x) − target) / tol‖`` for ``x`` within ``center ± half_width``.

    Bounded least squares from the centre and from ``starts`` seeded random points in the
    box (``numpy.random.default_rng(seed)``), so the result is deterministic. Entries with
    ``half_width == 0`` are held fixed.
    """
    center = np.asarray(center, float)
    half = np.asarray(half_width, float)
    target, tol = np.asarray(target, float), np.asarray(tol, float)
    free = half > 0
    lo, hi = center[free] - half[free], center[free] + half[free]

    def full(z):
        x = center.copy()
        x[free] = z
        return x

    def resid(z):
        return (np.asarray(f(full(z)), float) - target) / tol

    rng = np.random.default_rng(seed)
    tries = [center[free]] + [lo + (hi - lo) * rng.random(lo.size) for _ in range(starts)]
    best = None
    for z0 in tries:
        r = least_squares(resid, z0, bounds=(lo, hi))
        if best is None or r.cost < best.cost:
            best = r
    x = full(best.x)
    value = np.asarray(f(x), float)
    return BoxFit(x, value, float(np.abs((value - target) / tol).max()))


def matlab_display(v, decimals=4):
    """``v`` as MATLAB's ``format short`` shows a vector: one common factor ``10^e``
    (e from the largest entry, shown for ``e ≥ 3``), every entry rounded to ``decimals``
    decimals of that factor, then multiplied back out."""
    v = np.asarray(v, float)
    big = np.abs(v).max()
    e = int(np.floor(np.log10(big))) if big > 0 else 0
    scale = 10.0 ** e if e >= 3 else 1.0
    return np.round(v / scale, decimals) * scale
