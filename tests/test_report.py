"""Reports show the findings: Markdown rendered (and escaped), sections with a contents list,
long tables folded, every printed item beside ours in its printed shape, claims first, and an
index whose every link resolves."""
import ast
import html
import re
import runpy
import subprocess
import sys
import tomllib
import zlib
from pathlib import Path

import pandas as pd
import pytest

from pipeline.present.artifacts import Artifacts
from pipeline.present.document import LONG_TABLE, Figure, Heading, Report, Table, Text
from pipeline.present.markdown import render, render_inline, slug
from pipeline.replication.chapter import ROOT
from pipeline.replication.claims_table import evidence_markdown
from pipeline.replication.grids import VERDICT_MARKS, side_by_side
from pipeline.replication.report import ThesisReport
from pipeline.replication import compare
from pipeline.replication.scoreboard import scoreboard, scoreboard_sentence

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
    ("**Set-up.** rest", "<strong>Set-up.</strong> rest"),
    ("an *italic* word", "an <em>italic</em> word"),
    ("d_delta and mp_ts_j_6_8 stay", "d_delta and mp_ts_j_6_8 stay"),
    ("2 * 3 * 4 and A*B", "2 * 3 * 4 and A*B"),
    ("x < y & z > w", "x &lt; y &amp; z &gt; w"),
    ("<script>alert(1)</script>", "&lt;script&gt;alert(1)&lt;/script&gt;"),
    ("[claims.csv](claims.csv)", '<a href="claims.csv">claims.csv</a>'),
    ("[`S1`](report.html#s1)", '<a href="report.html#s1"><code>S1</code></a>'),
    ("**[bold link](a.html)**", '<strong><a href="a.html">bold link</a></strong>'),
    ("[x](javascript:alert(1))", "[x](javascript:alert(1))"),
    ("[x](JavaScript:alert(1))", "[x](JavaScript:alert(1))"),
    ("[x](data:text/html,hi)", "[x](data:text/html,hi)"),
    ('[a"b](x.csv)', '<a href="x.csv">a&quot;b</a>'),
    ("`**not bold**`", "<code>**not bold**</code>"),
])
def test_inline_markdown(text, expected):
    assert render_inline(text) == expected


def test_no_markup_or_script_urls_get_through():
    out = render('<div onclick="x()">hi</div>\n\n![i](javascript:alert(1)) '
                 '<a href="javascript:x">y</a>\n\n[ok](chapter6/report.html#findings)')
    assert "<div" not in out and "&lt;div onclick" in out and "<img" not in out
    assert 'href="javascript' not in out and 'src="javascript' not in out
    assert '<a href="chapter6/report.html#findings">ok</a>' in out


def test_block_markdown_lists_headings_code_tables():
    out = render("Verdicts:\n\n* ``reproduced`` — within;\n* ``erratum`` — the print\n"
                 "  contradicts itself;\n\n## A <b> head\n\n1. one\n2. two\n\n"
                 "```\nx < 1\n```\nlast\n\n| a | b |\n|---|---|\n| `1` | 2 |")
    assert "<p>Verdicts:</p>" in out
    assert out.count("<li>") == 4 and out.count("<ul>") == 1 and out.count("<ol>") == 1
    assert "<code>erratum</code> — the print\ncontradicts itself;" in out
    assert '<h2 id="a-b-head">A &lt;b&gt; head</h2>' in out
    assert "<pre><code>x &lt; 1\n</code></pre>" in out and "<p>last</p>" in out
    assert "<table>" in out and "<td><code>1</code></td>" in out
    assert "``" not in out and "**" not in out


def test_slugs_are_unique_and_github_like():
    taken = set()
    assert slug("§4.2 — PSS: K1 (LQR)", taken) == "42--pss-k1-lqr"
    assert slug("§4.2 — PSS: K1 (LQR)", taken) == "42--pss-k1-lqr-1"
    assert slug("`code` **b** [link](x.html)") == "code-b-link"


