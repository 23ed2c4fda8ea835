"""What a chapter script shares: its inputs read and checked up front, a comparison
ledger (``compare.Ledger``), the products it writes (``artifacts.Artifacts``), and one
atomic finish.

A chapter script says *which* models, designs, rules and printed values; designs and runs
go through the study layer (``pipeline.study``), the numerics live in ``design``,
``switching``, ``simulate`` and ``metrics``, and this module only keeps the books.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.replication import claims
from pipeline.replication import compare
from pipeline.replication import forensic
from pipeline.replication import golden
from pipeline.control import metrics
from pipeline.runtime import progress
from pipeline.present import figures
from pipeline.present.artifacts import CSV_FLOAT, Artifacts, in_notebook
from pipeline.errors import DataError
from pipeline.io.model_file import load_models, require
from pipeline.io.values import read_toml
from pipeline.runtime.outputs import OutputDir, writer
from pipeline.replication.grids import side_by_side
from pipeline.replication.report import ThesisReport
from pipeline.replication.scoreboard import scoreboard, scoreboard_sentence, share_text
from pipeline.study import switching_events

ROOT = Path(__file__).resolve().parents[2]
GRID_LEGEND = ("Every printed gain, matrix and table in the thesis's layout. Each cell: "
               "**printed | ours** (ours at the printed scale, two digits finer). Green: "
               "reproduced; amber: erratum (the print contradicts itself); red: differs; grey: "
               "not compared. **†**: a named reading reproduces the print; **‡**: a computation "
               "shows the cause (both listed under the grid). Hover over a cell for |diff|, "
               "tolerance, class and note.")
__all__ = ["ChapterRun", "RunOptions", "OPTIONS", "ROOT", "CSV_FLOAT", "switching_counts"]


@dataclass(frozen=True)
class RunOptions:
    """What the command line may change about a chapter run.

    ``model``: a model file in the chapter's schema instead of ``data/models/<chapter>.toml``;
    ``out``: the output folder (default ``reports/<chapter>``, or
    ``reports/<chapter>-<model file name>`` when ``model`` is given, so a user's model never
    overwrites the replication's own outputs).
    """

    model: Path | None = None
    out: Path | None = None


OPTIONS = RunOptions()     # set by ``pipeline.cli`` before it runs a chapter script


class ChapterRun:
    """One run of a chapter: its inputs, its ledger, its artifacts, written at the end.

    Parameters
    ----------
    name : str
        ``"chapter6"`` etc.; names the recording and the default output folder.
    title : str
        Report title.
    model_file, printed_file : str or Path
        Default data files (relative to the repository).
    script : str
        The chapter script's path, named under every table and figure.
    options : RunOptions, optional
        Model file and output folder overrides (default: what the command line set).

    Attributes
    ----------
    models : dict of str to Model
    printed : dict
        The printed-value file, parsed.
    ledger : compare.Ledger
        Printed numbers against ours.
    artifacts : artifacts.Artifacts
        Tables, figures, recording and report to write.
    """

    def __init__(self, name, title, model_file, printed_file, script, options=None):
        options = options or OPTIONS
        self.name, self.script = name, script
        progress.set_context(name)
        self.model_file = options.model or ROOT / model_file
        self.own_model = options.model is None      # the goldens are of the chapter's own
        self.printed_file = ROOT / printed_file
        default = f"{name}-{options.model.stem}" if options.model else name
        # `make notebooks` points this at notebooks/ so a notebook writes nothing elsewhere
        reports = Path(os.environ.get("PIPELINE_REPORTS", ROOT / "reports"))
        self.out = OutputDir(options.out or reports / default,
                             writer(name, options.model or ""))
        self.models = load_models(self.model_file)
        self.printed = read_toml(self.printed_file)
        self.ledger = compare.Ledger(self.printed_file, self.printed)
        self.artifacts = Artifacts(title, script, name, report=ThesisReport(title))
        self.report = self.artifacts.report
        self.artifacts.report.text(f"**Models:** `{self._shown(self.model_file)}`; printed "
                                   f"values: `{self._shown(self.printed_file)}`.")

    @staticmethod
    def _shown(path):
        path = Path(path).resolve()
        return path.relative_to(ROOT) if path.is_relative_to(ROOT) else path

    def need(self, names):
        """Check the model file has these models; returns them in order."""
        require(self.models, names, self.model_file)
        return [self.models[n] for n in names]

    def printed_list(self, key):
        """The list of printed entries under ``key`` of the printed-value file."""
        items = self.printed.get(key)
        if not isinstance(items, list):
            raise DataError(self.printed_file, key, "missing or not a list of tables")
        return items

    def add_switching_events(self, responses):
        """The table of switches and sliding intervals of these switched runs."""
        self.artifacts.add_table(
            "switching_events", switching_counts(responses),
            "Switches and sliding intervals of every switched run (exact simulator)",
            "pipeline.control.simulate.simulate_switched")

    def add_pole_map(self, name, loops, title, caption, spread=10.0):
        """A pole map (``figures/<name>.png``): the eigenvalues of each closed loop of
        ``loops`` (``{label: A_cl}``), one marker per loop.

        A pole more than ``spread`` times farther from the origin than the median pole would
        squeeze the others into one point: it is left off the map and its value named in
        the caption."""
        poles = {label: np.linalg.eigvals(np.asarray(A, float)) for label, A in loops.items()}
        drawn, far = split_far_poles(poles, spread)
        if far:
            caption += (f"; off the map (more than {spread:g}× the median pole's distance "
                        f"from the origin): {', '.join(far)}")
        self.artifacts.add_figure(name, figures.pole_map, (drawn, title), caption,
                                  "numpy.linalg.eigvals of each closed loop, "
                                  "pipeline.present.figures.pole_map")

    def finish(self, extra_definitions=""):
        """Write comparison, claims, tables, figures, recording and report; replace the old
        outputs.

        The report opens with the findings (the chapter's claims tested by
        ``pipeline.replication.claims``), then the scoreboard, then every printed item beside
        ours in its printed shape, then the script's sections (from its Markdown cells),
        then the comparison's details.
        """
        report = self.artifacts.report
        report.home = "../index.html"
        report.sections_from_script(ROOT / self.script, preamble="What was run")
        cmp = self.ledger.table()
        findings = forensic.search(cmp, self.ledger.entries,
                                   forensic.chapter_same_quantity(self.name, ROOT))
        cmp = forensic.annotate(cmp, findings)

        report.section("The comparison in detail")
        report.text(compare.__doc__.split("\n\n", 1)[1])
        self.artifacts.add_table(
            "forensic_search", findings, "Forensic search: for every differing printed number, "
            "the single typesetting changes and matrix checks that would explain it, and the "
            "second printed number that confirms or contradicts each (for developers)",
            "pipeline.replication.forensic.search", verdict_column="", fold=True)
        report.text("**Definitions.** " + " ".join(
            f"{k}: {v}." for k, v in metrics.DEFINITIONS.items()) + extra_definitions)
        report.table(compare.summary(cmp), "Per printed item (gain vector, matrix, table): "
                     "entries by verdict; worst |diff| / tolerance", verdict_column="")
        report.table(cmp[~cmp.verdict.isin(["reproduced", "not-printed"])],
                     f"Every printed number that is not reproduced, with its evidence (all "
                     f"rows: `comparison.csv`, made by {self.script})")
        found = claims.evaluate(self.name, self.artifacts.tables, cmp, models=self.models)

        # What a reader needs first goes first: findings, scoreboard, print against ours.
        front = ThesisReport(report.title)
        front.section("Findings")
        front.text(f"What the thesis claims about its results in this chapter, each tested "
                   f"on our tables ({len(found)} claims, from `data/thesis/claims.toml`, tested "
                   f"by `pipeline.replication.claims`; [claims.csv](claims.csv)).")
        front.claims(found)
        front.section("Scoreboard")
        front.text(scoreboard_sentence(cmp) + " Every row: [comparison.csv](comparison.csv).")
        front.table(scoreboard(cmp), "Compared printed numbers by class (decided by code "
                    "from the recorded evidence, never by a note: "
                    "`pipeline.replication.compare.row_class`), the strict and lenient totals, "
                    "then the numbers not compared", verdict_column="")
        front.text(self._golden_line(cmp, found))
        front.section("Printed against ours")
        front.grids(side_by_side(self.printed, cmp), GRID_LEGEND)
        report.blocks[:0] = front.blocks
        self.artifacts.add_csv("comparison.csv", cmp)
        self.artifacts.add_csv("claims.csv", found)
        self.artifacts.write(self.out, self.name)
        counts = ", ".join(f"{r.verdict} {r.count}"
                           for r in compare.scoreboard(cmp).itertuples())
        print(f"{self.name}: {len(cmp)} printed numbers compared ({counts}; "
              f"{share_text(cmp)}); "
              f"outputs in {self.out.target}")
        if in_notebook():
            _show_front(front, self.out.target)
        return cmp

    def _golden_line(self, cmp, found):
        """Which tables and rows differ from ``tests/golden/<chapter>/`` (computed now)."""
        where = Path("tests/golden") / self.name
        if not self.own_model:
            return (f"**Changed since the committed goldens:** not compared (`{where}` holds "
                    "the tables of the chapter's own model file).")
        if not (ROOT / where).is_dir():
            return f"**Changed since the committed goldens:** not compared (no `{where}` here)."
        tables = {f"{name}.csv": df for name, df in self.artifacts.tables.items()}
        tables.update({"comparison.csv": cmp, "claims.csv": found})
        return golden.sentence(golden.changes(ROOT / where, tables, CSV_FLOAT), where)


def _show_front(front, base):
    """A notebook's last output: the printed | ours grids and the scoreboard, then the
    findings, so the notebook ends on what the chapter found."""
    from IPython.display import HTML, display
    sections = {}
    for block in front.blocks:
        if getattr(block, "level", None) == 2:
            title = block.text
        sections.setdefault(title, []).append(block)
    order = ("Printed against ours", "Scoreboard", "Findings")
    display(HTML(front.fragment(base, [b for name in order for b in sections[name]])))


def split_far_poles(poles, spread):
    """``(drawn, far)``: each loop's poles within ``spread`` × the median distance from the
    origin (over every loop), and the others as ``"label value"`` texts."""
    limit = spread * np.median(np.abs(np.concatenate(list(poles.values()))))
    far = [f"{label} {shown_pole(p)}" for label, lam in poles.items()
           for p in sorted(lam, key=lambda z: (z.real, z.imag)) if abs(p) > limit]
    return {label: lam[np.abs(lam) <= limit] for label, lam in poles.items()}, far


def shown_pole(p):
    """A pole as a caption shows it: 4 significant digits, ``a ± bj`` for a complex one."""
    return f"{p.real:.4g}" if p.imag == 0 else f"{p.real:.4g}{p.imag:+.4g}j"


def experiment_name(key):
    """A run key (tuple) as the text the tables show, e.g. ``scenario1/mB/d_delta``."""
    return "/".join(map(str, key)) if isinstance(key, tuple) else str(key)


def switching_counts(responses):
    """Table of switches and sliding intervals per switched response (keys as in the
    chapter; see :func:`pipeline.study.switching_events`)."""
    return pd.DataFrame([{"experiment": experiment_name(key), **switching_events(r),
                          "J": r.run.J} for key, r in responses.items()])
