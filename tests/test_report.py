"""Reports show the findings: Markdown rendered (and escaped), sections with a contents list,
long tables folded, every printed item beside ours in its printed shape, claims first, and an
index whose every link resolves."""
import html
import re
import runpy
import subprocess
import sys
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from pipeline.replication.chapter import ROOT
from pipeline.present.report import (LONG_TABLE, Report, inline_html, markdown_html, scoreboard,
                             scoreboard_sentence, side_by_side, slug)

GOLDEN = Path(__file__).parent / "golden"
CHAPTERS = ["chapter4", "chapter5", "chapter6", "chapter7"]


def printed_and_comparison(chapter):
    printed = tomllib.loads((ROOT / "data/thesis" / f"{chapter}.toml").read_text("utf-8"))
    return printed, pd.read_csv(GOLDEN / chapter / "comparison.csv")


def page_of(report, base="."):
    return report.html(Path(base))


# --- Markdown ---------------------------------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("`tables/x.csv`", "<code>tables/x.csv</code>"),
    ("``reproduced`` and `a`", "<code>reproduced</code> and <code>a</code>"),
    ("`a < b & c`", "<code>a &lt; b &amp; c</code>"),
    ("**Set-up.** rest", "<b>Set-up.</b> rest"),
    ("an *italic* word", "an <em>italic</em> word"),
    ("d_delta and mp_ts_j_6_8 stay", "d_delta and mp_ts_j_6_8 stay"),
    ("2 * 3 * 4 and A*B", "2 * 3 * 4 and A*B"),
    ("x < y & z > w", "x &lt; y &amp; z &gt; w"),
    ("<script>alert(1)</script>", "&lt;script&gt;alert(1)&lt;/script&gt;"),
    ("[claims.csv](claims.csv)", '<a href="claims.csv">claims.csv</a>'),
    ("[`S1`](report.html#s1)", '<a href="report.html#s1"><code>S1</code></a>'),
    ("**[bold link](a.html)**", '<b><a href="a.html">bold link</a></b>'),
    ("[x](javascript:alert(1))", "[x](javascript:alert(1))"),
    ('[a"b](x.csv)', '<a href="x.csv">a"b</a>'),
    ("`**not bold**`", "<code>**not bold**</code>"),
])
def test_inline_markdown(text, expected):
    assert inline_html(text) == expected


def test_block_markdown_lists_headings_code():
    out = markdown_html("Verdicts:\n\n* ``reproduced`` — within;\n* ``erratum`` — the print\n"
                        "  contradicts itself;\n\n## A <b> head\n\n1. one\n2. two\n\n"
                        "```\nx < 1\n```\nlast")
    assert "<p>Verdicts:</p>" in out
    assert out.count("<li>") == 4 and out.count("<ul>") == 1 and out.count("<ol>") == 1
    assert "<code>erratum</code> — the print\n contradicts itself;" in out
    assert '<h2 id="a-b-head">A &lt;b&gt; head</h2>' in out
    assert "<pre><code>x &lt; 1</code></pre>" in out and out.endswith("<p>last</p>")
    assert "``" not in out and "**" not in out


def test_slugs_are_unique_and_github_like():
    taken = set()
    assert slug("§4.2 — PSS: K1 (LQR)", taken) == "42--pss-k1-lqr"
    assert slug("§4.2 — PSS: K1 (LQR)", taken) == "42--pss-k1-lqr-1"
    assert slug("`code` **b** [link](x.html)") == "code-b-link"


# --- Report structure -------------------------------------------------------------------

def anchors_resolve(page):
    ids = set(re.findall(r'id="([^"]+)"', page))
    return [h for h in re.findall(r'href="#([^"]*)"', page) if h not in ids]