def test_heading_ids_are_unique_across_blocks_and_match_the_outline():
    report = Report("A")            # the title takes "a" first
    report.section("A")
    report.text("## A\n\ntext\n\n```\n## not a heading\n```")
    report.heading("A", 3)
    page = page_of(report)
    ids = re.findall(r'<h\d id="([^"]+)"', page)
    assert ids == ["a", "a-1", "a-2", "a-3"]
    assert ids == [anchor for _, _, anchor in report.outline()]
    assert not anchors_resolve(page) and page.count('href="#a-') == 3
    assert "## not a heading" in page


# --- The report document ----------------------------------------------------------------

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
    assert f": {LONG_TABLE + 1} reproduced (click to show)" in summary
    assert table.count("<tr") == LONG_TABLE + 2            # header + rows
    assert page.count("<table") == 2 and '<p class="caption">Short one</p>' in page


def test_table_rows_wear_their_verdict_and_cells_are_escaped_or_markdown():
    df = pd.DataFrame({"what": ["<b>x</b>", "[a](a.csv)"], "link": ["[a](a.csv)", "`c`"],
                       "v": [1.23456789, float("nan")], "verdict": ["holds partly", "differs"]})
    page = page_of_table(df, markdown_columns=("link",))
    assert '<tr class="holds-partly">' in page and '<tr class="differs">' in page
    assert "&lt;b&gt;x&lt;/b&gt;" in page and '<td class="t">[a](a.csv)</td>' in page
    assert '<a href="a.csv">a</a>' in page and "<code>c</code>" in page
    assert "<td>1.23457</td>" in page and "<td></td>" in page
    md = Table(df).markdown(None)
    assert md.splitlines()[0] == "| what | link | v | verdict |"
    no_class = page_of_table(df, verdict_column="")
    assert "<tr class=" not in no_class


def page_of_table(df, **options):
    report = Report("t")
    report.table(df, **options)
    return page_of(report)


def test_captions_and_text_render_markdown_not_literal_marks():
    report = Report("t")
    report.text("**Models:** `data/models/x.toml`")
    report.table(pd.DataFrame({"a": [1.0]}), "Gains — `tables/gains.csv`, *made by* x")
    body = page_of(report).split("<body>")[1]
    assert "`" not in body and "**" not in body and "*made" not in body
    assert "<code>tables/gains.csv</code>" in body and "<strong>Models:</strong>" in body


def tiny_png(path):
    """A 1×1 PNG (no plotting library needed)."""
    def chunk(kind, data):
        return (len(data).to_bytes(4, "big") + kind + data
                + zlib.crc32(kind + data).to_bytes(4, "big"))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", bytes([0, 0, 0, 1, 0, 0, 0, 1, 8, 0,
                                                                   0, 0, 0]))
                     + chunk(b"IDAT", zlib.compress(b"\x00\x00")) + chunk(b"IEND", b""))


def test_figures_are_embedded_with_the_thesis_number_in_bold(tmp_path):
    (tmp_path / "figures").mkdir()
    tiny_png(tmp_path / "figures/f62.png")
    report = Report("t")
    report.figure("figures/f62.png", "Fig. 6.2: responses of *mB* (made by x)")
    report.add(Figure(Path("figures/f62.png"), "Figs 5.3–5.4 <two>"))
    report.add(Figure(Path("figures/f62.png"), "no number"))
    page = page_of(report, tmp_path)
    assert "<figcaption><b>Fig. 6.2</b>: responses of <em>mB</em> (made by x)</figcaption>" \
        in page
    assert "<b>Figs 5.3–5.4</b> &lt;two&gt;" in page and "<figcaption>no number" in page
    assert page.count('src="data:image/png;base64,iVBOR') == 3 and 'src="figures' not in page
    assert 'alt="Fig. 6.2: responses of *mB* (made by x)"' in page
    assert "![no number](figures/f62.png)\n\n*no number*" in report.markdown(tmp_path)


