"""The comparison rules: tolerance, readings (other computations, truncation), notes on
every differing row, and the explained share."""
import numpy as np
import pandas as pd
import pytest

from pipeline.replication import compare
from pipeline.errors import DataError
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


def test_a_note_never_explains_a_row_and_the_unexplained_are_named():
    ledger = compare.Ledger("f.toml", {"m": [{"id": "a", "differs_note": "cause: weights unknown"}]})
    ledger.add(compare.row("a[1]", "", "", "1.00", 1.5))
    ledger.add(compare.row("b[1]", "", "", "1.00", 1.5, readings=[("other", 1.3)]))
    ledger.add(compare.row("c[1]", "", "", "1.00", 1.0))
    t = ledger.table().set_index("id")
    # the cause note is kept, but it is no evidence: the row stays unexplained
    assert t.loc["a[1]", "class"] == "unexplained" and t.loc["a[1]", "explained"] == "no"
    assert t.loc["a[1]", "note"].endswith("not confirmed by the recorded evidence: "
                                          "cause: weights unknown")
    assert t.loc["b[1]", "class"] == "unexplained"
    assert t.loc["b[1]", "note"].startswith("unexplained: tried rounding and truncation of ours, other")
    assert "closest other 1.3" in t.loc["b[1]", "note"]
    assert t.loc["c[1]", "class"] == "reproduced" and t.loc["c[1]", "note"] == ""
    share = compare.explained_share(t.reset_index()).set_index("class")["count"]
    assert share["unexplained"] == 2 and share["strict"] == 1 and share["lenient"] == 1


def test_a_note_cannot_flip_a_class():
    """The class is a function of verdict and evidence: any note, on any row, changes none."""
    ledger = compare.Ledger("f.toml", {"m": [{"id": "a", "differs_note": "cause shown: it is"}]})
    ledger.add(compare.row("a[1]", "", "", "1.00", 1.5))
    ledger.add(compare.row("b[1]", "", "", "1.00", 1.5, note="erratum: a misprint"))
    t = ledger.table()
    assert set(t["class"]) == {"unexplained"}
    flipped = t.assign(note="reading (zero free parameters): explained")
    assert (compare.classify(flipped)["class"] == t["class"]).all()
    for ch in ("chapter4", "chapter5", "chapter6", "chapter7"):
        g = pd.read_csv(ROOT / "tests/golden" / ch / "comparison.csv", keep_default_na=False)
        assert (compare.classify(g)["class"] == g["class"]).all(), ch    # recomputable
        assert (compare.classify(g.assign(note=""))["class"] == g["class"]).all(), ch
        assert (compare.classify(g.assign(note="cause: stated"))["class"] == g["class"]).all()


def test_an_erratum_needs_confirmation():
    m = {"id": "S", "location": "", "printed": [["1.00", "0.25"], ["0.52", "2.00"]],
         "errata": ["S(2,1) prints '0.52' but S(1,2) prints '0.25'"]}
    ledger = compare.Ledger("f.toml", {"m": [m]})
    ledger.compare_matrix(m, np.array([[1.0, 0.25], [0.25, 2.0]]), "S")
    t = ledger.table().set_index("id")
    assert t.loc["S[2,1]", "verdict"] == "erratum" and t.loc["S[2,1]", "class"] == "erratum"
    assert t.loc["S[2,1]", "evidence"].startswith("erratum (symmetric partner)")
    lone = {"id": "D", "location": "", "printed": [["1.001", "0"], ["0", "2.00"]],
            "errata": ["S(1,1) is printed with 3 decimals; kept as printed"]}
    ledger = compare.Ledger("f.toml", {"m": [lone]})
    ledger.compare_matrix(lone, np.array([[1.0, 0.0], [0.0, 2.0]]), "D")
    t = ledger.table().set_index("id")
    assert t.loc["D[1,1]", "verdict"] == "erratum" and t.loc["D[1,1]", "class"] == "unexplained"
    assert "kept as printed" in t.loc["D[1,1]", "note"]          # the note is kept


