"""The whole-replication summary: scoreboards over chapters and studies, the errata list and
a ReScience-style verdict per study, from the chapters' ``comparison.csv`` files."""
from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from pipeline.replication.compare import VERDICTS
from pipeline.errors import DataError
from pipeline.io.model_file import load_models


def load_comparisons(reports, chapters):
    """``{chapter: comparison DataFrame}``; a missing chapter report is a one-line error."""
    out = {}
    for ch in chapters:
        path = Path(reports) / ch / "comparison.csv"
        if not path.exists():
            raise DataError(path, "", f"missing: run `make {ch}` first")
        out[ch] = pd.read_csv(path)
    return out


def counts(df):
    """Verdict counts of one comparison table, every verdict listed."""
    c = df["verdict"].value_counts()
    return {v: int(c.get(v, 0)) for v in VERDICTS}


def replication_verdict(c):
    """ReScience's terms, on the printed numbers that could be compared.

    *full*: every compared number is reproduced (errata explained count as explained);
    *partial*: some are; *failed*: none; *not assessable*: nothing printed survives.
    """
    compared = c["reproduced"] + c["differs"] + c["erratum"]
    if compared == 0:
        return "not assessable"
    if c["differs"] == 0:
        return "full"
    return "partial" if c["reproduced"] > 0 else "failed"


def study_table(comparisons, studies):
    """One row per study: counts per verdict and the verdict in ReScience's terms.

    ``studies`` is a list of ``(chapter, study name, id regex)``.
    """
    rows = []
    for ch, name, pattern in studies:
        df = comparisons[ch]
        c = counts(df[df["id"].str.match(pattern)])
        rows.append({"chapter": ch, "study": name, **c, "replication": replication_verdict(c)})
    return pd.DataFrame(rows)


def chapter_table(comparisons):
    rows = [{"chapter": ch, **counts(df)} for ch, df in comparisons.items()]
    total = {"chapter": "total", **{v: sum(r[v] for r in rows) for v in VERDICTS}}
    return pd.DataFrame(rows + [total])


def errata(comparisons):
    """Every printed item with an *erratum* row: its entries and the evidence."""
    rows = []
    for ch, df in comparisons.items():
        e = df[df["verdict"] == "erratum"]
        for item, g in e.groupby(e["id"].str.replace(r"\[.*$", "", regex=True), sort=False):
            rows.append({"chapter": ch, "item": item, "entries": ", ".join(
                re.sub(r"^.*?(\[.*\])$", r"\1", i) for i in g["id"]),
                "printed": ", ".join(f"{v:.6g}" for v in g["thesis"]),
                "ours": ", ".join(f"{v:.6g}" for v in g["reproduced"]),
                "evidence": g["note"].iloc[0]})
    return pd.DataFrame(rows)


def model_readings(model_files):
    """The reading of every garbled model entry, with its evidence (from ``data/models``)."""
    rows = []
    for path in model_files:
        for name, m in load_models(path).items():
            for r in m.readings:
                rows.append({"file": Path(path).name, "model": name, "reading": r})
    return pd.DataFrame(rows)