def test_the_page_and_the_markdown_hold_title_home_and_contents():
    report = Report("A <title>", home="../index.html")
    report.section("One")
    report.heading("One, part", 3)
    report.section("Two [linked](x.html)")
    page = page_of(report)
    assert "<title>A &lt;title&gt;</title>" in page and '<nav class="home"><a href=' \
        '"../index.html">' in page
    toc = re.search(r'<nav class="toc">.*?</nav>', page, re.S).group(0)
    assert re.findall(r'href="#([^"]+)"', toc) == ["one", "one-part", "two-linked"]
    assert "x.html" not in toc and toc.count("<ol>") == 2      # the subsection nests
    md = report.markdown(Path("."))
    assert md.startswith("# A <title>\n\n[← home](../index.html)\n\n**Contents**")
    assert "- [One](#one)\n  - [One, part](#one-part)\n- [Two [linked](x.html)](#two-linked)" in md
    single = Report("t")
    single.section("only")
    assert "<nav class=\"toc\">" not in page_of(single)      # one entry: no contents list


def test_sections_come_from_the_scripts_markdown_cells(tmp_path):
    script = tmp_path / "chapterX.py"
    script.write_text(
        "# %% [markdown]\n# # Chapter X\n#\n# What the chapter does.\n\n"
        "# %%\nimport pandas as pd\nfrom pipeline.present.document import Report\n"
        "report = Report('X')\nreport.text('**Set-up.** models')\n\n"
        "# %% [markdown]\n# ## §X.1 — gains\n#\n# Cell text with `code`.\n\n"
        "# %%\n# ## a comment in code, not a heading\n"
        "report.table(pd.DataFrame({'a': [1]}), 'gains')\n\n"
        "# %% [markdown]\n# ## Figs X.2 — responses\n\n"
        "# %%\nreport.text('after')\n", encoding="utf-8")
    report = runpy.run_path(str(script))["report"]
    report.sections_from_script(script, preamble="What was run")
    heads = [(b.level, b.text) for b in report.blocks if isinstance(b, Heading)]
    assert heads == [(2, "What was run"), (2, "§X.1 — gains"), (2, "Figs X.2 — responses")]
    kinds = [b.text if isinstance(b, Heading) else type(b).__name__ for b in report.blocks]
    assert kinds == ["What was run", "Text", "Text", "§X.1 — gains", "Text", "Table",
                     "Figs X.2 — responses", "Text"]
    page = page_of(report)
    assert "What the chapter does." in page and "<code>code</code>" in page
    assert "<nav class=\"toc\">" in page and not anchors_resolve(page)
    assert 'href="#x1--gains"' in page


def test_explicit_sections_are_kept():
    report = Report("t")
    report.section("Mine")
    report.text("x")
    blocks = list(report.blocks)
    report.sections_from_script(Path(__file__))
    assert report.blocks == blocks


def test_artifacts_fill_the_report_they_are_given():
    own = ThesisReport("mine")
    art = Artifacts("title", "script.py", "rec", report=own)
    art.add_table("gains", pd.DataFrame({"a": [1]}), "Gains", "f")
    assert art.report is own and isinstance(own.blocks[0], Table)
    assert type(Artifacts("title", "script.py", "rec").report) is Report


def test_presentation_imports_nothing_that_knows_the_thesis():
    """pipeline.present sits below replication, study, physics and sweep."""
    upper = ("pipeline.replication", "pipeline.study", "pipeline.physics", "pipeline.sweep",
             "pipeline.stages", "pipeline.cli")
    for path in (ROOT / "pipeline/present").glob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        names += [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module]
        assert not [m for m in names if m.startswith(upper)], path.name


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
    report = ThesisReport("t")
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
    report = ThesisReport("t")
    report.grids(side_by_side(printed, cmp))
    page = page_of(report)
    marked = re.findall(r'<td class="differs" title="[^"]*">.*?</td>', page)
    daggers = [c for c in marked if '<span class="mark">†</span>' in c]
    assert len(daggers) == len(with_reading)
    for r in with_reading.itertuples():
        note = f"† reproduced under the reading “{html.escape(r.reading, quote=False)}”"
        assert note in page
    score = scoreboard(cmp).set_index("class")["count"]
    compared = cmp["verdict"].isin(["reproduced", "differs", "erratum"])
    assert sum(score[k] for k in compare.CLASSES) == compared.sum()
    for k in compare.CLASSES:
        assert score[k] == cmp.loc[compared, "class"].eq(k).sum(), k
    assert score["strict"] == sum(score[k] for k in compare.STRICT)
    assert score["lenient"] == sum(score[k] for k in compare.LENIENT)
    sentence = scoreboard_sentence(cmp)
    s = compare.shares(cmp)
    assert f"strict {100 * s['strict_share']:.1f} % ({s['strict']} of {compared.sum()})" in sentence
    assert f"lenient {100 * s['lenient_share']:.1f} % ({s['lenient']})" in sentence