def test_a_reading_is_declared_per_item_not_picked_per_cell():
    decl = {"label": "from printed K", "items": ["m"], "basis": "zero free parameters",
            "why": "the printed gains"}
    ledger = compare.Ledger("f.toml", {"readings": [decl]})
    ledger.add(compare.row("m[1]", "", "", "1.25", 1.40, readings=[("from printed K", 1.2504)]))
    ledger.add(compare.row("n[1]", "", "", "1.25", 1.40, readings=[("from printed K", 1.2504),
                                                                  ("fixed step", 1.25)]))
    t = ledger.table().set_index("id")
    assert t.loc["m[1]", "reading"] == "from printed K" and t.loc["m[1]", "class"] == "reading"
    # n is not declared: neither the same reading nor another that fits this cell counts
    assert t.loc["n[1]", "reading"] == "" and t.loc["n[1]", "class"] == "unexplained"
    two = compare.Ledger("f.toml", {"readings": [decl, dict(decl, label="other")]})
    two.add(compare.row("m[1]", "", "", "1.25", 1.40))
    with pytest.raises(DataError, match="more than one declared reading"):
        two.table()


def test_a_fit_is_a_reading_only_when_confirmed_out_of_sample():
    fit = {"label": "fitted B", "items": ["K/*"], "basis": "fit", "confirmed_on": ["S/{1}"],
           "why": "B fitted to K"}
    check = {"label": "S from fitted B", "items": ["S/*"], "basis": "prediction", "why": "S"}
    ledger = compare.Ledger("f.toml", {"readings": [fit, check]})
    for inp, s_fits in (("a", True), ("b", False)):
        ledger.add(compare.row(f"K/{inp}[1]", "", "", "1.25", 1.40, readings=[("fitted B", 1.25)]))
        ledger.add(compare.row(f"S/{inp}[1]", "", "", "2.00", 2.30,
                               readings=[("S from fitted B", 2.0 if s_fits else 2.2)]))
    t = ledger.table().set_index("id")
    assert t.loc["K/a[1]", "class"] == "reading" and t.loc["S/a[1]", "class"] == "reading"
    assert t.loc["K/b[1]", "class"] == "in-sample fit" and t.loc["S/b[1]", "class"] == "unexplained"


def test_recorded_evidence_sets_inconsistent_and_in_sample_fit():
    ledger = compare.Ledger()
    ledger.add(compare.row("S[1,1]", "", "", "1.00", 1.5))
    ledger.add(compare.row("S[1,2]", "", "", "1.00", 1.5))
    ledger.add(compare.row("T[1,1]", "", "", "1.00", 1.5))
    ledger.evidence("S", "inconsistent", "no g fits", entries=["[1,1]"])
    ledger.evidence("T", "in-sample fit", "a gain fitted to T")
    t = ledger.table().set_index("id")
    assert t.loc["S[1,1]", "class"] == "inconsistent" and t.loc["S[1,2]", "class"] == "unexplained"
    assert t.loc["T[1,1]", "class"] == "in-sample fit"
    s = compare.shares(t.reset_index())
    assert s["strict"] == 0 and s["lenient"] == 2 and s["compared"] == 3


def test_truncation_stands_only_if_the_item_is_cut_that_way():
    ledger = compare.Ledger()
    ledger.add(compare.row("m[1]", "", "", "2.184", 2.1847))      # truncation fits
    ledger.add(compare.row("m[2]", "", "", "3.001", 3.0008))      # rounded up: refutes it
    ledger.add(compare.row("m[3]", "", "", "3.0011", 3.00106))    # other digit count: apart
    t = ledger.table().set_index("id")
    assert t.loc["m[1]", "reading"] == "" and "not the item's [2]" in t.loc["m[1]", "note"]


def test_a_refuted_truncation_falls_back_to_the_declared_reading_and_tried_notes_add_up():
    ledger = compare.Ledger("f.toml", {"m": [{"id": "m", "unexplained_note": "bands tried"}],
                                       "readings": [{"label": "from printed K", "items": ["m"],
                                                     "basis": "zero free parameters",
                                                     "why": "printed K"}]})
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


