"""The scoreboard of a chapter: its printed numbers by verdict, the differing ones split
by how they are explained, as a table (:func:`scoreboard`) and in one sentence
(:func:`scoreboard_sentence`)."""
from __future__ import annotations

import pandas as pd

from pipeline.replication import compare

__all__ = ["scoreboard", "scoreboard_sentence"]

def _yes(column):
    """A yes/no column (``explained``: "yes", "no", "" or booleans) as booleans."""
    if column.dtype == bool:
        return column
    return column.fillna("").astype(str).str.strip().str.lower().isin(["yes", "true", "1"])


_WHICH = {"reproduced": "within half a unit of the last printed digit",
          "differs": "outside the tolerance",
          "erratum": "the print contradicts itself",
          "not-printed": "lost in the text: ours only",
          "not-reproducible": "cannot be computed from what is printed"}
_DIFFERS = (("a named reading reproduces the print", "reading"),
            ("the note states the cause", "cause"), ("unexplained", "unexplained"))


def _differs_classes(cmp):
    """``{"reading": n, "cause": n, "unexplained": n}`` of the differing rows, or None when
    the comparison has no ``reading``/``explained`` columns."""
    if not {"reading", "explained"} <= set(cmp.columns):
        return None
    d = cmp[cmp["verdict"].eq("differs")]
    reading = d["reading"].fillna("").astype(str).str.strip().ne("")
    explained = _yes(d["explained"]) | reading
    return {"reading": int(reading.sum()), "cause": int((explained & ~reading).sum()),
            "unexplained": int((~explained).sum())}


def scoreboard(cmp):
    """Counts per verdict, the differing ones split by how they are explained (when the
    comparison says), with the share of the numbers actually compared."""
    counts = cmp["verdict"].value_counts()
    compared = int(cmp["verdict"].isin(compare.COMPARED).sum())
    split = _differs_classes(cmp)

    def share(v, n):
        return f"{100 * n / compared:.1f} %" if compared and v in compare.COMPARED else ""

    rows = []
    for v in compare.VERDICTS:
        if v == "differs" and split is not None:
            rows += [{"verdict": v, "which": what, "count": split[key],
                      "share of compared": share(v, split[key])} for what, key in _DIFFERS]
        else:
            n = int(counts.get(v, 0))
            rows.append({"verdict": v, "which": _WHICH[v], "count": n,
                         "share of compared": share(v, n)})
    return pd.DataFrame(rows)


def scoreboard_sentence(cmp, brief=False):
    """The scoreboard in one sentence (what a reader needs before any table); ``brief``:
    the short form of an overview."""
    c = cmp["verdict"].value_counts()
    n = {v: int(c.get(v, 0)) for v in compare.VERDICTS}
    compared = n["reproduced"] + n["differs"] + n["erratum"]
    share = f" ({100 * n['reproduced'] / compared:.0f} %)" if compared else ""
    errata = f"{n['erratum']} {'erratum' if n['erratum'] == 1 else 'errata'}"
    differ = f"{n['differs']} {'differs' if n['differs'] == 1 else 'differ'}"
    split = _differs_classes(cmp)
    ok = compared - split["unexplained"] if split is not None else None
    if brief:
        text = (f"**{len(cmp)} printed numbers, {compared} compared: {n['reproduced']} "
                f"reproduced{share}, {errata}, {differ}")
        if ok is not None and compared:
            text += f"; {ok} ({100 * ok / compared:.0f} %) reproduced or explained"
        return text + (f".** {n['not-printed']} lost in the text"
                       + (f", {n['not-reproducible']} not computable" if n["not-reproducible"]
                          else "") + ".")
    text = (f"**{len(cmp)} printed numbers, {compared} compared: {n['reproduced']} "
            f"reproduced{share}, {errata} (the print contradicts itself), {differ}.**")
    if ok is not None and n["differs"]:
        text += (f" Of the differing, {split['reading']} reproduce under a named reading and "
                 f"{split['cause']} have a stated cause: **{ok} of {compared} compared numbers "
                 f"({100 * ok / compared:.0f} %) are reproduced or explained**.")
    text += (f" {n['not-printed']} cells are lost in the text (ours only)"
             + (f"; {n['not-reproducible']} cannot be computed from what is printed."
                if n["not-reproducible"] else "."))
    return text
