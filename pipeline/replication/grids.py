"""The thesis's printed items in their printed shape, each printed number beside ours.

:func:`side_by_side` turns a printed-value file (``data/thesis/chapterN.toml``) and a
chapter's comparison rows into :class:`Grid` objects, one per printed gain vector, matrix
or table; :class:`GridsBlock` shows them in a report (HTML: ``templates/grid.html.j2``;
Markdown: one table per grid, the verdict as a mark from :data:`VERDICT_MARKS`).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import jinja2
from markupsafe import Markup

from pipeline.present.document import Block, Text
from pipeline.present.markdown import render_inline, slug
from pipeline.present.text import blank, fmt, shorten
from pipeline.replication import compare

__all__ = ["Cell", "Grid", "GridsBlock", "side_by_side", "grid_html", "grid_markdown",
           "group_title", "VERDICT_MARKS", "TEMPLATES"]

VERDICT_MARKS = {"reproduced": "✓", "erratum": "E", "differs": "✗", "not-reproducible": "–",
                 "not-printed": "·", "not-compared": ""}
TEMPLATES = jinja2.Environment(
    loader=jinja2.PackageLoader("pipeline.replication", "templates"), autoescape=True,
    trim_blocks=True, lstrip_blocks=True)

@dataclass
class Cell:
    """One printed number beside ours (``row`` is None: printed but not compared)."""

    printed: str
    factor: str = ""
    row: dict | None = None


@dataclass
class Grid:
    """A printed item in its printed shape: ``cells[(row label, column label)]``."""

    title: str
    location: str
    factor: str
    rows: list = field(default_factory=list)
    cols: list = field(default_factory=list)
    cells: dict = field(default_factory=dict)
    row_titles: dict = field(default_factory=dict)

    def verdicts(self):
        return [c.row["verdict"] if c.row else "not-compared" for c in self.cells.values()]


def _is_vector(p):
    return isinstance(p, list) and all(isinstance(v, str) for v in p)


def _is_number(text):
    try:
        compare.parse_printed(text)
    except compare.DataError:
        return False
    return True


def _is_matrix(p):
    return isinstance(p, list) and p and all(_is_vector(r) for r in p) and \
        all(isinstance(r, list) for r in p)


def side_by_side(printed, comparison):
    """The printed items of a printed-value file as grids in their printed shape, each cell
    the printed string beside our value.

    Parameters
    ----------
    printed : dict
        The parsed printed-value file (``data/thesis/chapterN.toml``): lists of entries
        with ``id``, ``location``, ``printed`` (a string, a vector or a matrix of strings,
        exactly as printed) and optional ``factor``.
    comparison : DataFrame
        The chapter's comparison rows (``pipeline.replication.compare.COLUMNS``, and ``reading``,
        ``reading_value``, ``explained`` when present). Matrix entries are ``id[i,j]``,
        vector entries ``id[j]`` (or ``id/real[j]``, ``id/<key>[j]`` for a second printed
        list such as ``imag``), table cells ``id``.

    Returns
    -------
    list of (str, list of Grid)
        Per list of the file (``gains``, ``switching_matrices`` …), in file order; entries
        no comparison row names are left out. Consecutive vectors that share an id prefix
        (``T6.4/mB/light``, ``…/normal``, ``…/heavy``) form one grid, one row each, as the
        thesis prints them; table cells (entries with a ``table`` key) form one grid per
        printed table, rows by ``row``, columns by ``input`` (or ``quantity``).
    """
    rows = {r["id"]: r for r in comparison.to_dict("records")}
    groups = []
    for key, entries in printed.items():
        if not (isinstance(entries, list) and entries and
                all(isinstance(e, dict) and "id" in e and "printed" in e for e in entries)):
            continue
        grids = []
        for entry in entries:
            p = entry["printed"]
            if _is_matrix(p) and len(p) == 1 and f"{entry['id']}[1,1]" not in rows:
                entry, p = {**entry, "printed": p[0]}, p[0]     # a row vector, ids id[j]
            if _is_matrix(p):
                grid = _matrix_grid(entry, rows)
            elif _is_vector(p):
                grid = _vector_grid(entry, rows, grids)
            else:
                grid = _table_grid(entry, rows, grids)
            if grid is not None:
                grids.append(grid)
        grids = [g for g in grids if any(c.row for c in g.cells.values())]
        if grids:
            groups.append((key, grids))
    return groups


def _factor_text(entry):
    f = str(entry.get("factor", "")).strip()
    return "" if f in ("", "1") else f


def _matrix_grid(entry, rows):
    p = entry["printed"]
    g = Grid(entry["id"], entry.get("location", ""), _factor_text(entry),
             [str(i + 1) for i in range(len(p))], [str(j + 1) for j in range(len(p[0]))])
    for i, prow in enumerate(p):
        for j, s in enumerate(prow):
            g.cells[(str(i + 1), str(j + 1))] = Cell(s, g.factor,
                                                     rows.get(f"{entry['id']}[{i + 1},{j + 1}]"))
    return g


def _vector_grid(entry, rows, grids):
    """A vector joins the grid before it when it shares the id prefix and length."""
    id = entry["id"]
    prefix, _, last = id.rpartition("/")
    lists = [("printed", entry["printed"])] + [     # a second printed list, e.g. ``imag``
        (k, v) for k, v in entry.items()
        if k != "printed" and _is_vector(v) and len(v) == len(entry["printed"])
        and all(_is_number(x) for x in v)]
    variants = []      # every printed list, so the item shows whole (uncompared ones grey)
    for k, values in lists:
        names = [id, f"{id}/real"] if k == "printed" else [f"{id}/{k}"]
        found = next((n for n in names if any(f"{n}[{j + 1}]" in rows
                                              for j in range(len(values)))), None)
        variants.append((k, values, found))
    if not any(found for _, _, found in variants):
        return None
    prev = grids[-1] if grids else None
    factor = _factor_text(entry)
    join = (prev is not None and prefix and prev.title == prefix and factor == prev.factor
            and len(prev.cols) == len(entry["printed"]))
    if join:
        g = prev
    else:
        g = Grid(prefix or id, entry.get("location", ""), factor, [],
                 [str(j + 1) for j in range(len(entry["printed"]))])
    for k, values, name in variants:
        label = (last if prefix else id) + ("" if k == "printed" else f" ({k})")
        g.rows.append(label)
        g.row_titles[label] = entry.get("location", "")
        for j, s in enumerate(values):
            g.cells[(label, str(j + 1))] = Cell(s, factor,
                                                rows.get(f"{name}[{j + 1}]") if name else None)
    return None if join else g


def _table_grid(entry, rows, grids):
    """A printed table cell joins the grid of its table."""
    if entry["id"] not in rows:
        return None
    table = entry.get("table")
    title = f"Table {table}" if table else "Printed values"
    prev = next((g for g in grids if g.title == title), None)
    g = prev or Grid(title, entry.get("location", ""), "")
    row = str(entry.get("row", entry["id"]))
    if "input" in entry:
        col = entry["input"] if entry["input"] != "unknown" else \
            "? " + entry["id"].rsplit("/", 1)[-1]
    else:
        unit = entry.get("unit", "")
        col = str(entry.get("quantity", "value")) + (f" ({unit})" if unit else "")
    if row not in g.rows:
        g.rows.append(row)
        g.row_titles[row] = entry.get("location", "")
    if col not in g.cols:
        g.cols.append(col)
    g.cells[(row, col)] = Cell(str(entry["printed"]), _factor_text(entry), rows[entry["id"]])
    return None if prev else g


def _decimals(printed):
    m = re.search(r"\.(\d*)", printed)
    return len(m.group(1)) if m else 0


def _ours_text(cell):
    """Our value at the printed scale, two digits finer than the print."""
    r = cell.row
    if r is None:
        return ""
    if blank(r.get("reproduced")):
        return "—"
    value = float(r["reproduced"])
    if cell.factor:
        value /= float(cell.factor.replace(" ", ""))
    if not math.isfinite(value):
        return fmt(value)
    mantissa = re.sub(r"[eE].*$", "", cell.printed)
    return f"{value:.{min(_decimals(mantissa) + 2, 6)}f}"


def _explained(r):
    v = r.get("explained") if r else None
    if isinstance(v, str):
        return v.strip().lower() in ("true", "yes", "1")
    return bool(v) and not (isinstance(v, float) and math.isnan(v))


def _mark(r):
    """``†`` a named reading reproduces this differing print, ``‡`` a strict class without
    a reading (a cause shown by a computation), ``""`` otherwise."""
    if not r:
        return ""
    if _reading(r):
        return "†"
    return "‡" if r.get("verdict") == "differs" and _explained(r) else ""


def _reading(r):
    """``(name, value)`` of the reading under which the print reproduces, or None."""
    if not r or blank(r.get("reading")):
        return None
    return str(r["reading"]), r.get("reading_value")


def _cell_title(cell):
    r = cell.row
    shown = cell.printed + (f" × {cell.factor}" if cell.factor else "")
    if r is None:
        return f"printed {shown}; not compared"
    parts = [f"printed {shown}", f"ours {fmt(r.get('reproduced'))}", r["verdict"]]
    if not blank(r.get("abs_diff")):
        parts.insert(2, f"|diff| {fmt(r['abs_diff'])} (tolerance {fmt(r['tolerance'])})")
    reading = _reading(r)
    if reading:
        parts.append(f"reproduced under the reading {reading[0]!r}"
                     + (f" ({fmt(reading[1])})" if not blank(reading[1]) else ""))
    if not blank(r.get("class")):
        parts.append(f"class: {r['class']}")
    elif _explained(r):
        parts.append("explained")
    if not blank(r.get("note")):
        parts.append(str(r["note"]))
    return "; ".join(parts)


def _cell_notes(grid):
    """``[(cells, text)]``: each note (or reading) once, with the cells it is about."""
    notes = {}
    for (ri, cj), cell in grid.cells.items():
        r = cell.row
        if not r:
            continue
        where = _where(ri, cj)
        reading = _reading(r)
        if reading:           # one line per reading, each cell with the value it gives
            value = f" = {fmt(reading[1])}" if not blank(reading[1]) else ""
            notes.setdefault(f"† reproduced under the reading “{reading[0]}”",
                             []).append(where + value)
        if not blank(r.get("note")):
            notes.setdefault(str(r["note"]), []).append(where)
    compared = sum(1 for c in grid.cells.values() if c.row)
    return [(["every entry"] if len(cells) == compared > 1 and not text.startswith("†")
             else cells, text) for text, cells in notes.items()]


def _where(ri, cj):
    """How a note names a cell: ``[i,j]`` in a matrix, ``row[j]`` in a vector grid."""
    if ri.isdigit() and cj.isdigit():
        return f"[{ri},{cj}]"
    return f"{ri}[{cj}]" if cj.isdigit() else f"{ri} / {cj}"


def _verdict(cell):
    return cell.row["verdict"] if cell.row else "not-compared"


def _printed_text(cell, grid):
    """The printed string, with its factor when it is not the grid's."""
    per_cell = f" ×{cell.factor}" if cell.factor and cell.factor != grid.factor else ""
    return cell.printed + per_cell


