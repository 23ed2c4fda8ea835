"""The forensic misprint search (pipeline.replication.forensic): each change kind, the chance and
weak rules, the matrix checks, and the confirmation rule of the search."""
from decimal import Decimal

import numpy as np
import pandas as pd
import pytest

from pipeline.replication import compare
from pipeline.replication.chapter import ROOT
from pipeline.errors import DataError
from pipeline.replication.forensic import (FINDING_COLUMNS, KINDS, SameQuantity, chance_of_fit,
                               chapter_same_quantity, explain_number, fit_summary,
                               load_printed, matrix_checks, near_copy, non_symmetrized,
                               partner_disagreements, search, sig_digits, single_changes,
                               truncation, write_findings)


def texts(printed, kind=None, factor=1.0):
    return [c.text for c in single_changes(printed, factor) if kind in (None, c.kind)]


def fits(printed, ours, factor=1.0):
    return [(m.change.kind, m.change.text) for m in explain_number(printed, ours, factor)]


# ---------------------------------------------------------------- single changes

def test_transpositions_are_adjacent_digit_swaps_only():
    assert texts("0.1234", "transposition") == ["0.2134", "0.1324", "0.1243"]
    assert "0.2143" not in texts("0.1234")          # two swaps: not a single change
    assert texts("1.1", "transposition") == []      # equal digits, and the point is no digit
    assert fits("0.1324", 0.1234) == [("transposition", "0.1234")]


def test_minus_lost_and_added():
    assert fits("0.5123", -0.5123) == [("minus-lost", "-0.5123")]
    assert fits("-0.5123", 0.5123) == [("minus-added", "0.5123")]
    assert "-0.5" in texts("+0.5", "minus-lost")


def test_digit_lost_and_doubled():
    [m] = explain_number("1.234", 1.2834)
    assert (m.change.kind, m.change.text) == ("digit-lost", "1.2834")
    assert m.change.description == "digit 8 lost after '1.2'"
    assert fits("1.2234", 1.234) == [("digit-doubled", "1.234")]


def test_zero_lost_after_the_point_and_zero_added():
    [m] = explain_number("0.523", 0.0523)
    assert (m.change.kind, m.change.text) == ("zero-lost", "0.0523")
    assert "after '0.'" in m.change.description and not m.weak
    [m] = explain_number("0.5023", 0.523)
    assert (m.change.kind, m.change.text) == ("zero-added", "0.523")
    assert m.weak                                   # 3 significant digits left of 4


def test_point_moved_either_way():
    assert fits("12.34", 1.234) == [("point-moved", "1.234")]
    assert fits("1.234", 12.34) == [("point-moved", "12.34")]
    assert "30.0" in texts("300", "point-moved")    # an integer's implicit point


def test_factor_lost_and_printed_factor_that_does_not_apply():
    assert fits("1.2345", 12345.0) == [("factor-lost", "1.2345e+4")]
    [m] = explain_number("2.5", 2.5, factor=1e4)
    assert m.change.kind == "factor-lost" and "printed factor 10000" in m.change.description
    # 10^7 is outside ±1..±6 but is the inverse of the printed factor 1e-7
    [m] = explain_number("3.1", 3.1, factor=1e-7)
    assert m.change.text == "3.1e+7"
    assert fits("3.1", 3.1e7) == []                 # without that printed factor: no fit


def test_no_single_change_explains_an_unrelated_number():
    assert explain_number("0.1234", 0.9876) == []
    assert explain_number("0.1234", float("nan")) == []


def test_candidates_are_distinct_and_never_the_print_itself():
    changes = single_changes("-0.0250")
    keys = {(Decimal(c.text).normalize(), Decimal(c.text).as_tuple().exponent) for c in changes}
    assert len(keys) == len(changes)                    # each value and precision once
    assert "-0.025" not in [c.text for c in changes]    # same value, only a coarser tolerance
    assert {c.kind for c in changes} <= set(KINDS)
    # the point moved left gives the value and precision of a lost zero: tried once, under
    # the kind that comes first
    [c] = [c for c in changes if Decimal(c.text) == Decimal("-0.0025")]
    assert c.kind == "zero-lost"


def test_sig_digits_and_the_weak_rule():
    assert (sig_digits("0.0000"), sig_digits("0.0120"), sig_digits("300")) == (0, 3, 3)
    [m] = [m for m in explain_number("-0.0000", -0.00006) if m.change.kind == "digit-lost"]
    assert m.weak and m.sig_digits == 1


def test_chance_of_fit():
    # a zero print: a digit inserted near its end "explains" much of its neighbourhood
    assert chance_of_fit("-0.0000", -0.00006) > 0.3
    assert chance_of_fit("112.7865", 112.15327) < 0.01
    assert np.isnan(chance_of_fit("0.1234", 0.12341))   # reproduced: nothing to explain


def test_truncation_pattern():
    t = truncation([["-2.7049", "-257.230", "-2.184"]], [[-2.704889, -257.2307, -2.184622]])
    assert t.not_rounded == ((0, 1), (0, 2)) and t.truncated == ((0, 1), (0, 2))
    assert t.rounded_only == ((0, 0),)              # truncation would print -2.7048


