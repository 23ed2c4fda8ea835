"""The single typesetting changes of a printed number, and those under which ours
reproduces the changed print.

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
``digit-added``
    a spurious non-zero digit anywhere (the candidate removes one digit 1-9; ``4.34615``
    printed for ``4.3461``); a doubled digit is named ``digit-doubled`` first.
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

A fit is *weak* when its changed text keeps fewer significant digits than the print (the
change removed digits, so it fits only under a coarser tolerance), or fewer than
:data:`~pipeline.replication.forensic.digits.MIN_SIG_DIGITS`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.replication.forensic.digits import (MIN_SIG_DIGITS, _decimal, _split, _value,
                                                  _within, sig_digits)

__all__ = ["KINDS", "FACTOR_POWERS", "Change", "Match", "single_changes", "explain_number"]

KINDS = ("transposition", "minus-lost", "minus-added", "digit-lost", "digit-doubled",
         "digit-added", "zero-lost", "zero-added", "point-moved", "factor-lost")
FACTOR_POWERS = (1, 2, 3, 4, 5, 6, -1, -2, -3, -4, -5, -6)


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
    for k, ch in enumerate(body):
        if ch in "123456789" and any(c.isdigit() for c in body[:k] + body[k + 1:]):
            yield Change("digit-added", f"spurious digit {ch} {_where(sign, body, k)}",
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
