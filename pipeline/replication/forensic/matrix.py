"""Checks of a printed vector or matrix as a whole: truncation instead of rounding, a
non-symmetrized quadratic form, a near-copy of a neighbouring print, and symmetric
partners that disagree.

:func:`truncation` tells whether a print's mismatches are ours truncated rather than
rounded — a printing convention, not a misprint. :func:`non_symmetrized` tests whether
the print Y satisfies Y + Yᵀ = S (or = 2S) with S ours, while Y itself is not symmetric.
:func:`near_copy` counts the strings a matrix repeats from a neighbouring printed matrix;
a copy is not an independent print. :func:`partner_disagreements` lists the printed
symmetric pairs that are two different numbers: the print contradicts itself.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from decimal import ROUND_DOWN, Decimal

import numpy as np

from pipeline.errors import DataError
from pipeline.replication.forensic.changes import single_changes
from pipeline.replication.forensic.digits import _REL, _decimal, _norm, _value, _within

__all__ = ["Truncation", "Relation", "NearCopy", "PartnerDisagreement", "truncation",
           "non_symmetrized", "near_copy", "partner_disagreements"]


@dataclass(frozen=True)
class Truncation:
    """Which entries of a print are ours *truncated* (toward zero) at their printed digits.

    Attributes
    ----------
    not_rounded : tuple of (int, int)
        Positions (0-based) whose print rounding of ours does not give.
    truncated : tuple of (int, int)
        Those of ``not_rounded`` whose print is ours truncated at the printed digits.
    rounded_only : tuple of (int, int)
        Positions rounding reproduces where truncation would print another number —
        evidence against a truncating print.
    evidence : str
    """

    not_rounded: tuple
    truncated: tuple
    rounded_only: tuple
    evidence: str


def _truncates(text, ours, factor):
    d = _decimal(text)
    cut = Decimal(repr(float(ours) / factor)).quantize(Decimal(1).scaleb(d.as_tuple().exponent),
                                                       rounding=ROUND_DOWN)
    return cut == d


def truncation(printed, ours, factor=1.0):
    """Compare rounding and truncation of ours against every entry of a print.

    Parameters
    ----------
    printed : array_like of str
        A printed vector (1 x n) or matrix.
    ours : array_like of float
        Same shape; non-finite entries are skipped.
    factor : float

    Returns
    -------
    Truncation
    """
    grid = np.asarray(printed, dtype=object)
    ours = np.asarray(ours, float)
    if grid.shape != ours.shape:
        raise DataError("", "", f"printed shape {grid.shape} differs from ours {ours.shape}")
    not_rounded, truncated, rounded_only = [], [], []
    for idx, text in np.ndenumerate(grid):
        if not np.isfinite(ours[idx]):
            continue
        v, t = _value(text, factor)
        pos = tuple(int(k) for k in idx)
        cut = _truncates(text, ours[idx], factor)
        if not _within(ours[idx], v, t):
            not_rounded.append(pos)
            if cut:
                truncated.append(pos)
        elif not cut:
            rounded_only.append(pos)
    evidence = (f"{len(truncated)} of the {len(not_rounded)} entries rounding does not "
                f"reproduce are ours truncated at their printed digits; {len(rounded_only)} "
                "entries are rounded where truncation would print another number")
    return Truncation(tuple(not_rounded), tuple(truncated), tuple(rounded_only), evidence)


@dataclass(frozen=True)
class Relation:
    """Does a printed matrix Y satisfy ``Y + Yᵀ = scale · S`` entry by entry?

    ``scale = 1``: Y is a non-symmetrized matrix of the quadratic form xᵀ(S/2)x (its
    diagonal is half of S's); ``scale = 2``: of xᵀSx. The tolerance of pair (i, j) is the
    sum of the half-units of the two printed entries (2 × that of Y(i,i) on the diagonal).

    Attributes
    ----------
    convention : str
    scale : float
    holds : bool
        Every pair i <= j within its tolerance.
    held, pairs : int
        Pairs within tolerance / pairs checked.
    worst_ratio : float
        max |Y(i,j) + Y(j,i) − scale·S(i,j)| / tolerance.
    asymmetric : tuple of (int, int)
        Pairs i < j (0-based) whose two prints disagree beyond their tolerances — the
        independent numbers that make the relation more than "Y = scale·S/2".
    failing : tuple of (int, int)
        Pairs outside tolerance.
    evidence : str
    """

    convention: str
    scale: float
    holds: bool
    held: int
    pairs: int
    worst_ratio: float
    asymmetric: tuple
    failing: tuple
    evidence: str

    @property
    def non_symmetrized(self):
        """The relation holds and the print is not symmetric: Y is non-symmetrized."""
        return self.holds and bool(self.asymmetric)


def _grid_values(printed, factor):
    grid = np.asarray(printed, dtype=object)
    if grid.ndim != 2:
        raise DataError("", "", f"a printed matrix must be 2-D, got shape {grid.shape}")
    vals = np.empty(grid.shape)
    tols = np.empty(grid.shape)
    for idx, text in np.ndenumerate(grid):
        vals[idx], tols[idx] = _value(text, factor)
    return grid, vals, tols


def non_symmetrized(printed, S, factor=1.0):
    """Test both conventions ``Y + Yᵀ = S`` and ``Y + Yᵀ = 2S`` for a printed matrix.

    Parameters
    ----------
    printed : array_like of str
        The printed square matrix Y (strings: their digits give the tolerances).
    S : array_like of float
        Our (symmetric) matrix; its symmetric part is used.
    factor : float
        The printed factor of Y.

    Returns
    -------
    tuple of Relation
        ``scale = 1`` first, then ``scale = 2``.
    """
    grid, Y, T = _grid_values(printed, factor)
    S = np.asarray(S, float)
    if Y.shape != S.shape or Y.shape[0] != Y.shape[1]:
        raise DataError("", "", f"printed shape {Y.shape} and ours {S.shape} must be the "
                                "same square shape")
    S = (S + S.T) / 2
    n = Y.shape[0]
    pairs = [(i, j) for i in range(n) for j in range(i, n)]
    asym = tuple((i, j) for i, j in pairs
                 if i < j and abs(Y[i, j] - Y[j, i]) > (T[i, j] + T[j, i]) * _REL)
    out = []
    for scale, name in ((1.0, "Y + Y' = S"), (2.0, "Y + Y' = 2S")):
        ratio = {(i, j): abs(Y[i, j] + Y[j, i] - scale * S[i, j]) / (T[i, j] + T[j, i])
                 for i, j in pairs}
        failing = tuple(p for p in pairs if ratio[p] > _REL)
        held = len(pairs) - len(failing)
        worst = max(ratio.values())
        evidence = (f"{name}: {held} of {len(pairs)} pairs i<=j within the summed half-units"
                    f" of the two printed entries (worst {worst:.3g} x tolerance); "
                    f"{len(asym)} off-diagonal pair(s) printed asymmetric")
        if failing:
            evidence += "; fails at " + ", ".join(f"({i + 1},{j + 1})" for i, j in failing)
        out.append(Relation(name, scale, not failing, held, len(pairs), worst, asym,
                            failing, evidence))
    return tuple(out)


@dataclass(frozen=True)
class NearCopy:
    """How many entries of a printed matrix repeat a neighbouring printed matrix's strings.

    Attributes
    ----------
    equal, of : int
        Entries printed with the same string / all entries.
    equal_nonzero, nonzero : int
        The same, counting only entries whose print is not zero (zeros agree trivially).
    positions : tuple of (int, int)
        0-based positions of the equal non-zero entries.
    is_near_copy : bool
        ``equal_nonzero >= max(2, ceil(nonzero / 2))``.
    evidence : str
    """

    equal: int
    of: int
    equal_nonzero: int
    nonzero: int
    positions: tuple
    is_near_copy: bool
    evidence: str


def near_copy(printed, neighbour_printed):
    """Compare two printed matrices string by string (same shape).

    Parameters
    ----------
    printed, neighbour_printed : array_like of str

    Returns
    -------
    NearCopy
    """
    a = np.asarray(printed, dtype=object)
    b = np.asarray(neighbour_printed, dtype=object)
    if a.shape != b.shape:
        raise DataError("", "", f"shapes {a.shape} and {b.shape} differ")
    equal, positions, nonzero = 0, [], 0
    for idx, text in np.ndenumerate(a):
        same = _norm(text) == _norm(b[idx])
        equal += same
        if _decimal(text) != 0:
            nonzero += 1
            if same:
                positions.append(tuple(int(k) for k in idx))
    flag = len(positions) >= max(2, math.ceil(nonzero / 2))
    evidence = (f"{equal} of {a.size} entries printed with the same strings "
                f"({len(positions)} of {nonzero} non-zero ones)")
    return NearCopy(equal, a.size, len(positions), nonzero, tuple(positions), flag, evidence)


@dataclass(frozen=True)
class PartnerDisagreement:
    """A printed entry (i, j) whose printed symmetric partner (j, i) is another number.

    Attributes
    ----------
    i, j : int
        0-based, i < j.
    text_ij, text_ji : str
    links_ij : tuple of Change
        Single changes of the (i, j) print that give the (j, i) print's value.
    links_ji : tuple of Change
        Single changes of the (j, i) print that give the (i, j) print's value.
    """

    i: int
    j: int
    text_ij: str
    text_ji: str
    links_ij: tuple
    links_ji: tuple


def _links(text, other):
    target = _decimal(other)
    return tuple(c for c in single_changes(text) if _decimal(c.text) == target)


def partner_disagreements(printed, factor=1.0):
    """The entries of a printed (should-be-symmetric) matrix that disagree with their
    printed symmetric partner beyond both tolerances.

    Parameters
    ----------
    printed : array_like of str
        A square printed matrix.
    factor : float

    Returns
    -------
    list of PartnerDisagreement
    """
    grid, Y, T = _grid_values(printed, factor)
    n = Y.shape[0]
    if Y.shape != (n, n):
        raise DataError("", "", f"a symmetric partner needs a square matrix, got {Y.shape}")
    return [PartnerDisagreement(i, j, _norm(grid[i, j]), _norm(grid[j, i]),
                                _links(grid[i, j], grid[j, i]), _links(grid[j, i], grid[i, j]))
            for i in range(n) for j in range(i + 1, n)
            if abs(Y[i, j] - Y[j, i]) > (T[i, j] + T[j, i]) * _REL]


def _disagreement_text(d):
    links = d.links_ij or d.links_ji
    link = f" ({links[0].kind}: {links[0].description})" if links else ""
    return f"({d.i + 1},{d.j + 1}) '{d.text_ij}' vs ({d.j + 1},{d.i + 1}) '{d.text_ji}'{link}"
