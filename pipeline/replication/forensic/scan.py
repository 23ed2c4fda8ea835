"""The search over a chapter's comparison: every searched row's finding lines
(:func:`search`) and every searched print's matrix checks (:func:`matrix_checks`)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.replication.forensic.chance import chance_of_fit
from pipeline.replication.forensic.changes import explain_number, single_changes
from pipeline.replication.forensic.context import _MatrixContext, _ours_by_base, _resolve
from pipeline.replication.forensic.digits import _value, _within
from pipeline.replication.forensic.lines import (FINDING_COLUMNS, _copy_lines,
                                                 _disagree_lines, _fit_lines, _line,
                                                 _relation_lines)
from pipeline.replication.forensic.matrix import _disagreement_text, partner_disagreements

__all__ = ["MATRIX_COLUMNS", "search", "matrix_checks"]

MATRIX_COLUMNS = ["matrix", "check", "holds", "count", "of", "worst_ratio", "evidence"]


def _searched(comparison, printed_entries, verdicts):
    """``(row, cell)`` of every comparison row whose verdict is in ``verdicts``."""
    for rec in comparison.itertuples(index=False):
        if rec.verdict in verdicts:
            yield rec, _resolve(str(rec.id), printed_entries, float(rec.thesis),
                                float(rec.tolerance))


def search(comparison, printed_entries, same_quantity=(), verdicts=("differs",)):
    """Run the single-change search and the matrix checks on comparison rows.

    Parameters
    ----------
    comparison : DataFrame
        A chapter's comparison table (:data:`pipeline.replication.compare.COLUMNS`); every row of a
        matrix is used for ours, the rows whose verdict is in ``verdicts`` are searched.
    printed_entries : dict
        ``{id: entry}`` of the chapter's printed file (:func:`load_printed`), in file order.
    same_quantity : sequence of SameQuantity
        Entries the text says are the same quantity (second independent prints).
    verdicts : tuple of str
        Which rows to search (default the ``differs`` rows).

    Returns
    -------
    DataFrame
        :data:`FINDING_COLUMNS`, in comparison order. One line per fit or matrix-level
        explanation of a row, and a ``none`` line for a row that nothing explains;
        ``tried`` is the row's number of distinct single changes. ``suggested_verdict`` is
        ``erratum`` only for a fit a second printed number confirms, that none contradicts
        and that is not weak.
    """
    ours_by_base = _ours_by_base(comparison)
    contexts, lines = {}, []
    for rec, cell in _searched(comparison, printed_entries, verdicts):
        key = (cell.entry_id, cell.key, cell.factor)
        if key not in contexts:
            contexts[key] = _MatrixContext(cell.entry_id, cell.key, cell.base,
                                           printed_entries, ours_by_base, same_quantity,
                                           cell.factor)
        lines.extend(_row_lines(cell, float(rec.reproduced), contexts[key]))
    return pd.DataFrame(lines, columns=FINDING_COLUMNS)


def _row_lines(cell, ours, ctx):
    """The finding lines of one searched row: ``reproduced`` (compared under its
    factor_reading), else its fits and matrix-level explanations, else ``none``."""
    tried = len(single_changes(cell.text, cell.factor))
    if _within(ours, *_value(cell.text, cell.factor)):
        return [_line(cell, "reproduced", tried=tried, evidence=(
            f"ours ({ours:.6g}) reproduces '{cell.text}' under the factor {cell.factor:g} "
            "the row was compared with (its factor_reading): nothing to explain."))]
    found = (_fit_lines(cell, ours, ctx, tried, explain_number(cell.text, ours, cell.factor))
             + _disagree_lines(cell, ours, ctx, tried) + _relation_lines(cell, ours, ctx, tried)
             + _copy_lines(cell, ours, ctx, tried))
    if not found:
        n_other = len(ctx.other_prints(cell.pos))
        found = [_line(cell, "none", tried=tried, evidence=(
            f"none of {tried} single changes of '{cell.text}' reproduces ours "
            f"({ours:.6g}); {n_other} second printed number(s) for it."))]
    chance = chance_of_fit(cell.text, ours, cell.factor)
    return [{**line, "chance": chance} for line in found]


def matrix_checks(comparison, printed_entries, same_quantity=(), verdicts=("differs",)):
    """The matrix-level checks of every printed vector or matrix with a searched row.

    Parameters
    ----------
    comparison, printed_entries, same_quantity, verdicts
        As for :func:`search`.

    Returns
    -------
    DataFrame
        :data:`MATRIX_COLUMNS`, per print: ``truncation`` (:func:`truncation`); for a
        square print, ``symmetric`` (is ours), and when it is, both
        :func:`non_symmetrized` conventions and ``partner`` (printed symmetric pairs that
        disagree, :func:`partner_disagreements`); ``near-copy of <id>`` for each
        neighbour in file order that it nearly copies (:func:`near_copy`).
    """
    ours_by_base = _ours_by_base(comparison)
    rows, done = [], set()
    for _, cell in _searched(comparison, printed_entries, verdicts):
        key = (cell.entry_id, cell.key, cell.factor)
        if key in done:
            continue
        done.add(key)
        rows += _matrix_rows(_MatrixContext(cell.entry_id, cell.key, cell.base,
                                            printed_entries, ours_by_base, same_quantity,
                                            cell.factor))
    return pd.DataFrame(rows, columns=MATRIX_COLUMNS)


def _check(ctx, check, holds, count, of, evidence, worst=np.nan):
    return {"matrix": ctx.base, "check": check, "holds": holds, "count": count,
            "of": of, "worst_ratio": worst, "evidence": evidence}


def _matrix_rows(ctx):
    """The check rows of one print: truncation; for a square print, symmetry, the
    relations and the partners; then its near-copies. A scalar has none, a non-square
    print only truncation."""
    n_rows, n_cols = len(ctx.grid), len(ctx.grid[0])
    if n_rows * n_cols < 2:
        return []
    tr = ctx.truncation
    rows = [_check(ctx, "truncation", bool(tr.not_rounded) and tr.truncated == tr.not_rounded,
                   len(tr.truncated), len(tr.not_rounded), tr.evidence)]
    if n_rows != n_cols:
        return rows
    rows.append(_check(ctx, "symmetric", ctx.symmetric, np.nan, n_rows * n_cols,
                       "ours is symmetric" if ctx.symmetric else
                       "ours is not symmetric: no partner or relation checks"))
    rows += [_check(ctx, rel.convention, rel.holds, rel.held, rel.pairs, rel.evidence,
                    rel.worst_ratio) for rel in ctx.relations]
    if ctx.symmetric:
        dis = partner_disagreements(ctx.grid, ctx.factor)
        rows.append(_check(ctx, "partner", not dis, len(dis), n_rows * (n_rows - 1) // 2,
                           "; ".join(_disagreement_text(d) for d in dis)
                           or "every printed symmetric pair agrees"))
    rows += [_check(ctx, f"near-copy of {nb}", True, nc.equal_nonzero, nc.nonzero, nc.evidence)
             for nb, nc, _ in ctx.copies]
    return rows
