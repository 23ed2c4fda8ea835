"""A report as Markdown and as one self-contained HTML page (CSS inline, figures embedded).

A :class:`Report` is a list of blocks — :class:`Heading`, :class:`Text`, :class:`Table`,
:class:`Figure`, or any other :class:`Block` — each rendering itself to Markdown and to
HTML and naming its headings for the contents list. The page around them is the Jinja2
template ``templates/report.html.j2``; text is Markdown (:mod:`pipeline.present.markdown`).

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
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import jinja2
from markupsafe import Markup

from pipeline.present.markdown import headings, render, render_inline, slug, strip_links
from pipeline.present.text import css_class, fmt

__all__ = ["Report", "Block", "Heading", "Text", "Table", "Figure", "Page", "LONG_TABLE",
           "TEMPLATES", "script_cells"]

LONG_TABLE = 15            # rows; longer tables fold into <details>
PACKAGE = Path(__file__).resolve().parents[1]   # the pipeline package
TEMPLATES = jinja2.Environment(loader=jinja2.PackageLoader("pipeline.present", "templates"),
                               autoescape=True, trim_blocks=True, lstrip_blocks=True,
                               keep_trailing_newline=False)
_CELL_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


@dataclass
class Page:
    """What a block renders into: the folder the page is written to and the anchors taken.

    Blocks call :meth:`anchor` once per heading, in the order of their
    :meth:`Block.headings`, so the ids match :meth:`Report.outline`.
    """

    base: Path
    taken: set = field(default_factory=set)

    def anchor(self, text):
        """A unique id for a heading of this text."""
        return slug(text, self.taken)


@dataclass
class Block:
    """One piece of a report. Subclasses render it; ``origin`` is ``(file, line)`` of the
    script line that added it (see :meth:`Report.sections_from_script`)."""

    origin: tuple | None = field(default=None, kw_only=True, compare=False, repr=False)

    def headings(self):
        """``[(level, text)]`` of the headings the block shows, in page order."""
        return []

    def markdown(self, page):
        """The block as Markdown (a string)."""
        raise NotImplementedError

    def html(self, page):
        """The block as HTML (a string); take heading ids from ``page.anchor``."""
        raise NotImplementedError


@dataclass
class Heading(Block):
    """A heading: level 2 starts a section, 3 a subsection."""

    level: int
    text: str

    def headings(self):
        return [(self.level, self.text)]

    def markdown(self, page):
        return "#" * self.level + " " + self.text

    def html(self, page):
        n = self.level
        return f'<h{n} id="{page.anchor(self.text)}">{render_inline(self.text)}</h{n}>'


@dataclass
class Text(Block):
    """Paragraphs of Markdown (headings in it are in the contents list too)."""

    source: str

    def headings(self):
        return headings(self.source)

    def markdown(self, page):
        return self.source

    def html(self, page):
        return render(self.source, page.taken)


@dataclass
class Table(Block):
    """A table; rows take the CSS class of their ``verdict_column``; cells of
    ``markdown_columns`` render as Markdown, the others are escaped."""

    df: object
    caption: str = ""
    verdict_column: str = "verdict"
    markdown_columns: tuple = ()
    fold: bool = False          # folded whatever its length (developer material)

    def markdown(self, page):
        cols = [str(c) for c in self.df.columns]
        lines = [f"*{self.caption}*", ""] if self.caption else []
        lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        lines += ["| " + " | ".join(fmt(v).replace("|", "\\|").replace("\n", " ")
                                    for v in rec) + " |"
                  for rec in self.df.itertuples(index=False)]
        return "\n".join(lines)

    def html(self, page):
        vcol = self.verdict_column if self.verdict_column in self.df.columns else None
        rows = [(css_class(rec[vcol]) if vcol else "",
                 [(isinstance(v, str), self._cell(k, v)) for k, v in rec.items()])
                for rec in self.df.to_dict("records")]
        return TEMPLATES.get_template("table.html.j2").render(
            head=[str(c) for c in self.df.columns], rows=rows,
            folded=self.fold or len(rows) > LONG_TABLE,
            caption=Markup(render_inline(self.caption)), tally=self._tally(vcol))

    def _cell(self, column, value):
        text = fmt(value)
        return Markup(render_inline(text)) if column in self.markdown_columns else text

    def _tally(self, vcol):
        if not vcol:
            return ""
        counts = self.df[vcol].value_counts(sort=False)
        return ": " + ", ".join(f"{n} {v}" for v, n in counts.items())


_FIGURE_NUMBER = re.compile(r"^(Figs?\.?\s*[\d.]+(?:\s*[–-]\s*[\d.]+)?)(:?)(.*)$", re.S)


@dataclass
class Figure(Block):
    """A PNG figure, embedded in the page as a data URI, with its caption (a leading
    figure number, ``Fig. 6.2`` or ``Figs 5.3–5.4``, in bold)."""

    path: Path
    caption: str = ""

    def markdown(self, page):
        rel = self.path.relative_to(page.base) if self.path.is_absolute() else self.path
        return f"![{self.caption}]({rel.as_posix()})\n\n*{self.caption}*"

    def html(self, page):
        path = self.path if self.path.is_absolute() else Path(page.base) / self.path
        return TEMPLATES.get_template("figure.html.j2").render(
            id=slug("figure " + path.stem), caption=self.caption,
            data=base64.b64encode(path.read_bytes()).decode("ascii"),
            caption_html=self.caption_html())

    def caption_html(self):
        """The caption as HTML, its figure number in bold."""
        m = _FIGURE_NUMBER.match(self.caption)
        if not m:
            return Markup(render_inline(self.caption))
        return Markup("<b>{}</b>{}").format(m.group(1), m.group(2)) + \
            Markup(render_inline(m.group(3)))


def _origin():
    """``(file, line)`` of the innermost caller outside the package (the script)."""
    frame = sys._getframe(1)
    while frame is not None:
        path = Path(frame.f_code.co_filename)
        if path.is_absolute() and not path.resolve().is_relative_to(PACKAGE):
            return str(path.resolve()), frame.f_lineno
        frame = frame.f_back
    return None


def script_cells(script):
    """The headings of the ``# %% [markdown]`` cells of a jupytext percent script.

    Parameters
    ----------
    script : str or Path

    Returns
    -------
    list of (int, str or None, int, str)
        ``(line, heading, level, text)`` per heading (1-based line; ``heading`` None and
        level 0 for the text before a cell's first heading); empty entries are left out.
    """
    out, current = [], None
    for number, line in enumerate(Path(script).read_text(encoding="utf-8").splitlines(), 1):
        if line.startswith("# %% [markdown]"):
            out.append(current := [number, None, 0, []])
        elif current is None or not line.startswith("#") or line.startswith("# %%"):
            current = None          # a code cell: its comments are not Markdown
        elif h := _CELL_HEADING.match(line[2:] if line.startswith("# ") else line[1:]):
            out.append(current := [number, h.group(2), len(h.group(1)), []])
        else:
            current[3].append(line[2:] if line.startswith("# ") else line[1:])
    return [(line, heading, level, "\n".join(text).strip())
            for line, heading, level, text in out if heading or "\n".join(text).strip()]


def script_sections(blocks, script, preamble):
    """``blocks`` with the headings (and text) of the script's Markdown cells put before
    the first block each cell's section holds (see the module doc)."""
    script = str(Path(script).resolve())
    cells = script_cells(script)
    heads = [c for c in cells if c[2] >= 2]
    intro = [Text(c[3]) for c in cells if c[2] <= 1 and c[3]][:1]
    out, current = [Heading(2, preamble), *intro], None
    for block in blocks:
        if block.origin and block.origin[0] == script:
            above = [c for c in heads if c[0] < block.origin[1]]
            if above and above[-1] is not current:
                current = above[-1]
                out.append(Heading(min(current[2], 3), current[1]))
                out += [Text(current[3])] if current[3] else []
        out.append(block)
    return out


def _toc_tree(toc):
    """``[(entry, [child entries])]`` of the contents list (deeper levels under the last
    top-level entry); each entry has ``anchor`` and ``text`` (HTML, links dropped)."""
    tree, top = [], min((lvl for lvl, _, _ in toc), default=2)
    for lvl, text, anchor in toc:
        entry = {"anchor": anchor, "text": Markup(render_inline(strip_links(text)))}
        if lvl == top or not tree:
            tree.append((entry, []))
        else:
            tree[-1][1].append(entry)
    return tree


def _toc_markdown(toc):
    """The contents list as a nested Markdown list of links."""
    top = min(lvl for lvl, _, _ in toc)
    return "**Contents**\n\n" + "\n".join(f"{'  ' * (lvl - top)}- [{text}](#{anchor})"
                                            for lvl, text, anchor in toc)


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
    """

    home_text = "← home"
    css = ("report.css",)          # style sheets of TEMPLATES, inlined in this order

    def __init__(self, title, home=None, toc_levels=(2, 3)):
        self.title, self.home, self.toc_levels = title, home, tuple(toc_levels)
        self.blocks = []

    def add(self, block):
        """Append a block (any :class:`Block`), remembering the script line that added it."""
        block.origin = block.origin or _origin()
        self.blocks.append(block)
        return block

    def section(self, title):
        """Start a section: it gets an anchor and a line in the contents list."""
        self.add(Heading(2, title))

    def heading(self, text, level=2):
        """A heading (level 2: a section, 3: a subsection, both in the contents list)."""
        self.add(Heading(level, text))

    def text(self, markdown):
        """A paragraph of Markdown (empty text adds nothing)."""
        if str(markdown or "").strip():
            self.add(Text(markdown))

    def table(self, df, caption="", verdict_column="verdict", markdown_columns=(), fold=False):
        """A table (see :class:`Table`); the DataFrame is copied; ``fold``: shown folded
        under its caption whatever its length (material for developers)."""
        self.add(Table(df.copy(), caption, verdict_column, tuple(markdown_columns), fold))

    def figure(self, path, caption):
        """A PNG figure, ``path`` relative to the folder the page is written to."""
        self.add(Figure(Path(path), caption))

    def sections_from_script(self, script, preamble="Set-up"):
        """Give the blocks sections from the script's Markdown cells (see the module doc);
        blocks before the first ``## `` heading go under ``preamble``, with the text of the
        script's first cell. Does nothing if the report has sections."""
        if not any(isinstance(b, Heading) and b.level == 2 for b in self.blocks):
            self.blocks = script_sections(self.blocks, script, preamble)

    def outline(self):
        """``[(level, text, anchor)]`` of every heading the page shows, the title first;
        the anchors are the ids :meth:`html` gives them."""
        page = Page(Path("."))
        return [(1, self.title, page.anchor(self.title))] + [
            (lvl, text, page.anchor(text)) for b in self.blocks for lvl, text in b.headings()]

    def toc(self):
        """The contents list: the :meth:`outline` entries of ``toc_levels``."""
        toc = [h for h in self.outline() if h[0] in self.toc_levels]
        return toc if len(toc) > 1 else []

    def markdown(self, base):
        """The report as Markdown; figure paths relative to ``base``."""
        page = Page(Path(base))
        head = [f"# {self.title}"] + ([f"[{self.home_text}]({self.home})"] if self.home else [])
        head += [_toc_markdown(self.toc())] if self.toc() else []
        return "\n\n".join(head + [b.markdown(page) for b in self.blocks]) + "\n"

    def html(self, base, page_name="report.html"):
        """The report as one HTML page; figures are read from ``base`` and embedded.

        Links to CSV files under ``base`` open an HTML view of the table, written beside
        the CSV (:mod:`pipeline.present.viewer`); a recording (``*.rrd``) in ``base`` is
        linked with the command that opens it; the foot shows the run's provenance
        (:mod:`pipeline.present.provenance`)."""
        from pipeline.present.provenance import provenance
        from pipeline.present.viewer import link_viewers
        title_id = slug(self.title)
        page = Page(Path(base), {title_id})
        foot = TEMPLATES.get_template("provenance.html.j2").render(rows=provenance())
        body = [link_viewers(b.html(page), base, page_name, foot) for b in self.blocks]
        recordings = sorted(p.name for p in Path(base).glob("*.rrd"))
        # the run's own file first (the others, one per group of runs, add "-group")
        main = min(recordings, key=len, default=None)
        recordings.sort(key=lambda name: name != main)
        return TEMPLATES.get_template("report.html.j2").render(
            title=self.title, title_id=title_id, home=self.home, home_text=self.home_text,
            toc=_toc_tree(self.toc()), body=body, css=Markup(self.style()),
            recordings=recordings, foot=Markup(foot)) + "\n"

    def fragment(self, base, blocks=None):
        """Some blocks (default: all) as one HTML fragment with the page's CSS, for a
        notebook cell's output (``IPython.display.HTML``); links stay relative to ``base``."""
        page = Page(Path(base))
        return (f"<style>{self.style()}</style>\n" +
                "\n".join(b.html(page) for b in (self.blocks if blocks is None else blocks)))

    def style(self):
        """The page's CSS: the sheets named by ``css``."""
        return "\n".join(TEMPLATES.loader.get_source(TEMPLATES, name)[0] for name in self.css)
