# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The whole replication — main findings, scoreboard, errata (`reports/index.html`)
#
# Reads what the chapters wrote (`reports/chapterN/comparison.csv`, `claims.csv`,
# `report.md`); run after the chapters: `python -m pipeline index`. Imports only the light
# modules (no python-control, no matplotlib): it reads tables and writes a page.

# %%
from pathlib import Path

import pandas as pd

from pipeline.control import metrics
from pipeline.replication import summary
from pipeline.replication.compare import __doc__ as TOLERANCE_RULE
from pipeline.runtime.outputs import write_atomically
from pipeline.replication.report import ThesisReport
from pipeline.replication.scoreboard import scoreboard_sentence

ROOT = Path(__file__).resolve().parents[1]
CHAPTERS = ["chapter4", "chapter5", "chapter6", "chapter7"]
# The index shows the claims that fail first: they are what a reader needs to know.
VERDICT_ORDER = {"does not hold": 0, "holds partly": 1, "holds": 2, "not testable": 3}
# Which printed numbers belong to which study (id patterns of comparison.csv).
STUDIES = [
    ("chapter4", "§4.2 PSS: LQR K1 vs place K2, Alg. I and II", r"(4\.2/|T4\.1/)"),
    ("chapter4", "§4.3 UPFC: two LQR designs per input", r"(4\.3/|T4\.[2-4]/)"),
    ("chapter4", "§4.3 Table 4.5 (proposed row; quoted literature rows)", r"T4\.5/"),
    ("chapter4", "§4.4–4.6 coordinated PSS + δE, Alg. I", r"(4\.[56]/|T4\.[89]/)"),
    ("chapter5", "§5.2 gains: individual, coordinated, Kalman", r"(5\.2/|L/)"),
    ("chapter5", "Case I.(i)/(ii): switching matrices", r"S/"),
    ("chapter5", "Case I.(ii): Table 5.5", r"T5\.5/"),
    ("chapter5", "Case II: LQR vs LQG, switched LQG (Tables 5.6, 5.7)", r"T5\.[67]/"),
    ("chapter6", "Tables 6.4–6.7: LQR gains per load", r"T6\.[4-7]/"),
    ("chapter6", "S1–S6: switching matrices of the scenarios", r"S\d/"),
    ("chapter6", "Tables 6.8–6.13: Mp, Ts, J", r"T6\.(8|9|1[0-3])/"),
    ("chapter7", "§7.2 Bryson, Boudarel, multistage gains", r"7\.2/"),
    ("chapter7", "§7.3 switching matrices", r"S_d[dw]/"),
    ("chapter7", "Tables 7.1–7.13: Mp, Ts, J", r"T7\."),
]
# Reports beyond the thesis that were built (each described by its own title).
BEYOND = ("physics/report.html", "studies/*/report.html", "sweeps/*/report.html")


INF_RATIO = ("*Worst ratio inf*: the value it should not exceed is 0 (a loop alone with no "
             "overshoot, |Mp| = 0, or already settled, Ts = 0), so any positive value of the "
             "switched loop is an infinite ratio: the claim fails there however small that "
             "value is.")


def chapter_title(reports, chapter):
    """The chapter report's title (the first line of its report.md)."""
    path = reports / chapter / "report.md"
    first = path.read_text(encoding="utf-8").split("\n", 1)[0] if path.exists() else ""
    return first.lstrip("# ").strip() or chapter


def read_claims(reports):
    """``{chapter: claims DataFrame}`` of the chapters (and the conclusions, written by
    ``python -m pipeline conclusions``) that wrote a claims.csv."""
    return {ch: pd.read_csv(p) for ch in (*CHAPTERS, "conclusions")
            if (p := reports / ch / "claims.csv").exists()}


def conclusions(report, claims, comparisons=None):
    """The thesis's overall conclusions, tested on every chapter's tables."""
    if "conclusions" not in claims:
        return
    report.section("The thesis's conclusions")
    c = claims["conclusions"]
    if comparisons:
        total = summary.class_table(comparisons).iloc[-1]
        report.text(f"They rest on printed numbers that are, overall, strict "
                    f"{total['strict_share']} / lenient {total['lenient_share']} reproduced "
                    "or explained (Scoreboard below).")
    report.text("Claims of §8.1 and the abstract, each tested on the chapters' tables "
                "(`python -m pipeline conclusions`, `pipeline.replication.claims`; all: "
                "[conclusions/claims.csv](conclusions/claims.csv)).")
    report.claims(c, link_prefix="", brief=True)
    if c["ours"].astype(str).str.contains("ratio inf").any():
        report.text(INF_RATIO)


