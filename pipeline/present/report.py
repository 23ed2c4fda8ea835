"""A report as Markdown and as one self-contained HTML page (figures embedded).

A report is a list of blocks (headings, paragraphs, tables, figures, side-by-side printed
grids) rendered twice from the same content, so the Markdown reads well on its own and the
HTML needs no network. Text is Markdown; :func:`markdown_html` turns it into HTML (inline
code, bold, italics, links, lists, headings, fenced code), escaping everything else.

Sections
--------
:meth:`Report.section` starts a section: the blocks added after it belong to it, and the
contents list at the top of the page links to it (:meth:`Report.heading` with ``level=3``
starts a subsection). A script that calls neither still gets sections: every block
remembers the script line that added it (the innermost caller outside ``pipeline``), and
:meth:`Report.sections_from_script` puts each block under the last ``## `` heading of the
``# %% [markdown]`` cells (jupytext percent format) above that line, with the cell's text.
A report that has explicit sections is left as it is.

Tables longer than :data:`LONG_TABLE` rows fold into ``<details>`` with a summary line.
"""
from __future__ import annotations

import base64
import html
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from pipeline.replication import compare

__all__ = ["Report", "Grid", "Cell", "side_by_side", "scoreboard", "scoreboard_sentence",
           "markdown_html", "inline_html", "slug", "evidence_markdown", "fmt", "LONG_TABLE",
           "VERDICT_MARKS"]

LONG_TABLE = 15            # rows; longer tables fold into <details>
PACKAGE = Path(__file__).resolve().parents[1]   # the pipeline package

CSS = """body{font-family:sans-serif;max-width:1150px;margin:1.5em auto;padding:0 1em;
color:#222;line-height:1.4}table{border-collapse:collapse;font-size:12px;margin:.5em 0}
td,th{border:1px solid #ccc;padding:2px 6px;text-align:right;vertical-align:top}
th{background:#eee;text-align:left}td:first-child,th:first-child,td.t{text-align:left}
.reproduced,.holds,.full{background:#e3f6e3}.differs,.does-not-hold,.failed{background:#fbe3e3}
.erratum,.holds-partly,.partial{background:#fff4d6}.not-printed{background:#eef}
.not-reproducible,.not-testable,.not-compared,.not-assessable{background:#e6e6e6}
figure{margin:1em 0}figcaption{font-size:12px;color:#555}img{max-width:100%}
code{background:#f4f4f4;padding:0 2px}nav.home{font-size:13px}nav.toc{font-size:13px;
background:#fafafa;border:1px solid #ddd;padding:.3em 1em;margin:1em 0}nav.toc ol{margin:.2em 0}
nav.toc>ol{columns:2}nav.toc>ol>li{break-inside:avoid}
details>summary{cursor:pointer;font-size:13px;color:#333}
.caption{font-size:13px;color:#444;font-style:italic;margin:.6em 0 .2em}
.grids{display:flex;flex-wrap:wrap;gap:.4em 1.5em;align-items:flex-start}
.grid{margin:.3em 0 .6em;max-width:100%}.grid table{margin:.2em 0;font-size:11px}
.grid .title{font-size:13px;font-weight:bold}.grid .where{font-size:11px;color:#666;
max-width:520px}.grid td{white-space:nowrap;padding:1px 4px}.grid td .p{font-family:monospace}
.grid td .o{color:#555;font-family:monospace}.grid td .sep{color:#aaa;padding:0 2px}
.mark{color:#a05a00;font-weight:bold}.notes{font-size:11px;color:#444;max-width:560px;
margin:.2em 0 0 1.2em;padding:0}.claim .test{font-size:11px;color:#555}
td.claim{text-align:left;max-width:430px}td.found{text-align:left;max-width:330px}"""

VERDICT_MARKS = {"reproduced": "✓", "erratum": "E", "differs": "✗", "not-reproducible": "–",
                 "not-printed": "·", "not-compared": ""}


