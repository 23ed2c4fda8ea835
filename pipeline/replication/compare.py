"""Compare the numbers the thesis prints with the numbers we compute.

Tolerance rule (one for every row): half a unit of the last printed digit, times any
printed ``1.0e+00N`` factor — a computed value is *reproduced* when it rounds to the print.

Verdicts:

* ``reproduced`` — within the tolerance;
* ``differs`` — outside it;
* ``erratum`` — the print contradicts itself (e.g. a symmetric partner prints another
  value, a factor was lost); the row's note gives the evidence and the reading compared;
* ``not-printed`` — the thesis's cell is lost in the text: our value only;
* ``not-reproducible`` — the data needed to compute it are missing.

A ``differs`` row is *explained* when a named **reading** reproduces the print — a value
computed another way (e.g. from the thesis's printed, rounded gains instead of ours), or
the print read as our value truncated instead of rounded — or when its note states the
cause with evidence (``differs_note`` of the printed entry, or a note the chapter sets).
The reading's name and value are their own columns; the verdict stays ``differs``. Every
other ``differs`` row gets a note listing the readings tried and the closest value.
"""
from __future__ import annotations

import re
from decimal import Decimal, InvalidOperation

import numpy as np
import pandas as pd

from pipeline.errors import DataError

VERDICTS = ("reproduced", "differs", "erratum", "not-printed", "not-reproducible")
COLUMNS = ["id", "location", "quantity", "thesis", "reproduced", "abs_diff", "rel_diff",
           "tolerance", "verdict", "reading", "reading_value", "explained", "note"]
TRUNCATED = "truncated, not rounded"
COMPARED = ("reproduced", "differs", "erratum")   # verdicts of numbers actually compared


def parse_printed(text, path="", key=""):
    """A printed number string → ``(value, tolerance)`` (half a unit of its last digit)."""
    s = str(text).strip().replace("−", "-")
    try:
        d = Decimal(s)
    except InvalidOperation:
        raise DataError(path, key, f"not a printed number: {text!r}") from None
    exp = d.as_tuple().exponent
    return float(d), 0.5 * 10.0 ** exp


def parse_factor(text, path="", key=""):
    """A printed factor such as ``"1.0e+005"`` (or ``"1"``) → float."""
    try:
        return float(str(text).replace(" ", ""))
    except ValueError:
        raise DataError(path, key, f"not a factor: {text!r}") from None


def is_truncation(printed, value, factor=1.0):
    """Whether ``printed`` is ``value`` truncated (cut toward zero) to the printed digits:
    the same sign, and ``|value|`` at most one unit of the last digit above ``|printed|``.

    A named reading of its own, never a wider tolerance: a print that rounds would put
    ``value`` within half a unit on either side.
    """
    p, half = parse_printed(printed)
    p, unit = p * factor, 2 * half * factor
    if value == 0 or (p != 0 and np.sign(p) != np.sign(value)):
        return False
    return abs(p) <= abs(value) < abs(p) + unit * (1 - 1e-9)


def row(id, location, quantity, printed=None, ours=None, factor=1.0, note="",
        erratum=None, readings=()):
    """One comparison row.

    Parameters
    ----------
    printed : str or None
        The number as printed (None: the cell is lost in the text).
    ours : float or None
        Our value (None: not computable).
    factor : float
        Printed multiplier of ``printed``.
    erratum : str, optional
        Evidence that the print is inconsistent here; a mismatch then gets ``erratum``.
    readings : sequence of (str, float)
        Values computed another way (label, value), tried in order when ours differs; the
        first that reproduces the print names the row's ``reading``. Truncation of ours is
        tried first.
    """
    rec = dict.fromkeys(COLUMNS, "")
    rec.update(id=id, location=location, quantity=quantity, note=note, reading_value=np.nan)
    rec["reproduced"] = np.nan if ours is None else float(ours)
    if printed is None:
        rec.update(thesis=np.nan, abs_diff=np.nan, rel_diff=np.nan, tolerance=np.nan,
                   verdict="not-printed" if ours is not None else "not-reproducible")
        return rec
    value, tol = parse_printed(printed)
    value, tol = value * factor, tol * factor
    rec.update(thesis=value, tolerance=tol)
    if ours is None or not np.isfinite(ours):
        rec.update(abs_diff=np.nan, rel_diff=np.nan, verdict="not-reproducible")
        return rec
    diff = abs(float(ours) - value)
    rec.update(abs_diff=diff, rel_diff=diff / abs(value) if value else np.nan)
    if diff <= tol * (1 + 1e-9):
        rec["verdict"] = "reproduced"
    elif erratum:
        rec["verdict"] = "erratum"
        rec["note"] = (note + "; " if note else "") + erratum
    else:
        rec["verdict"] = "differs"
        _try_readings(rec, printed, float(ours), factor, readings)
    return rec


