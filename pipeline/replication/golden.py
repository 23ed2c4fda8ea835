"""What changed since the committed golden tables (``tests/golden/<chapter>/``), at run time.

The regression test (``tests/test_chapters.py``) fails on a changed table; a chapter report
says the same thing to its reader in one line: none, or which tables and rows differ from the
goldens, and which tables are new or gone. Numbers count as equal within the regression's
tolerance (``rtol = 1e-7``, ``atol = 1e-10``); text must be equal.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd

RTOL, ATOL = 1e-7, 1e-10           # as tests/test_chapters.py
KEYED = {"comparison.csv": "id", "claims.csv": "id"}   # rows named by their id
SHOWN_ROWS = 3                     # row names listed per changed table


def as_written(df, float_format):
    """``df`` as the CSV file it is written to, read back (the types a golden has)."""
    return pd.read_csv(io.StringIO(df.to_csv(index=False, float_format=float_format)))


def _same(g, n):
    if pd.api.types.is_numeric_dtype(g) and pd.api.types.is_numeric_dtype(n):
        return np.isclose(g.to_numpy(float), n.to_numpy(float), rtol=RTOL, atol=ATOL,
                          equal_nan=True)
    return (g.astype(str).where(g.notna(), "") == n.astype(str).where(n.notna(), "")).to_numpy()


def changed_rows(golden, new, key=None):
    """Names of the rows of ``new`` that differ from ``golden`` (added and removed rows
    included): by ``key`` when given, else by position, named by the first column."""
    if list(golden.columns) != list(new.columns):
        return ["(columns: " + ", ".join(sorted(set(golden.columns) ^ set(new.columns))
                or "reordered") + ")"]
    if key is None:
        label = golden.columns[0]
        rows = min(len(golden), len(new))
        bad = np.zeros(rows, bool)
        for col in golden.columns:
            bad |= ~_same(golden[col].iloc[:rows].reset_index(drop=True),
                          new[col].iloc[:rows].reset_index(drop=True))
        names = [str(new[label].iloc[i]) for i in np.nonzero(bad)[0]]
        longer = golden if len(golden) > len(new) else new
        return names + [f"{'removed' if longer is golden else 'added'} "
                        f"{longer[label].iloc[i]}" for i in range(rows, len(longer))]
    merged = golden.merge(new, on=key, how="outer", suffixes=("_g", "_n"), indicator=True)
    bad = merged["_merge"].to_numpy() != "both"
    for col in (c for c in golden.columns if c != key):
        bad |= ~_same(merged[f"{col}_g"], merged[f"{col}_n"])
    return [str(v) for v in merged.loc[bad, key]]


def changes(golden_dir, tables, float_format):
    """``{file name: changed row names}`` of the tables that differ from ``golden_dir``'s,
    plus ``"new"`` and ``"gone"`` lists of file names; ``tables`` maps a file name (e.g.
    ``comparison.csv``, ``table5_6_lqr_vs_lqg.csv``) to the frame about to be written."""
    golden_dir = Path(golden_dir)
    have = {p.name for p in golden_dir.glob("*.csv")}
    out = {"new": sorted(set(tables) - have), "gone": sorted(have - set(tables)),
           "changed": {}}
    for name in sorted(have & set(tables)):
        rows = changed_rows(pd.read_csv(golden_dir / name),
                            as_written(tables[name], float_format), KEYED.get(name))
        if rows:
            out["changed"][name] = rows
    return out


def sentence(found, where):
    """One line for the report: none, or the changed tables with their first rows."""
    if not found["changed"] and not found["gone"]:
        text = f"**Changed since the committed goldens** (`{where}`): none"
    else:
        parts = [f"`{name}` ({len(rows)} row{'s' * (len(rows) != 1)}: "
                 f"{', '.join(rows[:SHOWN_ROWS])}{', …' * (len(rows) > SHOWN_ROWS)})"
                 for name, rows in found["changed"].items()]
        parts += [f"`{name}` (no longer written)" for name in found["gone"]]
        text = f"**Changed since the committed goldens** (`{where}`): " + "; ".join(parts)
    if found["new"]:
        text += "; not in the goldens: " + ", ".join(f"`{n}`" for n in found["new"])
    return text + "."