def fmt(v):
    """Format a cell: floats to 6 significant digits, NaN as empty."""
    if isinstance(v, float):
        if math.isnan(v):
            return ""
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return f"{v:.6g}"
    return str(v)


def _blank(v):
    return v is None or (isinstance(v, float) and math.isnan(v)) or str(v).strip() == ""


def slug(text, taken=None):
    """An anchor for a heading, as GitHub makes them (so the Markdown's links work too):
    lower case, Markdown marks and punctuation dropped, spaces as ``-``; ``taken`` (a set)
    makes it unique with ``-1``, ``-2`` …"""
    plain = re.sub(r"[`*]|\[([^\]]*)\]\([^)]*\)", r"\1", str(text)).strip().lower()
    base = re.sub(r"[^\w\- ]", "", plain).replace(" ", "-") or "section"
    if taken is None:
        return base
    name, n = base, 0
    while name in taken:
        n += 1
        name = f"{base}-{n}"
    taken.add(name)
    return name


# --- Markdown -> HTML ---------------------------------------------------------------------

_CODE = re.compile(r"(?<!`)(`+)(?!`)(.+?)(?<!`)\1(?!`)")
_LINK = re.compile(r"\[([^\]\n]+)\]\(([^()\s]+)\)")
_SAFE_URL = re.compile(r"^(https?:|mailto:|#|[\w./~%-])", re.I)
_BOLD = re.compile(r"\*\*(?=\S)(.+?)(?<=\S)\*\*|(?<!\w)__(?=\S)(.+?)(?<=\S)__(?!\w)")
_ITALIC = re.compile(r"(?<![\w*])\*(?=[^\s*])(.+?)(?<=[^\s*])\*(?![\w*])"
                     r"|(?<!\w)_(?=[^\s_])(.+?)(?<=[^\s_])_(?!\w)")


def inline_html(text):
    """One line of Markdown → HTML: ```code```, ``**bold**``, ``*italic*``, ``[text](url)``;
    everything else escaped (``<``, ``&``, ``>``, quotes)."""
    held = []

    def hold(fragment):
        held.append(fragment)
        return f"\x00{len(held) - 1}\x00"

    def code(m):
        body = m.group(2)
        if body.startswith(" ") and body.endswith(" ") and body.strip():
            body = body[1:-1]
        return hold(f"<code>{html.escape(body)}</code>")

    def link(m):
        url = m.group(2)
        if not _SAFE_URL.match(url) or url.lower().startswith("javascript:"):
            return m.group(0)
        # Only the tags are held: the link text still gets escaped and emphasised.
        return hold(f'<a href="{html.escape(url, quote=True)}">') + m.group(1) + hold("</a>")

    s = _CODE.sub(code, str(text).replace("\x00", ""))
    s = _LINK.sub(link, s)
    s = html.escape(s, quote=False)
    s = _BOLD.sub(lambda m: f"<b>{m.group(1) or m.group(2)}</b>", s)
    s = _ITALIC.sub(lambda m: f"<em>{m.group(1) or m.group(2)}</em>", s)
    return re.sub(r"\x00(\d+)\x00", lambda m: held[int(m.group(1))], s)