def _cell_view(cell, grid):
    """What the grid template shows of one cell (None: no cell there)."""
    if cell is None:
        return None
    return {"verdict": _verdict(cell), "title": _cell_title(cell),
            "printed": _printed_text(cell, grid), "ours": _ours_text(cell),
            "mark": _mark(cell.row)}


def grid_html(grid):
    """One grid as HTML: title, where it is printed with the verdict tally, the cells
    (``printed | ours``, hover for the details) and the notes under it."""
    counts = {}
    for v in grid.verdicts():
        counts[v] = counts.get(v, 0) + 1
    rows = [(ri, grid.row_titles.get(ri, ""),
             [_cell_view(grid.cells.get((ri, cj)), grid) for cj in grid.cols])
            for ri in grid.rows]
    notes = [(", ".join(cells), Markup(render_inline(text))) for cells, text in _cell_notes(grid)]
    return TEMPLATES.get_template("grid.html.j2").render(
        grid=grid, id=slug("grid " + grid.title), where=shorten(grid.location), rows=rows,
        tally=", ".join(f"{n} {v}" for v, n in counts.items()), notes=notes)


def _cell_markdown(cell, grid):
    if cell is None:
        return ""
    mark = VERDICT_MARKS.get(_verdict(cell), "") + _mark(cell.row)
    return f"`{_printed_text(cell, grid)}` / {_ours_text(cell)} {mark}".strip()


