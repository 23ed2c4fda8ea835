"""The search's findings applied to a chapter's comparison rows."""
from __future__ import annotations

from pipeline.replication.forensic.changes import KINDS
from pipeline.replication.forensic.lines import MATRIX_KINDS

__all__ = ["annotate"]


def annotate(comparison, findings):
    """The comparison table with the search's findings applied to its rows.

    * a finding whose ``suggested_verdict`` is ``erratum`` (a second printed number
      confirms it) makes the row an ``erratum`` with that evidence;
    * a ``near-copy`` explains a row when the print fits the neighbour's value better than
      ours (the print is the copy): the cause is stated, the verdict stays ``differs``;
    * any other single-change fit is added to an unexplained row's note as a lone (or
      contradicted) candidate — it explains nothing.

    Parameters
    ----------
    comparison : DataFrame
        A chapter's comparison table (:data:`pipeline.replication.compare.COLUMNS`).
    findings : DataFrame
        :func:`search` on that table.

    Returns
    -------
    DataFrame
        A copy; rows without findings unchanged.
    """
    from pipeline.replication.compare import classify, item_of

    out = comparison.copy()
    if "evidence" not in out.columns:
        out["evidence"] = ""
    out["evidence"] = out["evidence"].fillna("").astype(str)
    pos = {rid: k for k, rid in enumerate(out["id"])}
    ours = dict(zip(out["id"], out["reproduced"]))
    identities = {}
    for rid, lines in findings.groupby("id", sort=False):
        k = pos.get(rid)
        if k is not None and out.at[k, "verdict"] == "differs":
            _annotate_row(out, k, rid, lines, ours)
            if out.at[k, "evidence"].startswith("erratum (identity)"):
                identities.setdefault(item_of(rid), out.at[k, "evidence"])
    # A matrix identity the search confirmed (Y + Yᵀ = S) explains the whole print: the
    # item's other errata rows are confirmed by it too.
    for k in range(len(out)):
        item = item_of(out.at[k, "id"])
        if (out.at[k, "verdict"] == "erratum" and item in identities
                and not out.at[k, "evidence"].startswith("erratum (")):
            out.at[k, "evidence"] = identities[item]
    return classify(out)


def _annotate_row(out, k, rid, lines, ours):
    """Apply the finding lines of a ``differs`` row to row ``k`` of ``out``, in place."""
    confirmed = lines[lines["suggested_verdict"] == "erratum"]
    if len(confirmed):
        c = confirmed.iloc[0]
        how = "identity" if c["kind"] in MATRIX_KINDS else "second print"
        out.at[k, "verdict"] = "erratum"
        out.at[k, "note"] = f"forensic: {c['evidence']}"
        out.at[k, "evidence"] = (f"erratum ({how}): forensic {c['kind']}, confirmed by "
                                 f"{c['confirmed_by']}")
        return
    if out.at[k, "evidence"].startswith("reading ("):
        return
    copy = _copy_explains(lines, rid, out.at[k, "thesis"], ours)
    if copy is not None:
        out.at[k, "evidence"] = f"cause shown: forensic near-copy — {copy}"
        out.at[k, "note"] = f"forensic: {copy}"
        return
    if out.at[k, "evidence"]:
        return
    fits = lines[lines["kind"].isin(KINDS)]
    if len(fits):
        f = fits.iloc[0]
        status = (f"contradicted by {f['contradicted_by']}" if f["contradicted_by"]
                  else "no second print confirms it")
        out.at[k, "note"] += (f"; forensic: one single change fits — {f['description']} "
                              f"('{f['changed_print']}'), {status}; a change this far "
                              f"off fits by chance {f['chance']:.0%} of the time")


def _copy_explains(lines, rid, printed_value, ours):
    """The near-copy evidence if the print is the neighbour's number, not this one's."""
    for line in lines[lines["kind"] == "near-copy"].itertuples():
        neighbour = line.description.rsplit(" ", 1)[-1]
        theirs = ours.get(neighbour + rid[rid.index("["):])
        if theirs is not None and abs(theirs - printed_value) < abs(ours[rid] - printed_value):
            return line.evidence
    return None