def test_long_tables_fold_into_details_short_ones_do_not():
    report = Report("t")
    long = pd.DataFrame({"verdict": ["reproduced"] * (LONG_TABLE + 1), "x": range(LONG_TABLE + 1)})
    report.table(long, "Long `one`")
    report.table(long.head(LONG_TABLE), "Short one")
    page = page_of(report)
    folded = re.findall(r"<details><summary>(.*?)</summary>(.*?)</details>", page, re.S)
    assert len(folded) == 1
    summary, table = folded[0]
    assert "<code>one</code>" in summary and f"{LONG_TABLE + 1} rows" in summary
    assert table.count("<tr") == LONG_TABLE + 2            # header + rows
    assert page.count("<table") == 2 and '<p class="caption">Short one</p>' in page


def test_captions_and_text_render_markdown_not_literal_marks():
    report = Report("t")
    report.text("**Models:** `data/models/x.toml`")
    report.table(pd.DataFrame({"a": [1.0]}), "Gains — `tables/gains.csv`, *made by* x")
    body = page_of(report).split("<body>")[1]
    assert "`" not in body and "**" not in body and "*made" not in body
    assert "<code>tables/gains.csv</code>" in body and "<b>Models:</b>" in body


def test_sections_come_from_the_scripts_markdown_cells(tmp_path):
    script = tmp_path / "chapterX.py"
    script.write_text(
        "# %% [markdown]\n# # Chapter X\n#\n# What the chapter does.\n\n"
        "# %%\nimport pandas as pd\nfrom pipeline.present.report import Report\n"
        "report = Report('X')\nreport.text('**Set-up.** models')\n\n"
        "# %% [markdown]\n# ## §X.1 — gains\n#\n# Cell text with `code`.\n\n"
        "# %%\nreport.table(pd.DataFrame({'a': [1]}), 'gains')\n\n"
        "# %% [markdown]\n# ## Figs X.2 — responses\n\n"
        "# %%\nreport.text('after')\n", encoding="utf-8")
    report = runpy.run_path(str(script))["report"]
    report.sections_from_script(script, preamble="What was run")
    heads = [(b[1], b[2]) for b in report.blocks if b[0] == "h"]
    assert heads == [(2, "What was run"), (2, "§X.1 — gains"), (2, "Figs X.2 — responses")]
    kinds = [b[0] if b[0] != "h" else b[2] for b in report.blocks]
    assert kinds == ["What was run", "p", "p", "§X.1 — gains", "p", "t",
                     "Figs X.2 — responses", "p"]
    page = page_of(report)
    assert "What the chapter does." in page and "<code>code</code>" in page
    assert "<nav class='toc'>" in page and not anchors_resolve(page)
    assert 'href="#x1--gains"' in page


def test_explicit_sections_are_kept():
    report = Report("t")
    report.section("Mine")
    report.text("x")
    blocks = list(report.blocks)
    report.sections_from_script(Path(__file__))
    assert report.blocks == blocks


# --- Side by side -------------------------------------------------------------------------

def printed_strings(entry):
    p = entry["printed"]
    if isinstance(p, str):
        return [p]
    if isinstance(p[0], list):
        return [s for row in p for s in row]
    return list(p) + [s for k, v in entry.items() if k != "printed" and isinstance(v, list)
                      and len(v) == len(p) and all(isinstance(x, str) for x in v) for s in v]


@pytest.mark.parametrize("chapter", CHAPTERS)
def test_side_by_side_grids_hold_the_printed_strings(chapter):
    printed, cmp = printed_and_comparison(chapter)
    groups = side_by_side(printed, cmp)
    report = Report("t")
    report.grids(groups)
    page = page_of(report)
    cells = re.findall(r'<td class="([\w-]+)" title="[^"]*"><span class="p">([^<]*)</span>',
                       page)
    shown = [html.unescape(p).split(" ×")[0] for _, p in cells]
    items = set(cmp["id"].str.replace(r"\[.*$", "", regex=True))
    compared = [e for key, entries in printed.items() if isinstance(entries, list)
                for e in entries if isinstance(e, dict) and "printed" in e and
                (e["id"] in items or e["id"] in set(cmp["id"]) or
                 any(i.startswith(e["id"] + "/") for i in items))]
    assert compared
    expected = [s for e in compared for s in printed_strings(e)]
    # Every printed string of every compared entry, as printed (".8227", "-0.0000", "0.003").
    for s in expected:
        assert s in shown, s
    assert len(shown) >= len(expected)
    # Each cell wears the verdict of its comparison row; the counts agree with the ledger.
    in_grids = cmp[~cmp["verdict"].eq("not-printed")]
    verdicts = pd.Series([v for v, _ in cells if v != "not-compared"]).value_counts()
    assert verdicts.to_dict() == in_grids["verdict"].value_counts().to_dict()


