"""Evidence in the browser: a CSV as a self-contained HTML table page (sortable by a click
on a column, filterable by a text box; a few lines of vanilla script), and the rewriting of
a page's links to CSV files so that they open that page instead of downloading the file.
The CSV itself is never touched."""
from __future__ import annotations

import csv
import html
import re
from pathlib import Path

from markupsafe import Markup

__all__ = ["csv_page", "link_viewers", "VIEWER_SUFFIX"]

VIEWER_SUFFIX = ".html"        # tables/gains.csv is shown by tables/gains.csv.html
_HREF = re.compile(r'href="(?![a-z]+:|#|/)([^"#]+\.csv)(#[^"]*)?"')

_SCRIPT = """
const table = document.querySelector('table.viewer'), body = table.tBodies[0];
const rows = Array.from(body.rows), count = document.getElementById('count');
document.getElementById('filter').addEventListener('input', e => {
  const q = e.target.value.toLowerCase(); let n = 0;
  for (const r of rows) { const show = r.textContent.toLowerCase().includes(q);
    r.style.display = show ? '' : 'none'; n += show; }
  count.textContent = n + ' of ' + rows.length + ' rows';
});
table.tHead.querySelectorAll('th').forEach((th, i) => th.addEventListener('click', () => {
  const dir = th.dataset.dir === 'asc' ? -1 : 1;
  table.tHead.querySelectorAll('th').forEach(h => delete h.dataset.dir);
  th.dataset.dir = dir > 0 ? 'asc' : 'desc';
  const key = r => r.cells[i].textContent, num = s => s.trim() !== '' && !isNaN(Number(s));
  rows.sort((a, b) => { const x = key(a), y = key(b);
    return dir * (num(x) && num(y) ? Number(x) - Number(y) : x.localeCompare(y)); });
  rows.forEach(r => body.appendChild(r));
}));
"""

_STYLE = """
body { font-family: sans-serif; margin: 1em; color: #222 }
.scroll { overflow-x: auto; max-width: 100% }
table { border-collapse: collapse; font-size: 12px }
td, th { border: 1px solid #ccc; padding: 2px 6px; vertical-align: top; text-align: left;
         max-width: 480px; overflow-wrap: break-word }
th { background: #eee; cursor: pointer; position: sticky; top: 0; white-space: nowrap }
th[data-dir=asc]::after { content: " ▲" } th[data-dir=desc]::after { content: " ▼" }
td.w { min-width: 26em }            /* long text: a readable column, not a sliver */
td.n { text-align: right; font-family: monospace; white-space: nowrap }
input { font-size: 14px; padding: 2px 6px; width: 24em }
.reproduced, .holds, .full { background: #d7f0d7 }
.differs, .does-not-hold, .failed { background: #fbe3e3 }
.erratum, .holds-partly, .partial { background: #fff4d6 }
nav, .count { font-size: 13px; margin: .4em 0 }
footer { font-size: 12px; color: #444; border-top: 1px solid #ccc; margin-top: 1.5em }
footer dl { display: grid; grid-template-columns: max-content 1fr; gap: 0 1em; margin: .3em 0 }
footer dt { font-weight: bold } footer dd { margin: 0 }
"""


def _is_number(text):
    try:
        float(text)
        return True
    except ValueError:
        return False


def csv_page(path, back=None, foot=""):
    """The CSV at ``path`` as one HTML page (a string).

    Parameters
    ----------
    path : Path
        The CSV file.
    back : str, optional
        Relative link to the report that cites it.
    foot : str, optional
        HTML shown at the foot (the provenance).
    """
    path = Path(path)
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    head, body = (rows[0], rows[1:]) if rows else ([], [])
    verdict = next((head.index(c) for c in ("verdict", "replication") if c in head), None)
    e = html.escape
    lines = []
    for r in body:
        cls = (' class="' + re.sub(r"[^\w-]+", "-", r[verdict].strip().lower()) + '"'
               if verdict is not None and verdict < len(r) else "")
        cells = "".join(f'<td class="n">{e(c)}</td>' if _is_number(c) else
                        f'<td class="w">{e(c)}</td>' if len(c) > 60 else f"<td>{e(c)}</td>"
                        for c in r)
        lines.append(f"<tr{cls}>{cells}</tr>")
    nav = f'<a href="{e(back)}">← the report</a> · ' if back else ""
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>'
            f"{e(path.name)}</title><style>{_STYLE}</style></head><body>\n"
            f"<nav>{nav}<a href=\"{e(path.name)}\" download>download {e(path.name)}</a></nav>\n"
            f"<h1>{e(path.name)}</h1>\n"
            f'<p class="count"><input id="filter" placeholder="filter rows (any text)" '
            f'aria-label="filter rows"> <span id="count">{len(body)} of {len(body)} rows'
            f"</span> · click a column heading to sort</p>\n"
            f'<div class="scroll"><table class="viewer"><thead><tr>'
            + "".join(f"<th>{e(c)}</th>" for c in head) + "</tr></thead><tbody>\n"
            + "\n".join(lines) + f"\n</tbody></table></div>\n{foot}\n"
            f"<script>{_SCRIPT}</script>\n</body></html>\n")


def link_viewers(page_html, base, page_name="report.html", foot=""):
    """``page_html`` with every relative link to a CSV that exists under ``base`` pointed
    at its viewer page, which is written beside the CSV (``X.csv`` → ``X.csv.html``)."""
    base = Path(base)
    written = {}

    def repl(m):
        target = base / html.unescape(m.group(1))
        if not target.is_file():
            return m.group(0)
        viewer = target.with_name(target.name + VIEWER_SUFFIX)
        fresh = viewer.exists() and viewer.stat().st_mtime >= target.stat().st_mtime
        if target not in written and not fresh:     # the first page to cite it keeps it
            back = Path(*[".."] * (len(Path(html.unescape(m.group(1))).parts) - 1),
                        page_name).as_posix()
            viewer.write_text(csv_page(target, back, foot), encoding="utf-8")
            written[target] = viewer
        return f'href="{m.group(1)}{VIEWER_SUFFIX}"'

    return Markup(_HREF.sub(repl, str(page_html)))
