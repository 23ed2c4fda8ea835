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

Classes (one per compared row, :data:`CLASSES`, decided by :func:`row_class` from the
verdict and the recorded ``evidence`` — never from a note):

* ``reproduced`` — the verdict is ``reproduced``;
* ``reading`` — a differing row reproduced under the reading *declared in the data* for
  its item (``[[readings]]`` of ``chapterN.toml``: one per item, chosen before comparison)
  that has zero free parameters, or is a fit confirmed on printed numbers it did not use;
  truncation of ours counts only when every entry of the item is consistent with it;
* ``erratum`` — the print contradicts itself and a second print, a symmetric partner or an
  identity confirms which number is wrong (checked by code; an unconfirmed erratum is
  ``unexplained``, its note kept);
* ``cause shown`` — a computation pins the misprint (e.g. the forensic near-copy);
* ``inconsistent`` — the print is proven self-contradictory, cause unknown;
* ``in-sample fit`` — reproduced only by parameters fitted to these very numbers;
* ``unexplained`` — everything else, whatever its note says.

Shares (:func:`shares`, the one definition): *strict* = reproduced + reading + erratum +
cause shown; *lenient* = strict + inconsistent + in-sample fit, of the compared rows. The
reading's name and value are their own columns; the verdict stays ``differs``. An
unexplained row's note lists the readings tried and the closest value.
"""
from __future__ import annotations

import re
from decimal import Decimal, InvalidOperation

import numpy as np
import pandas as pd

from fnmatch import fnmatchcase

from pipeline.errors import DataError

VERDICTS = ("reproduced", "differs", "erratum", "not-printed", "not-reproducible")
COLUMNS = ["id", "location", "quantity", "thesis", "reproduced", "abs_diff", "rel_diff",
           "tolerance", "verdict", "reading", "reading_value", "explained", "class",
           "evidence", "note"]
CLASSES = ("reproduced", "reading", "erratum", "cause shown", "inconsistent",
           "in-sample fit", "unexplained")
STRICT = ("reproduced", "reading", "erratum", "cause shown")
LENIENT = STRICT + ("inconsistent", "in-sample fit")
# ``evidence`` starts with one of these (the kind), then ": " and where it comes from.
EVIDENCE_KINDS = {"reading (zero free parameters)": "reading",
                  "reading (fit confirmed out of sample)": "reading",
                  "reading (fit, not confirmed)": "in-sample fit",
                  "erratum (symmetric partner)": "erratum",
                  "erratum (second print)": "erratum",
                  "erratum (identity)": "erratum",
                  "cause shown": "cause shown",
                  "inconsistent": "inconsistent",
                  "in-sample fit": "in-sample fit"}
READING_BASES = ("zero free parameters", "prediction", "fit")
ERRATUM_CONFIRMATIONS = ("second print", "identity")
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
        Values computed another way (label, value), tried when ours differs; every one
        that reproduces the print is recorded. A standalone row names the first as its
        ``reading``; in a :class:`Ledger` only the reading declared for the row's item
        counts (:meth:`Ledger.table`), the others stay in the note of what was tried.
        Truncation of ours is tried first.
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
    """Record every reading that reproduces a differing print (``_fits``) and what was tried
    (``_tried``); name the first provisionally (a :class:`Ledger` decides)."""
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


def evidence_kind(evidence):
    """The kind of an ``evidence`` string (its part before the first ``": "``)."""
    text = "" if not isinstance(evidence, str) else evidence
    return text.split(": ", 1)[0].strip()


def row_class(verdict, evidence):
    """The class of one row (:data:`CLASSES`) from its verdict and recorded evidence only.

    A reproduced row is ``reproduced``; an ``erratum`` needs confirming evidence (second
    print, symmetric partner, identity), else it is ``unexplained``; a ``differs`` row takes
    the class its evidence kind names (:data:`EVIDENCE_KINDS`), else ``unexplained``. Rows
    not compared (lost in the text, not computable) have no class (``""``). The note is not
    an argument: no note can change a class.
    """
    if verdict == "reproduced":
        return "reproduced"
    if verdict not in COMPARED:
        return ""
    cls = EVIDENCE_KINDS.get(evidence_kind(evidence))
    if verdict == "erratum":
        return "erratum" if cls == "erratum" else "unexplained"
    return cls if cls not in (None, "erratum") else "unexplained"


def classify(df):
    """``df`` with ``class`` and ``explained`` (yes: a strict class) set from the verdict and
    the evidence of every row (a copy)."""
    out = df.copy()
    ev = out["evidence"] if "evidence" in out.columns else pd.Series("", index=out.index)
    out["class"] = [row_class(v, e) for v, e in zip(out["verdict"], ev.fillna(""))]
    out["explained"] = ["" if c == "" else ("yes" if c in STRICT else "no")
                        for c in out["class"]]
    return out


def finish_row(rec, cause="", tried_note=""):
    """Set ``class`` and ``explained`` (:func:`row_class`) and the note: a differing row
    keeps the printed entry's ``differs_note`` (``cause``) or the reading's note; an
    unexplained one gets what was tried first (``tried_note``: the entry's
    ``unexplained_note``), any note it had kept after it."""
    tried = rec.pop("_tried", [])
    rec.pop("_fits", None)
    refuted = rec.pop("_refuted", None)
    rec.setdefault("evidence", "")
    rec["class"] = row_class(rec["verdict"], rec["evidence"])
    if rec["verdict"] not in COMPARED:
        rec["explained"] = ""
        return rec
    rec["explained"] = "yes" if rec["class"] in STRICT else "no"
    if rec["verdict"] == "differs" and not rec["note"]:
        rec["note"] = cause or (rec["reading"] and _reading_note(rec))
    if rec["class"] == "unexplained":
        kept = rec["note"]
        note = _tried_note(rec, tried) if rec["verdict"] == "differs" else "unexplained"
        if refuted:
            note += (f"; truncation fits this entry but not the item's "
                     f"{', '.join(refuted[:4])}{' …' if len(refuted) > 4 else ''}")
        if tried_note and tried_note not in kept:
            note += f"; {tried_note}"
        if kept:
            note += f"; not confirmed by the recorded evidence: {kept}"
        rec["note"] = note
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


def shares(df):
    """The one definition of the shares: counts per class (:data:`CLASSES`) of the compared
    rows, and ``strict`` (:data:`STRICT`) and ``lenient`` (:data:`LENIENT`) counts and
    shares. ``df`` needs ``verdict`` and ``class`` (or ``evidence``) columns."""
    if "class" not in df.columns:
        df = classify(df)
    c = df[df["verdict"].isin(COMPARED)]
    counts = {k: int((c["class"] == k).sum()) for k in CLASSES}
    compared = len(c)
    strict = sum(counts[k] for k in STRICT)
    lenient = sum(counts[k] for k in LENIENT)
    return {"compared": compared, **counts, "strict": strict, "lenient": lenient,
            "strict_share": strict / compared if compared else float("nan"),
            "lenient_share": lenient / compared if compared else float("nan")}


def explained_share(df):
    """One row per class (:data:`CLASSES`) with its count and share of the compared rows,
    then the strict and lenient totals (:func:`shares`)."""
    s = shares(df)
    total = max(s["compared"], 1)
    names = list(CLASSES) + ["strict", "lenient"]
    out = pd.DataFrame({"class": names, "count": [s[k] for k in names]})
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
        self.readings = [self._checked_reading(d) for d in (printed or {}).get("readings", [])]
        self.evidence_records = []

    def _checked_reading(self, d):
        """One ``[[readings]]`` declaration, checked: ``label`` (as the chapter names the
        reading), ``items`` (printed item ids or patterns), ``basis`` (:data:`READING_BASES`),
        ``why``; a ``fit`` names ``confirmed_on``, the items it did not use."""
        where = f"readings[{d.get('label', '?')}]"
        for key in ("label", "items", "basis", "why"):
            if not d.get(key):
                raise DataError(self.printed_file, where, f"needs '{key}'")
        if d["basis"] not in READING_BASES:
            raise DataError(self.printed_file, where, f"basis {d['basis']!r} is not one of "
                                                      f"{', '.join(READING_BASES)}")
        if d["basis"] == "fit" and "confirmed_on" not in d:
            raise DataError(self.printed_file, where, "a fit needs 'confirmed_on' (the "
                                                      "printed items it did not use; [] if none)")
        return d

    def declared_reading(self, item):
        """The one reading declared for a printed item (None if none); two declarations
        for one item are an error — a reading is chosen per item, never per cell."""
        found = [d for d in self.readings
                 if any(fnmatchcase(item, pat) for pat in d["items"])]
        if len(found) > 1:
            raise DataError(self.printed_file, item, "has more than one declared reading: "
                            + "; ".join(d["label"] for d in found))
        return found[0] if found else None

    def evidence(self, items, kind, source, entries=None):
        """Record computed evidence for the differing rows of printed ``items`` (ids or
        patterns) that no declared reading reproduces: ``kind`` is ``cause shown``,
        ``inconsistent`` or ``in-sample fit``; ``source`` says what computed it;
        ``entries`` (row-id suffixes such as ``"[2,2]"``) limits it to those rows."""
        if kind not in ("cause shown", "inconsistent", "in-sample fit"):
            raise ValueError(f"evidence kind {kind!r}")
        items = [items] if isinstance(items, str) else list(items)
        self.evidence_records.append((items, kind, source,
                                      None if entries is None else set(entries)))

    def _recorded(self, row_id):
        item = item_of(row_id)
        for items, kind, source, entries in self.evidence_records:
            if any(fnmatchcase(item, pat) for pat in items) and (
                    entries is None or row_id[len(item):] in entries):
                return f"{kind}: {source}"
        return ""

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
        """All rows as a DataFrame (:data:`COLUMNS`), each classed and finished
        (:func:`finish_row`).

        A differing row takes a reading only if it is the one declared for its item
        (``[[readings]]``); truncation only if every compared entry of the item printed with
        as many digits is consistent with truncation of ours. A declared ``fit`` counts as a
        reading only when every compared entry of the items it names in ``confirmed_on`` is
        reproduced (by ours or under their own reading); otherwise it is an in-sample fit.
        """
        rows = [dict(r) for r in self.rows]
        refuted = _truncation_refuted(rows)
        for r in rows:
            if r["verdict"] != "differs":
                continue
            item = item_of(r["id"])
            fits = dict(r.get("_fits", []))
            decl = self.declared_reading(item)
            r.update(reading="", reading_value=np.nan)
            truncation_holds = (item, r["tolerance"]) not in refuted
            if TRUNCATED in fits and truncation_holds:
                r.update(reading=TRUNCATED, reading_value=fits[TRUNCATED],
                         evidence="reading (zero free parameters): every entry of the item "
                                  "is consistent with ours truncated")
            elif decl is not None and decl["label"] in fits:
                r.update(reading=decl["label"], reading_value=fits[decl["label"]])
                r["_decl"] = decl
            if TRUNCATED in fits and not truncation_holds:
                r["_refuted"] = refuted[(item, r["tolerance"])]
        strict_rows = {}
        for r in rows:
            d = r.get("_decl")
            if d is not None and d["basis"] != "fit":
                kind = ("reading (zero free parameters)" if d["basis"] == "zero free parameters"
                        else "reading (fit confirmed out of sample)")
                r["evidence"] = f"{kind}: {d['why']}"
            ok = r["verdict"] == "reproduced" or (r["verdict"] == "differs" and (
                r.get("evidence", "").startswith("reading (zero")
                or r.get("evidence", "").startswith("reading (fit confirmed")))
            strict_rows.setdefault(item_of(r["id"]), []).append(
                ok or r["verdict"] not in COMPARED)
        for r in rows:
            d = r.pop("_decl", None)
            if d is not None and d["basis"] == "fit":
                parts = item_of(r["id"]).split("/")
                checks = [c.format(*parts) for c in d["confirmed_on"]]
                confirmed = bool(checks) and all(
                    item in strict_rows and all(strict_rows[item]) for item in checks)
                r["evidence"] = (
                    f"reading (fit confirmed out of sample): {d['why']}; every entry of "
                    f"{', '.join(checks)} (not used in the fit) reproduces" if confirmed else
                    f"reading (fit, not confirmed): {d['why']}; "
                    + (f"not every entry of {', '.join(checks)} reproduces" if checks
                       else "no printed number outside the fit can check it"))
            if r["verdict"] == "differs" and not r.get("evidence"):
                r["evidence"] = self._recorded(r["id"])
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
                if r["verdict"] == "erratum":
                    r["evidence"] = self._erratum_confirmation(entry, i, j, float(ours[i, j]),
                                                               factor, index_1d)
                if r["verdict"] != "reproduced" and reading:
                    r = self._under_reading(r, reading, printed[i][j], float(ours[i, j]))
                self.rows.append(r)

    def _erratum_confirmation(self, entry, i, j, ours, factor, index_1d):
        """The evidence confirming an erratum of entry (i, j), or ``""``.

        * symmetric partner: the transposed entry prints another number and ours
          reproduces that one (computed here);
        * second print: a ``confirmations`` record ``{entry = "S(i,j)", by = "second
          print", item = <printed id>, index = [row, col]}`` whose printed number ours
          reproduces (computed here);
        * identity: a ``confirmations`` record ``{entry, by = "identity", shown_by}``
          naming the computation (an identity of the method, e.g. a trace).
        """
        printed = entry["printed"]
        if not index_1d and i != j and j < len(printed) and i < len(printed[j]):
            partner = printed[j][i]
            if _parses(partner) and str(partner) != str(printed[i][j]) and row(
                    "", "", "", partner, ours, factor=factor)["verdict"] == "reproduced":
                return (f"erratum (symmetric partner): S({j + 1},{i + 1}) prints "
                        f"'{partner}', which ours ({ours:.6g}) reproduces")
        name = f"S({i + 1},{j + 1})" if not index_1d else f"S(1,{j + 1})"
        for c in entry.get("confirmations", []):
            if c.get("entry") not in (name, f"S({j + 1},{i + 1})"):
                continue
            if c.get("by") == "second print":
                other = self.entries.get(c.get("item", ""))
                if other is None:       # the second print is not in this ledger: unconfirmed
                    continue
                a, b = (int(k) - 1 for k in c["index"])
                text = other["printed"][a][b] if isinstance(other["printed"][a], list) \
                    else other["printed"][b]
                f2 = parse_factor(other.get("factor", "1"))
                if row("", "", "", text, ours, factor=f2)["verdict"] == "reproduced":
                    return (f"erratum (second print): {c['item']} prints '{text}' at "
                            f"{c['index']}, which ours ({ours:.6g}) reproduces")
            elif c.get("by") == "identity" and c.get("shown_by"):
                return f"erratum (identity): {c['shown_by']}"
        return ""

    def _under_reading(self, r, reading, printed, ours):
        """A mismatch compared under the entry's ``factor_reading``: an erratum when it
        reproduces, confirmed when the items named in ``confirmed_by`` print that factor."""
        alt = _under_reading(r, reading, printed, ours)
        if alt is r:
            return r
        f = parse_factor(reading["factor"])
        others = [self.entries.get(k) for k in reading.get("confirmed_by", [])]
        if others and all(o is not None and parse_factor(o.get("factor", "1")) == f
                          for o in others):
            alt["evidence"] = (f"erratum (second print): "
                               f"{', '.join(reading['confirmed_by'])} print the factor "
                               f"{reading['factor']}")
        return alt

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


def _parses(text):
    try:
        parse_printed(text)
        return True
    except DataError:
        return False


def _under_reading(r, reading, printed, ours):
    alt = row(r["id"], r["location"], r["quantity"], printed, ours,
              factor=parse_factor(reading["factor"]))
    if alt["verdict"] != "reproduced":
        return r
    alt["verdict"] = "erratum"
    alt["note"] = f"compared under the reading factor {reading['factor']}: {reading['evidence']}"
    return alt