def test_grids_keep_the_printed_shape_and_factor():
    printed, cmp = printed_and_comparison("chapter6")
    groups = dict(side_by_side(printed, cmp))
    s1 = next(g for g in groups["switching_matrices"] if g.title == "S1/mB")
    assert (s1.rows, s1.cols, s1.factor) == (["1", "2", "3", "4"], ["1", "2", "3", "4"],
                                             "1.0e+005")
    entry = next(e for e in printed["switching_matrices"] if e["id"] == "S1/mB")
    assert [[s1.cells[(str(i + 1), str(j + 1))].printed for j in range(4)]
            for i in range(4)] == entry["printed"]
    t64 = next(g for g in groups["gains"] if g.title == "T6.4/mB")
    assert t64.rows == ["light", "normal", "heavy"]         # Table 6.4's rows kL, kN, kH
    printed4, cmp4 = printed_and_comparison("chapter4")
    t48 = next(g for g in dict(side_by_side(printed4, cmp4))["tables"] if g.title == "Table 4.8")
    assert t48.rows == ["K1", "Switch K1 / K2"] and t48.cols == ["Mp", "Ts (s)", "J"]


def test_readings_and_causes_are_marked_listed_and_counted():
    printed, cmp = printed_and_comparison("chapter7")
    differs = cmp[cmp["verdict"].eq("differs") & cmp["id"].str.contains(r"\[")]
    with_reading = differs[differs["reading"].fillna("").ne("")]
    assert len(with_reading)                # the golden chapter 7 has readings to show
    report = Report("t")
    report.grids(side_by_side(printed, cmp))
    page = page_of(report)
    marked = re.findall(r'<td class="differs" title="[^"]*">.*?</td>', page)
    daggers = [c for c in marked if "<span class=mark>†</span>" in c]
    assert len(daggers) == len(with_reading)
    for r in with_reading.itertuples():
        note = f"† reproduced under the reading “{html.escape(r.reading, quote=False)}”"
        assert note in page
    score = scoreboard(cmp)
    rows = score[score["verdict"].eq("differs")].set_index("which")["count"]
    assert rows.sum() == len(cmp[cmp["verdict"].eq("differs")])
    assert rows["a named reading reproduces the print"] == \
        cmp[cmp["verdict"].eq("differs")]["reading"].fillna("").ne("").sum()
    assert rows["unexplained"] == cmp["explained"].eq("no").sum()
    sentence = scoreboard_sentence(cmp)
    compared = cmp["verdict"].isin(["reproduced", "differs", "erratum"]).sum()
    ok = compared - rows["unexplained"]
    assert f"{ok} of {compared} compared numbers" in sentence


def test_scoreboard_without_reading_columns_counts_verdicts():
    cmp = pd.DataFrame({"id": ["a", "b", "c"], "verdict": ["reproduced", "differs", "not-printed"]})
    score = scoreboard(cmp).set_index("verdict")
    assert score.loc["differs", "count"] == 1 and score.loc["reproduced", "share of compared"] \
        == "50.0 %" and score.loc["not-printed", "share of compared"] == ""
    assert "explained" not in scoreboard_sentence(cmp)


# --- Claims -------------------------------------------------------------------------------

CLAIMS = pd.DataFrame([
    {"id": "6/1", "chapter": "chapter6", "location": "Ch. 6, §6.4", "claim": "Switching "
     "lowers *J*", "test": "J(switch) < J", "ours": "6 of 8", "verdict": "holds partly",
     "evidence": "tables/gains.csv"},
    {"id": "6/2", "chapter": "chapter6", "location": "", "claim": "a < b & c", "test": "",
     "ours": "x", "verdict": "does not hold", "evidence": "tables/absent.csv"}])


