"""Forensic misprint search: which single typesetting change of a printed number makes
ours reproduce it, and which *second, independent printed number* confirms that change.

A comparison row that ``differs`` (see :mod:`pipeline.replication.compare`) may be a
misprint. This package tries, for every such row, each single change a typesetter (or a
copy by hand) makes to a number string, and keeps the changes under which ours
reproduces the changed print — by the same rule as :func:`pipeline.replication.compare.row`:
within half a unit of the last digit of the *changed* text, times the entry's printed
factor.

- :mod:`~pipeline.replication.forensic.digits` — printed number strings and the rule
- :mod:`~pipeline.replication.forensic.changes` — the single changes (:data:`KINDS`) and
  the fits among them (:func:`explain_number`)
- :mod:`~pipeline.replication.forensic.chance` — how often a fit is a coincidence
  (:func:`chance_of_fit`, :func:`fit_summary`)
- :mod:`~pipeline.replication.forensic.matrix` — checks of a print as a whole
  (:func:`truncation`, :func:`non_symmetrized`, :func:`near_copy`,
  :func:`partner_disagreements`)
- :mod:`~pipeline.replication.forensic.printed` — the printed-value files and the
  entries printed twice (:data:`THESIS_SAME_QUANTITY`)
- :mod:`~pipeline.replication.forensic.context` — a comparison row's printed cell and
  what the matrix around it says
- :mod:`~pipeline.replication.forensic.lines` — the finding lines and the confirmation
  rule
- :mod:`~pipeline.replication.forensic.scan` — :func:`search` and :func:`matrix_checks`
  over a chapter's comparison
- :mod:`~pipeline.replication.forensic.findings` — the chapters' findings as files
- :mod:`~pipeline.replication.forensic.annotation` — the findings applied to the
  comparison rows (:func:`annotate`)
"""
from pipeline.replication.forensic.annotation import annotate
from pipeline.replication.forensic.chance import SUMMARY_COLUMNS, chance_of_fit, fit_summary
from pipeline.replication.forensic.changes import (FACTOR_POWERS, KINDS, Change, Match,
                                                   explain_number, single_changes)
from pipeline.replication.forensic.digits import MIN_SIG_DIGITS, sig_digits
from pipeline.replication.forensic.findings import (chapter_search, write_chapter_findings,
                                                    write_findings)
from pipeline.replication.forensic.lines import FINDING_COLUMNS, MATRIX_KINDS
from pipeline.replication.forensic.matrix import (NearCopy, PartnerDisagreement, Relation,
                                                  Truncation, near_copy, non_symmetrized,
                                                  partner_disagreements, truncation)
from pipeline.replication.forensic.printed import (THESIS_SAME_QUANTITY, SameQuantity,
                                                   chapter_same_quantity, load_printed)
from pipeline.replication.forensic.scan import MATRIX_COLUMNS, matrix_checks, search

__all__ = ["annotate", "KINDS", "MATRIX_KINDS", "MIN_SIG_DIGITS", "FACTOR_POWERS", "FINDING_COLUMNS",
           "MATRIX_COLUMNS", "SUMMARY_COLUMNS", "THESIS_SAME_QUANTITY", "Change", "Match",
           "Relation", "NearCopy", "PartnerDisagreement", "Truncation", "SameQuantity",
           "single_changes", "explain_number", "sig_digits", "chance_of_fit", "truncation",
           "non_symmetrized", "near_copy", "partner_disagreements", "load_printed", "search",
           "matrix_checks", "fit_summary", "chapter_same_quantity", "chapter_search",
           "write_findings", "write_chapter_findings"]