def test_scoreboard_without_evidence_columns_counts_differing_rows_unexplained():
    cmp = pd.DataFrame({"id": ["a", "b", "c"], "verdict": ["reproduced", "differs", "not-printed"]})
    score = scoreboard(cmp).set_index("class")
    assert score.loc["unexplained", "count"] == 1 and score.loc["reproduced", "share of compared"] \
        == "50.0 %" and score.loc["not-printed", "share of compared"] == ""
    assert "strict 50.0 % (1 of 2), lenient 50.0 % (1)" in scoreboard_sentence(cmp)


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
    report = ThesisReport("t")
    report.claims(CLAIMS)
    page = report.html(tmp_path)
    assert '<tr class="holds-partly">' in page and '<tr class="does-not-hold">' in page
    # the CSV opens as an HTML table page written beside it, not as a download
    assert '<a href="tables/gains.csv.html">tables/gains.csv</a>' in page
    viewer = (tmp_path / "tables/gains.csv.html").read_text()
    assert '<table class="viewer">' in viewer and 'href="gains.csv" download' in viewer
    assert (tmp_path / "tables/gains.csv").read_text() == "a\n1\n"       # untouched
    assert 'href="tables/absent.csv"' not in page and "<em>missing</em>" in page
    assert "a &lt; b &amp; c" in page and "<em>J</em>" in page
    assert "Test:" not in page and '(Ch. 6, §6.4)</span>' in page
    md = report.markdown(tmp_path)
    assert "| Switching lowers *J* (Ch. 6, §6.4) | 6 of 8 | **holds partly** | " \
        "[tables/gains.csv](tables/gains.csv) |" in md
    assert "`tables/absent.csv` (*missing*)" in md


def test_brief_claims_leave_the_tests_out_and_links_take_the_prefix(tmp_path):
    (tmp_path / "chapter6/tables").mkdir(parents=True)
    (tmp_path / "chapter6/tables/gains.csv").write_text("a\n1\n")
    report = ThesisReport("t")
    report.claims(CLAIMS.assign(location="Ch. 6, §6.4 (p. 90), the discussion; again"),
                  link_prefix="chapter6/", brief=True)
    page = page_of(report, tmp_path)
    assert "Test:" not in page and "(Ch. 6, §6.4)</span>" in page
    assert "title=" not in page.split("<table", 1)[1]          # nothing only on hover
    assert '<a href="chapter6/tables/gains.csv.html">' in page
    assert evidence_markdown("see tables/a.csv and ../b.html#x, not 3.5") == \
        "see [tables/a.csv](tables/a.csv) and [../b.html#x](../b.html#x), not 3.5"


def test_grids_in_markdown_carry_the_verdict_marks():
    printed, cmp = printed_and_comparison("chapter6")
    report = ThesisReport("t")
    report.grids(side_by_side(printed, cmp), "Legend.")
    md = report.markdown(Path("."))
    assert "Legend.\n\nCells: `printed` / ours, then the verdict: ✓ reproduced, E erratum" in md
    assert "### Switching matrices" in md and "**S1/mB** (printed × 1.0e+005)" in md
    cells = re.findall(r"`[^`]+` / [^|]*", md)
    erratum = cmp["verdict"].eq("erratum").sum()
    assert sum(c.rstrip().endswith(VERDICT_MARKS["erratum"]) for c in cells) == erratum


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
    assert not re.search(r"\(issue \d+", body) and "Test: pipeline." not in body
    # computed at run time against tests/golden/<chapter>/ (the run's own goldens: none)
    assert re.search(r"Changed since the committed goldens</strong> \(<code>tests/golden/"
                     rf"{chapter}</code>\): none", body)
    claims = pd.read_csv(folder / "claims.csv")
    assert len(claims) and page.index('<table class="claims">') < page.index('id="scoreboard"')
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