def _try_readings(rec, printed, ours, factor, readings):
    """Name the first reading that reproduces a differing print; keep what was tried."""
    value, tol = parse_printed(printed)
    value, tol = value * factor, tol * factor
    tried = [(TRUNCATED, ours)] + [(label, float(v)) for label, v in readings]
    rec["_tried"] = tried
    rec["_fits"] = [(label, v) for label, v in tried
                    if (is_truncation(printed, v, factor) if label == TRUNCATED
                        else np.isfinite(v) and abs(v - value) <= tol * (1 + 1e-9))]
    if rec["_fits"]:
        rec.update(reading=rec["_fits"][0][0], reading_value=rec["_fits"][0][1])


def table(rows):
    """Rows → a DataFrame with the standard columns."""
    return pd.DataFrame(list(rows), columns=COLUMNS)


def finish_row(rec, cause="", tried_note=""):
    """Set ``explained`` and, for a differing row with neither a reading nor a note, the
    note of what was tried (``cause``: the printed entry's ``differs_note``;
    ``tried_note``: its ``unexplained_note``, added to that note)."""
    tried = rec.pop("_tried", [])
    rec.pop("_fits", None)
    refuted = rec.pop("_refuted", None)
    if rec["verdict"] not in COMPARED:
        rec["explained"] = ""
        return rec
    if rec["verdict"] == "differs" and not rec["note"]:
        rec["note"] = cause or (rec["reading"] and _reading_note(rec))
    explained = rec["verdict"] != "differs" or bool(rec["reading"] or rec["note"])
    rec["explained"] = "yes" if explained else "no"
    if not explained:
        rec["note"] = _tried_note(rec, tried)
        if refuted:
            rec["note"] += (f"; truncation fits this entry but not the item's "
                            f"{', '.join(refuted[:4])}{' …' if len(refuted) > 4 else ''}")
        if tried_note:
            rec["note"] += f"; {tried_note}"
    return rec


def item_of(row_id):
    """The printed item a row belongs to: its id before the entry index ``[...]``."""
    return re.sub(r"\[.*$", "", row_id)


def _truncation_refuted(rows):
    """``{(item, tolerance): entries}`` where some compared entry printed with that many
    digits is *not* ours truncated (the print rounds it up, or lies more than a unit
    below): truncation cannot be how those entries were cut."""
    out = {}
    for r in rows:
        if r["verdict"] not in COMPARED or not np.isfinite(r["reproduced"]):
            continue
        p, v, unit = r["thesis"], r["reproduced"], 2 * r["tolerance"]
        same_side = p == 0 or np.sign(p) == np.sign(v)
        if not (same_side and abs(p) <= abs(v) < abs(p) + unit * (1 - 1e-9)):
            out.setdefault((item_of(r["id"]), r["tolerance"]), []).append(
                r["id"][len(item_of(r["id"])):])
    return out


def _reading_note(rec):
    ratio = rec["abs_diff"] / rec["tolerance"]
    return (f"the print is {rec['reading']} ({rec['reading_value']:.6g})" if
            rec["reading"] == TRUNCATED else
            f"reproduced {rec['reading']} ({rec['reading_value']:.6g})") + \
        f"; ours is {ratio:.3g} × the tolerance away"


def _tried_note(rec, tried):
    value = rec["thesis"]
    readings = [(label, v) for label, v in tried if label != TRUNCATED]
    closest = min([("ours", rec["reproduced"])] + readings, key=lambda lv: abs(lv[1] - value))
    names = ", ".join(["rounding and truncation of ours"] + [label for label, _ in readings])
    return (f"unexplained: tried {names}; closest {closest[0]} {closest[1]:.6g} "
            f"({abs(closest[1] - value) / rec['tolerance']:.3g} × the tolerance)")


