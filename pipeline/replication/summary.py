"""The whole-replication summary: scoreboards over chapters and studies, the errata list and
a ReScience-style verdict per study, from the chapters' ``comparison.csv`` files."""
from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from pipeline.replication.compare import CLASSES, VERDICTS, classify, shares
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


def class_table(comparisons):
    """One row per chapter and a total: compared rows per class (:data:`CLASSES`), and the
    strict and lenient counts and shares (:func:`pipeline.replication.compare.shares`, the
    one definition; README's Fidelity table is tested against this)."""
    rows = []
    for ch, df in comparisons.items():
        rows.append({"chapter": ch, **shares(df if "class" in df.columns else classify(df))})
    total = {"chapter": "total", **{k: sum(r[k] for r in rows)
                                    for k in ("compared", *CLASSES, "strict", "lenient")}}
    n = total["compared"] or float("nan")
    total.update(strict_share=total["strict"] / n, lenient_share=total["lenient"] / n)
    out = pd.DataFrame(rows + [total])
    for k in ("strict_share", "lenient_share"):
        out[k] = (100 * out[k]).map(lambda v: f"{v:.1f} %")
    return out


def fidelity_markdown(comparisons):
    """README's Fidelity table (Markdown) from :func:`class_table`."""
    t = class_table(comparisons)
    head = ["chapter", "compared", *CLASSES, "strict", "lenient"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in t.to_dict("records"):
        name = str(r["chapter"]).replace("chapter", "").replace("total", "all")
        cells = [name, str(r["compared"]), *(str(r[k]) for k in CLASSES),
                 f"{r['strict']} ({r['strict_share']})", f"{r['lenient']} ({r['lenient_share']})"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def errata(comparisons):
    """Every printed item with an *erratum* row: its entries and the evidence."""
    rows = []
    for ch, df in comparisons.items():
        df = df if "class" in df.columns else classify(df)
        e = df[df["verdict"] == "erratum"]
        for item, g in e.groupby(e["id"].str.replace(r"\[.*$", "", regex=True), sort=False):
            rows.append({"chapter": ch, "item": item, "entries": ", ".join(
                re.sub(r"^.*?(\[.*\])$", r"\1", i) for i in g["id"]),
                "printed": ", ".join(f"{v:.6g}" for v in g["thesis"]),
                "ours": ", ".join(f"{v:.6g}" for v in g["reproduced"]),
                "confirmed": ", ".join(sorted(set(
                    "yes" if c == "erratum" else "no (unexplained)" for c in g["class"]))),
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