def grid_markdown(grid):
    """One grid as Markdown lines: a bold title, a table, the notes as a list."""
    factor = f" (printed × {grid.factor})" if grid.factor else ""
    lines = [f"**{grid.title}**{factor}", "",
             "| | " + " | ".join(grid.cols) + " |", "|---|" + "---|" * len(grid.cols)]
    for ri in grid.rows:
        cells = [_cell_markdown(grid.cells.get((ri, cj)), grid) for cj in grid.cols]
        lines.append(f"| {ri} | " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return lines + [""] + [f"- {', '.join(c)}: {t}" for c, t in _cell_notes(grid)]


_GROUPS = {"gains": "Gains", "vectors": "Vectors and eigenvalues", "matrices": "Matrices",
           "tables": "Printed tables", "switching_matrices": "Switching matrices",
           "kalman_gains": "Kalman gains"}


def group_title(key):
    """The heading of a list of the printed-value file (``switching_matrices`` →
    ``Switching matrices``)."""
    return _GROUPS.get(key, key.replace("_", " ").capitalize())


@dataclass
class GridsBlock(Block):
    """The grids of :func:`side_by_side` in a report: the caption (Markdown), the verdict
    marks, then one subsection per group of the printed-value file."""

    groups: list
    caption: str = ""

    def headings(self):
        return Text(self.caption).headings() + [(3, group_title(k)) for k, _ in self.groups]

    def markdown(self, page):
        out = [self.caption, ""] if self.caption else []
        out += ["Cells: `printed` / ours, then the verdict: " + ", ".join(
            f"{m} {v}" for v, m in VERDICT_MARKS.items() if m) + ".", ""]
        for key, grids in self.groups:
            out += [f"### {group_title(key)}", ""]
            for g in grids:
                out += grid_markdown(g) + [""]
        return "\n".join(out).rstrip("\n")

    def html(self, page):
        out = [Text(self.caption).html(page)] if self.caption else []
        for key, grids in self.groups:
            out.append(f'<h3 id="{page.anchor(group_title(key))}">'
                       f"{Markup.escape(group_title(key))}</h3>")
            out.append('<div class="grids">' + "".join(grid_html(g) for g in grids) + "</div>")
        return "\n".join(out)
