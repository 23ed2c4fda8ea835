"""Model files (``data/models/*.toml``, the ``[points]`` of a study file): read, check and
write them. Every problem is a :class:`DataError` naming the file and the key, so the command
line prints it as one line (schema: ``data/README.md``)."""
from __future__ import annotations

import math

import numpy as np

from pipeline.control.model import Model
from pipeline.errors import DataError
from pipeline.io.values import read_toml

__all__ = ["load_models", "parse_models", "require", "models_toml", "MODEL_KEYS"]

MODEL_KEYS = {"A", "B", "states", "inputs", "location", "readings"}


def _matrix(path, key, value, rows=None, cols=None):
    if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
        raise DataError(path, key, "must be a non-empty list of rows")
    widths = {len(r) for r in value}
    if len(widths) != 1:
        raise DataError(path, key, f"rows have different lengths {sorted(widths)}")
    for i, row in enumerate(value):
        for j, v in enumerate(row):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise DataError(path, f"{key}[{i}][{j}]", f"not a number: {v!r}")
            if not math.isfinite(v):
                raise DataError(path, f"{key}[{i}][{j}]", f"not finite: {v!r}")
    M = np.array(value, dtype=float)
    if rows is not None and M.shape[0] != rows:
        raise DataError(path, key, f"has {M.shape[0]} rows, expected {rows}")
    if cols is not None and M.shape[1] != cols:
        raise DataError(path, key, f"has {M.shape[1]} columns, expected {cols}")
    return M


def _names(path, key, value):
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise DataError(path, key, "must be a non-empty list of names")
    if len(set(value)) != len(value):
        raise DataError(path, key, "names must be unique")
    return tuple(value)


def load_models(path):
    """Read every model of a model file.

    Parameters
    ----------
    path : str or Path
        A TOML file in the schema of ``data/README.md``.

    Returns
    -------
    dict of str to Model
        In file order.

    Raises
    ------
    DataError
        Missing keys, wrong shapes, non-numeric or non-finite entries, repeated names.
    """
    doc = read_toml(path)
    if doc.get("schema") != 1:
        raise DataError(path, "schema", "missing or unsupported (expected 1)")
    return parse_models(doc, path, "models")


def parse_models(doc, path, section):
    """The models of table ``section`` (``[models.NAME]``, or ``[points.NAME]`` in a study
    file) of a parsed TOML document; state and input names default to the file's."""
    models = doc.get(section)
    if not isinstance(models, dict) or not models:
        raise DataError(path, section, f"missing: the file defines no [{section}.NAME] table")
    out = {}
    for name, spec in models.items():
        key = f"{section}.{name}"
        if not isinstance(spec, dict):
            raise DataError(path, key, "must be a table")
        for required in ("A", "B"):
            if required not in spec:
                raise DataError(path, f"{key}.{required}", "missing")
        unknown = sorted(set(spec) - MODEL_KEYS)
        if unknown:
            raise DataError(path, f"{key}.{unknown[0]}", "unknown key (known: "
                                                          f"{', '.join(sorted(MODEL_KEYS))})")
        states = spec.get("states", doc.get("states"))
        inputs = spec.get("inputs", doc.get("inputs"))
        if states is None:
            raise DataError(path, f"{key}.states", "missing (and no file-level default)")
        if inputs is None:
            raise DataError(path, f"{key}.inputs", "missing (and no file-level default)")
        states = _names(path, f"{key}.states", states)
        inputs = _names(path, f"{key}.inputs", inputs)
        n, m = len(states), len(inputs)
        A = _matrix(path, f"{key}.A", spec["A"], n, n)
        B = _matrix(path, f"{key}.B", spec["B"], n, m)
        readings = spec.get("readings", [])
        if not isinstance(readings, list) or not all(isinstance(r, str) for r in readings):
            raise DataError(path, f"{key}.readings", "must be a list of strings")
        location = spec.get("location", "")
        if not isinstance(location, str):
            raise DataError(path, f"{key}.location", "must be a string")
        out[name] = Model(name, A, B, states, inputs, location, tuple(readings), str(path),
                          section)
    return out


def require(models, names, path):
    """Check that a model file defines the models a study needs."""
    missing = [n for n in names if n not in models]
    if missing:
        raise DataError(path, f"models.{missing[0]}", "missing (this study needs "
                                                       f"{', '.join(names)})")


def models_toml(models, title, section="models"):
    """Models as the text of a model file (the schema :func:`load_models` reads).

    Numbers are written with ``repr`` (they read back bit for bit); each model's
    ``location`` and ``readings`` go along.
    """
    def text(s):
        return '"' + str(s).replace("\\", "\\\\").replace('"', '\\"') + '"'

    def matrix(M):
        return "[\n" + "".join("  [" + ", ".join(repr(float(v)) for v in row) + "],\n"
                               for row in M) + "]"
    lines = ["schema = 1", f"title = {text(title)}", ""]
    for m in models:
        lines += [f"[{section}.{m.name}]", f"location = {text(m.location)}",
                  "states = [" + ", ".join(map(text, m.states)) + "]",
                  "inputs = [" + ", ".join(map(text, m.inputs)) + "]",
                  f"A = {matrix(m.A)}", f"B = {matrix(m.B)}"]
        if m.readings:
            lines.append("readings = [" + ", ".join(map(text, m.readings)) + "]")
        lines.append("")
    return "\n".join(lines)
