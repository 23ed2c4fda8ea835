"""The comparison rules: tolerance, readings (other computations, truncation), notes on
every differing row, and the explained share."""
import numpy as np
import pandas as pd
import pytest

from pipeline.replication import compare
from pipeline.replication.chapter import ROOT


def test_truncation_is_its_own_reading_not_a_wider_tolerance():
    assert compare.is_truncation("-257.230", -257.230723)
    assert compare.is_truncation("2.184", 2.1849)
    assert not compare.is_truncation("2.184", 2.1851)        # a unit above: not a cut
    assert not compare.is_truncation("2.184", 2.1838)        # below the print: rounding
    assert not compare.is_truncation("-2.184", 2.1845)       # sign differs
    r = compare.row("x", "", "", "2.184", 2.1847)
    assert r["verdict"] == "differs" and r["reading"] == compare.TRUNCATED


def test_a_reading_names_the_other_computation_and_keeps_ours():
    r = compare.row("x", "", "", "1.25", 1.40, readings=[("far", 9.0), ("from printed K", 1.2504)])
    assert r["verdict"] == "differs" and r["reproduced"] == 1.40
    assert r["reading"] == "from printed K" and r["reading_value"] == 1.2504


def test_every_differing_row_gets_a_note_and_the_unexplained_are_named():
    ledger = compare.Ledger("f.toml", {"m": [{"id": "a", "differs_note": "cause: weights unknown"}]})
    ledger.add(compare.row("a[1]", "", "", "1.00", 1.5))
    ledger.add(compare.row("b[1]", "", "", "1.00", 1.5, readings=[("other", 1.3)]))
    ledger.add(compare.row("c[1]", "", "", "1.00", 1.0))
    t = ledger.table().set_index("id")
    assert t.loc["a[1]", "note"] == "cause: weights unknown" and t.loc["a[1]", "explained"] == "yes"
    assert t.loc["b[1]", "explained"] == "no"
    assert t.loc["b[1]", "note"].startswith("unexplained: tried rounding and truncation of ours, other")
    assert "closest other 1.3" in t.loc["b[1]", "note"]
    assert t.loc["c[1]", "explained"] == "yes" and t.loc["c[1]", "note"] == ""
    share = compare.explained_share(t.reset_index()).set_index("class")["count"]
    assert share["differs, cause stated"] == 1 and share["differs, unexplained"] == 1


def test_truncation_stands_only_if_the_item_is_cut_that_way():
    ledger = compare.Ledger()
    ledger.add(compare.row("m[1]", "", "", "2.184", 2.1847))      # truncation fits
    ledger.add(compare.row("m[2]", "", "", "3.001", 3.0008))      # rounded up: refutes it
    ledger.add(compare.row("m[3]", "", "", "3.0011", 3.00106))    # other digit count: apart
    t = ledger.table().set_index("id")
    assert t.loc["m[1]", "reading"] == "" and "not the item's [2]" in t.loc["m[1]", "note"]


def test_a_refuted_truncation_falls_back_to_the_next_reading_and_tried_notes_add_up():
    ledger = compare.Ledger("f.toml", {"m": [{"id": "m", "unexplained_note": "bands tried"}]})
    ledger.add(compare.row("m[1]", "", "", "2.184", 2.1847, readings=[("from printed K", 2.1842)]))
    ledger.add(compare.row("m[2]", "", "", "3.001", 3.0008))      # refutes truncation
    ledger.add(compare.row("m[3]", "", "", "5.000", 5.2))
    t = ledger.table().set_index("id")
    assert t.loc["m[1]", "reading"] == "from printed K" and t.loc["m[1]", "explained"] == "yes"
    assert t.loc["m[3]", "explained"] == "no" and t.loc["m[3]", "note"].endswith("; bands tried")


@pytest.mark.parametrize("chapter", ["chapter4", "chapter5", "chapter6", "chapter7"])
def test_golden_comparison_keeps_the_rules(chapter):
    """Every reproduced row is within its tolerance, every differing row has a note."""
    df = pd.read_csv(ROOT / "tests/golden" / chapter / "comparison.csv",
                     keep_default_na=False, na_values=[""])
    rep = df[df.verdict == "reproduced"]
    assert (rep.abs_diff <= rep.tolerance * (1 + 1e-9)).all()
    assert (df[df.verdict == "differs"].note.fillna("") != "").all()
    assert set(df.verdict) <= set(compare.VERDICTS)
