"""Testing the claims: of one chapter on its tables (:func:`evaluate`, as a chapter
finishes), and of every chapter and the conclusions from the tables on disk
(:func:`collect`, :func:`collect_conclusions`: ``python -m pipeline conclusions``)."""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from pipeline.errors import DataError
from pipeline.replication.claims.loading import load_claims
from pipeline.replication.claims.registry import (CHAPTERS, COLUMNS, CONCLUSIONS, TESTS,
                                                  ChapterData, Outcome)

__all__ = ["evaluate", "collect", "collect_conclusions"]


def evaluate(chapter, tables, comparison=None, *, models=None, claims=None, prefix=""):
    """Test the claims of one chapter on its tables.

    Parameters
    ----------
    chapter : str
        ``"chapter4"`` … ``"chapter7"``, or ``"conclusions"``.
    tables : dict of str to DataFrame
        The chapter's tables keyed by file stem (what it writes to ``tables/*.csv``). For
        ``"conclusions"``: every chapter's, keyed ``"chapterN/<stem>"``, with each
        chapter's comparison under ``"chapterN/comparison"``.
    comparison : DataFrame, optional
        The chapter's ``comparison.csv`` (chapter 5's Tables 5.4/5.5 runs are only there).
    models : dict, optional
        The chapter's models (name to Model), for the two claims whose runs no table holds
        (default: read ``data/models/<chapter>.toml``). For ``"conclusions"``: chapter to
        such a dict.
    claims : list of Claim, optional
        Default: :func:`load_claims` of :data:`CLAIMS_FILE`.
    prefix : str
        Put before every evidence link (default: links relative to the chapter folder,
        e.g. ``tables/performance.csv``; for ``"conclusions"`` they start ``chapterN/``).

    Returns
    -------
    DataFrame
        Columns :data:`COLUMNS`, one row per claim of the chapter, sorted by id.
    """
    if chapter not in CHAPTERS + (CONCLUSIONS,):
        raise ValueError(f"unknown chapter {chapter!r} (expected one of "
                         f"{', '.join(CHAPTERS + (CONCLUSIONS,))})")
    claims = load_claims() if claims is None else claims
    if chapter == CONCLUSIONS:
        data, wanted = _conclusions_data(tables, models, prefix), CONCLUSIONS
    else:
        data = ChapterData(chapter, tables, comparison, models, prefix)
        wanted = chapter.removeprefix("chapter")
    rows = [_claim_row(c, data)
            for c in sorted((c for c in claims if c.chapter == wanted), key=lambda c: c.order)]
    return pd.DataFrame(rows, columns=COLUMNS)


def _conclusions_data(tables, models, prefix):
    """``{chapter: ChapterData}`` from tables keyed ``"chapterN/<stem>"`` (each chapter's
    comparison under ``"chapterN/comparison"``)."""
    return {ch: ChapterData(ch, {k.split("/", 1)[1]: v for k, v in tables.items()
                                 if k.startswith(f"{ch}/") and k != f"{ch}/comparison"},
                            tables.get(f"{ch}/comparison"), (models or {}).get(ch),
                            prefix=f"{prefix}{ch}/")
            for ch in CHAPTERS}


def _claim_row(c, data):
    """The row of :data:`COLUMNS` for claim ``c``: its test's outcome, or why none."""
    out = (TESTS[c.test][1](data) if c.test
           else Outcome(c.untestable, "not testable", ""))
    return {"id": c.id, "chapter": c.chapter, "location": c.location,
            "claim": c.claim, "test": c.test, "ours": out.ours,
            "verdict": out.verdict, "why": out.why, "evidence": out.evidence}


def _read_csv(path):
    try:
        return pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise DataError(path, "", f"cannot read as CSV ({type(exc).__name__})") from None


def collect_conclusions(report_dir, claims=None):
    """The claims of the thesis's conclusions, tested on every chapter's tables read from
    ``<report_dir>/chapterN/`` (evidence links relative to ``report_dir``).

    Parameters
    ----------
    report_dir : str or Path
        The folder of the chapters' reports (``reports/``).
    claims : list of Claim, optional
        Default: :func:`~pipeline.replication.claims.loading.load_claims`.

    Returns
    -------
    DataFrame
        Columns :data:`~pipeline.replication.claims.registry.COLUMNS`, the conclusions'
        claims sorted by id.
    """
    report_dir = Path(report_dir)
    claims = load_claims() if claims is None else claims
    everything = {}
    for ch in CHAPTERS:
        folder = report_dir / ch
        everything.update({f"{ch}/{p.stem}": _read_csv(p)
                           for p in sorted((folder / "tables").glob("*.csv"))})
        if (folder / "comparison.csv").is_file():
            everything[f"{ch}/comparison"] = _read_csv(folder / "comparison.csv")
    return evaluate(CONCLUSIONS, everything, claims=claims)


def collect(report_dir, claims=None):
    """Read ``<report_dir>/chapterN/tables/*.csv`` and ``comparison.csv`` from disk and
    test every claim; evidence links are relative to ``report_dir``.

    Parameters
    ----------
    report_dir : str or Path
        The folder of the chapters' reports (``reports/``).
    claims : list of Claim, optional
        Default: :func:`~pipeline.replication.claims.loading.load_claims`.

    Returns
    -------
    DataFrame
        Columns :data:`~pipeline.replication.claims.registry.COLUMNS`, chapters 4-7 then
        the conclusions, sorted by id.
    """
    report_dir = Path(report_dir)
    claims = load_claims() if claims is None else claims
    frames, everything = [], {}
    for ch in CHAPTERS:
        folder = report_dir / ch
        tables = {p.stem: _read_csv(p) for p in sorted((folder / "tables").glob("*.csv"))}
        cmp_path = folder / "comparison.csv"
        comparison = _read_csv(cmp_path) if cmp_path.is_file() else None
        frames.append(evaluate(ch, tables, comparison, claims=claims, prefix=f"{ch}/"))
        everything.update({f"{ch}/{k}": v for k, v in tables.items()})
        if comparison is not None:
            everything[f"{ch}/comparison"] = comparison
    frames.append(evaluate(CONCLUSIONS, everything, claims=claims))
    return pd.concat(frames, ignore_index=True)
