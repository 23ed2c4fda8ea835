"""Forensic misprint search: which single typesetting change of a printed number makes
ours reproduce it, and which *second, independent printed number* confirms that change.

A comparison row that ``differs`` (see :mod:`pipeline.replication.compare`) may be a misprint. This
module tries, for every such row, each single change a typesetter (or a copy by hand)
makes to a number string, and keeps the changes under which ours reproduces the changed
print — by the same rule as :func:`pipeline.replication.compare.row`: within half a unit of the last
digit of the *changed* text, times the entry's printed factor.

Single changes (:data:`KINDS`; each names the error that turned the true text into the
print, and the candidate is the true text):

``transposition``
    two adjacent digits swapped (``0.1324`` printed for ``0.1234``); digits on the two
    sides of the decimal point are not adjacent.
``minus-lost`` / ``minus-added``
    the minus sign dropped / a spurious minus sign.
``digit-lost``
    a digit 1-9 dropped anywhere (the candidate inserts it).
``digit-doubled``
    a digit 1-9 typed twice (the candidate removes one of an equal adjacent pair).
``zero-lost`` / ``zero-added``
    a zero dropped / a spurious zero, anywhere, also right after the decimal point
    (``0.523`` printed for ``0.0523``).
``point-moved``
    the decimal point one place off, either way (an integer's implicit point moves left).
``factor-lost``
    a ``× 10^k`` lost, k = ±1 … ±6, and the inverse of the entry's printed power-of-ten
    factor (the printed factor does not apply).

Not tried, on purpose: replacing a digit by another digit. With nine replacements per
digit, the last digit alone fits almost any nearby value, so such a fit is no evidence.
A change that leaves the value unchanged (a trailing zero) is not tried either: it only
widens the tolerance. Candidates with the same value and precision are tried once (the
first kind in :data:`KINDS` names it), so ``tried`` counts distinct candidates.

Chance fits. With 50-100 candidates per number some fit by chance. Per row the search
reports ``tried`` (distinct candidates) and ``chance`` (:func:`chance_of_fit`: the share
of values as far off as ours that some candidate would "explain"); summed over rows it is
the number of rows chance alone would fit (:func:`fit_summary`). A fit is *weak* when its
changed text keeps fewer significant digits than the print (the change removed digits, so
it fits only under a coarser tolerance), or fewer than :data:`MIN_SIG_DIGITS`.

Confirmation (the rule of issue 14). Only a second, independent printed number can make a
fit an erratum:

* the **symmetric partner** — entry (j, i) of a matrix that is symmetric by construction
  (ours is symmetric) — is a second typesetting of the same number;
* the **same quantity printed elsewhere** (:class:`SameQuantity`, declared from the text,
  e.g. Kβ of §4.5 and K1 of §4.6; :data:`THESIS_SAME_QUANTITY`).

Such a print *confirms* a fit when it agrees (at the coarser of the two precisions) with
the changed text and not with the print, and *contradicts* it when it agrees with the
print and not with the changed text, or is the very same string — the misprint would
then be needed twice. ``suggested_verdict`` is ``erratum`` only for a confirmed,
uncontradicted, not weak explanation; a lone fit stays ``differs``.

Matrix checks, each also a kind of finding line in :func:`search`:

``partner-disagrees`` / ``elsewhere-disagrees``
    the printed symmetric partner (:func:`partner_disagreements`) / the same quantity
    printed elsewhere is another number: the print contradicts itself; confirmed when ours
    reproduces that second print (weak when it has fewer than :data:`MIN_SIG_DIGITS`
    significant digits).
``non-symmetrized``
    the print Y satisfies Y + Yᵀ = S (or = 2S) with S ours, while Y itself is not
    symmetric (:func:`non_symmetrized`); confirmed by the asymmetric printed pairs,
    independent numbers that the relation ties to ours.
``near-copy``
    the matrix repeats most strings of a neighbouring printed matrix (:func:`near_copy`);
    a copy is not an independent print, so this explains a print but confirms nothing.

:func:`truncation` (in :func:`matrix_checks`) tells whether a print's mismatches are ours
truncated rather than rounded — a printing convention, not a misprint.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from decimal import ROUND_DOWN, Decimal, InvalidOperation
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.replication.compare import parse_factor, parse_printed
from pipeline.errors import DataError, OutputError

__all__ = ["annotate", "KINDS", "MATRIX_KINDS", "MIN_SIG_DIGITS", "FACTOR_POWERS", "FINDING_COLUMNS",
           "MATRIX_COLUMNS", "SUMMARY_COLUMNS", "THESIS_SAME_QUANTITY", "Change", "Match",
           "Relation", "NearCopy", "PartnerDisagreement", "Truncation", "SameQuantity",
           "single_changes", "explain_number", "sig_digits", "chance_of_fit", "truncation",
           "non_symmetrized", "near_copy", "partner_disagreements", "load_printed", "search",
           "matrix_checks", "fit_summary", "chapter_same_quantity", "chapter_search",
           "write_findings", "write_chapter_findings"]

KINDS = ("transposition", "minus-lost", "minus-added", "digit-lost", "digit-doubled",
         "zero-lost", "zero-added", "point-moved", "factor-lost")
# the other kinds of finding lines: matrix-level explanations, then "none" (nothing
# explains the row) and "reproduced" (a row compared under its factor_reading)
MATRIX_KINDS = ("partner-disagrees", "elsewhere-disagrees", "non-symmetrized", "near-copy")
MIN_SIG_DIGITS = 2          # a changed text with fewer significant digits fits by chance
FACTOR_POWERS = (1, 2, 3, 4, 5, 6, -1, -2, -3, -4, -5, -6)
FINDING_COLUMNS = ["id", "kind", "description", "changed_print", "value", "tolerance",
                   "tried", "chance", "weak", "confirmed_by", "contradicted_by",
                   "suggested_verdict", "evidence"]
MATRIX_COLUMNS = ["matrix", "check", "holds", "count", "of", "worst_ratio", "evidence"]
SUMMARY_COLUMNS = ["rows", "rows_with_fit", "expected_by_chance", "weak_fits", "contradicted",
                   "confirmed", "matrix_explained", "suggested_errata"]
FLOAT_FORMAT = "%.10g"      # as pipeline.present.artifacts.CSV_FLOAT (not imported: it pulls matplotlib)
_REL = 1 + 1e-9             # the slack of compare.row
_SYMMETRY_RTOL = 1e-8       # ours counts as symmetric (the CSV keeps 10 digits)
_BODY = re.compile(r"(?:\d+\.?\d*|\.\d+)")
_ROW_ID = re.compile(r"^(?P<base>.*)\[(?P<i>\d+)(?:,(?P<j>\d+))?\]$")


# ---------------------------------------------------------------- single numbers

@dataclass(frozen=True)
class Change:
    """One single typesetting change: ``text`` is the candidate true text of the print.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    description : str
        What the typesetting did, e.g. ``"digits '23' printed as '32'"``.
    text : str
        The number string before the change (what ours is compared with).
    """

    kind: str
    description: str
    text: str


@dataclass(frozen=True)
class Match:
    """A change under which ours reproduces the changed print.

    Attributes
    ----------
    change : Change
    value, tolerance : float
        The changed text's value and half-unit tolerance, times the printed factor.
    sig_digits : int
        Significant digits of the changed text.
    weak : bool
        True when the changed text keeps fewer significant digits than the print, or
        fewer than :data:`MIN_SIG_DIGITS` (module docstring).
    """

    change: Change
    value: float
    tolerance: float
    sig_digits: int
    weak: bool


def _split(printed):
    """``(sign, body)`` of a printed number string; a one-line error otherwise."""
    s = str(printed).strip().replace("−", "-")
    sign, body = (s[0], s[1:]) if s[:1] in "+-" else ("", s)
    if not _BODY.fullmatch(body):
        raise DataError("", "", f"not a printed number: {printed!r}")
    return sign, body


def _decimal(text):
    try:
        return Decimal(str(text).strip().replace("−", "-"))
    except InvalidOperation:
        raise DataError("", "", f"not a printed number: {text!r}") from None


def sig_digits(text):
    """Significant digits of a number string: from its first non-zero digit to its last
    printed digit (``"0.0000"`` has none, ``"0.0120"`` three, ``"300"`` three)."""
    digits = _decimal(text).as_tuple().digits
    nonzero = [k for k, d in enumerate(digits) if d]
    return len(digits) - nonzero[0] if nonzero else 0


def _where(sign, body, pos):
    if pos == 0:
        return "at the start"
    return "at the end" if pos == len(body) else f"after '{sign}{body[:pos]}'"


def _candidates(sign, body, factor):
    """Every single change of ``sign + body`` (duplicates and no-ops not yet removed)."""
    for k in range(len(body) - 1):
        a, b = body[k], body[k + 1]
        if a.isdigit() and b.isdigit() and a != b:
            yield Change("transposition", f"digits '{b}{a}' printed as '{a}{b}'",
                         sign + body[:k] + b + a + body[k + 2:])
    if sign != "-":
        yield Change("minus-lost", "minus sign lost", "-" + body)
    else:
        yield Change("minus-added", "spurious minus sign", body)
    for pos in range(len(body) + 1):
        for d in "123456789":
            yield Change("digit-lost", f"digit {d} lost {_where(sign, body, pos)}",
                         sign + body[:pos] + d + body[pos:])
    for k in range(len(body) - 1):
        if body[k] == body[k + 1] and body[k] in "123456789":
            yield Change("digit-doubled", f"digit {body[k]} doubled {_where(sign, body, k)}",
                         sign + body[:k] + body[k + 1:])
    for pos in range(len(body) + 1):
        yield Change("zero-lost", f"zero lost {_where(sign, body, pos)}",
                     sign + body[:pos] + "0" + body[pos:])
    for k, ch in enumerate(body):
        if ch == "0":
            yield Change("zero-added", f"spurious zero {_where(sign, body, k)}",
                         sign + body[:k] + body[k + 1:])
    yield from _point_moves(sign, body)
    powers = list(FACTOR_POWERS)
    printed_power = _power_of_ten(factor)
    if printed_power and -printed_power not in powers:
        powers.append(-printed_power)
    for k in powers:
        what = (f"printed factor {factor:g} does not apply"
                if printed_power and k == -printed_power else f"factor 10^{k} lost")
        yield Change("factor-lost", f"{what} (value x 10^{k})", f"{sign}{body}e{k:+d}")


def _point_moves(sign, body):
    digits = body.replace(".", "")
    p = body.index(".") if "." in body else len(body)
    if p > 0:                                   # true point one place left of the print's
        yield Change("point-moved", "decimal point printed one place right",
                     sign + digits[:p - 1] + "." + digits[p - 1:])
    if "." in body and p < len(digits):         # true point one place right
        text = digits[:p + 1] + "." + digits[p + 1:]
        yield Change("point-moved", "decimal point printed one place left",
                     sign + text.rstrip("."))


def _power_of_ten(factor):
    """k when ``factor`` is 10^k with k != 0, else None."""
    if factor <= 0:
        return None
    k = round(math.log10(factor))
    return k if k and math.isclose(factor, 10.0 ** k, rel_tol=1e-12) else None


def single_changes(printed, factor=1.0):
    """Every distinct single typesetting change of a printed number string.

    Parameters
    ----------
    printed : str
        The number as printed (``"-0.1234"``, ``".8227"``, ``"300"``).
    factor : float
        The entry's printed factor; if a power of ten, its inverse is also tried as a
        ``factor-lost`` change (the printed factor does not apply).

    Returns
    -------
    list of Change
        In :data:`KINDS` order; a candidate with the print's value is left out, and of
        candidates with equal value and precision only the first is kept.
    """
    sign, body = _split(printed)
    original = _decimal(printed)
    seen, out = set(), []
    for change in _candidates(sign, body, factor):
        d = _decimal(change.text)
        key = (d.normalize(), d.as_tuple().exponent)
        if d == original or key in seen:
            continue
        seen.add(key)
        out.append(change)
    return out


def _within(ours, value, tol):
    return abs(float(ours) - value) <= tol * _REL


def _value(text, factor):
    value, tol = parse_printed(text)
    return value * factor, tol * factor


def explain_number(printed, ours, factor=1.0):
    """The single changes of ``printed`` under which ``ours`` reproduces the print.

    Parameters
    ----------
    printed : str
        The number as printed.
    ours : float
        Our value (same units as ``printed × factor``).
    factor : float
        The printed factor.

    Returns
    -------
    list of Match
        Empty when no single change explains the print (or ``ours`` is not finite).
    """
    if ours is None or not np.isfinite(ours):
        return []
    s0 = sig_digits(printed)
    out = []
    for change in single_changes(printed, factor):
        value, tol = _value(change.text, factor)
        if _within(ours, value, tol):
            s = sig_digits(change.text)
            out.append(Match(change, value, tol, s, s < s0 or s < MIN_SIG_DIGITS))
    return out


def chance_of_fit(printed, ours, factor=1.0):
    """How likely some single change fits by coincidence, for a value as far off as ours.

    The fraction of the values within twice |ours − print| of the print (outside the
    print's own tolerance, where a value would be reproduced) that some single change of
    the print reproduces: the union of the candidates' tolerance intervals over that
    window. Near 1, any value that far off has an "explanation"; near 0, a fit is unlikely
    to be a coincidence.

    Parameters
    ----------
    printed : str
    ours : float
    factor : float

    Returns
    -------
    float
        In [0, 1]; NaN when ours reproduces the print or is not finite.
    """
    p, t = _value(printed, factor)
    if ours is None or not np.isfinite(ours) or abs(ours - p) <= t * _REL:
        return float("nan")
    d = abs(float(ours) - p)
    merged = []
    for a, b in sorted((v - tc, v + tc) for v, tc in
                       (_value(c.text, factor) for c in single_changes(printed, factor))):
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    window = ((p - 2 * d, p - t), (p + t, p + 2 * d))
    covered = sum(max(0.0, min(b, hi) - max(a, lo)) for lo, hi in window for a, b in merged)
    return covered / (4 * d - 2 * t)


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


# ---------------------------------------------------------------- matrix checks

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


def _norm(text):
    return str(text).strip().replace("−", "-")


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


# ---------------------------------------------------------------- the search

@dataclass(frozen=True)
class SameQuantity:
    """Two printed entries the text says are the same quantity (same shape, same units).

    Attributes
    ----------
    id : str
        An entry of the searched chapter.
    other_id : str
        The other entry (in another chapter: e.g. ``"chapter6:T6.7/deltaE/normal"``).
    evidence : str
        Where the text says so.
    other_entry : dict, optional
        The other printed entry when it is not among the searched chapter's entries.
    """

    id: str
    other_id: str
    evidence: str
    other_entry: dict | None = None


def load_printed(path):
    """``{id: entry}`` of every entry with an ``id`` in a printed-value TOML file, in file
    order (the order neighbours are taken in)."""
    from pipeline.io.values import read_toml# lazy: model pulls in the control stack
    out = {}
    for section, value in read_toml(path).items():
        if isinstance(value, list):
            for entry in value:
                if isinstance(entry, dict) and "id" in entry:
                    if entry["id"] in out:
                        raise DataError(path, f"{section}.{entry['id']}", "duplicate id")
                    out[entry["id"]] = entry
    return out


def _grid(entry, key="printed"):
    """The printed strings of an entry as a list of rows (a scalar is 1 x 1, a vector 1 x n)."""
    value = entry[key]
    if isinstance(value, str):
        return [[value]]
    if all(isinstance(v, str) for v in value):
        return [list(value)]
    return [list(r) for r in value]


@dataclass(frozen=True)
class _Cell:
    row_id: str
    base: str                   # row id without the index: entry id (+ "/imag")
    entry_id: str
    key: str
    pos: tuple                  # 0-based (i, j) in the entry's grid
    text: str
    factor: float


def _parse_row_id(row_id):
    m = _ROW_ID.match(row_id)
    if not m:
        return row_id, None
    i, j = int(m["i"]), m["j"]
    return m["base"], ((i - 1, int(j) - 1) if j is not None else (None, i - 1))


def _resolve(row_id, entries, thesis=None, tolerance=None):
    """The printed cell of a comparison row; with the row's ``thesis`` and ``tolerance``
    (printed value and half-unit times factor), the factor it was compared under: the
    entry's ``factor``, else its ``factor_reading`` (see
    :meth:`pipeline.replication.compare.Ledger.compare_matrix`)."""
    base, idx = _parse_row_id(row_id)
    if base in entries:
        entry_id, key = base, "printed"
    elif base.endswith("/imag") and base[:-5] in entries:
        entry_id, key = base[:-5], "imag"
    else:
        raise DataError("", row_id, "no printed entry has this comparison row's id")
    grid = _grid(entries[entry_id], key)
    if idx is None:
        pos = (0, 0)
    elif idx[0] is None:
        if len(grid) != 1:
            raise DataError("", row_id, f"a 1-D index into a {len(grid)}-row printed entry")
        pos = (0, idx[1])
    else:
        pos = idx
    try:
        text = grid[pos[0]][pos[1]]
    except IndexError:
        raise DataError("", row_id, "index outside the printed entry") from None
    entry = entries[entry_id]
    factors = [parse_factor(entry.get("factor", "1"), "", f"{entry_id}.factor")]
    if "factor_reading" in entry:
        factors.append(parse_factor(entry["factor_reading"]["factor"], "",
                                    f"{entry_id}.factor_reading"))
    for factor in factors if thesis is not None else factors[:1]:
        value, tol = _value(text, factor)
        if thesis is None or (math.isclose(value, thesis, rel_tol=1e-9, abs_tol=tol * 1e-6)
                              and math.isclose(tol, tolerance, rel_tol=1e-9)):
            return _Cell(row_id, base, entry_id, key, pos, _norm(text), factor)
    raise DataError("", row_id, f"the printed entry gives {_value(text, factors[0])[0]:.10g}, "
                                f"the comparison row {thesis:.10g}")


def _cell_id(base, grid, pos):
    if len(grid) == 1 and len(grid[0]) == 1:
        return base
    if len(grid) == 1:
        return f"{base}[{pos[1] + 1}]"
    return f"{base}[{pos[0] + 1},{pos[1] + 1}]"


def _ours_by_base(comparison):
    """``{base: {(i, j): ours}}`` from every comparison row (any verdict)."""
    out = {}
    for row_id, ours in zip(comparison["id"], comparison["reproduced"]):
        base, idx = _parse_row_id(str(row_id))
        pos = (0, 0) if idx is None else ((0, idx[1]) if idx[0] is None else idx)
        out.setdefault(base, {})[pos] = float(ours)
    return out


def _ours_matrix(ours, shape):
    M = np.full(shape, np.nan)
    for (i, j), v in ours.items():
        if i < shape[0] and j < shape[1]:
            M[i, j] = v
    return M


def _is_symmetric(M):
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] < 2 or not np.isfinite(M).all():
        return False
    return bool(np.allclose(M, M.T, rtol=_SYMMETRY_RTOL, atol=0.0))


class _MatrixContext:
    """What the matrix-level checks say about one printed entry (computed once)."""

    def __init__(self, entry_id, key, base, entries, ours, same_quantity, factor):
        entry = entries[entry_id]
        self.base = base
        self.grid = _grid(entry, key)
        self.factor = factor            # the one the searched rows were compared under
        shape = (len(self.grid), len(self.grid[0]))
        self.ours = _ours_matrix(ours.get(base, {}), shape)
        self.symmetric = _is_symmetric(self.ours)
        self.truncation = truncation(self.grid, self.ours, self.factor)
        self.relations = (non_symmetrized(self.grid, self.ours, self.factor)
                          if self.symmetric else ())
        self.others = []                # (row-id style base of the other, grid, factor, evidence)
        for sq in same_quantity:
            if entry_id not in (sq.id, sq.other_id):
                continue
            other_id = sq.other_id if sq.id == entry_id else sq.id
            other = sq.other_entry if (sq.other_entry is not None and sq.id == entry_id) \
                else entries.get(other_id)
            if other is None:
                raise DataError("", other_id, f"same-quantity partner of {entry_id} not found")
            grid = _grid(other, key) if key in other else None
            if grid is None:
                continue
            if np.shape(grid) != shape:
                raise DataError("", other_id, f"same-quantity partner of {entry_id} has "
                                              f"shape {np.shape(grid)}, not {shape}")
            self.others.append((other_id + ("/imag" if key == "imag" else ""), grid,
                                parse_factor(other.get("factor", "1"), "", f"{other_id}.factor"),
                                sq.evidence))
        declared = {frozenset((sq.id, sq.other_id)) for sq in same_quantity}
        self.copies = []                # (neighbour id, NearCopy, ours of the neighbour)
        if shape[0] > 1:
            ids = list(entries)
            k = ids.index(entry_id)
            for nb in (ids[k - 1] if k > 0 else None, ids[k + 1] if k + 1 < len(ids) else None):
                if nb is None or frozenset((entry_id, nb)) in declared:
                    continue
                if key not in entries[nb] or np.shape(_grid(entries[nb], key)) != shape:
                    continue
                nc = near_copy(self.grid, _grid(entries[nb], key))
                if nc.is_near_copy:
                    nb_base = nb + ("/imag" if key == "imag" else "")
                    self.copies.append((nb, nc, _ours_matrix(ours.get(nb_base, {}), shape)))

    def partner(self, pos):
        i, j = pos
        if not self.symmetric or i == j:
            return None
        return _cell_id(self.base, self.grid, (j, i)), self.grid[j][i], self.factor

    def other_prints(self, pos):
        """``[(id, text, factor, what)]``: second printed numbers of the entry at ``pos``."""
        out = []
        p = self.partner(pos)
        if p:
            out.append((*p, "symmetric partner"))
        for other_base, grid, factor, _ in self.others:
            out.append((_cell_id(other_base, grid, pos), _norm(grid[pos[0]][pos[1]]), factor,
                        "same quantity printed elsewhere"))
        return out


def _judge(other_text, other_factor, match, text, factor):
    """``"confirms"``, ``"contradicts"`` or ``"uninformative"``: what a second print says
    about a fit of ``text`` (agreement at the coarser of the two precisions; the very same
    string as the print always contradicts: the misprint would be needed twice)."""
    value, tol = _value(text, factor)
    v, t = _value(other_text, other_factor)
    if _norm(other_text) == _norm(text) and math.isclose(other_factor, factor):
        return "contradicts"
    with_change = abs(v - match.value) <= max(t, match.tolerance) * _REL
    with_print = abs(v - value) <= max(t, tol) * _REL
    if with_change and not with_print:
        return "confirms"
    if with_print and not with_change:
        return "contradicts"
    return "uninformative"


def _line(cell, kind, description="", changed="", value=np.nan, tol=np.nan, tried=0,
          weak=False, confirmed=(), contradicted=(), evidence="", chance=np.nan):
    suggested = "erratum" if confirmed and not contradicted and not weak else "differs"
    return {"id": cell.row_id, "kind": kind, "description": description,
            "changed_print": changed, "value": value, "tolerance": tol, "tried": tried,
            "chance": chance, "weak": bool(weak), "confirmed_by": " ".join(confirmed),
            "contradicted_by": " ".join(contradicted), "suggested_verdict": suggested,
            "evidence": evidence}


def _fit_lines(cell, ours, ctx, tried, matches):
    others = ctx.other_prints(cell.pos)
    out = []
    for m in matches:
        confirmed, contradicted, said = [], [], []
        for oid, otext, ofactor, what in others:
            verdict = _judge(otext, ofactor, m, cell.text, cell.factor)
            if verdict == "confirms":
                confirmed.append(oid)
                said.append(f"the {what} {oid} prints '{otext}', the value this change gives")
            elif verdict == "contradicts":
                contradicted.append(oid)
                said.append(f"the {what} {oid} prints '{otext}', the value of this print, so "
                            "the same misprint would be needed twice")
            else:
                said.append(f"the {what} {oid} prints '{otext}', which agrees with both at "
                            "its precision")
        sentence = (f"{len(matches)} of {tried} single changes of '{cell.text}' reproduce ours "
                    f"({ours:.6g}); ")
        sentence += "; ".join(said) if said else ("no second printed number exists for it, "
                                                  "so the fit stays a lone fit")
        if m.change.kind == "digit-lost" and m.change.description.endswith("at the end"):
            sentence += f"; of the print {ctx.base}: {ctx.truncation.evidence}"
        if m.weak:
            sentence += (f"; weak: the changed text has {m.sig_digits} significant digit(s), "
                         f"the print {sig_digits(cell.text)}")
        out.append(_line(cell, m.change.kind, m.change.description, m.change.text, m.value,
                         m.tolerance, tried, m.weak, confirmed, contradicted, sentence + "."))
    return out


def _disagree_lines(cell, ours, ctx, tried):
    """A line per second print of the row (partner, same quantity) that is another number."""
    value, tol = _value(cell.text, cell.factor)
    out = []
    for oid, otext, ofactor, what in ctx.other_prints(cell.pos):
        ov, ot = _value(otext, ofactor)
        if abs(ov - value) <= (ot + tol) * _REL:
            continue
        kind = "partner-disagrees" if what == "symmetric partner" else "elsewhere-disagrees"
        links = _links(cell.text, otext) if math.isclose(ofactor, cell.factor) else ()
        link = (f"a single change links the two prints ({links[0].kind}: "
                f"{links[0].description})" if links else "no single change links the two prints")
        if _within(ours, ov, ot):
            weak = sig_digits(otext) < MIN_SIG_DIGITS     # reproducing it says little
            out.append(_line(cell, kind, f"the {what} {oid} prints '{otext}'", otext, ov, ot,
                             tried, weak, (oid,), (),
                             f"the print contradicts itself: the {what} {oid} prints "
                             f"'{otext}', which ours ({ours:.6g}) reproduces; {link}"
                             + (f"; weak: '{otext}' has {sig_digits(otext)} significant "
                                "digit(s)" if weak else "") + "."))
        else:
            out.append(_line(cell, kind, f"the {what} {oid} prints '{otext}'", otext, ov, ot,
                             tried, False, (), (),
                             f"the print contradicts itself (the {what} {oid} prints "
                             f"'{otext}'), but ours ({ours:.6g}) reproduces neither print; "
                             f"{link}."))
    return out


def _relation_lines(cell, ours, ctx, tried):
    out = []
    i, j = cell.pos
    for rel in ctx.relations:
        if not rel.non_symmetrized:
            continue
        a, b = ctx.grid[i][j], ctx.grid[j][i]
        va, ta = _value(a, ctx.factor)
        vb, tb = _value(b, ctx.factor)
        changed = f"2 x {_norm(a)}" if i == j else f"{_norm(a)} + {_norm(b)}"
        if rel.scale != 1:
            changed = f"({changed}) / {rel.scale:g}"
        own = tuple(sorted((i, j)))
        confirming = [_cell_id(ctx.base, ctx.grid, q) for p in rel.asymmetric if p != own
                      for q in (p, p[::-1])]
        value = (va + vb) / rel.scale
        out.append(_line(
            cell, "non-symmetrized", f"the print is a non-symmetrized Y with {rel.convention}"
            " (S = ours)", changed, value, (ta + tb) / rel.scale, tried, False, confirming, (),
            f"{rel.evidence}; here {changed} = {value:.6g} against ours {ours:.6g}."))
    return out


def _copy_lines(cell, ours, ctx, tried):
    out = []
    for nb, nc, nb_ours in ctx.copies:
        if tuple(cell.pos) not in nc.positions:
            continue
        x = nb_ours[cell.pos]
        out.append(_line(
            cell, "near-copy", f"printed as a near-copy of {nb}", cell.text, np.nan, np.nan,
            tried, False, (), (),
            f"{nc.evidence} as the neighbouring {nb}, this entry among them; ours here is "
            f"{ours:.6g}, ours of {nb} here {x:.6g}; a copy is not an independent print, so "
            "it explains the print but confirms no value."))
    return out


def search(comparison, printed_entries, same_quantity=(), verdicts=("differs",)):
    """Run the single-change search and the matrix checks on comparison rows.

    Parameters
    ----------
    comparison : DataFrame
        A chapter's comparison table (:data:`pipeline.replication.compare.COLUMNS`); every row of a
        matrix is used for ours, the rows whose verdict is in ``verdicts`` are searched.
    printed_entries : dict
        ``{id: entry}`` of the chapter's printed file (:func:`load_printed`), in file order.
    same_quantity : sequence of SameQuantity
        Entries the text says are the same quantity (second independent prints).
    verdicts : tuple of str
        Which rows to search (default the ``differs`` rows).

    Returns
    -------
    DataFrame
        :data:`FINDING_COLUMNS`, in comparison order. One line per fit or matrix-level
        explanation of a row, and a ``none`` line for a row that nothing explains;
        ``tried`` is the row's number of distinct single changes. ``suggested_verdict`` is
        ``erratum`` only for a fit a second printed number confirms, that none contradicts
        and that is not weak.
    """
    ours_by_base = _ours_by_base(comparison)
    contexts, lines = {}, []
    for rec in comparison.itertuples(index=False):
        if rec.verdict not in verdicts:
            continue
        cell = _resolve(str(rec.id), printed_entries, float(rec.thesis), float(rec.tolerance))
        key = (cell.entry_id, cell.key, cell.factor)
        if key not in contexts:
            contexts[key] = _MatrixContext(cell.entry_id, cell.key, cell.base,
                                           printed_entries, ours_by_base, same_quantity,
                                           cell.factor)
        ctx = contexts[key]
        ours = float(rec.reproduced)
        tried = len(single_changes(cell.text, cell.factor))
        if _within(ours, *_value(cell.text, cell.factor)):
            lines.append(_line(cell, "reproduced", tried=tried, evidence=(
                f"ours ({ours:.6g}) reproduces '{cell.text}' under the factor {cell.factor:g} "
                "the row was compared with (its factor_reading): nothing to explain.")))
            continue
        found = (_fit_lines(cell, ours, ctx, tried, explain_number(cell.text, ours, cell.factor))
                 + _disagree_lines(cell, ours, ctx, tried) + _relation_lines(cell, ours, ctx, tried)
                 + _copy_lines(cell, ours, ctx, tried))
        if not found:
            n_other = len(ctx.other_prints(cell.pos))
            found = [_line(cell, "none", tried=tried, evidence=(
                f"none of {tried} single changes of '{cell.text}' reproduces ours "
                f"({ours:.6g}); {n_other} second printed number(s) for it."))]
        chance = chance_of_fit(cell.text, ours, cell.factor)
        lines.extend({**line, "chance": chance} for line in found)
    return pd.DataFrame(lines, columns=FINDING_COLUMNS)


def matrix_checks(comparison, printed_entries, same_quantity=(), verdicts=("differs",)):
    """The matrix-level checks of every printed vector or matrix with a searched row.

    Parameters
    ----------
    comparison, printed_entries, same_quantity, verdicts
        As for :func:`search`.

    Returns
    -------
    DataFrame
        :data:`MATRIX_COLUMNS`, per print: ``truncation`` (:func:`truncation`); for a
        square print, ``symmetric`` (is ours), and when it is, both
        :func:`non_symmetrized` conventions and ``partner`` (printed symmetric pairs that
        disagree, :func:`partner_disagreements`); ``near-copy of <id>`` for each
        neighbour in file order that it nearly copies (:func:`near_copy`).
    """
    ours_by_base = _ours_by_base(comparison)
    rows, done = [], set()

    def add(ctx, check, holds, count, of, evidence, worst=np.nan):
        rows.append({"matrix": ctx.base, "check": check, "holds": holds, "count": count,
                     "of": of, "worst_ratio": worst, "evidence": evidence})

    for rec in comparison.itertuples(index=False):
        if rec.verdict not in verdicts:
            continue
        cell = _resolve(str(rec.id), printed_entries, float(rec.thesis), float(rec.tolerance))
        if (cell.entry_id, cell.key, cell.factor) in done:
            continue
        done.add((cell.entry_id, cell.key, cell.factor))
        ctx = _MatrixContext(cell.entry_id, cell.key, cell.base, printed_entries, ours_by_base,
                             same_quantity, cell.factor)
        n_rows, n_cols = len(ctx.grid), len(ctx.grid[0])
        if n_rows * n_cols < 2:
            continue
        tr = ctx.truncation
        add(ctx, "truncation", bool(tr.not_rounded) and tr.truncated == tr.not_rounded,
            len(tr.truncated), len(tr.not_rounded), tr.evidence)
        if n_rows != n_cols:
            continue
        add(ctx, "symmetric", ctx.symmetric, np.nan, n_rows * n_cols,
            "ours is symmetric" if ctx.symmetric else
            "ours is not symmetric: no partner or relation checks")
        for rel in ctx.relations:
            add(ctx, rel.convention, rel.holds, rel.held, rel.pairs, rel.evidence,
                rel.worst_ratio)
        if ctx.symmetric:
            dis = partner_disagreements(ctx.grid, ctx.factor)
            add(ctx, "partner", not dis, len(dis), n_rows * (n_rows - 1) // 2,
                "; ".join(_disagreement_text(d) for d in dis)
                or "every printed symmetric pair agrees")
        for nb, nc, _ in ctx.copies:
            add(ctx, f"near-copy of {nb}", True, nc.equal_nonzero, nc.nonzero, nc.evidence)
    return pd.DataFrame(rows, columns=MATRIX_COLUMNS)


def _disagreement_text(d):
    links = d.links_ij or d.links_ji
    link = f" ({links[0].kind}: {links[0].description})" if links else ""
    return f"({d.i + 1},{d.j + 1}) '{d.text_ij}' vs ({d.j + 1},{d.i + 1}) '{d.text_ji}'{link}"


# ---------------------------------------------------------------- the thesis's chapters

# Entries the thesis prints twice, with the place the printed-value files record it
# (data/thesis/chapterN.toml). Ids of another chapter are "chapterM:<id>".
THESIS_SAME_QUANTITY = (
    ("chapter4", "4.5/Kbeta", "chapter4:4.6/K1", "chapter4.toml notes.kbeta_vs_K1: both are "
     "the LQR gain of the MIMO model [B_PSS B_UPFC] with Q and R identity"),
    ("chapter5", "5.2/KmB", "chapter6:T6.4/mB/normal", "chapter5.toml notes.gains_vs_chapter6"),
    ("chapter5", "5.2/KdeltaB", "chapter6:T6.5/deltaB/normal",
     "chapter5.toml notes.gains_vs_chapter6"),
    ("chapter5", "5.2/KmE", "chapter6:T6.6/mE/normal", "chapter5.toml notes.gains_vs_chapter6"),
    ("chapter5", "5.2/KdeltaE", "chapter6:T6.7/deltaE/normal",
     "chapter5.toml notes.gains_vs_chapter6"),
    ("chapter7", "7.2/bryson/light", "chapter6:T6.5/deltaB/light",
     "chapter7.toml header: the Bryson gains are printed with the same strings as Table 6.5"),
    ("chapter7", "7.2/bryson/normal", "chapter6:T6.5/deltaB/normal",
     "chapter7.toml header: the Bryson gains are printed with the same strings as Table 6.5"),
    ("chapter7", "7.2/bryson/heavy", "chapter6:T6.5/deltaB/heavy",
     "chapter7.toml header: the Bryson gains are printed with the same strings as Table 6.5"),
)


def chapter_same_quantity(chapter, root):
    """The :class:`SameQuantity` pairs of one chapter (either side), from
    :data:`THESIS_SAME_QUANTITY`, with entries of other chapters read from their files.

    Parameters
    ----------
    chapter : str
        ``"chapter4"`` … ``"chapter7"``.
    root : str or Path
        The repository root (``data/thesis/<chapter>.toml``).
    """
    root = Path(root)
    cache = {}

    def entry(ref):
        ch, eid = ref.split(":", 1)
        if ch not in cache:
            cache[ch] = load_printed(root / "data/thesis" / f"{ch}.toml")
        if eid not in cache[ch]:
            raise DataError(root / "data/thesis" / f"{ch}.toml", eid, "entry not found")
        return cache[ch][eid]

    out = []
    for ch, eid, other, evidence in THESIS_SAME_QUANTITY:
        pairs = [(f"{ch}:{eid}", other), (other, f"{ch}:{eid}")]
        for mine, theirs in pairs:
            mch, mid = mine.split(":", 1)
            if mch != chapter:
                continue
            tch, tid = theirs.split(":", 1)
            if tch == chapter:
                out.append(SameQuantity(mid, tid, evidence))
            else:
                out.append(SameQuantity(mid, theirs, evidence, entry(theirs)))
    unique = {}                     # a pair inside one chapter comes twice: keep one
    for sq in out:
        unique.setdefault(frozenset((sq.id, sq.other_id)), sq)
    return list(unique.values())


def chapter_search(chapter, root, comparison_csv=None, verdicts=("differs",)):
    """:func:`search` and :func:`matrix_checks` on one chapter's comparison table.

    Parameters
    ----------
    chapter : str
        ``"chapter4"`` … ``"chapter7"``.
    root : str or Path
        Repository root: ``data/thesis/<chapter>.toml`` and, unless given,
        ``reports/<chapter>/comparison.csv``.
    comparison_csv : str or Path, optional
    verdicts : tuple of str

    Returns
    -------
    (DataFrame, DataFrame)
        The findings and the matrix checks.
    """
    root = Path(root)
    path = Path(comparison_csv) if comparison_csv else root / "reports" / chapter / "comparison.csv"
    try:
        comparison = pd.read_csv(path, keep_default_na=False, na_values=[""])
    except FileNotFoundError:
        raise DataError(path, "", f"file not found (run `python -m pipeline {chapter}` "
                                  "first)") from None
    entries = load_printed(root / "data/thesis" / f"{chapter}.toml")
    pairs = chapter_same_quantity(chapter, root)
    return (search(comparison, entries, pairs, verdicts),
            matrix_checks(comparison, entries, pairs, verdicts))


def fit_summary(findings):
    """Per chapter (or overall): how many searched rows a single change fits, against the
    number chance alone predicts (the sum of the rows' ``chance``).

    Parameters
    ----------
    findings : DataFrame
        From :func:`search` (optionally with a ``chapter`` column).

    Returns
    -------
    DataFrame
        :data:`SUMMARY_COLUMNS`, indexed by chapter (``"all"`` without one).
    """
    df = findings if "chapter" in findings else findings.assign(chapter="all")
    single = df["kind"].isin(KINDS)
    out = {}
    for ch, g in df.groupby("chapter", sort=False):
        s = single[g.index]
        fits = g[s]
        per_row = g.drop_duplicates("id")
        out[ch] = {"rows": len(per_row),
                   "rows_with_fit": fits["id"].nunique(),
                   "expected_by_chance": float(per_row["chance"].sum()),
                   "weak_fits": int(fits["weak"].sum()),
                   "contradicted": int((fits["contradicted_by"] != "").sum()),
                   "confirmed": int((fits["confirmed_by"] != "").sum()),
                   "matrix_explained": g.loc[g["kind"].isin(MATRIX_KINDS), "id"].nunique(),
                   "suggested_errata": g.loc[g["suggested_verdict"] == "erratum", "id"].nunique()}
    return pd.DataFrame.from_dict(out, orient="index", columns=SUMMARY_COLUMNS)


def _markdown(df):
    def cell(v):
        if isinstance(v, float):
            return "" if np.isnan(v) else FLOAT_FORMAT % v
        return str(v).replace("|", "\\|")
    lines = ["| " + " | ".join(df.columns) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |"
              for row in df.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def write_findings(findings, path):
    """Write a findings (or matrix-check) table: CSV, or a Markdown table for ``.md``.

    Parameters
    ----------
    findings : DataFrame
        From :func:`search`, :func:`matrix_checks` or :func:`write_chapter_findings`.
    path : str or Path
        The file to write (its folder must exist). Same table, same bytes.
    """
    path = Path(path)
    try:
        if path.suffix == ".md":
            path.write_text(_markdown(findings), encoding="utf-8")
        else:
            findings.to_csv(path, index=False, float_format=FLOAT_FORMAT, lineterminator="\n")
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the findings ({exc.strerror})") from None
    return path


def write_chapter_findings(out_dir, root, chapters=("chapter4", "chapter5", "chapter6",
                                                    "chapter7"), verdicts=("differs",)):
    """Search the chapters' current comparison tables and write ``findings.csv`` and
    ``findings.md`` (:func:`search`), ``matrices.csv`` (:func:`matrix_checks`) and
    ``summary.csv`` (:func:`fit_summary`) into ``out_dir`` (created if missing).

    Parameters
    ----------
    out_dir : str or Path
    root : str or Path
        Repository root (``data/thesis/``, ``reports/<chapter>/comparison.csv``).
    chapters : tuple of str
    verdicts : tuple of str
        Which comparison rows to search.

    Returns
    -------
    (DataFrame, DataFrame)
        All findings and matrix checks, with a leading ``chapter`` column.
    """
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out_dir}: cannot make the folder ({exc.strerror})") from None
    found, mats = [], []
    for ch in chapters:
        f, m = chapter_search(ch, root, verdicts=verdicts)
        found.append(f.assign(chapter=ch))
        mats.append(m.assign(chapter=ch))
    found = pd.concat(found, ignore_index=True)[["chapter", *FINDING_COLUMNS]]
    mats = pd.concat(mats, ignore_index=True)[["chapter", *MATRIX_COLUMNS]]
    write_findings(found, out_dir / "findings.csv")
    write_findings(found, out_dir / "findings.md")
    write_findings(mats, out_dir / "matrices.csv")
    write_findings(fit_summary(found).rename_axis("chapter").reset_index(),
                   out_dir / "summary.csv")
    return found, mats


def annotate(comparison, findings):
    """The comparison table with the search's findings applied to its rows.

    * a finding whose ``suggested_verdict`` is ``erratum`` (a second printed number
      confirms it) makes the row an ``erratum`` with that evidence;
    * a ``near-copy`` explains a row when the print fits the neighbour's value better than
      ours (the print is the copy): the cause is stated, the verdict stays ``differs``;
    * any other single-change fit is added to an unexplained row's note as a lone (or
      contradicted) candidate — it explains nothing.

    Parameters
    ----------
    comparison : DataFrame
        A chapter's comparison table (:data:`pipeline.replication.compare.COLUMNS`).
    findings : DataFrame
        :func:`search` on that table.

    Returns
    -------
    DataFrame
        A copy; rows without findings unchanged.
    """
    out = comparison.copy()
    pos = {rid: k for k, rid in enumerate(out["id"])}
    ours = dict(zip(out["id"], out["reproduced"]))
    for rid, lines in findings.groupby("id", sort=False):
        k = pos.get(rid)
        if k is None or out.at[k, "verdict"] != "differs":
            continue
        confirmed = lines[lines["suggested_verdict"] == "erratum"]
        if len(confirmed):
            out.at[k, "verdict"], out.at[k, "explained"] = "erratum", "yes"
            out.at[k, "note"] = f"forensic: {confirmed.iloc[0]['evidence']}"
            continue
        if out.at[k, "explained"] == "yes":
            continue
        copy = _copy_explains(lines, rid, out.at[k, "thesis"], ours)
        if copy is not None:
            out.at[k, "explained"] = "yes"
            out.at[k, "note"] = f"forensic: {copy}"
            continue
        fits = lines[lines["kind"].isin(KINDS)]
        if len(fits):
            f = fits.iloc[0]
            status = (f"contradicted by {f['contradicted_by']}" if f["contradicted_by"]
                      else "no second print confirms it")
            out.at[k, "note"] += (f"; forensic: one single change fits — {f['description']} "
                                  f"('{f['changed_print']}'), {status}; a change this far "
                                  f"off fits by chance {f['chance']:.0%} of the time")
    return out


def _copy_explains(lines, rid, printed_value, ours):
    """The near-copy evidence if the print is the neighbour's number, not this one's."""
    for line in lines[lines["kind"] == "near-copy"].itertuples():
        neighbour = line.description.rsplit(" ", 1)[-1]
        theirs = ours.get(neighbour + rid[rid.index("["):])
        if theirs is not None and abs(theirs - printed_value) < abs(ours[rid] - printed_value):
            return line.evidence
    return None