# Every number on the index comes from a table: the cells (and row and value counts) of the
# tables it reads (claims.csv, comparison.csv) and of the tables it shows, or the set-up line
# a chapter wrote; references to the thesis's sections, figures and tables are not results.
_NUMBER = re.compile(r"(?<![\w.])\d+(?:\.\d+)?")


def _table_numbers(reports):
    """Every number the index may show: the cells of the tables it reads and of its own
    tables, their row counts and the counts of each value of each column."""
    page = (reports / "index.html").read_text(encoding="utf-8")
    known = set()
    frames = [pd.read_csv(p, dtype=str, keep_default_na=False)
              for p in [*reports.glob("*/claims.csv"), *reports.glob("*/comparison.csv")]]
    for t in re.findall(r"<table.*?</table>", page, flags=re.S):
        rows = [[html.unescape(re.sub(r"<[^>]+>", "", c)).strip()
                 for c in re.findall(r"<t[dh]\b[^>]*>(.*?)</t[dh]>", r, flags=re.S)]
                for r in re.findall(r"<tr\b.*?</tr>", t, flags=re.S)]
        if len(rows) > 1:
            frames.append(pd.DataFrame(rows[1:], columns=rows[0]))
    for df in frames:
        known.add(str(len(df)))
        for col in df.columns:
            known.update(_NUMBER.findall(str(col)))
            values = df[col].astype(str)
            known.update(str(n) for n in values.value_counts())
            for v in values:
                known.update(_NUMBER.findall(v))
    for p in reports.glob("*/report.md"):
        lines = p.read_text(encoding="utf-8").splitlines()
        for line in lines[:1] + [x for x in lines if x.startswith("**Set-up.**")]:
            known.update(_NUMBER.findall(line))
    return known

def _prose_numbers(reports):
    page = (reports / "index.html").read_text(encoding="utf-8")
    body = page.split("<body>", 1)[1]
    body = re.sub(r"<(table|style|footer|nav|code)\b.*?</\1>", " ", body, flags=re.S)
    text = html.unescape(re.sub(r"<[^>]+>", " ", body))
    # references to the thesis's sections, figures, tables and equations are not results
    text = re.sub(r"(§|\bFigs?\.?|\bTables?|\bCh\.|\b[Cc]hapter|\bEq\.|\bcases?|\bScenarios?)\s*"
                  r"[\d.]+(?:\s*[–-]\s*[\d.]+)?", " ", text)
    return text, _NUMBER.findall(text)


def test_every_number_on_the_index_comes_from_a_table(built_reports):
    known = _table_numbers(built_reports)
    text, numbers = _prose_numbers(built_reports)
    assert len(numbers) > 30
    assert [n for n in numbers if n not in known] == []


def test_the_index_opens_on_its_bottom_line_and_shows_every_why(built_reports):
    page = (built_reports / "index.html").read_text(encoding="utf-8")
    heads = re.findall(r"<h2 id=\"[^\"]+\">(.*?)</h2>", page)
    assert heads[0] == "Bottom line"
    bottom = page.split('id="bottom-line"', 1)[1].split("<h2", 1)[0]
    assert bottom.count(". ") >= 4 and "%" in bottom
    for stale in ("not built here", "ANDES agreement", "Test: pipeline."):
        assert stale not in page
    claims = pd.concat([pd.read_csv(built_reports / ch / "claims.csv") for ch in CHAPTERS])
    failing = claims[claims["verdict"].isin(["does not hold", "holds partly"])]
    for why in failing["why"].dropna():
        assert str(why) in html.unescape(page), why
    rows = page.split('<table class="claims">')[1:]
    assert rows and not any("…" in r.split("</table>")[0] for r in rows)