# ---------------------------------------------------------------- matrix checks

def fmt(M):
    return [[f"{v:.4f}" for v in row] for row in M]


S = np.array([[1.0, 0.25, -0.5], [0.25, 4.0, 0.125], [-0.5, 0.125, 0.0625]])


def test_non_symmetrized_print_satisfies_y_plus_y_transpose_equals_s():
    Y = np.triu(S, 1) + np.diag(np.diag(S) / 2)     # Y + Y' = S, Y not symmetric
    same, double = non_symmetrized(fmt(Y), S)
    assert same.holds and same.non_symmetrized and same.held == same.pairs == 6
    assert len(same.asymmetric) == 3
    assert not double.holds and (1, 1) in double.failing


def test_symmetric_prints_are_not_called_non_symmetrized():
    half, _ = non_symmetrized(fmt(S / 2), S)
    assert half.holds and not half.non_symmetrized  # just S / 2
    same, double = non_symmetrized(fmt(S), S)
    assert double.holds and not double.non_symmetrized and not same.holds


def test_near_copy_counts_equal_non_zero_strings():
    a = [["17.9", "302.6"], ["302.6", "-0.0000"]]
    b = [["18.9", "302.6"], ["302.6", "-0.0000"]]
    nc = near_copy(a, b)
    assert (nc.equal, nc.of, nc.equal_nonzero, nc.nonzero) == (3, 4, 2, 3)
    assert nc.is_near_copy and nc.positions == ((0, 1), (1, 0))
    assert not near_copy(a, [["1.0", "2.0"], ["2.0", "-0.0000"]]).is_near_copy


def test_partner_disagreements_and_the_change_linking_them():
    [d] = partner_disagreements([["1.0000", "-0.0064"], ["0.0064", "2.0000"]])
    assert (d.i, d.j, d.text_ij, d.text_ji) == (0, 1, "-0.0064", "0.0064")
    assert [c.kind for c in d.links_ij] == ["minus-added"]
    assert partner_disagreements([["1.0", "0.5"], ["0.5", "2.0"]]) == []


# ---------------------------------------------------------------- the search

def ledger_rows(entry, ours):
    led = compare.Ledger()
    if np.ndim(ours) == 1:
        led.compare_vector(entry["id"], "here", "q", entry["printed"], ours)
    else:
        led.compare_matrix(entry, np.asarray(ours, float), "q")
    return led.rows


def comparison(*blocks):
    return compare.table(r for entry, ours in blocks for r in ledger_rows(entry, ours))


SYM = [[1.0, 0.1234], [0.1234, 2.0]]


def test_symmetric_partner_confirms_a_transposition():
    m = {"id": "M", "location": "here", "printed": [["1.0000", "0.1324"], ["0.1234", "2.0000"]]}
    out = search(comparison((m, SYM)), {"M": m})
    assert list(out.columns) == FINDING_COLUMNS
    [fit] = out[out.kind == "transposition"].to_dict("records")
    assert fit["id"] == "M[1,2]" and fit["changed_print"] == "0.1234"
    assert fit["confirmed_by"] == "M[2,1]" and fit["suggested_verdict"] == "erratum"
    assert fit["tried"] == len(single_changes("0.1324")) and 0 < fit["chance"] < 1


def test_a_partner_printing_the_same_string_contradicts_the_fit():
    m = {"id": "M", "location": "here", "printed": [["1.0000", "0.1324"], ["0.1324", "2.0000"]]}
    out = search(comparison((m, SYM)), {"M": m})
    fit = out[out.kind == "transposition"]
    assert len(fit) == 2 and (fit.suggested_verdict == "differs").all()
    assert fit.contradicted_by.tolist() == ["M[2,1]", "M[1,2]"]
    assert (fit.confirmed_by == "").all()


def test_a_lone_fit_stays_differs_and_a_second_print_elsewhere_confirms():
    k = {"id": "K", "location": "here", "printed": ["-0.5123", "1.0000"]}
    k_again = {"id": "K_again", "location": "there", "printed": ["0.5123", "1.0000"]}
    rows = comparison((k, [0.5123, 1.0]))
    lone = search(rows, {"K": k})
    assert lone.kind.tolist() == ["minus-added"] and lone.suggested_verdict.tolist() == ["differs"]
    pair = SameQuantity("K", "K_again", "the text says so")
    out = search(rows, {"K": k, "K_again": k_again}, [pair])
    fit = out[out.kind == "minus-added"].iloc[0]
    assert fit.confirmed_by == "K_again[1]" and fit.suggested_verdict == "erratum"
    assert "elsewhere-disagrees" in out.kind.tolist()


def test_a_non_symmetrized_print_explains_its_diagonal():
    Y = np.triu(S, 1) + np.diag(np.diag(S) / 2)
    m = {"id": "Y", "location": "here", "printed": fmt(Y)}
    out = search(comparison((m, S)), {"Y": m})
    diag = out[(out.kind == "non-symmetrized") & out.id.isin(["Y[1,1]", "Y[2,2]"])]
    assert len(diag) == 2 and (diag.suggested_verdict == "erratum").all()
    assert "Y[1,2]" in diag.iloc[0].confirmed_by


