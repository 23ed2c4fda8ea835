"""A report that knows the thesis: the generic :class:`~pipeline.present.document.Report`
with printed-against-ours grids and claims tables, and their styles."""
from __future__ import annotations

from pipeline.present.document import Report
from pipeline.replication.claims_table import ClaimsBlock
from pipeline.replication.grids import TEMPLATES, GridsBlock

__all__ = ["ThesisReport"]


class ThesisReport(Report):
    """A :class:`~pipeline.present.document.Report` of the replication.

    Adds :meth:`grids` and :meth:`claims`; the home link leads back to the whole
    replication.
    """

    home_text = "← the whole replication"

    def grids(self, groups, caption=""):
        """Side-by-side printed grids (``pipeline.replication.grids.side_by_side``), one
        subsection per group; ``caption`` is Markdown shown above them."""
        self.add(GridsBlock(groups, caption))

    def claims(self, claims, link_prefix="", brief=False):
        """The claims a chapter tests (``pipeline.replication.claims``): claim, test, what
        we found, verdict, evidence (relative links, each prefixed with ``link_prefix``);
        ``brief`` leaves the tests out (an overview)."""
        self.add(ClaimsBlock(claims.copy(), link_prefix, brief))

    def style(self):
        """The generic CSS, then the grids' and claims' (``templates/thesis.css``)."""
        thesis = TEMPLATES.loader.get_source(TEMPLATES, "thesis.css")[0]
        return super().style() + "\n" + thesis
