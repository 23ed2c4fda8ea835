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
