"""The finding lines of a searched row, and the confirmation rule (the rule of issue 14).

Only a second, independent printed number can make a fit an erratum:

* the **symmetric partner** — entry (j, i) of a matrix that is symmetric by construction
  (ours is symmetric) — is a second typesetting of the same number;
* the **same quantity printed elsewhere**
  (:class:`~pipeline.replication.forensic.printed.SameQuantity`, declared from the text,
  e.g. Kβ of §4.5 and K1 of §4.6).

Such a print *confirms* a fit when it agrees (at the coarser of the two precisions) with
the changed text and not with the print, and *contradicts* it when it agrees with the
print and not with the changed text, or is the very same string — the misprint would
then be needed twice. ``suggested_verdict`` is ``erratum`` only for a confirmed,
uncontradicted, not weak explanation; a lone fit stays ``differs``.

Matrix-level kinds of line (:data:`MATRIX_KINDS`):

``partner-disagrees`` / ``elsewhere-disagrees``
    the printed symmetric partner / the same quantity printed elsewhere is another
    number: the print contradicts itself; confirmed when ours reproduces that second
    print (weak when it has fewer than
    :data:`~pipeline.replication.forensic.digits.MIN_SIG_DIGITS` significant digits).
``non-symmetrized``
    the print is a non-symmetrized matrix of ours
    (:func:`~pipeline.replication.forensic.matrix.non_symmetrized`); confirmed by the
    asymmetric printed pairs, independent numbers that the relation ties to ours.
``near-copy``
    the matrix repeats most strings of a neighbouring printed matrix
    (:func:`~pipeline.replication.forensic.matrix.near_copy`); a copy is not an
    independent print, so this explains a print but confirms nothing.
"""
from __future__ import annotations

import math

import numpy as np

from pipeline.replication.forensic.context import _cell_id
from pipeline.replication.forensic.digits import (_REL, MIN_SIG_DIGITS, _norm, _value,
                                                  _within, sig_digits)
from pipeline.replication.forensic.matrix import _links

__all__ = ["MATRIX_KINDS", "FINDING_COLUMNS"]

# the other kinds of finding lines: matrix-level explanations, then "none" (nothing
# explains the row) and "reproduced" (a row compared under its factor_reading)
MATRIX_KINDS = ("partner-disagrees", "elsewhere-disagrees", "non-symmetrized", "near-copy")
FINDING_COLUMNS = ["id", "kind", "description", "changed_print", "value", "tolerance",
                   "tried", "chance", "weak", "confirmed_by", "contradicted_by",
                   "suggested_verdict", "evidence"]


def _judge(other_text, other_factor, match, text, factor):
    """``"confirms"``, ``"contradicts"`` or ``"uninformative"``: what a second print says
    about a fit of ``text`` (agreement at the coarser of the two precisions; the very same
    string as the print always contradicts: the misprint would be needed twice)."""
    value, tol = _value(text, factor)
    v, t = _value(other_text, other_factor)
    if _norm(other_text) == _norm(text) and math.isclose(other_factor, factor):
        return "contradicts"
    with_change = abs(v - match.value) <= max(t, match.tolerance) * _REL
    with_print = abs(v - value) <= max(t, tol) * _REL
    if with_change and not with_print:
        return "confirms"
    if with_print and not with_change:
        return "contradicts"
    return "uninformative"


def _line(cell, kind, description="", changed="", value=np.nan, tol=np.nan, tried=0,
          weak=False, confirmed=(), contradicted=(), evidence="", chance=np.nan):
    suggested = "erratum" if confirmed and not contradicted and not weak else "differs"
    return {"id": cell.row_id, "kind": kind, "description": description,
            "changed_print": changed, "value": value, "tolerance": tol, "tried": tried,
            "chance": chance, "weak": bool(weak), "confirmed_by": " ".join(confirmed),
            "contradicted_by": " ".join(contradicted), "suggested_verdict": suggested,
            "evidence": evidence}


