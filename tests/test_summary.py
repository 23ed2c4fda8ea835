import pandas as pd

from pipeline.replication.summary import chapter_table, errata, replication_verdict, study_table


def counts(**kw):
    base = dict.fromkeys(["reproduced", "differs", "erratum", "not-printed",
                          "not-reproducible"], 0)
    base.update({k.replace("_", "-"): v for k, v in kw.items()})
    return base


def test_replication_verdicts():
    assert replication_verdict(counts(reproduced=5, erratum=1)) == "full"
    assert replication_verdict(counts(reproduced=5, differs=1)) == "partial"
    assert replication_verdict(counts(differs=3)) == "failed"
    assert replication_verdict(counts(not_printed=9)) == "not assessable"


def test_tables_count_each_study_and_list_errata():
    df = pd.DataFrame({"id": ["A/x[1]", "A/x[2]", "B/y[1]", "B/y[2]"],
                       "verdict": ["reproduced", "erratum", "differs", "not-printed"],
                       "thesis": [1.0, 2.0, 3.0, float("nan")],
                       "reproduced": [1.0, 2.5, 3.5, 4.0],
                       "note": ["", "partner prints 2.5", "", ""]})
    studies = study_table({"ch": df}, [("ch", "a", r"A/"), ("ch", "b", r"B/")])
    assert studies.replication.tolist() == ["full", "failed"]
    assert chapter_table({"ch": df}).iloc[-1]["differs"] == 1
    e = errata({"ch": df})
    assert e.item.tolist() == ["A/x"] and e.entries.iloc[0] == "[2]"


def test_readme_fidelity_block_matches_the_golden_csvs(tmp_path):
    """README's Fidelity table and claim counts are generated, never typed: they must be
    what chapters/fidelity.py makes from the golden comparison.csv and claims.csv."""
    from pipeline.replication import summary
    from pipeline.replication.chapter import ROOT
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    a = readme.index(summary.FIDELITY_BEGIN)
    b = readme.index(summary.FIDELITY_END) + len(summary.FIDELITY_END)
    reports = summary.golden_reports(ROOT / "tests/golden", tmp_path)
    assert readme[a:b] == summary.fidelity_from_reports(reports)
    # and no other hand-typed count of claims or shares survives elsewhere in README
    assert "98.5 %" not in readme and "16 hold" not in readme
