"""The search on the thesis's chapters, and its tables as files (CSV or Markdown)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.errors import DataError, OutputError
from pipeline.replication.forensic.chance import fit_summary
from pipeline.replication.forensic.lines import FINDING_COLUMNS
from pipeline.replication.forensic.printed import chapter_same_quantity, load_printed
from pipeline.replication.forensic.scan import MATRIX_COLUMNS, matrix_checks, search

__all__ = ["chapter_search", "write_findings", "write_chapter_findings"]

FLOAT_FORMAT = "%.10g"      # as pipeline.present.artifacts.CSV_FLOAT (not imported: it pulls matplotlib)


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

    Returns
    -------
    Path
        ``path``.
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