# The rows issue 21 names, in the class their evidence supports (the golden comparison).
RECLASSIFIED = {
    "chapter4": {"unexplained": ["4.2/F1[2]", "4.2/F1[3]", "4.2/F2[2]", "4.2/K2[2]",
                                 "4.2/S_dd[2,2]", "4.2/S_dw[2,2]", "T4.8/switch/Ts",
                                 "T4.9/switch/J"],
                 "inconsistent": [f"4.3/S/deltaB[{i},{j}]" for i in range(1, 5)
                                  for j in range(1, 5) if (i, j) != (4, 4)],
                 "in-sample fit": ["4.3/deltaB/K1[2]", "4.3/deltaB/K1[3]", "4.3/deltaB/K2[1]",
                                   "4.3/deltaB/K2[2]"],
                 "reading": ["4.3/mE/K1[2]", "4.3/mB/K1[1]", "4.3/S/mB[1,2]", "4.2/F1[1]",
                             "4.2/K2[1]", "4.3/deltaE/K2[2]"],
                 "erratum": ["4.2/K2[4]", "4.5/Kbeta[1,4]"]},
    "chapter5": {"unexplained": ["5.2/KdeltaE[1]", "5.2/KdeltaE[2]", "5.2/KdeltaE[3]",
                                 "5.2/KdeltaE[4]", "L/mE[2]", "L/deltaE[2]",
                                 "T5.5/Switch PSS+mB / PSS+deltaB/Mp",
                                 "T5.5/Switch PSS+mB / PSS+deltaB/J",
                                 "T5.5/Switch PSS+mE / PSS+deltaE/Ts",
                                 "T5.5/Switch PSS+mE / PSS+deltaE/J",
                                 "T5.5/Switch PSS+mB / PSS+mE/J",
                                 "T5.5/Switch PSS+deltaB / PSS+deltaE/Mp",
                                 "T5.5/Switch PSS+deltaB / PSS+deltaE/J"],
                 "erratum": ["S/I.i/C[1,2]"], "reading": ["L/mB[2]", "S/I.i/A[2,2]"]},
    "chapter6": {"unexplained": ["S1/deltaB[2,2]"],
                 "erratum": ["S2/deltaB[3,2]", "S2/mE[1,2]", "S2/mE[2,2]", "S5/mB[2,3]",
                             "S5/deltaE[1,1]"]},
    "chapter7": {"unexplained": [f"S_dd/caseI[{i},{j}]" for i in range(1, 5)
                                 for j in range(1, 5)] + ["S_dw/caseI[1,1]", "S_dw/caseI[2,2]"],
                 "in-sample fit": ["S_dd/caseII[2,2]", "S_dd/caseIII[1,1]", "S_dw/caseIII[1,2]"],
                 "cause shown": ["S_dw/caseI[1,2]"],
                 "reading": ["S_dd/caseII[1,2]", "7.2/multistage/light[1]"]},
}


@pytest.mark.parametrize("chapter", sorted(RECLASSIFIED))
def test_reclassified_rows_are_in_the_class_their_evidence_supports(chapter):
    g = pd.read_csv(ROOT / "tests/golden" / chapter / "comparison.csv",
                    keep_default_na=False).set_index("id")
    for cls, ids in RECLASSIFIED[chapter].items():
        for i in ids:
            assert g.loc[i, "class"] == cls, (i, g.loc[i, "class"], g.loc[i, "evidence"])
    # the fixed-step run is nowhere a reading; no unexplained row counts as explained
    assert not g["reading"].str.contains("fixed-step").any()
    assert (g.loc[g["class"] == "unexplained", "explained"] == "no").all()


def test_every_reading_in_the_goldens_is_the_declared_one_for_its_item():
    import tomllib
    for ch in ("chapter4", "chapter5", "chapter6", "chapter7"):
        data = tomllib.loads((ROOT / "data/thesis" / f"{ch}.toml").read_text(encoding="utf-8"))
        ledger = compare.Ledger(ch, data)
        g = pd.read_csv(ROOT / "tests/golden" / ch / "comparison.csv", keep_default_na=False)
        for r in g[g["reading"] != ""].itertuples():
            if r.reading == compare.TRUNCATED:
                continue
            d = ledger.declared_reading(compare.item_of(r.id))
            assert d is not None and d["label"] == r.reading, r.id