def test_claims_render_with_verdicts_and_evidence_links(tmp_path):
    (tmp_path / "tables").mkdir()
    (tmp_path / "tables/gains.csv").write_text("a\n1\n")
    report = Report("t")
    report.claims(CLAIMS)
    page = report.html(tmp_path)
    assert '<tr class="holds-partly">' in page and '<tr class="does-not-hold">' in page
    assert '<a href="tables/gains.csv">tables/gains.csv</a>' in page
    assert 'href="tables/absent.csv"' not in page and "<em>missing</em>" in page
    assert "a &lt; b &amp; c" in page and "<em>J</em>" in page


# --- The index ----------------------------------------------------------------------------

def test_index_imports_stay_light():
    code = ("import runpy, sys; runpy.run_path('chapters/index.py'); "
            "print(sorted(m for m in ('control', 'matplotlib', 'rerun', 'scipy.signal') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout.strip()
    assert out == "[]"


@pytest.fixture(scope="module")
def built_reports(chapter_runs):
    """The four chapters run into a fresh reports folder (the shared runs of
    tests/conftest.py), then the index built over it."""
    reports = chapter_runs["chapter4"].parent
    runpy.run_path(str(ROOT / "chapters/index.py"))["build"](reports)
    return reports


def local_links(page):
    return [h for h in re.findall(r'href="([^"]+)"', page)
            if not h.startswith(("http:", "https:", "mailto:"))]


def test_every_link_in_the_index_resolves(built_reports):
    page = (built_reports / "index.html").read_text(encoding="utf-8")
    links = local_links(page)
    for ch in CHAPTERS:
        assert f"{ch}/report.html" in links
    assert not anchors_resolve(page)
    for link in links:
        if link.startswith("#"):
            continue
        path, _, anchor = link.partition("#")
        target = built_reports / html.unescape(path)
        assert target.is_file(), link
        if anchor:
            assert f'id="{anchor}"' in target.read_text(encoding="utf-8"), link


@pytest.mark.parametrize("chapter", CHAPTERS)
def test_chapter_report_opens_with_findings_and_links_resolve(built_reports, chapter):
    folder = built_reports / chapter
    page = (folder / "report.html").read_text(encoding="utf-8")
    heads = re.findall(r"<h2 id=\"[^\"]+\">(.*?)</h2>", page)
    assert heads[:4] == ["Findings", "Scoreboard", "Printed against ours", "What was run"]
    assert len(heads) > 5 and not anchors_resolve(page)
    assert '<a href="../index.html">' in page
    for link in local_links(page):
        if not link.startswith("#"):
            assert (folder / html.unescape(link.split("#")[0])).is_file(), link
    body = page.split("<body>")[1]
    assert "``" not in body and not re.search(r"\*\*\w", body)
    claims = pd.read_csv(folder / "claims.csv")
    assert len(claims) and page.index("<table class='claims'>") < page.index('id="scoreboard"')
    assert page.count("<tr class=") >= len(claims)


def test_index_claims_csv_concatenates_the_chapters(built_reports):
    per_chapter = [pd.read_csv(built_reports / ch / "claims.csv") for ch in CHAPTERS]
    combined = pd.read_csv(built_reports / "claims.csv")
    assert len(combined) == sum(len(c) for c in per_chapter) > 0
    assert list(combined["id"]) == [i for c in per_chapter for i in c["id"]]


def test_write_claims_concatenates(tmp_path):
    index = runpy.run_path(str(ROOT / "chapters/index.py"))
    index["write_claims"](tmp_path, {"chapter6": CLAIMS, "chapter7": CLAIMS.head(1)})
    assert len(pd.read_csv(tmp_path / "claims.csv")) == 3
    index["write_claims"](tmp_path, {})
    assert not (tmp_path / "claims.csv").exists()
