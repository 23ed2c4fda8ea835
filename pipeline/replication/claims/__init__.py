"""The thesis's qualitative claims about its results, tested on our tables.

``data/thesis/claims.toml`` lists each claim: where the thesis makes it, a verbatim quote,
our one-line reading, and the name of the test function here that checks it (or why it
cannot be checked). A test reads the tables a chapter writes — the frames of
``reports/chapterN/tables/*.csv``, keyed by file stem — and, for per-run numbers that only
the ledger holds (chapter 5's Tables 5.4 and 5.5), the chapter's ``comparison.csv``. Two
claims need runs no table holds (the single-input loops of Tables 4.6/4.7 and the
multistage stages of Figs 7.1-7.3); their tests run them through ``pipeline.study`` from
the chapter's models and first check that the loop the table does hold comes out the same.

- :mod:`~pipeline.replication.claims.registry` — claims, outcomes, what a test reads, and
  the registry of tests (:data:`TESTS`)
- :mod:`~pipeline.replication.claims.checks` — the comparisons and their verdict
- :mod:`~pipeline.replication.claims.chapter4` … :mod:`~pipeline.replication.claims.chapter7`,
  :mod:`~pipeline.replication.claims.conclusions` — the tests, registered on import
- :mod:`~pipeline.replication.claims.loading` — reading and checking ``claims.toml``
- :mod:`~pipeline.replication.claims.evaluation` — the claims tested, per chapter or all
"""
from pipeline.replication.claims import chapter4, chapter5, chapter6, chapter7, conclusions
from pipeline.replication.claims.evaluation import collect, collect_conclusions, evaluate
from pipeline.replication.claims.loading import load_claims
from pipeline.replication.claims.registry import (CHAPTERS, CLAIMS_FILE, COLUMNS, CONCLUSIONS,
                                                  TESTS, VERDICTS, ChapterData, Check, Claim,
                                                  Missing, Outcome)

__all__ = ["Claim", "CLAIMS_FILE", "COLUMNS", "VERDICTS", "CHAPTERS", "TESTS", "load_claims",
           "evaluate", "collect", "collect_conclusions", "CONCLUSIONS", "ChapterData", "Check",
           "Outcome", "Missing"]

# Importing the test modules registers their tests in TESTS.
_TEST_MODULES = (chapter4, chapter5, chapter6, chapter7, conclusions)
