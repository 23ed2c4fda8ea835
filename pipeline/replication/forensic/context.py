"""From a comparison row to its printed cell, and what the matrix around that cell says
(:class:`_MatrixContext`: ours as a matrix, its symmetry, the matrix checks, the second
prints of the same numbers and the neighbours the print nearly copies).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from pipeline.errors import DataError
from pipeline.replication.compare import parse_factor
from pipeline.replication.forensic.digits import _norm, _value
from pipeline.replication.forensic.matrix import near_copy, non_symmetrized, truncation
from pipeline.replication.forensic.printed import _grid

_ROW_ID = re.compile(r"^(?P<base>.*)\[(?P<i>\d+)(?:,(?P<j>\d+))?\]$")
_SYMMETRY_RTOL = 1e-8       # ours counts as symmetric (the CSV keeps 10 digits)


@dataclass(frozen=True)
class _Cell:
    row_id: str
    base: str                   # row id without the index: entry id (+ "/imag")
    entry_id: str
    key: str
    pos: tuple                  # 0-based (i, j) in the entry's grid
    text: str
    factor: float


def _parse_row_id(row_id):
    m = _ROW_ID.match(row_id)
    if not m:
        return row_id, None
    i, j = int(m["i"]), m["j"]
    return m["base"], ((i - 1, int(j) - 1) if j is not None else (None, i - 1))


def _resolve(row_id, entries, thesis=None, tolerance=None):
    """The printed cell of a comparison row; with the row's ``thesis`` and ``tolerance``
    (printed value and half-unit times factor), the factor it was compared under: the
    entry's ``factor``, else its ``factor_reading`` (see
    :meth:`pipeline.replication.compare.Ledger.compare_matrix`)."""
    base, idx = _parse_row_id(row_id)
    if base in entries:
        entry_id, key = base, "printed"
    elif base.endswith("/imag") and base[:-5] in entries:
        entry_id, key = base[:-5], "imag"
    else:
        raise DataError("", row_id, "no printed entry has this comparison row's id")
    grid = _grid(entries[entry_id], key)
    if idx is None:
        pos = (0, 0)
    elif idx[0] is None:
        if len(grid) != 1:
            raise DataError("", row_id, f"a 1-D index into a {len(grid)}-row printed entry")
        pos = (0, idx[1])
    else:
        pos = idx
    try:
        text = grid[pos[0]][pos[1]]
    except IndexError:
        raise DataError("", row_id, "index outside the printed entry") from None
    entry = entries[entry_id]
    factors = [parse_factor(entry.get("factor", "1"), "", f"{entry_id}.factor")]
    if "factor_reading" in entry:
        factors.append(parse_factor(entry["factor_reading"]["factor"], "",
                                    f"{entry_id}.factor_reading"))
    for factor in factors if thesis is not None else factors[:1]:
        value, tol = _value(text, factor)
        if thesis is None or (math.isclose(value, thesis, rel_tol=1e-9, abs_tol=tol * 1e-6)
                              and math.isclose(tol, tolerance, rel_tol=1e-9)):
            return _Cell(row_id, base, entry_id, key, pos, _norm(text), factor)
    raise DataError("", row_id, f"the printed entry gives {_value(text, factors[0])[0]:.10g}, "
                                f"the comparison row {thesis:.10g}")


def _cell_id(base, grid, pos):
    if len(grid) == 1 and len(grid[0]) == 1:
        return base
    if len(grid) == 1:
        return f"{base}[{pos[1] + 1}]"
    return f"{base}[{pos[0] + 1},{pos[1] + 1}]"


def _ours_by_base(comparison):
    """``{base: {(i, j): ours}}`` from every comparison row (any verdict)."""
    out = {}
    for row_id, ours in zip(comparison["id"], comparison["reproduced"]):
        base, idx = _parse_row_id(str(row_id))
        pos = (0, 0) if idx is None else ((0, idx[1]) if idx[0] is None else idx)
        out.setdefault(base, {})[pos] = float(ours)
    return out


def _ours_matrix(ours, shape):
    M = np.full(shape, np.nan)
    for (i, j), v in ours.items():
        if i < shape[0] and j < shape[1]:
            M[i, j] = v
    return M


def _is_symmetric(M):
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] < 2 or not np.isfinite(M).all():
        return False
    return bool(np.allclose(M, M.T, rtol=_SYMMETRY_RTOL, atol=0.0))


class _MatrixContext:
    """What the matrix-level checks say about one printed entry (computed once)."""

    def __init__(self, entry_id, key, base, entries, ours, same_quantity, factor):
        entry = entries[entry_id]
        self.base = base
        self.grid = _grid(entry, key)
        self.factor = factor            # the one the searched rows were compared under
        shape = (len(self.grid), len(self.grid[0]))
        self.ours = _ours_matrix(ours.get(base, {}), shape)
        self.symmetric = _is_symmetric(self.ours)
        self.truncation = truncation(self.grid, self.ours, self.factor)
        self.relations = (non_symmetrized(self.grid, self.ours, self.factor)
                          if self.symmetric else ())
        # (row-id style base of the other, grid, factor, evidence)
        self.others = _same_quantity_prints(entry_id, key, shape, entries, same_quantity)
        # (neighbour id, NearCopy, ours of the neighbour)
        self.copies = _neighbour_copies(entry_id, key, self.grid, entries, ours, same_quantity)

    def partner(self, pos):
        """``(id, text, factor)`` of the printed symmetric partner of ``pos``; None off a
        symmetric ours or on the diagonal."""
        i, j = pos
        if not self.symmetric or i == j:
            return None
        return _cell_id(self.base, self.grid, (j, i)), self.grid[j][i], self.factor

    def other_prints(self, pos):
        """``[(id, text, factor, what)]``: second printed numbers of the entry at ``pos``."""
        out = []
        p = self.partner(pos)
        if p:
            out.append((*p, "symmetric partner"))
        for other_base, grid, factor, _ in self.others:
            out.append((_cell_id(other_base, grid, pos), _norm(grid[pos[0]][pos[1]]), factor,
                        "same quantity printed elsewhere"))
        return out


def _same_quantity_prints(entry_id, key, shape, entries, same_quantity):
    """``[(other base, grid, factor, evidence)]``: the entry printed again elsewhere."""
    out = []
    for sq in same_quantity:
        if entry_id not in (sq.id, sq.other_id):
            continue
        other_id = sq.other_id if sq.id == entry_id else sq.id
        other = sq.other_entry if (sq.other_entry is not None and sq.id == entry_id) \
            else entries.get(other_id)
        if other is None:
            raise DataError("", other_id, f"same-quantity partner of {entry_id} not found")
        grid = _grid(other, key) if key in other else None
        if grid is None:
            continue
        if np.shape(grid) != shape:
            raise DataError("", other_id, f"same-quantity partner of {entry_id} has "
                                          f"shape {np.shape(grid)}, not {shape}")
        out.append((other_id + ("/imag" if key == "imag" else ""), grid,
                    parse_factor(other.get("factor", "1"), "", f"{other_id}.factor"),
                    sq.evidence))
    return out


def _neighbour_copies(entry_id, key, grid, entries, ours, same_quantity):
    """``[(neighbour id, NearCopy, ours of the neighbour)]`` for the entries just before
    and after in file order that this print nearly copies (a declared same-quantity pair
    is a second print, not a copy)."""
    shape = (len(grid), len(grid[0]))
    if shape[0] <= 1:
        return []
    declared = {frozenset((sq.id, sq.other_id)) for sq in same_quantity}
    ids = list(entries)
    k = ids.index(entry_id)
    out = []
    for nb in (ids[k - 1] if k > 0 else None, ids[k + 1] if k + 1 < len(ids) else None):
        if nb is None or frozenset((entry_id, nb)) in declared:
            continue
        if key not in entries[nb] or np.shape(_grid(entries[nb], key)) != shape:
            continue
        nc = near_copy(grid, _grid(entries[nb], key))
        if nc.is_near_copy:
            nb_base = nb + ("/imag" if key == "imag" else "")
            out.append((nb, nc, _ours_matrix(ours.get(nb_base, {}), shape)))
    return out