def _fit_lines(cell, ours, ctx, tried, matches):
    others = ctx.other_prints(cell.pos)
    out = []
    for m in matches:
        confirmed, contradicted, said = [], [], []
        for oid, otext, ofactor, what in others:
            verdict = _judge(otext, ofactor, m, cell.text, cell.factor)
            if verdict == "confirms":
                confirmed.append(oid)
                said.append(f"the {what} {oid} prints '{otext}', the value this change gives")
            elif verdict == "contradicts":
                contradicted.append(oid)
                said.append(f"the {what} {oid} prints '{otext}', the value of this print, so "
                            "the same misprint would be needed twice")
            else:
                said.append(f"the {what} {oid} prints '{otext}', which agrees with both at "
                            "its precision")
        sentence = (f"{len(matches)} of {tried} single changes of '{cell.text}' reproduce ours "
                    f"({ours:.6g}); ")
        sentence += "; ".join(said) if said else ("no second printed number exists for it, "
                                                  "so the fit stays a lone fit")
        if m.change.kind == "digit-lost" and m.change.description.endswith("at the end"):
            sentence += f"; of the print {ctx.base}: {ctx.truncation.evidence}"
        if m.weak:
            sentence += (f"; weak: the changed text has {m.sig_digits} significant digit(s), "
                         f"the print {sig_digits(cell.text)}")
        out.append(_line(cell, m.change.kind, m.change.description, m.change.text, m.value,
                         m.tolerance, tried, m.weak, confirmed, contradicted, sentence + "."))
    return out


def _disagree_lines(cell, ours, ctx, tried):
    """A line per second print of the row (partner, same quantity) that is another number."""
    value, tol = _value(cell.text, cell.factor)
    out = []
    for oid, otext, ofactor, what in ctx.other_prints(cell.pos):
        ov, ot = _value(otext, ofactor)
        if abs(ov - value) <= (ot + tol) * _REL:
            continue
        kind = "partner-disagrees" if what == "symmetric partner" else "elsewhere-disagrees"
        links = _links(cell.text, otext) if math.isclose(ofactor, cell.factor) else ()
        link = (f"a single change links the two prints ({links[0].kind}: "
                f"{links[0].description})" if links else "no single change links the two prints")
        if _within(ours, ov, ot):
            weak = sig_digits(otext) < MIN_SIG_DIGITS     # reproducing it says little
            out.append(_line(cell, kind, f"the {what} {oid} prints '{otext}'", otext, ov, ot,
                             tried, weak, (oid,), (),
                             f"the print contradicts itself: the {what} {oid} prints "
                             f"'{otext}', which ours ({ours:.6g}) reproduces; {link}"
                             + (f"; weak: '{otext}' has {sig_digits(otext)} significant "
                                "digit(s)" if weak else "") + "."))
        else:
            out.append(_line(cell, kind, f"the {what} {oid} prints '{otext}'", otext, ov, ot,
                             tried, False, (), (),
                             f"the print contradicts itself (the {what} {oid} prints "
                             f"'{otext}'), but ours ({ours:.6g}) reproduces neither print; "
                             f"{link}."))
    return out


def _relation_lines(cell, ours, ctx, tried):
    out = []
    i, j = cell.pos
    for rel in ctx.relations:
        if not rel.non_symmetrized:
            continue
        a, b = ctx.grid[i][j], ctx.grid[j][i]
        va, ta = _value(a, ctx.factor)
        vb, tb = _value(b, ctx.factor)
        changed = f"2 x {_norm(a)}" if i == j else f"{_norm(a)} + {_norm(b)}"
        if rel.scale != 1:
            changed = f"({changed}) / {rel.scale:g}"
        own = tuple(sorted((i, j)))
        confirming = [_cell_id(ctx.base, ctx.grid, q) for p in rel.asymmetric if p != own
                      for q in (p, p[::-1])]
        value = (va + vb) / rel.scale
        out.append(_line(
            cell, "non-symmetrized", f"the print is a non-symmetrized Y with {rel.convention}"
            " (S = ours)", changed, value, (ta + tb) / rel.scale, tried, False, confirming, (),
            f"{rel.evidence}; here {changed} = {value:.6g} against ours {ours:.6g}."))
    return out


def _copy_lines(cell, ours, ctx, tried):
    out = []
    for nb, nc, nb_ours in ctx.copies:
        if tuple(cell.pos) not in nc.positions:
            continue
        x = nb_ours[cell.pos]
        out.append(_line(
            cell, "near-copy", f"printed as a near-copy of {nb}", cell.text, np.nan, np.nan,
            tried, False, (), (),
            f"{nc.evidence} as the neighbouring {nb}, this entry among them; ours here is "
            f"{ours:.6g}, ours of {nb} here {x:.6g}; a copy is not an independent print, so "
            "it explains the print but confirms no value."))
    return out