def test_nothing_explains_a_row_gives_a_none_line_with_the_count():
    k = {"id": "K", "location": "here", "printed": ["0.1234"]}
    out = search(comparison((k, [0.9876])), {"K": k})
    assert out.kind.tolist() == ["none"] and out.tried.iloc[0] == len(single_changes("0.1234"))
    summary = fit_summary(out)
    assert summary.loc["all", "rows"] == 1 and summary.loc["all", "rows_with_fit"] == 0


def test_a_row_without_a_printed_entry_is_a_one_line_error():
    k = {"id": "K", "location": "here", "printed": ["0.1234"]}
    with pytest.raises(DataError, match=r"K\[1\]: no printed entry"):
        search(comparison((k, [0.9876])), {})


def test_write_findings_is_deterministic(tmp_path):
    m = {"id": "M", "location": "here", "printed": [["1.0000", "0.1324"], ["0.1234", "2.0000"]]}
    out = search(comparison((m, SYM)), {"M": m})
    a, b = write_findings(out, tmp_path / "a.csv"), write_findings(out, tmp_path / "b.csv")
    assert a.read_bytes() == b.read_bytes()
    back = pd.read_csv(a, keep_default_na=False)
    assert back.id.tolist() == out.id.tolist()
    md = write_findings(out, tmp_path / "f.md").read_text()
    assert md.startswith("| id | kind |") and "transposition" in md


def test_the_same_string_in_the_partner_contradicts_even_at_a_rounding_boundary():
    # '-0.0039' x 1e3 against ours -3.95006: the changed '-0.00395' and the partner's
    # '-0.0039' agree at the partner's precision, but the partner is the very same string
    m = {"id": "M", "location": "here", "factor": "1.0e+003",
         "printed": [["1.0", "-0.0039"], ["-0.0039", "2.0"]]}
    out = search(comparison((m, [[1000.0, -3.95006], [-3.95006, 2000.0]])), {"M": m})
    fit = out[(out.id == "M[1,2]") & (out.kind == "digit-lost")].iloc[0]
    assert fit.changed_print == "-0.00395" and fit.contradicted_by == "M[2,1]"


def test_a_confirmed_but_weak_fit_stays_differs():
    m = {"id": "M", "location": "here", "printed": [["1.0000", "0.0001"], ["-0.0001", "2.0000"]]}
    out = search(comparison((m, [[1.0, 0.000057], [0.000057, 2.0]])), {"M": m})
    row = out[out.id == "M[2,1]"].set_index("kind")
    assert set(row.index) == {"minus-added", "digit-added", "partner-disagrees"}
    assert (row.confirmed_by == "M[1,2]").all() and row.weak.all()
    assert (row.suggested_verdict == "differs").all()


def test_matrix_checks_report_both_conventions_and_the_partners():
    Y = np.triu(S, 1) + np.diag(np.diag(S) / 2)
    m = {"id": "Y", "location": "here", "printed": fmt(Y)}
    checks = matrix_checks(comparison((m, S)), {"Y": m}).set_index("check")
    assert bool(checks.loc["Y + Y' = S", "holds"]) and not checks.loc["Y + Y' = 2S", "holds"]
    assert checks.loc["partner", "count"] == 3 and checks.loc["partner", "of"] == 3


def test_the_thesis_pairs_resolve_and_kbeta_k1_confirm_each_other():
    pairs = chapter_same_quantity("chapter4", ROOT)
    assert [(p.id, p.other_id) for p in pairs] == [("4.5/Kbeta", "4.6/K1")]
    ch5 = chapter_same_quantity("chapter5", ROOT)
    assert len(ch5) == 4 and all(p.other_entry is not None for p in ch5)
    entries = load_printed(ROOT / "data/thesis/chapter4.toml")
    kbeta, k1 = entries["4.5/Kbeta"], entries["4.6/K1"]
    # a stand-in for ours: the K1 print's own values (the search only needs a number)
    ours = np.array([[compare.parse_printed(v)[0] for v in row] for row in k1["printed"]])
    out = search(comparison((kbeta, ours)), entries, pairs, verdicts=("differs", "erratum"))
    fit = out[out.kind == "transposition"].iloc[0]
    assert fit.id == "4.5/Kbeta[1,4]" and fit.confirmed_by == "4.6/K1[1,4]"
    assert fit.suggested_verdict == "erratum"


def test_a_row_compared_under_its_factor_reading_is_searched_under_that_factor():
    m = {"id": "M", "location": "here", "factor": "1",
         "factor_reading": {"factor": "1.0e+004", "evidence": "a lost factor"},
         "printed": [["0.0000", "0.0579"], ["0.0579", "2.8394"]]}
    rows = comparison((m, [[0.0002, 579.4], [579.4, 28394.3]]))
    assert set(rows.verdict) == {"erratum"}
    out = search(rows, {"M": m}, verdicts=("erratum",))
    assert (out.kind == "reproduced").all()         # even the '0.0000': tolerance 0.5 x 1e4