def main_findings(report, reports, comparisons, claims, studies):
    """Per chapter: the scoreboard in a sentence and the claims tested (or, without
    claims, the verdict per study), each one click from its evidence."""
    report.section("Main findings")
    for ch in CHAPTERS:
        report.heading(f"[{chapter_title(reports, ch)}]({ch}/report.html)", 3)
        numbers = (f"{scoreboard_sentence(comparisons[ch], brief=True)} "
                   f"([printed against ours]({ch}/report.html#printed-against-ours), "
                   f"[comparison.csv]({ch}/comparison.csv))")
        if ch not in claims:          # a chapter run without claims: the studies' verdicts
            rows = studies[studies["chapter"] == ch]
            report.text(numbers + "\n\n" + "\n".join(
                f"- {r['study']}: **{r['replication']}** ({r['reproduced']} reproduced, "
                f"{r['erratum']} errata, {r['differs']} differ; {r['not-printed']} lost)"
                for r in rows.to_dict("records")))
            continue
        c = claims[ch]
        tally = c["verdict"].value_counts()
        order = c["verdict"].map(VERDICT_ORDER).fillna(len(VERDICT_ORDER))
        shown = c.iloc[order.argsort(kind="stable")]
        shown = shown[shown["verdict"].isin(["does not hold", "holds partly"])]
        report.text(numbers + "\n\nThe thesis's claims: **" + ", ".join(
            f"{v} {tally[v]}" for v in VERDICT_ORDER if v in tally) + f"** of {len(c)} "
            + (f"(below, every one that fails or holds partly, with why; " if len(shown)
               else "(") + f"all: [findings]({ch}/report.html#findings), "
            f"[claims.csv]({ch}/claims.csv)).")
        if len(shown):
            report.claims(shown, link_prefix=f"{ch}/", brief=True)
            if shown["ours"].astype(str).str.contains("ratio inf").any():
                report.text(INF_RATIO)


def beyond_the_thesis(report, reports):
    report.section("Beyond the thesis")
    lines = []
    for pattern in BEYOND:
        for p in sorted(p for p in reports.glob(pattern) if ".cache" not in p.parts):
            rel = p.relative_to(reports).as_posix()
            lines.append(f"- [{rel}]({rel}) — {chapter_title(reports, Path(rel).parent)}")
    report.text("\n".join(lines) or "No report beyond the thesis was built here.")
    report.heading("API reference", 3)
    if (reports / "api" / "index.html").exists():
        report.text("The study layer (`pipeline.study`) and the control library "
                    "(`pipeline.control`), every public function with its parameters and a "
                    "worked example: [api/index.html](api/index.html) (made by `make docs` "
                    "from the docstrings).")
    else:
        report.text("`make docs` writes the API reference of the study layer and the control "
                    "library to `reports/api/index.html`; this page links it once it is there.")


def write_claims(reports, claims):
    """``reports/claims.csv``: every chapter's claims, one table (none: no file)."""
    path = reports / "claims.csv"
    if claims:
        table = pd.concat(claims.values(), ignore_index=True)
        write_atomically(path, table.to_csv(index=False, float_format="%.10g"))
    elif path.exists():
        path.unlink()         # stale: no chapter has claims any more


def how_far_from_optimal(report, reports):
    """Each chapter's gap table (``tables/optimality.csv``) in one row: how far Algorithm II
    and the best switching found are from the certified lower bound."""
    from pipeline.replication.optimality import gap_summary
    rows = []
    for ch in CHAPTERS:
        path = reports / ch / "tables" / "optimality.csv"
        if path.exists():
            rows.append({"chapter": f"[{chapter_title(reports, ch)}]({ch}/report.html)",
                         **gap_summary(pd.read_csv(path)),
                         "table": f"[{ch}/tables/optimality.csv]({ch}/tables/optimality.csv)"})
    if rows:
        report.section("How far from optimal")
        report.text("The certified lower bound on J over [0, ∞) for every switching signal "
                    "between a pair's two loops (an SDP whose solution is certified in "
                    "floating point), against Algorithm II, each loop alone, min-switching, "
                    "the Lyapunov–Metzler law and the DP law (value iteration over quadratics "
                    "with exact mode propagation; the best timed open-loop schedule too with "
                    "`make optimality`) (`pipeline.control.optimality`). J* lies between the "
                    "bound and the best "
                    "found; a gap to the bound is an upper bound on the distance to the "
                    "optimum. Each chapter's report says it in one sentence, with its worst "
                    "case.")
        report.table(pd.DataFrame(rows), "How far from optimal, per chapter (percent of the "
                     "certified lower bound; made by chapters/index.py from each chapter's "
                     "tables/optimality.csv)", verdict_column="",
                     markdown_columns=("chapter", "table"))


