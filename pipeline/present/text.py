"""Small formatting helpers shared by the report's tables and cells."""
from __future__ import annotations

import math
import re

__all__ = ["fmt", "blank", "shorten", "css_class"]


def fmt(v):
    """Format a table cell.

    Parameters
    ----------
    v : object
        A cell value.

    Returns
    -------
    str
        Floats to 6 significant digits (NaN as empty, infinities as ``inf``/``-inf``);
        anything else as ``str(v)``.
    """
    if isinstance(v, float):
        if math.isnan(v):
            return ""
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return f"{v:.6g}"
    return str(v)


def blank(v):
    """Whether a cell is empty: None, NaN or only white space."""
    return v is None or (isinstance(v, float) and math.isnan(v)) or str(v).strip() == ""


def shorten(text, n=110):
    """``text`` cut to at most ``n`` characters, an ellipsis marking the cut."""
    return text if len(text) <= n else text[: n - 1].rstrip() + "…"


def css_class(value):
    """A verdict (``holds partly``) as a CSS class name (``holds-partly``)."""
    return re.sub(r"[^\w-]+", "-", str(value).strip().lower()).strip("-")