_ITEM = re.compile(r"^(\s*)([-*+]|\d+[.)])\s+(.*)$")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def markdown_html(text, heading_ids=None):
    """Markdown → HTML: paragraphs, ``#`` headings, ``-``/``*``/``1.`` lists (an indented
    line continues the item above; a deeper item nests), fenced code, and the inline marks
    of :func:`inline_html`. ``heading_ids`` (a set) makes heading anchors unique."""
    out, para, lists = [], [], []       # lists: stack of (indent, tag) with an open <li>

    def flush_para():
        if para:
            out.append("<p>" + " ".join(inline_html(p) for p in para) + "</p>")
            para.clear()

    def close_lists(indent=-1):
        while lists and lists[-1][0] > indent:
            out.append(f"</li></{lists.pop()[1]}>")

    lines = str(text).replace("\r\n", "\n").split("\n")
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.strip().startswith("```"):
            flush_para(), close_lists()
            body, i = [], i + 1
            while i < len(lines) and not lines[i].strip().startswith("```"):
                body.append(lines[i])
                i += 1
            out.append("<pre><code>" + html.escape("\n".join(body)) + "</code></pre>")
        elif not line.strip():
            flush_para()
            if lists and not (i + 1 < len(lines) and (_ITEM.match(lines[i + 1]) or
                                                      lines[i + 1].startswith(" "))):
                close_lists()
        elif h := _HEADING.match(line):
            flush_para(), close_lists()
            n, title = len(h.group(1)), h.group(2)
            anchor = slug(title, heading_ids)
            out.append(f'<h{n} id="{anchor}">{inline_html(title)}</h{n}>')
        elif item := _ITEM.match(line):
            flush_para()
            indent = len(item.group(1))
            tag = "ol" if item.group(2)[0].isdigit() else "ul"
            if lists and indent > lists[-1][0]:
                out.append(f"<{tag}><li>")
                lists.append((indent, tag))
            else:
                close_lists(indent)
                if lists and lists[-1][1] == tag:
                    out.append("</li><li>")
                else:
                    close_lists(indent - 1)
                    out.append(f"<{tag}><li>")
                    lists.append((indent, tag))
            out.append(inline_html(item.group(3)))
        elif lists and line.startswith(" "):
            out.append(" " + inline_html(line.strip()))
        else:
            close_lists()
            para.append(line.strip())
        i += 1
    flush_para(), close_lists()
    return "\n".join(out)


# --- Side-by-side printed grids -------------------------------------------------------------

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
    if _blank(r.get("reproduced")):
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
    """``†`` a named reading reproduces this differing print, ``‡`` its note states the
    cause, ``""`` otherwise."""
    if not r:
        return ""
    if _reading(r):
        return "†"
    return "‡" if r.get("verdict") == "differs" and _explained(r) else ""


def _reading(r):
    """``(name, value)`` of the reading under which the print reproduces, or None."""
    if not r or _blank(r.get("reading")):
        return None
    return str(r["reading"]), r.get("reading_value")


def _cell_title(cell):
    r = cell.row
    shown = cell.printed + (f" × {cell.factor}" if cell.factor else "")
    if r is None:
        return f"printed {shown}; not compared"
    parts = [f"printed {shown}", f"ours {fmt(r.get('reproduced'))}", r["verdict"]]
    if not _blank(r.get("abs_diff")):
        parts.insert(2, f"|diff| {fmt(r['abs_diff'])} (tolerance {fmt(r['tolerance'])})")
    reading = _reading(r)
    if reading:
        parts.append(f"reproduced under the reading {reading[0]!r}"
                     + (f" ({fmt(reading[1])})" if not _blank(reading[1]) else ""))
    if _explained(r):
        parts.append("explained")
    if not _blank(r.get("note")):
        parts.append(str(r["note"]))
    return "; ".join(parts)


def _cell_notes(grid):
    """``[(cells, text)]``: each note (or reading) once, with the cells it is about."""
    notes = {}
    for (ri, cj), cell in grid.cells.items():
        r = cell.row
        if not r:
            continue
        if ri.isdigit() and cj.isdigit():
            where = f"[{ri},{cj}]"
        elif cj.isdigit():
            where = f"{ri}[{cj}]"
        else:
            where = f"{ri} / {cj}"
        reading = _reading(r)
        if reading:           # one line per reading, each cell with the value it gives
            value = f" = {fmt(reading[1])}" if not _blank(reading[1]) else ""
            notes.setdefault(f"† reproduced under the reading “{reading[0]}”",
                             []).append(where + value)
        if not _blank(r.get("note")):
            notes.setdefault(str(r["note"]), []).append(where)
    compared = sum(1 for c in grid.cells.values() if c.row)
    return [(["every entry"] if len(cells) == compared > 1 and not text.startswith("†")
             else cells, text) for text, cells in notes.items()]