def build(reports):
    """Write ``index.html``, ``README.md`` and ``claims.csv`` into ``reports``."""
    reports = Path(reports)
    comparisons = summary.load_comparisons(reports, CHAPTERS)
    claims = read_claims(reports)
    studies = summary.study_table(comparisons, STUDIES)
    report = ThesisReport("Replication of 'Optimal Switching Strategy for Power System with "
                          "FACTS Based Controllers'", toc_levels=(2,))
    report.section("Bottom line")
    report.text(" ".join(summary.bottom_line(comparisons, claims, studies)))
    report.text("Every number the thesis prints, compared with what we compute from its own "
                "models, and its claims tested on our tables (made by `chapters/index.py`).")
    total = summary.class_table(comparisons).iloc[-1]
    report.text(f"**Overall: {total['compared']} printed numbers compared — strict "
                f"{total['strict_share']} ({total['strict']}) reproduced or explained, lenient "
                f"{total['lenient_share']} ({total['lenient']}).** Strict counts reproduced "
                "numbers, readings declared per item (zero free parameters or a fit "
                "confirmed out of sample), confirmed errata and causes shown by a "
                "computation; lenient adds prints proven inconsistent and in-sample fits.")
    main_findings(report, reports, comparisons, claims, studies)
    conclusions(report, claims, comparisons)
    beyond_the_thesis(report, reports)
    how_far_from_optimal(report, reports)

    report.section("Scoreboard")
    report.table(summary.class_table(comparisons), "Compared printed numbers per class, per "
                 "chapter, with the two shares side by side — strict: reproduced + reading + "
                 "confirmed erratum + cause shown; lenient: strict + proven inconsistent + "
                 "in-sample fit (`pipeline.replication.compare.shares`)", verdict_column="")
    report.table(summary.chapter_table(comparisons), "Printed numbers per verdict, per "
                 "chapter", verdict_column="")
    if claims:
        report.table(summary.claim_table(claims), "The thesis's claims per verdict, per "
                     "chapter (conclusions: §8.1 and the abstract)", verdict_column="")
    report.table(studies, "Per study, with the verdict in ReScience's terms — full: every "
                 "compared number reproduced or explained as an erratum; partial: some; "
                 "failed: none; not assessable: no printed number survives (ours only)",
                 verdict_column="replication")

    report.section("What each chapter ran")
    for ch in CHAPTERS:
        md = (reports / ch / "report.md").read_text(encoding="utf-8")
        setup = next((line for line in md.splitlines() if line.startswith("**Set-up.**")), "")
        report.heading(chapter_title(reports, ch), 3)
        report.text(setup + f"\n\nFigures and tables, each with the script and library "
                    f"function that made it: [{ch}/report.html]({ch}/report.html); every "
                    f"printed number with its verdict: [{ch}/comparison.csv]"
                    f"({ch}/comparison.csv).")

    report.section("Errata — where the print contradicts itself")
    report.table(summary.errata(comparisons), "Printed items with erratum rows; the evidence "
                 "is the print's own (a symmetric partner, a lost factor, a digit count)",
                 verdict_column="")
    model_files = sorted((ROOT / "data/models").glob("chapter*.toml"))
    report.heading("How garbled model entries were read", 3)
    report.table(summary.model_readings(model_files), "Readings of data/models/*.toml with "
                 "the downstream printed numbers that confirm them", verdict_column="")

    report.section("Definitions")
    report.text("\n".join(f"- **{k}** — {v}" for k, v in metrics.DEFINITIONS.items()) +
                "\n- **Ess** — RMS of Δω over the last 2 s of a noisy run (chapter 5).")
    report.text(TOLERANCE_RULE.split("\n\n", 1)[1])

    # Both files at once: the HTML embeds nothing, the Markdown links the same files.
    write_atomically(reports / "README.md", report.markdown(reports))
    write_claims(reports, claims)
    write_atomically(reports / "index.html", report.html(reports, page_name="index.html"))
    verdicts = studies["replication"].value_counts()
    print("index: " + ", ".join(f"{n} {v}" for v, n in verdicts.items()) + " studies; "
          f"{sum(len(c) for c in claims.values())} claims; {reports / 'index.html'}")


if __name__ == "__main__":
    build(ROOT / "reports")
