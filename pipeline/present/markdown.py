"""Markdown → HTML for the reports, with markdown-it-py (CommonMark and tables).

Raw HTML in the text is escaped, not passed through, and links go through markdown-it's
own check (no ``javascript:``, ``vbscript:``, ``file:`` or ``data:`` targets), so text
that quotes a table cell or a note cannot inject anything into a page. Headings get ids
from :func:`slug`; one ``taken`` set shared by every call on a page keeps them unique, so
the contents list can link to each.
"""
from __future__ import annotations

import re

from markdown_it import MarkdownIt

__all__ = ["slug", "unique", "render", "render_inline", "headings", "strip_links"]

_LINK = re.compile(r"\[([^\]]*)\]\([^)]*\)")


def slug(text, taken=None):
    """An anchor for a heading, as GitHub makes them (so the Markdown's links work too).

    Parameters
    ----------
    text : str
        The heading as written (Markdown).
    taken : set of str, optional
        Anchors already on the page; the new one is made unique with ``-1``, ``-2`` … and
        added to it.

    Returns
    -------
    str
        Lower case, Markdown marks and punctuation dropped, spaces as ``-``.
    """
    plain = re.sub(r"[`*]|" + _LINK.pattern, r"\1", str(text)).strip().lower()
    base = re.sub(r"[^\w\- ]", "", plain).replace(" ", "-") or "section"
    return base if taken is None else unique(base, taken)


def unique(base, taken):
    """``base``, or ``base-1``, ``base-2``… when taken; the name returned is added to
    ``taken`` (a set)."""
    name, n = base, 0
    while name in taken:
        n += 1
        name = f"{base}-{n}"
    taken.add(name)
    return name


def strip_links(text):
    """Markdown text with each ``[label](url)`` replaced by its label (for a link's text)."""
    return _LINK.sub(r"\1", str(text))


def _heading_ids(state):
    """Core rule: an ``id`` on every heading, unique within ``env["taken"]``."""
    taken = state.env.setdefault("taken", set())
    tokens = state.tokens
    for i, token in enumerate(tokens):
        if token.type == "heading_open":
            token.attrSet("id", slug(tokens[i + 1].content, taken))


def _parser():
    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    md.core.ruler.push("heading_ids", _heading_ids)
    return md


_MD = _parser()


def render(text, taken=None):
    """Markdown text → HTML (paragraphs, headings, lists, code, tables, links).

    Parameters
    ----------
    text : str
        The Markdown.
    taken : set of str, optional
        Heading anchors already on the page (updated with the ones added here).

    Returns
    -------
    str
        HTML; raw HTML in ``text`` comes out escaped.
    """
    return _MD.render(str(text or ""), {"taken": set() if taken is None else taken}).strip()


def render_inline(text):
    """One line of Markdown (a table cell, a caption) → HTML without a ``<p>``."""
    return _MD.renderInline(str(text or ""))


def headings(text):
    """``[(level, text)]`` of the headings in Markdown text, in order (fenced code skipped),
    exactly the headings :func:`render` gives ids."""
    tokens = _MD.parse(str(text or ""))
    return [(int(t.tag[1]), tokens[i + 1].content) for i, t in enumerate(tokens)
            if t.type == "heading_open"]
