"""The registry of claim tests and what they read and return.

A claim (:class:`Claim`, one entry of ``data/thesis/claims.toml``) names a test function
registered here by :func:`_test` in :data:`TESTS`. A chapter's test takes a
:class:`ChapterData` (the conclusions' tests: a dict of them, by chapter) and returns an
:class:`Outcome`; a table, column, row or model it needs that is not there raises
:class:`Missing`, which the registered function turns into a "not testable" outcome.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from pipeline.io.model_file import load_models

__all__ = ["ROOT", "CLAIMS_FILE", "COLUMNS", "VERDICTS", "CHAPTERS", "CONCLUSIONS", "TESTS",
           "Claim", "Check", "Outcome", "Missing", "ChapterData"]

ROOT = Path(__file__).resolve().parents[3]
CLAIMS_FILE = ROOT / "data/thesis/claims.toml"
COLUMNS = ["id", "chapter", "location", "claim", "test", "ours", "verdict", "why",
           "evidence"]
VERDICTS = ("holds", "holds partly", "does not hold", "not testable")
CHAPTERS = ("chapter4", "chapter5", "chapter6", "chapter7")
CONCLUSIONS = "conclusions"
ID_PATTERN = re.compile(r"C([4-8])\.([1-9][0-9]*)")


@dataclass(frozen=True)
class Claim:
    """One claim of ``claims.toml``; ``chapter`` is ``"4"`` … ``"7"`` or ``"conclusions"``."""

    id: str
    chapter: str
    location: str
    quote: str
    claim: str
    test: str
    untestable: str = ""

    @property
    def order(self):
        """Sort key: ``C4.2`` before ``C4.10``."""
        return tuple(int(g) for g in ID_PATTERN.fullmatch(self.id).groups())


@dataclass(frozen=True)
class Check:
    """One comparison a claim makes: which runs, whether it holds, ours / reference."""

    case: str
    ok: bool
    ratio: float = math.nan


@dataclass(frozen=True)
class Outcome:
    """What a test found: our sentence, the verdict (one of :data:`VERDICTS`) and the
    evidence links."""

    ours: str
    verdict: str
    evidence: str
    why: str = ""       # for "holds partly" / "does not hold": one sentence, from the numbers


class Missing(Exception):
    """A table, column, row or model a test needs is not there: the claim is not testable."""

    def __init__(self, what, evidence=""):
        super().__init__(what)
        self.what, self.evidence = what, evidence


class ChapterData:
    """What one chapter's tests read.

    Parameters
    ----------
    chapter : str
        ``"chapter4"`` … ``"chapter7"``.
    tables : dict of str to DataFrame
        The chapter's tables by file stem.
    comparison : DataFrame, optional
        The chapter's ``comparison.csv``.
    models : dict of str to Model, optional
        The chapter's models (default: read ``data/models/<chapter>.toml`` when a test
        needs them).
    prefix : str
        Put before every evidence link (``"chapter4/"`` when the links are relative to
        ``reports/``).
    """

    def __init__(self, chapter, tables, comparison=None, models=None, prefix=""):
        self.chapter, self.tables, self.comparison = chapter, dict(tables), comparison
        self._models, self.prefix = models, prefix

    def link(self, stem):
        """The evidence link of table ``stem``."""
        return f"{self.prefix}tables/{stem}.csv"

    def table(self, stem, columns=()):
        """The table ``stem`` with these columns, or :class:`Missing`."""
        df = self.tables.get(stem)
        if df is None:
            raise Missing(f"tables/{stem}.csv is missing", self.link(stem))
        absent = [c for c in columns if c not in df.columns]
        if absent:
            raise Missing(f"tables/{stem}.csv has no column {absent[0]!r}", self.link(stem))
        return df

    def ledger(self):
        """The comparison table, or :class:`Missing`."""
        link = f"{self.prefix}comparison.csv"
        if self.comparison is None:
            raise Missing("comparison.csv is missing", link)
        if not {"id", "reproduced"} <= set(self.comparison.columns):
            raise Missing("comparison.csv has no columns id, reproduced", link)
        return self.comparison, link

    def model(self, name):
        """The chapter's model ``name``, or :class:`Missing`."""
        if self._models is None:
            self._models = load_models(ROOT / "data/models" / f"{self.chapter}.toml")
        if name not in self._models:
            raise Missing(f"the chapter's model file has no model {name!r}")
        return self._models[name]


# -- the registry of tests ----------------------------------------------------------------
TESTS = {}      # name -> (scope, function); scope is a chapter or "conclusions"


def _test(scope):
    """Register a claim test; the registered function turns :class:`Missing` into a
    "not testable" outcome naming what is missing."""
    def register(fn):
        def guarded(data):
            try:
                return fn(data)
            except Missing as exc:
                return Outcome(f"not testable here: {exc.what}", "not testable", exc.evidence)
        guarded.__name__, guarded.__doc__ = fn.__name__, fn.__doc__
        TESTS[fn.__name__] = (scope, guarded)
        return fn
    return register
