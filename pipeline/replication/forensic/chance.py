"""The chance model: how often a single change fits by coincidence.

With 50-100 candidates per number some fit by chance. Per row the search reports
``tried`` (distinct candidates) and ``chance`` (:func:`chance_of_fit`: the share of
values as far off as ours that some candidate would "explain"); summed over rows it is
the number of rows chance alone would fit (:func:`fit_summary`).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.replication.forensic.changes import KINDS, single_changes
from pipeline.replication.forensic.digits import _REL, _value
from pipeline.replication.forensic.lines import MATRIX_KINDS

__all__ = ["SUMMARY_COLUMNS", "chance_of_fit", "fit_summary"]

SUMMARY_COLUMNS = ["rows", "rows_with_fit", "expected_by_chance", "weak_fits", "contradicted",
                   "confirmed", "matrix_explained", "suggested_errata"]


def chance_of_fit(printed, ours, factor=1.0):
    """How likely some single change fits by coincidence, for a value as far off as ours.

    The fraction of the values within twice |ours − print| of the print (outside the
    print's own tolerance, where a value would be reproduced) that some single change of
    the print reproduces: the union of the candidates' tolerance intervals over that
    window. Near 1, any value that far off has an "explanation"; near 0, a fit is unlikely
    to be a coincidence.

    Parameters
    ----------
    printed : str
    ours : float
    factor : float

    Returns
    -------
    float
        In [0, 1]; NaN when ours reproduces the print or is not finite.
    """
    p, t = _value(printed, factor)
    if ours is None or not np.isfinite(ours) or abs(ours - p) <= t * _REL:
        return float("nan")
    d = abs(float(ours) - p)
    merged = []
    for a, b in sorted((v - tc, v + tc) for v, tc in
                       (_value(c.text, factor) for c in single_changes(printed, factor))):
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    window = ((p - 2 * d, p - t), (p + t, p + 2 * d))
    covered = sum(max(0.0, min(b, hi) - max(a, lo)) for lo, hi in window for a, b in merged)
    return covered / (4 * d - 2 * t)


def fit_summary(findings):
    """Per chapter (or overall): how many searched rows a single change fits, against the
    number chance alone predicts (the sum of the rows' ``chance``).

    Parameters
    ----------
    findings : DataFrame
        From :func:`search` (optionally with a ``chapter`` column).

    Returns
    -------
    DataFrame
        :data:`SUMMARY_COLUMNS`, indexed by chapter (``"all"`` without one).
    """
    df = findings if "chapter" in findings else findings.assign(chapter="all")
    single = df["kind"].isin(KINDS)
    out = {}
    for ch, g in df.groupby("chapter", sort=False):
        s = single[g.index]
        fits = g[s]
        per_row = g.drop_duplicates("id")
        out[ch] = {"rows": len(per_row),
                   "rows_with_fit": fits["id"].nunique(),
                   "expected_by_chance": float(per_row["chance"].sum()),
                   "weak_fits": int(fits["weak"].sum()),
                   "contradicted": int((fits["contradicted_by"] != "").sum()),
                   "confirmed": int((fits["confirmed_by"] != "").sum()),
                   "matrix_explained": g.loc[g["kind"].isin(MATRIX_KINDS), "id"].nunique(),
                   "suggested_errata": g.loc[g["suggested_verdict"] == "erratum", "id"].nunique()}
    return pd.DataFrame.from_dict(out, orient="index", columns=SUMMARY_COLUMNS)