def explained_share(df):
    """Per verdict and reading: how many compared numbers are reproduced or explained.

    Returns a one-row-per-class table (reproduced, erratum, differs with a reading,
    differs with a stated cause, differs unexplained) and the explained share of the
    compared numbers.
    """
    c = df[df["verdict"].isin(COMPARED)]
    differs = c[c["verdict"] == "differs"]
    with_reading = differs["reading"].fillna("").ne("")
    classes = {"reproduced": int((c["verdict"] == "reproduced").sum()),
               "erratum": int((c["verdict"] == "erratum").sum()),
               "differs, a reading reproduces it": int(with_reading.sum()),
               "differs, cause stated": int((~with_reading & differs["explained"].eq("yes")).sum()),
               "differs, unexplained": int(differs["explained"].eq("no").sum())}
    out = pd.DataFrame({"class": list(classes), "count": list(classes.values())})
    total = max(len(c), 1)
    out["share"] = out["count"] / total
    return out


def scoreboard(df):
    """Counts per verdict (every verdict listed, zeros included)."""
    counts = df["verdict"].value_counts()
    return pd.DataFrame({"verdict": VERDICTS,
                         "count": [int(counts.get(v, 0)) for v in VERDICTS]})


def summary(df):
    """One line per printed item (the id before ``[``): counts per verdict, worst ratio."""
    item = df["id"].str.replace(r"\[.*$", "", regex=True)
    item = item.where(~df["verdict"].eq("not-printed"), item.str.rsplit("/", n=1).str[0])
    ratio = df["abs_diff"] / df["tolerance"]
    g = pd.DataFrame({"item": item, "verdict": df["verdict"], "ratio": ratio})
    out = g.pivot_table(index="item", columns="verdict", values="ratio", aggfunc="size",
                        fill_value=0, sort=False)
    out = out.reindex(columns=[v for v in VERDICTS if v in out.columns], fill_value=0)
    out["worst diff/tol"] = g.groupby("item", sort=False)["ratio"].max()
    return out.reset_index()


def count_reproduced(entry, matrix):
    """How many entries of a printed matrix ``matrix`` reproduces, and the worst
    |diff| / tolerance (evidence for a search; adds no comparison row)."""
    factor = parse_factor(entry.get("factor", "1"))
    rows = [row("", "", "", p, float(v), factor=factor)
            for p_row, v_row in zip(entry["printed"], matrix) for p, v in zip(p_row, v_row)]
    return {"reproduced": sum(r["verdict"] == "reproduced" for r in rows),
            "of": len(rows),
            "worst diff/tol": max(r["abs_diff"] / r["tolerance"] for r in rows)}


def errata_entries(notes):
    """``{(i, j): [notes]}`` (0-based) of the ``S(i,j)`` entries each erratum note names,
    with their symmetric partners."""
    out = {}
    for note in notes:
        for i, j in re.findall(r"S\((\d+),(\d+)\)", note):
            for a, b in ((i, j), (j, i)):
                listed = out.setdefault((int(a) - 1, int(b) - 1), [])
                if note not in listed:
                    listed.append(note)
    return out


