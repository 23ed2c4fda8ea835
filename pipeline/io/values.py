"""Checks of values read from TOML files: each failure is a one-line :class:`DataError`
naming the file and the key (shared by the study, sweep and plant files)."""
from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

from pipeline.errors import DataError

__all__ = ["read_toml", "entries", "text", "number", "positive", "numbers", "safe_name"]


def read_toml(path):
    """Parse a TOML file, turning any failure into a :class:`DataError`."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise DataError(path, "", "file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise DataError(path, "", f"not valid TOML ({exc})") from None
    except OSError as exc:
        raise DataError(path, "", f"cannot read ({exc.strerror})") from None


_SAFE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


def entries(doc, key, path):
    """The non-empty array of tables ``[[key]]``."""
    items = doc.get(key)
    if not isinstance(items, list) or not items:
        raise DataError(path, key, f"missing: the file defines no [[{key}]] entry")
    return items


def text(value, path, key):
    """A string."""
    if not isinstance(value, str):
        raise DataError(path, key, "must be a string")
    return value


def number(value, path, key):
    """A finite number (not a boolean), as float."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise DataError(path, key, f"must be a finite number, not {value!r}")
    return float(value)


def positive(value, path, key):
    """A finite number above 0."""
    value = number(value, path, key)
    if value <= 0:
        raise DataError(path, key, "must be positive")
    return value


def numbers(value, path, key):
    """A non-empty list of finite numbers."""
    if not isinstance(value, list) or not value:
        raise DataError(path, key, "must be a non-empty list of numbers")
    return [number(v, path, f"{key}[{i}]") for i, v in enumerate(value)]


def safe_name(value, path, key):
    """A name that is also a folder name: letters, digits, ``_ . -``, not starting with a
    dot (a name such as ``../chapter6`` must not pick another output folder)."""
    value = text(value, path, key)
    if not _SAFE.fullmatch(value) or value in (".", ".."):
        raise DataError(path, key, f"{value!r}: use letters, digits, _ . - (it names the "
                                   "output folder)")
    return value
