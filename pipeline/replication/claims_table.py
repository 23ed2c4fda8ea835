"""The claims a chapter tests (``pipeline.replication.claims``) as a report table: claim and
where the thesis makes it, what we found, the verdict, and the evidence one click away."""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from markupsafe import Markup

from pipeline.present.document import Block
from pipeline.present.markdown import render_inline
from pipeline.present.text import blank, css_class, fmt
from pipeline.replication.grids import TEMPLATES

__all__ = ["ClaimsBlock", "claims_html", "claims_markdown", "evidence_markdown"]

_EVIDENCE = re.compile(r"(?<![\w/.])((?:\.\./)?[\w.-]+(?:/[\w.-]+)*\."
                       r"(?:csv|html|md|png|toml|rrd)(?:#[\w-]+)?)")


def evidence_markdown(evidence, prefix="", base=None):
    """Evidence text with each file path in it as a Markdown link.

    Parameters
    ----------
    evidence : str
        The claim's evidence (paths such as ``tables/gains.csv`` among words).
    prefix : str
        Put before every path of a link (e.g. ``chapter6/`` on the index).
    base : str or Path, optional
        The folder the page is written to: a path naming no file there is not linked but
        marked *missing*.

    Returns
    -------
    str
        Markdown.
    """
    if blank(evidence):
        return ""

    def link(m):
        target = prefix + m.group(1)
        if base is not None and not (Path(base) / target.split("#", 1)[0]).exists():
            return f"`{m.group(1)}` (*missing*)"
        return f"[{m.group(1)}]({target})"

    return _EVIDENCE.sub(link, str(evidence))


def _cells(rec, prefix="", base=None):
    """``(claim, where, test, ours, verdict, evidence)`` of one claim row, as text."""
    claim = str(rec.get("claim", ""))
    where = "" if blank(rec.get("location")) else str(rec["location"])
    test = "" if blank(rec.get("test")) else str(rec["test"])
    return claim, where, test, fmt(rec.get("ours", "")), str(rec.get("verdict", "")), \
        evidence_markdown(rec.get("evidence"), prefix, base)


def _short_location(location):
    """``Ch. 4, §4.2 (heading lost …), discussion of …; repeated …`` → ``Ch. 4, §4.2``."""
    plain = re.sub(r"\s*\([^()]*\)", "", location).split(";")[0]
    return ", ".join(p.strip() for p in plain.split(",")[:2] if p.strip())


def _row_view(rec, prefix, base, brief):
    """What the claims template shows of one claim; ``brief`` (an overview): the section
    instead of page and line. What we found and the why are shown whole (no cell is cut,
    nothing is only on hover); the test's name is not shown (it is in claims.csv)."""
    claim, where, test, ours, verdict, evidence = _cells(rec, prefix, base)
    shown_where = _short_location(where) if brief else where
    return {"class": css_class(verdict), "claim": Markup(render_inline(claim)),
            "where": Markup(render_inline(shown_where)),
            "ours": Markup(render_inline(ours)), "verdict": verdict,
            "why": "" if blank(rec.get("why")) else str(rec["why"]),
            "evidence": Markup(render_inline(evidence))}


def claims_html(claims, prefix="", base=None, brief=False):
    """The claims as an HTML table, one row per claim coloured by its verdict.

    Parameters
    ----------
    claims : DataFrame
        Rows of ``pipeline.replication.claims.evaluate`` (``claim``, ``location``,
        ``test``, ``ours``, ``verdict``, ``evidence``).
    prefix, base
        As in :func:`evidence_markdown`.
    brief : bool
        An overview: locations shortened to the section.
    """
    rows = [_row_view(rec, prefix, base, brief) for rec in claims.to_dict("records")]
    return TEMPLATES.get_template("claims.html.j2").render(rows=rows)


def claims_markdown(claims, prefix="", base=None):
    """The claims as a Markdown table (lines)."""
    lines = ["| claim (where) | what we found | verdict | evidence |", "|---|---|---|---|"]
    for rec in claims.to_dict("records"):
        claim, where, _, ours, verdict, evidence = _cells(rec, prefix, base)
        text = claim + (f" ({where})" if where else "")
        why = "" if blank(rec.get("why")) else f" — {rec['why']}"
        lines.append("| " + " | ".join(s.replace("|", "\\|").replace("\n", " ") for s in
                                       (text, ours, f"**{verdict}**{why}", evidence)) + " |")
    return lines


@dataclass
class ClaimsBlock(Block):
    """A claims table in a report; evidence links are checked against the page's folder."""

    claims: object
    prefix: str = ""
    brief: bool = False

    def markdown(self, page):
        return "\n".join(claims_markdown(self.claims, self.prefix, page.base))

    def html(self, page):
        return claims_html(self.claims, self.prefix, page.base, self.brief)