class Ledger:
    """The comparison rows of one chapter: every printed number against ours.

    Parameters
    ----------
    printed_file : str or Path
        The printed-value file the entries come from (named in errors).
    """

    def __init__(self, printed_file="", printed=None):
        self.printed_file = printed_file
        self.rows = []
        self.entries = {e["id"]: e for v in (printed or {}).values() if isinstance(v, list)
                        for e in v if isinstance(e, dict) and "id" in e}

    def cause(self, row_id):
        """``(differs_note, unexplained_note)`` of the printed entry a row belongs to (its
        id, or the longest ``/``-prefix of it that names an entry): the stated cause of a
        difference, and what was tried where no cause is known."""
        parts = re.sub(r"\[.*$", "", row_id).split("/")
        for n in range(len(parts), 0, -1):
            entry = self.entries.get("/".join(parts[:n]))
            if entry is not None:
                return (str(entry.get("differs_note", "")),
                        str(entry.get("unexplained_note", "")))
        return "", ""

    def add(self, rec):
        """Add one row made by :func:`row` or :meth:`cell_row`."""
        self.rows.append(rec)

    def table(self):
        """All rows as a DataFrame (:data:`COLUMNS`), each finished (:func:`finish_row`).

        Truncation is a reading of how a whole printed item was cut to its digits: it
        stands for a row only if every compared entry of the item printed with as many
        digits is consistent with truncation of ours.
        """
        rows = [dict(r) for r in self.rows]
        refuted = _truncation_refuted(rows)
        for r in rows:
            key = (item_of(r["id"]), r["tolerance"])
            if r["reading"] == TRUNCATED and key in refuted:
                others = [(label, v) for label, v in r.get("_fits", []) if label != TRUNCATED]
                r.update(reading=others[0][0] if others else "",
                         reading_value=others[0][1] if others else np.nan)
                r["_refuted"] = refuted[key]
        return table(finish_row(r, *self.cause(r["id"])) for r in rows)

    def compare_vector(self, id, location, quantity, printed, ours, alternatives=()):
        """Compare a printed vector entry by entry (``alternatives`` as in
        :meth:`compare_matrix`)."""
        if len(printed) != len(ours):
            raise DataError(self.printed_file, id, f"has {len(printed)} entries, "
                                                   f"computed {len(ours)}")
        self.compare_matrix({"id": id, "location": location, "printed": [list(printed)]},
                            np.asarray(ours, float)[None, :], quantity,
                            [(label, np.asarray(v, float)[None, :]) for label, v in alternatives],
                            index_1d=True)

    def compare_matrix(self, entry, ours, quantity, alternatives=(), index_1d=False):
        """Compare a printed matrix entry by entry; errata name entries as ``S(i,j)``.

        A ``factor_reading`` of the entry (a factor the extraction lost) is tried second:
        an entry that matches only under it is an ``erratum`` with that evidence.
        ``alternatives`` are ``(label, matrix)`` pairs computed another way (e.g. from the
        printed, rounded gains). They never change a verdict; where ours differs but an
        alternative reproduces the print, the row's ``reading`` names it (see :func:`row`).
        """
        id, location, printed = entry["id"], entry["location"], entry["printed"]
        factor = parse_factor(entry.get("factor", "1"), self.printed_file, f"{id}.factor")
        reading = entry.get("factor_reading")
        errata = errata_entries(entry.get("errata", []))
        if np.shape(printed) != np.shape(ours):
            raise DataError(self.printed_file, f"{id}.printed",
                            f"shape {np.shape(printed)} differs from computed {np.shape(ours)}")
        for i in range(ours.shape[0]):
            for j in range(ours.shape[1]):
                rid = f"{id}[{j + 1}]" if index_1d else f"{id}[{i + 1},{j + 1}]"
                note = " | ".join(errata.get((i, j), [])) or None
                r = row(rid, location, quantity, printed[i][j], float(ours[i, j]),
                        factor=factor, erratum=note,
                        readings=[(label, other[i, j]) for label, other in alternatives])
                if r["verdict"] != "reproduced" and reading:
                    r = _under_reading(r, reading, printed[i][j], float(ours[i, j]))
                self.rows.append(r)

    def cell_row(self, entry, ours, note="", readings=()):
        """A comparison row for one printed table cell (``printed``, optional ``factor``;
        ``readings`` as in :func:`row`); returned, not added (see :meth:`add`)."""
        factor = parse_factor(entry.get("factor", "1"), self.printed_file,
                              f"{entry['id']}.factor")
        return row(entry["id"], entry["location"], entry["quantity"], entry["printed"], ours,
                   factor=factor, note=note, readings=readings)

    def not_printed(self, id, location, quantity, ours):
        """Our value of a cell the text lost."""
        self.rows.append(row(id, location, quantity, None, ours))


def _under_reading(r, reading, printed, ours):
    alt = row(r["id"], r["location"], r["quantity"], printed, ours,
              factor=parse_factor(reading["factor"]))
    if alt["verdict"] != "reproduced":
        return r
    alt["verdict"] = "erratum"
    alt["note"] = f"compared under the reading factor {reading['factor']}: {reading['evidence']}"
    return alt
