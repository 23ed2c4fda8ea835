"""Checks of values read from TOML files: each failure is a one-line :class:`DataError`
naming the file and the key (shared by the study, sweep and plant files)."""
from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

from pipeline.errors import DataError

__all__ = ["read_toml", "entries", "text", "number", "positive", "numbers", "safe_name",
           "entity", "unique_entities", "grid_samples", "MAX_NAME", "MAX_SAMPLES"]

MAX_NAME = 100          # characters of a name that names a folder or a file
MAX_SAMPLES = 1_000_001     # points of one run's uniform sampling grid (8 MB per array)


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
    except UnicodeDecodeError as exc:
        raise DataError(path, "", f"not a text file (not UTF-8: byte {exc.start}); a "
                                  "TOML file is UTF-8 text") from None
    except IsADirectoryError:
        raise DataError(path, "", "is a folder, not a TOML file") from None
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
    if len(value) > MAX_NAME:
        raise DataError(path, key, f"{len(value)} characters: at most {MAX_NAME} (it names "
                                   "the output folder)")
    return value


def entity(text):
    """A name as a recording entity or file name part (letters, digits, ``_ - .``)."""
    return re.sub(r"[^\w.-]+", "_", str(text))


def unique_entities(names, path, key, what):
    """Refuse names that differ but give the same file name part (``"x y"``, ``"x_y"``), or
    one too long for a file name; ``key(i)`` is the TOML key of the i-th name."""
    seen = {}
    for i, name in enumerate(names):
        part = entity(name)
        if len(part) > MAX_NAME:
            raise DataError(path, key(i), f"{what} name of {len(part)} characters: at most "
                                          f"{MAX_NAME} (it names files)")
        if part in seen and names[seen[part]] != name:
            raise DataError(path, key(i), f"{what} {name!r} and {key(seen[part])} "
                                          f"({names[seen[part]]!r}) both write files named "
                                          f"{part!r}: rename one")
        seen.setdefault(part, i)


def grid_samples(horizon, step, path, key):
    """Points of the uniform grid of ``[0, horizon]``; refuse a grid shorter than 10 steps
    or longer than :data:`MAX_SAMPLES` (before anything is allocated)."""
    n = int(round(horizon / step)) + 1
    if horizon < 10 * step:
        raise DataError(path, key, f"{horizon:g} s is shorter than 10 steps of the "
                                   f"{step:g} s sampling grid (Mp and Ts would be 0): at "
                                   f"least {10 * step:g} s")
    if n > MAX_SAMPLES:
        raise DataError(path, key, f"{horizon:g} s needs {n:.3g} samples on the {step:g} s "
                                   f"grid ({_bytes(8 * n)} per sampled signal): at most "
                                   f"{(MAX_SAMPLES - 1) * step:g} s")
    return n


def _bytes(n):
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
