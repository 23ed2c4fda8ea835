"""Printed number strings: their sign and digits, their significant digits, and the rule
that says whether ours reproduces one.

The rule is that of :func:`pipeline.replication.compare.row`: ours reproduces a printed
text when it lies within half a unit of the text's last digit, times the entry's printed
factor (with the slack :data:`_REL`). Helpers here are shared by the modules of
:mod:`pipeline.replication.forensic`.
"""
from __future__ import annotations

import re
from decimal import Decimal, InvalidOperation

from pipeline.errors import DataError
from pipeline.replication.compare import parse_printed

__all__ = ["MIN_SIG_DIGITS", "sig_digits"]

MIN_SIG_DIGITS = 2          # a changed text with fewer significant digits fits by chance
_REL = 1 + 1e-9             # the slack of compare.row
_BODY = re.compile(r"(?:\d+\.?\d*|\.\d+)")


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
    printed digit (``"0.0000"`` has none, ``"0.0120"`` three, ``"300"`` three).

    Parameters
    ----------
    text : str
        A printed number (a Unicode minus is read as ``-``).

    Returns
    -------
    int
    """
    digits = _decimal(text).as_tuple().digits
    nonzero = [k for k, d in enumerate(digits) if d]
    return len(digits) - nonzero[0] if nonzero else 0


def _norm(text):
    return str(text).strip().replace("−", "-")


def _within(ours, value, tol):
    return abs(float(ours) - value) <= tol * _REL


def _value(text, factor):
    value, tol = parse_printed(text)
    return value * factor, tol * factor