def _grid_html(grid):
    counts = {}
    for v in grid.verdicts():
        counts[v] = counts.get(v, 0) + 1
    head = "".join(f"<th>{html.escape(c)}</th>" for c in grid.cols)
    body = []
    for ri in grid.rows:
        title = grid.row_titles.get(ri, "")
        cells = [f'<th title="{html.escape(title, quote=True)}">{html.escape(ri)}</th>']
        for cj in grid.cols:
            cell = grid.cells.get((ri, cj))
            if cell is None:
                cells.append('<td class="not-compared"></td>')
                continue
            verdict = cell.row["verdict"] if cell.row else "not-compared"
            mark = _mark(cell.row)
            per_cell = f" ×{cell.factor}" if cell.factor and cell.factor != grid.factor else ""
            cells.append(
                f'<td class="{verdict}" title="{html.escape(_cell_title(cell), quote=True)}">'
                f'<span class="p">{html.escape(cell.printed + per_cell)}</span>'
                f'<span class="sep">|</span><span class="o">{html.escape(_ours_text(cell))}'
                f'</span>{f"<span class=mark>{mark}</span>" if mark else ""}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    factor = f" — printed × {html.escape(grid.factor)}" if grid.factor else ""
    tally = ", ".join(f"{n} {v}" for v, n in counts.items())
    notes = "".join(f"<li><b>{html.escape(', '.join(c))}</b>: {inline_html(t)}</li>"
                    for c, t in _cell_notes(grid))
    return (f'<div class="grid" id="{html.escape(slug("grid " + grid.title))}">'
            f'<div class="title">{html.escape(grid.title)}{factor}</div>'
            f'<div class="where" title="{html.escape(grid.location, quote=True)}">'
            f"{html.escape(_short(grid.location))} — {html.escape(tally)}</div>"
            f"<table><thead><tr><th></th>{head}</tr></thead><tbody>{''.join(body)}</tbody>"
            f"</table>{f'<ul class=notes>{notes}</ul>' if notes else ''}</div>")


def _short(location, n=110):
    return location if len(location) <= n else location[: n - 1].rstrip() + "…"


def _grid_markdown(grid):
    factor = f" (printed × {grid.factor})" if grid.factor else ""
    lines = [f"**{grid.title}**{factor}", "",
             "| | " + " | ".join(grid.cols) + " |", "|---|" + "---|" * len(grid.cols)]
    for ri in grid.rows:
        cells = []
        for cj in grid.cols:
            cell = grid.cells.get((ri, cj))
            if cell is None:
                cells.append("")
                continue
            verdict = cell.row["verdict"] if cell.row else "not-compared"
            mark = VERDICT_MARKS.get(verdict, "") + _mark(cell.row)
            per_cell = f" ×{cell.factor}" if cell.factor and cell.factor != grid.factor else ""
            cells.append(f"`{cell.printed}{per_cell}` / {_ours_text(cell)} {mark}".strip())
        lines.append(f"| {ri} | " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    lines += [""] + [f"- {', '.join(c)}: {t}" for c, t in _cell_notes(grid)]
    return lines


# --- The scoreboard -------------------------------------------------------------------------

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


# --- The report ------------------------------------------------------------------------------

def _origin():
    """``(file, line)`` of the innermost caller outside this package (the script)."""
    frame = sys._getframe(2)
    while frame is not None:
        path = Path(frame.f_code.co_filename)
        if path.is_absolute() and not path.resolve().is_relative_to(PACKAGE):
            return str(path.resolve()), frame.f_lineno
        frame = frame.f_back
    return None


def _meta(block):
    return block[-1] if isinstance(block[-1], dict) else {}


def script_cells(script):
    """The ``# %% [markdown]`` cells of a jupytext percent script: ``[(line, heading, level,
    text)]`` per heading (``heading`` None for the text before a cell's first heading);
    ``line`` is 1-based."""
    lines = Path(script).read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        if not lines[i].startswith("# %% [markdown]"):
            i += 1
            continue
        current = [i + 1, None, 0, []]
        i += 1
        while i < len(lines) and lines[i].startswith("#") and not lines[i].startswith("# %%"):
            text = lines[i][2:] if lines[i].startswith("# ") else lines[i][1:]
            h = _HEADING.match(text)
            if h:
                out.append(current)
                current = [i + 1, h.group(2), len(h.group(1)), []]
            else:
                current[3].append(text)
            i += 1
        out.append(current)
    return [(line, heading, level, "\n".join(text).strip())
            for line, heading, level, text in out if heading or "\n".join(text).strip()]


class Report:
    """Blocks of a report; render with :meth:`markdown` and :meth:`html`.

    Parameters
    ----------
    title : str
        The page title (``<h1>``).
    home : str, optional
        Relative link to the page above (e.g. ``../index.html``), shown at the top.
    toc_levels : tuple of int
        Heading levels the contents list shows.

    Blocks are tuples ``(kind, …)`` — ``("h", level, text)``, ``("p", markdown)``,
    ``("t", df, caption, verdict_column)``, ``("f", path, caption)``, ``("g", groups,
    caption)``, ``("c", claims)`` — optionally ending in a dict (the script line that added
    it, display options). Code may insert such tuples directly.
    """

    def __init__(self, title, home=None, toc_levels=(2, 3)):
        self.title = title
        self.home = home
        self.toc_levels = tuple(toc_levels)
        self.blocks = []

    def _add(self, *block, **meta):
        origin = _origin()
        if origin:
            meta["origin"] = origin
        self.blocks.append((*block, meta) if meta else block)

    def section(self, title):
        """Start a section: it gets an anchor and a line in the contents list."""
        self._add("h", 2, title)

    def heading(self, text, level=2):
        """A heading (level 2: a section, 3: a subsection, both in the contents list)."""
        self._add("h", level, text)

    def text(self, markdown):
        """A paragraph of Markdown (empty text adds nothing)."""
        if str(markdown or "").strip():
            self._add("p", markdown)

    def table(self, df, caption="", verdict_column="verdict", markdown_columns=()):
        """A table; rows take the class of their ``verdict_column``; cells of
        ``markdown_columns`` are rendered as Markdown (links), the others escaped."""
        self._add("t", df.copy(), caption, verdict_column, markdown=tuple(markdown_columns))

    def figure(self, path, caption):
        self._add("f", Path(path), caption)

    def grids(self, groups, caption=""):
        """Side-by-side printed grids (:func:`side_by_side`), one subsection per group."""
        self._add("g", groups, caption)

    def claims(self, claims, link_prefix="", brief=False):
        """The claims a chapter tests (``pipeline.replication.claims``): claim, test, what we found,
        verdict, evidence (relative links, each prefixed with ``link_prefix``); ``brief``
        leaves the tests out (an overview)."""
        self._add("c", claims.copy(), prefix=link_prefix, brief=brief)

    def has_sections(self):
        return any(b[0] == "h" and b[1] == 2 for b in self.blocks)

    def sections_from_script(self, script, preamble="Set-up"):
        """Give the blocks sections from the script's Markdown cells (see the module doc).

        Blocks added before the script's first ``## `` heading go under ``preamble``, with
        the text of the script's first cell. Does nothing if the report has sections.
        """
        if self.has_sections():
            return
        script = str(Path(script).resolve())
        cells = script_cells(script)
        heads = [c for c in cells if c[2] >= 2]
        intro = [c[3] for c in cells if c[2] <= 1 and c[3]]
        blocks, current = [("h", 2, preamble)] + [("p", t) for t in intro[:1]], None
        for b in self.blocks:
            origin = _meta(b).get("origin")
            if origin and origin[0] == script:
                above = [c for c in heads if c[0] < origin[1]]
                if above and above[-1] is not current:
                    current = above[-1]
                    blocks.append(("h", min(current[2], 3), current[1]))
                    if current[3]:
                        blocks.append(("p", current[3]))
            blocks.append(b)
        self.blocks = blocks

    def outline(self):
        """``[(level, text, anchor)]`` of every heading the page shows, in order (the title
        first); the anchors are the ids :meth:`html` gives them."""
        taken, out = set(), [(1, self.title, slug(self.title, set()))]
        taken.add(out[0][2])
        for b in self.blocks:
            if b[0] == "h":
                out.append((b[1], b[2], slug(b[2], taken)))
            elif b[0] == "p":
                for line in _outside_fences(b[1]):
                    h = _HEADING.match(line)
                    if h:
                        out.append((len(h.group(1)), h.group(2), slug(h.group(2), taken)))
            elif b[0] == "g":
                for line in _outside_fences(b[2]):
                    h = _HEADING.match(line)
                    if h:
                        out.append((len(h.group(1)), h.group(2), slug(h.group(2), taken)))
                for key, _ in b[1]:
                    out.append((3, _group_title(key), slug(_group_title(key), taken)))
        return out

    def toc(self):
        """The contents list: ``[(level, text, anchor)]`` of the headings of
        ``toc_levels``."""
        return [h for h in self.outline() if h[0] in self.toc_levels]

    # --- Markdown ---
    def markdown(self, base):
        out = [f"# {self.title}", ""]
        if self.home:
            out += [f"[← the whole replication]({self.home})", ""]
        toc = self.toc()
        if len(toc) > 1:
            out += ["**Contents**", ""] + [f"{'  ' * (lvl - 2)}- [{t}](#{a})"
                                           for lvl, t, a in toc] + [""]
        for b in self.blocks:
            kind = b[0]
            if kind == "h":
                out += ["#" * b[1] + " " + b[2], ""]
            elif kind == "p":
                out += [b[1], ""]
            elif kind == "t":
                df, caption = b[1], b[2]
                if caption:
                    out += [f"*{caption}*", ""]
                out += _md_table(df) + [""]
            elif kind == "f":
                rel = b[1].relative_to(base) if b[1].is_absolute() else b[1]
                out += [f"![{b[2]}]({rel.as_posix()})", "", f"*{b[2]}*", ""]
            elif kind == "g":
                if b[2]:
                    out += [b[2], ""]
                out += ["Cells: `printed` / ours, then the verdict: " + ", ".join(
                    f"{m} {v}" for v, m in VERDICT_MARKS.items() if m) + ".", ""]
                for key, grids in b[1]:
                    out += [f"### {_group_title(key)}", ""]
                    for g in grids:
                        out += _grid_markdown(g) + [""]
            elif kind == "c":
                out += _md_claims(b[1], _meta(b).get("prefix", ""), base) + [""]
        return "\n".join(out)

    # --- HTML ---
    def html(self, base):
        outline = self.outline()
        taken = {a for _, _, a in outline[:1]}     # text headings draw from the same pool
        anchors = iter(a for lvl, _, a in outline[1:])
        body = []
        if self.home:
            body.append(f'<nav class="home"><a href="{html.escape(self.home)}">← the whole '
                        "replication</a></nav>")
        body.append(f'<h1 id="{outline[0][2]}">{html.escape(self.title)}</h1>')
        toc = [h for h in outline if h[0] in self.toc_levels]
        if len(toc) > 1:
            body.append(_toc_html(toc))

        def text(markdown):
            rendered = markdown_html(markdown, taken)
            for _ in re.findall(r"<h\d id=", rendered):
                next(anchors)
            return rendered

        for b in self.blocks:
            kind = b[0]
            if kind == "h":
                anchor = next(anchors)
                taken.add(anchor)
                body.append(f'<h{b[1]} id="{anchor}">{inline_html(b[2])}</h{b[1]}>')
            elif kind == "p":
                body.append(text(b[1]))
            elif kind == "t":
                df, caption, vcol = b[1], b[2], b[3]
                table = _html_table(df, vcol, _meta(b).get("markdown", ()))
                cap = inline_html(caption) if caption else ""
                if len(df) > LONG_TABLE:
                    body.append(f"<details><summary>{cap or 'Table'} — {len(df)} rows"
                                f"{_tally(df, vcol)} (click to show)</summary>{table}</details>")
                else:
                    if cap:
                        body.append(f'<p class="caption">{cap}</p>')
                    body.append(table)
            elif kind == "f":
                path = b[1] if b[1].is_absolute() else Path(base) / b[1]
                data = base64.b64encode(path.read_bytes()).decode("ascii")
                body.append(f'<figure id="{html.escape(slug("figure " + path.stem))}">'
                            f'<img alt="{html.escape(b[2], quote=True)}" '
                            f'src="data:image/png;base64,{data}"><figcaption>'
                            f"{_caption_html(b[2])}</figcaption></figure>")
            elif kind == "g":
                if b[2]:
                    body.append(text(b[2]))
                for key, grids in b[1]:
                    anchor = next(anchors)
                    taken.add(anchor)
                    body.append(f'<h3 id="{anchor}">{html.escape(_group_title(key))}</h3>')
                    body.append('<div class="grids">' + "".join(_grid_html(g) for g in grids)
                                + "</div>")
            elif kind == "c":
                body.append(_html_claims(b[1], _meta(b).get("prefix", ""), base,
                                         _meta(b).get("brief", False)))
        return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>"
                f"{html.escape(self.title)}</title><style>{CSS}</style></head><body>"
                + "\n".join(body) + "</body></html>\n")


def _outside_fences(markdown):
    """The lines of Markdown text outside fenced code."""
    fenced = False
    for line in str(markdown or "").split("\n"):
        if line.strip().startswith("```"):
            fenced = not fenced
        elif not fenced:
            yield line


_GROUPS = {"gains": "Gains", "vectors": "Vectors and eigenvalues", "matrices": "Matrices",
           "tables": "Printed tables", "switching_matrices": "Switching matrices",
           "kalman_gains": "Kalman gains"}


def _group_title(key):
    return _GROUPS.get(key, key.replace("_", " ").capitalize())


def _toc_html(toc):
    out, level = ["<nav class='toc'><b>Contents</b><ol>"], 2
    for i, (lvl, text, anchor) in enumerate(toc):
        if lvl > level:
            out.append("<ol>")
        elif lvl < level:
            out.append("</li></ol></li>")
        elif i:
            out.append("</li>")
        text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)     # no links inside a link
        out.append(f'<li><a href="#{anchor}">{inline_html(text)}</a>')
        level = lvl
    out.append("</li>" + ("</ol></li>" if level > 2 else "") + "</ol></nav>")
    return "".join(out)


