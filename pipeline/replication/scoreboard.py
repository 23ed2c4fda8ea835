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
_CLASS = {"reproduced": "within half a unit of the last printed digit",
          "reading": "reproduced under the reading declared for its item",
          "erratum": "the print contradicts itself; a second print, partner or identity confirms",
          "cause shown": "a computation pins the misprint",
          "inconsistent": "the print is proven self-contradictory, cause unknown",
          "in-sample fit": "reproduced only by parameters fitted to these numbers",
          "unexplained": "none of the above, whatever its note says"}


def _classed(cmp):
    return cmp if "class" in cmp.columns else compare.classify(cmp)


def share_text(cmp):
    """``"strict 86.0 % (…), lenient 95.0 % (…)"`` — the two shares, computed
    (:func:`pipeline.replication.compare.shares`)."""
    s = compare.shares(_classed(cmp))
    if not s["compared"]:
        return "nothing compared"
    return (f"strict {100 * s['strict_share']:.1f} % ({s['strict']} of {s['compared']}), "
            f"lenient {100 * s['lenient_share']:.1f} % ({s['lenient']})")


def scoreboard(cmp):
    """Counts per class of the compared rows (:data:`compare.CLASSES`), then the rows not
    compared by verdict, with the share of the numbers actually compared, and the strict
    and lenient totals."""
    cmp = _classed(cmp)
    s = compare.shares(cmp)
    compared = s["compared"]

    def share(n):
        return f"{100 * n / compared:.1f} %" if compared else ""

    rows = [{"class": k, "which": _CLASS[k], "count": s[k], "share of compared": share(s[k])}
            for k in compare.CLASSES]
    rows += [{"class": "strict", "which": "reproduced + reading + erratum + cause shown",
              "count": s["strict"], "share of compared": share(s["strict"])},
             {"class": "lenient", "which": "strict + inconsistent + in-sample fit",
              "count": s["lenient"], "share of compared": share(s["lenient"])}]
    counts = cmp["verdict"].value_counts()
    rows += [{"class": v, "which": _WHICH[v], "count": int(counts.get(v, 0)),
              "share of compared": ""} for v in ("not-printed", "not-reproducible")]
    return pd.DataFrame(rows)


def scoreboard_sentence(cmp, brief=False):
    """The scoreboard in one sentence (what a reader needs before any table); ``brief``:
    the short form of an overview."""
    cmp = _classed(cmp)
    c = cmp["verdict"].value_counts()
    n = {v: int(c.get(v, 0)) for v in compare.VERDICTS}
    s = compare.shares(cmp)
    compared = s["compared"]
    share = f" ({100 * n['reproduced'] / compared:.0f} %)" if compared else ""
    lost = (f"{n['not-printed']} lost in the text"
            + (f", {n['not-reproducible']} not computable" if n["not-reproducible"] else ""))
    if brief:              # every number of it is in the scoreboard tables of the index
        text = (f"**{len(cmp)} printed numbers, {compared} compared: {n['reproduced']} "
                f"reproduced")
        if compared:
            text += f"; {share_text(cmp)} reproduced or explained"
        return text + f".** {lost}."
    text = (f"**{len(cmp)} printed numbers, {compared} compared: {n['reproduced']} "
            f"reproduced{share}.**")
    if compared:
        text += (f" By class: {s['reading']} under a declared reading, {s['erratum']} "
                 f"confirmed errata, {s['cause shown']} with the cause shown, "
                 f"{s['inconsistent']} proven inconsistent, {s['in-sample fit']} in-sample "
                 f"fits, {s['unexplained']} unexplained: **{share_text(cmp)}** reproduced or "
                 "explained (strict: reproduced, readings, confirmed errata, causes shown; "
                 "lenient adds inconsistent prints and in-sample fits).")
    text += f" {lost}."
    return text