def _caption_html(caption):
    """A figure caption with its thesis number (``Fig. 6.2``, ``Figs 5.3–5.4``) in bold."""
    m = re.match(r"^(Figs?\.?\s*[\d.]+(?:\s*[–-]\s*[\d.]+)?)(:?)(.*)$", caption, re.S)
    if not m:
        return inline_html(caption)
    return f"<b>{html.escape(m.group(1))}</b>{m.group(2)}{inline_html(m.group(3))}"


def _tally(df, vcol):
    if not vcol or vcol not in df.columns:
        return ""
    counts = df[vcol].value_counts(sort=False)
    return ": " + ", ".join(f"{n} {v}" for v, n in counts.items())


def _md_table(df):
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for rec in df.itertuples(index=False):
        lines.append("| " + " | ".join(fmt(v).replace("|", "\\|").replace("\n", " ")
                                       for v in rec) + " |")
    return lines


def _css_class(value):
    return re.sub(r"[^\w-]+", "-", str(value).strip().lower()).strip("-")


def _html_table(df, vcol, md_cols=()):
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    rows = []
    for rec in df.to_dict("records"):
        cls = f' class="{_css_class(rec[vcol])}"' if vcol and vcol in rec else ""
        cells = "".join(
            f"<td{' class=t' if isinstance(v, str) else ''}>"
            f"{inline_html(fmt(v)) if k in md_cols else html.escape(fmt(v))}</td>"
            for k, v in rec.items())
        rows.append(f"<tr{cls}>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


_EVIDENCE = re.compile(r"(?<![\w/.])((?:\.\./)?[\w.-]+(?:/[\w.-]+)*\.(?:csv|html|md|png|toml|rrd)"
                       r"(?:#[\w-]+)?)")


def evidence_markdown(evidence, prefix="", base=None):
    """Evidence text with each file path in it as a Markdown link (``prefix`` + path).

    With ``base`` (the folder the page is written to), a path that names no file there is
    not linked but marked *missing*."""
    if _blank(evidence):
        return ""

    def link(m):
        target = prefix + m.group(1)
        if base is not None and not (Path(base) / target.split("#", 1)[0]).exists():
            return f"`{m.group(1)}` (*missing*)"
        return f"[{m.group(1)}]({target})"

    return _EVIDENCE.sub(link, str(evidence))


def _claim_cells(rec, prefix="", base=None):
    claim = str(rec.get("claim", ""))
    where = "" if _blank(rec.get("location")) else str(rec["location"])
    test = "" if _blank(rec.get("test")) else str(rec["test"])
    return claim, where, test, fmt(rec.get("ours", "")), str(rec.get("verdict", "")), \
        evidence_markdown(rec.get("evidence"), prefix, base)


def _html_claims(claims, prefix="", base=None, brief=False):
    """The findings: one row per claim, coloured by verdict, evidence one click away."""
    rows = []
    for rec in claims.to_dict("records"):
        claim, where, test, ours, verdict, evidence = _claim_cells(rec, prefix, base)
        full_where, full_ours = where, ours
        if brief:              # an overview: the section, not the page and line numbers
            test, where, ours = "", _short_location(where), _short(ours, 150)
        where_html = (f' <span class=test title="{html.escape(full_where, quote=True)}">'
                      f"({inline_html(where)})</span>" if where else "")
        rows.append(
            f'<tr class="{_css_class(verdict)}"><td class="claim">{inline_html(claim)}'
            f"{where_html}"
            f'{f"<div class=test>Test: {_test_html(test)}</div>" if test else ""}</td>'
            f'<td class="found" title="{html.escape(full_ours, quote=True)}">'
            f"{inline_html(ours)}</td><td class=t><b>{html.escape(verdict)}"
            f"</b></td><td class=t>{inline_html(evidence)}</td></tr>")
    return ("<table class='claims'><thead><tr><th>The thesis claims (where)</th>"
            "<th>What we found</th><th>Verdict</th><th>Evidence</th></tr></thead><tbody>"
            + "".join(rows) + "</tbody></table>")


def _test_html(test):
    """A claim's test: its name in ``pipeline.replication.claims.TESTS`` (the test modules of
    that package) shown as code under the package's name; other text as is."""
    if re.fullmatch(r"[A-Za-z_]\w*", test):
        return f"<code>pipeline.replication.claims.{html.escape(test)}</code>"
    return inline_html(test)


def _short_location(location):
    """``Ch. 4, §4.2 (heading lost …), discussion of …; repeated …`` → ``Ch. 4, §4.2``."""
    plain = re.sub(r"\s*\([^()]*\)", "", location).split(";")[0]
    return ", ".join(p.strip() for p in plain.split(",")[:2] if p.strip())


def _md_claims(claims, prefix="", base=None):
    lines = ["| claim (where) | what we found | verdict | evidence |", "|---|---|---|---|"]
    for rec in claims.to_dict("records"):
        claim, where, test, ours, verdict, evidence = _claim_cells(rec, prefix, base)
        text = claim + (f" ({where})" if where else "")
        lines.append("| " + " | ".join(s.replace("|", "\\|").replace("\n", " ") for s in
                                       (text, ours, f"**{verdict}**", evidence)) + " |")
    return lines
