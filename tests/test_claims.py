"""The claims file and the claim tests of pipeline.replication.claims, on small synthetic tables."""
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.replication import claims
from pipeline.replication.claims import chapter5, chapter6, chapter7
from pipeline.replication.claims.checks import _verdict
from pipeline.errors import DataError
from pipeline.control.model import Model
from pipeline.replication.chapter import ROOT
from pipeline.study import Lqr, Multistage, design_loop, single_response

THESIS = Path("/work/shared/thesis/thesis.txt")
CHAPTER_OF = {"4": "chapter4", "5": "chapter5", "6": "chapter6", "7": "chapter7",
              "conclusions": "conclusions"}


# -- the claims file ----------------------------------------------------------------------
def test_claims_file_loads_and_names_real_tests():
    cs = claims.load_claims()
    assert len({c.id for c in cs}) == len(cs) >= 15
    used = {c.test for c in cs if c.test}
    for c in cs:
        if c.test:
            scope, fn = claims.TESTS[c.test]
            assert scope == CHAPTER_OF[c.chapter], c.id
            assert "holds" in (fn.__doc__ or "").lower(), c.test   # states its threshold
        else:
            assert c.untestable.strip(), c.id
    assert used == set(claims.TESTS), "a test function no claim uses"


def test_quotes_are_verbatim_in_the_thesis():
    if not THESIS.exists():
        pytest.skip("thesis text not on this machine")
    text = THESIS.read_text(encoding="utf-8")
    flat = re.sub(r"\s+", " ", re.sub(r"-\n", "", text))    # line-break hyphens joined
    for c in claims.load_claims():
        assert re.sub(r"\s+", " ", c.quote) in flat, c.id


def _write(tmp_path, body):
    path = tmp_path / "claims.toml"
    path.write_text(body, encoding="utf-8")
    return path


GOOD = '''[[claims]]
id = "C4.1"
chapter = 4
location = "Ch. 4"
quote = "switching is better"
claim = "switching is better"
test = "pss_switching_no_worse_than_lqr"
'''


@pytest.mark.parametrize("change, key", [
    (('test = "pss_switching_no_worse_than_lqr"', 'test = "no_such_test"'), "claims[0].test"),
    (('test = "pss_switching_no_worse_than_lqr"', 'test = "scenario_J_below_both_loads"'),
     "claims[0].test"),
    (('test = "pss_switching_no_worse_than_lqr"', 'test = ""'), "claims[0].untestable"),
    (('quote = "switching is better"\n', ''), "claims[0].quote"),
    (('chapter = 4', 'chapter = 9'), "claims[0].chapter"),
    (('chapter = 4', 'chapter = 5'), "claims[0].id"),
    (('id = "C4.1"', 'id = "4.1"'), "claims[0].id"),
    (('claim = "switching is better"', 'claim = "x"\nfoo = 1'), "claims[0].foo"),
    (('location = "Ch. 4"', 'location = 3'), "claims[0].location"),
])
def test_bad_claims_file_names_the_key(tmp_path, change, key):
    path = _write(tmp_path, GOOD.replace(*change))
    with pytest.raises(DataError) as err:
        claims.load_claims(path)
    message = str(err.value)
    assert message.startswith(str(path)) and f": {key}:" in message and "\n" not in message


def test_duplicate_id_and_bad_files(tmp_path):
    with pytest.raises(DataError, match=r"claims\[1\]\.id: duplicate"):
        claims.load_claims(_write(tmp_path, GOOD + "\n" + GOOD))
    with pytest.raises(DataError, match="not valid TOML"):
        claims.load_claims(_write(tmp_path, "[[claims]\n"))
    with pytest.raises(DataError, match=": claims: missing"):
        claims.load_claims(_write(tmp_path, "schema = 1\n"))
    assert claims.load_claims(_write(tmp_path, GOOD))[0].test == "pss_switching_no_worse_than_lqr"


# -- synthetic chapter tables -------------------------------------------------------------
def _frame(rows, columns):
    return pd.DataFrame([dict(zip(columns, r)) for r in rows], columns=columns)


def ch4(**change):
    """performance.csv where every chapter 4 claim holds; ``change`` sets (Mp, Ts2, J) of
    a run, keyed 'study:run'."""
    runs = {"pss:K1/d_delta": (-0.9, np.inf, 1.0), "pss:K2/d_delta": (-100, np.inf, 1e4),
            "pss:K1/d_omega": (-0.9, np.inf, 1.0), "pss:K2/d_omega": (0, np.inf, 1.2),
            "pss:Sw1/d_delta": (-0.5, 3, 0.8), "pss:Sw1/d_omega": (0, 1, 0.2),
            "pss:Sw2/d_delta": (-0.6, 5, 0.9), "pss:Sw2/d_omega": (-0.7, 6, 0.5)}
    for inp in ("mE", "mB", "deltaB"):
        runs.update({f"upfc:{inp}/K1": (-0.9, 30, 2.0), f"upfc:{inp}/K2": (-0.95, 35, 2.2),
                     f"upfc:{inp}/switch": (-0.85, 28, 1.9)})
    runs.update({"upfc:deltaE/K1": (-0.6, 1.5, 0.09), "upfc:deltaE/K2": (-0.8, 6, 0.4),
                 "upfc:deltaE/switch": (-0.55, 1.4, 0.085)})
    runs.update({"coordinated:K1/d_delta": (-0.14, 0.73, 0.126),
                 "coordinated:switch/d_delta": (0, 0.31, 0.1225),
                 "coordinated:K1/d_omega": (-0.28, 0.93, 0.0589),
                 "coordinated:switch/d_omega": (-0.28, 0.46, 0.0576)})
    runs.update(change)
    rows = [(*k.split(":"), mp, ts, ts, j) for k, (mp, ts, j) in runs.items()]
    return {"performance": _frame(rows, ["study", "run", "Mp", "Ts2", "Ts5", "J"])}


PAIRS5 = ("mB/deltaB", "mE/deltaE", "mB/mE", "deltaB/deltaE")


def ch5(ledger=None, events=None, readings=None, ess=None, lqg=None):
    """Chapter 5 tables and ledger; each argument changes a part (dicts of values)."""
    singles = {"mB": (-0.7, 6.6, 0.6), "deltaB": (-0.2, 0.33, 0.026),
               "mE": (-0.34, 2.5, 0.18), "deltaE": (-0.6, 5.7, 0.42)}
    pairs = {"mB/deltaB": (-0.06, 0.30, 0.020), "mE/deltaE": (-0.3, 2.4, 0.17),
             "mB/mE": (-0.28, 2.3, 0.157), "deltaB/deltaE": (-0.13, 0.32, 0.024)}
    coord = {"mB": (-0.28, 1.8, 0.113), "deltaB": (-0.22, 0.6, 0.046),
             "mE": (-0.44, 3.5, 0.288), "deltaE": (-0.6, 4.8, 0.498)}
    switched = {"mB/deltaB": (-0.05, 0.25, 0.015), "mE/deltaE": (-0.4, 3.4, 0.27),
                "mB/mE": (-0.25, 1.7, 0.108), "deltaB/deltaE": (-0.08, 0.55, 0.04)}
    for k, v in (ledger or {}).items():
        group, name = k.split(":")
        {"I.i": singles, "I.i pair": pairs, "I.ii": coord, "I.ii pair": switched}[group][name] = v
    rows = []
    for name, v in {**singles, **pairs}.items():
        rows += [(f"T5.4/{name}/{q}", x) for q, x in zip(("Mp", "Ts2", "J"), v)]
    for name, v in coord.items():
        rows += [(f"T5.5/Coordinated PSS+{name}/{q}", x) for q, x in zip(("Mp", "Ts", "J"), v)]
    for name, v in switched.items():
        a, b = name.split("/")
        rows += [(f"T5.5/Switch PSS+{a} / PSS+{b}/{q}", x)
                 for q, x in zip(("Mp", "Ts", "J"), v)]
    rows.append(("5.2/KPSS[1]", 0.37))          # a ledger row of another kind
    comparison = _frame(rows, ["id", "reproduced"])
    j_events = {f"I.i/{p}": pairs[p][2] for p in PAIRS5}
    j_events.update({f"I.ii/{p}": 0.9 * pairs[p][2] for p in PAIRS5})
    j_events.update(events or {})
    read = {p: switched[p] for p in PAIRS5}
    read.update(readings or {})
    ess_rows = {("mB", "LQR"): 8.9, ("deltaB", "LQR"): 0.056, ("mE", "LQR"): 0.25,
                ("deltaE", "LQR"): 0.015, ("mB", "LQG"): 1.0, ("deltaB", "LQG"): 0.01,
                ("mE", "LQG"): 0.1, ("deltaE", "LQG"): 0.01}
    ess_rows.update(ess or {})
    lqg_rows = {}
    for inp, base in (("mB", 8e5), ("deltaB", 2.8), ("mE", 5.8), ("deltaE", 4.0)):
        lqg_rows.update({(inp, chapter5.LQG_SWITCH): base, (inp, "LQG K1"): 1.05 * base,
                         (inp, "LQG K2"): 1.1 * base})
    lqg_rows.update(lqg or {})
    tables = {
        "switching_events": _frame([(k, 1, 1, 0, 0.0, v) for k, v in j_events.items()],
                                   ["experiment", "switches", "switches_above_1e-6",
                                    "sliding_intervals", "sliding_time_s", "J"]),
        "table5_5_readings": _frame(
            [(f"PSS+{p.split('/')[0]} / PSS+{p.split('/')[1]}", chapter5.I_II_READING, *v[:2],
              v[1], v[2]) for p, v in read.items()] +
            [("PSS+mB / PSS+deltaB", "coordinated gains, fixed step 1 ms", np.nan, np.nan,
              np.nan, 0.001)],
            ["pair", "reading", "Mp", "Ts2", "Ts5", "J"]),
        "table5_6_lqr_vs_lqg": _frame([(i, c, v, 0.1, 0.0, 0.1, 20)
                                       for (i, c), v in ess_rows.items()],
                                      ["input", "controller", "Ess_mean", "Ess_std",
                                       "Mp_mean", "Mp_std", "seeds"]),
        "table5_7_switched_lqg": _frame([(i, c, v, 0.1, 0.0, 0) for (i, c), v in lqg_rows.items()],
                                        ["input", "controller", "J_mean", "J_std",
                                         "switches_mean", "switches_max"]),
    }
    return tables, comparison


INPUTS6 = ("mB", "deltaB", "mE", "deltaE")


def ch6(change=None):
    """mp_ts_j_6_8-6_13: δB best; each scenario 0.9 x the better of its two loads.
    ``change``: {(input, output, system): factor on Mp, Ts2 and J of that row}."""
    base = {"mB": 1.0, "deltaB": 0.1, "mE": 0.5, "deltaE": 0.7}
    load = {"light": 1.0, "normal": 0.8, "heavy": 0.9}
    rows = []
    for inp in INPUTS6:
        for out in ("d_delta", "d_omega"):
            values = {s: base[inp] * f for s, f in load.items()}
            for sc, (a, b) in chapter6.SCENARIO_LOADS.items():
                values[sc] = 0.9 * min(values[a], values[b])
            for system, v in values.items():
                v *= (change or {}).get((inp, out, system), 1.0)
                rows.append((inp, out, system, -v, 10 * v, 10 * v, v))
    return {chapter6.PERF6: _frame(rows, ["input", "output", "system", "Mp", "Ts2", "Ts5", "J"])}


def ch7(prelim=None, cases=None, pairs=None):
    """Chapter 7 tables: Bryson best |Mp|, multistage best Ts at every load, every switched
    loop better than both its designs; arguments change values."""
    design = {"bryson": (0.05, 1.0, 0.1), "boudarel": (0.3, 0.6, 0.2),
              "multistage": (0.2, 0.2, 0.03)}
    rows = []
    for load in ("light", "normal", "heavy"):
        for name, (mp, ts, j) in design.items():
            for out in ("d_delta", "d_omega"):
                mp_, ts_, j_ = (prelim or {}).get((load, name, out), (mp, ts, j))
                rows.append((load, name, out, -mp_, ts_, ts_, j_))
    prelim_df = _frame(rows, ["load", "design", "output", "Mp", "Ts2", "Ts5", "J"])
    rows = []
    for case, (k1, k2) in {"I": ("bryson", "multistage"), "II": ("bryson", "boudarel"),
                           "III": ("bryson", "multistage"),
                           "III-heading": ("bryson", "boudarel")}.items():
        for out in ("d_delta", "d_omega"):
            for system in (k1, k2, "switch"):
                mp, ts, j = (0.01, 0.1, 0.01) if system == "switch" else design[system]
                mp, ts, j = (cases or {}).get((case, out, system), (mp, ts, j))
                rows.append((case, out, system, -mp, ts, ts, j))
    cases_df = _frame(rows, ["case", "output", "system", "Mp", "Ts2", "Ts5", "J"])
    chosen = {"light": ("bryson", "multistage"), "normal": ("bryson", "boudarel"),
              "heavy": ("bryson", "multistage")}
    chosen.update(pairs or {})
    pair_df = _frame([(load, k1, k2, "x") for load, (k1, k2) in chosen.items()],
                     ["load", "K1", "K2", "thesis"])
    return {chapter7.PRELIM7: prelim_df, chapter7.CASES7: cases_df, "pair_7_4": pair_df}


def run(test, tables, comparison=None, models=None):
    scope, fn = claims.TESTS[test]
    return fn(claims.ChapterData(scope, tables, comparison, models))


CASES = [
    # chapter 4
    ("pss_switching_no_worse_than_lqr", ch4(), "holds"),
    ("pss_switching_no_worse_than_lqr", ch4(**{"pss:Sw2/d_delta": (-0.6, 5, 1.5)}), "holds partly"),
    ("pss_switching_no_worse_than_lqr", ch4(**{f"pss:{s}/{o}": (-2, np.inf, 3)
                                               for s in ("Sw1", "Sw2")
                                               for o in ("d_delta", "d_omega")}), "does not hold"),
    ("pss_algorithm_ii_beats_algorithm_i", ch4(), "holds"),
    ("pss_algorithm_ii_beats_algorithm_i", ch4(**{"pss:Sw1/d_delta": (-1.3, 3, 0.8)}), "holds partly"),
    ("upfc_switching_no_worse_than_both_loops", ch4(), "holds"),
    ("upfc_switching_no_worse_than_both_loops",
     ch4(**{"upfc:mE/switch": (-0.85, 31, 1.9), "upfc:mB/switch": (-0.85, 31, 1.9)}), "holds partly"),
    ("upfc_deltaE_switching_improves_mp_ts", ch4(), "holds"),
    ("upfc_deltaE_switching_improves_mp_ts", ch4(**{"upfc:deltaE/switch": (-0.55, 1.6, 0.085)}),
     "does not hold"),
    ("upfc_switching_J_below_both_loops", ch4(), "holds"),
    ("upfc_switching_J_below_both_loops", ch4(**{"upfc:mE/switch": (-0.85, 28, 2.1)}), "holds partly"),
    ("upfc_deltaE_damps_best", ch4(), "holds"),
    ("upfc_deltaE_damps_best", ch4(**{"upfc:deltaB/switch": (-0.85, 28, 0.05)}), "does not hold"),
    ("coordinated_switching_improves_mp_ts", ch4(), "holds"),
    ("coordinated_switching_improves_mp_ts", ch4(**{"coordinated:switch/d_delta": (0, 0.8, 0.12)}),
     "holds partly"),
    ("coordinated_switching_J_below_lqr", ch4(), "holds"),
    ("coordinated_switching_J_below_lqr", ch4(**{"coordinated:switch/d_delta": (0, 0.3, 0.2),
                                                 "coordinated:switch/d_omega": (0, 0.3, 0.2)}),
     "does not hold"),
    # chapter 5
    ("input_switching_improves_mp_ts", ch5(), "holds"),
    ("input_switching_improves_mp_ts", ch5(ledger={"I.i pair:mB/deltaB": (-0.06, 1.0, 0.02)}),
     "holds partly"),
    ("input_switching_J_below_both_inputs", ch5(), "holds"),
    ("input_switching_J_below_both_inputs", ch5(ledger={"I.i pair:mB/deltaB": (-0.06, 0.3, 0.03)}),
     "holds partly"),
    ("mB_deltaB_switch_lowest_J", ch5(), "holds"),
    ("mB_deltaB_switch_lowest_J", ch5(ledger={"I.i pair:deltaB/deltaE": (-0.1, 0.3, 0.019)}),
     "does not hold"),
    ("mB_deltaB_switch_settles_slower_than_deltaB", ch5(), "does not hold"),
    ("mB_deltaB_switch_settles_slower_than_deltaB",
     ch5(ledger={"I.i pair:mB/deltaB": (-0.06, 1.0, 0.02)}), "holds"),
    ("deltaB_deltaE_switch_improves_mp_ts_J", ch5(), "holds"),
    ("deltaB_deltaE_switch_improves_mp_ts_J",
     ch5(ledger={"I.i pair:deltaB/deltaE": (-0.13, 0.9, 0.024)}), "holds partly"),
    ("pss_coordinated_switching_J_below_uncoordinated", ch5(), "holds"),
    ("pss_coordinated_switching_J_below_uncoordinated",
     ch5(events={f"I.ii/{p}": 1.0 for p in PAIRS5[1:]}), "does not hold"),
    ("pss_mB_deltaB_switch_best_in_case_ii", ch5(), "holds"),
    ("pss_mB_deltaB_switch_best_in_case_ii", ch5(readings={"deltaB/deltaE": (-0.08, 0.55, 0.01)}),
     "holds partly"),
    ("pss_mB_deltaB_switch_best_of_all", ch5(), "holds"),
    ("pss_mB_deltaB_switch_best_of_all", ch5(ledger={"I.i pair:mB/mE": (-0.01, 0.1, 0.001)}),
     "does not hold"),
    ("lqr_leaves_steady_state_error", ch5(), "holds"),
    ("lqr_leaves_steady_state_error", ch5(ess={("mB", "LQR"): 0.0}), "holds partly"),
    ("lqg_beats_lqr_under_noise", ch5(), "holds"),
    ("lqg_beats_lqr_under_noise", ch5(ess={(i, "LQG"): 10.0 for i in INPUTS6}), "does not hold"),
    ("switched_lqg_J_below_both_lqg", ch5(), "holds"),
    ("switched_lqg_J_below_both_lqg", ch5(lqg={("mE", chapter5.LQG_SWITCH): 7.0}), "holds partly"),
    ("switched_lqg_deltaB_lowest_J", ch5(), "holds"),
    ("switched_lqg_deltaB_lowest_J", ch5(lqg={("deltaB", chapter5.LQG_SWITCH): 6.0}), "does not hold"),
    # chapter 6
    ("deltaB_best_mp_ts_in_scenarios", ch6(), "holds"),
    ("deltaB_best_mp_ts_in_scenarios", ch6({("deltaB", "d_delta", "scenario1"): 20.0}),
     "holds partly"),
    ("scenario_switching_improves_mp_ts", ch6(), "holds"),
    ("scenario_switching_improves_mp_ts",
     ch6({(i, o, s): 2.0 for i in INPUTS6 for o in ("d_delta", "d_omega")
          for s in ("scenario1", "scenario2")}), "does not hold"),
    ("scenario_J_below_both_loads_almost_all", ch6({("deltaB", "d_omega", "scenario3"): 1.2}),
     "holds"),
    ("scenario_J_below_both_loads_almost_all",
     ch6({(i, o, "scenario3"): 1.2 for i in INPUTS6 for o in ("d_delta", "d_omega")}),
     "holds partly"),
    ("scenario_J_below_both_loads", ch6(), "holds"),
    ("scenario_J_below_both_loads", ch6({("deltaB", "d_omega", "scenario3"): 1.2}), "holds partly"),
    # chapter 7
    ("bryson_best_mp_multistage_best_ts_light_heavy", ch7(), "holds"),
    ("bryson_best_mp_multistage_best_ts_light_heavy",
     ch7(prelim={("heavy", "boudarel", o): (0.3, 0.1, 0.2) for o in ("d_delta", "d_omega")}),
     "holds partly"),
    ("bryson_best_mp_boudarel_best_ts_normal", ch7(), "does not hold"),
    ("bryson_best_mp_boudarel_best_ts_normal",
     ch7(prelim={("normal", "boudarel", o): (0.3, 0.1, 0.2) for o in ("d_delta", "d_omega")}),
     "holds"),
    ("selected_pairs_match", ch7(), "holds"),
    ("selected_pairs_match", ch7(pairs={"normal": ("bryson", "multistage")}), "holds partly"),
    ("light_switching_improves_mp_ts", ch7(), "holds"),
    ("light_switching_improves_mp_ts",
     ch7(cases={("I", o, "switch"): (0.01, 0.5, 0.01) for o in ("d_delta", "d_omega")}),
     "does not hold"),
    ("normal_switching_improves_mp_ts", ch7(), "holds"),
    ("normal_switching_improves_mp_ts", ch7(cases={("II", "d_omega", "switch"): (0.5, 0.1, 0.01)}),
     "holds partly"),
    ("heavy_switching_improves_mp_ts", ch7(), "holds"),
    ("heavy_switching_improves_mp_ts",
     ch7(cases={("III", o, "switch"): (0.5, 0.5, 0.01) for o in ("d_delta", "d_omega")}),
     "does not hold"),
    ("multi_lqr_switching_J_below_both", ch7(), "holds"),
    ("multi_lqr_switching_J_below_both", ch7(cases={("I", "d_delta", "switch"): (0.01, 0.1, 1.0)}),
     "holds partly"),
]


@pytest.mark.parametrize("test, data, verdict", CASES,
                         ids=[f"{c[0]}-{c[2]}-{i}" for i, c in enumerate(CASES)])
def test_claim_test_on_synthetic_tables(test, data, verdict):
    tables, comparison = data if isinstance(data, tuple) else (data, None)
    out = run(test, tables, comparison)
    assert out.verdict == verdict, out.ours
    assert out.evidence and out.ours


def test_every_chapter_test_has_a_failing_case():
    failing = {t for t, _, v in CASES if v in ("does not hold", "holds partly")}
    chapter_tests = {n for n, (scope, _) in claims.TESTS.items() if scope != claims.CONCLUSIONS}
    computed = {"coordinated_beats_each_alone", "multistage_stage4_best"}   # tested below
    assert chapter_tests - computed <= failing


def test_lqg_claim_tests_steady_state_error_as_its_quote_says():
    """C5.10's quote is about steady-state error: J readings of the LQR loop do not decide it."""
    tables, comparison = ch5(ess={(i, "LQG"): 10.0 for i in INPUTS6})   # Table 5.6: fails
    rows = [(reading, inp, 1.0, 0.5, True, "") for reading in ("a", "b") for inp in INPUTS6]
    tables["lqg_vs_lqr_readings"] = _frame(rows, ["reading", "input", "J_lqr", "J_lqg",
                                                  "lqg_better", "note"])
    out = run("lqg_beats_lqr_under_noise", tables)
    assert out.verdict == "does not hold" and "Ess(LQG) ≤ Ess(LQR) in 0 of 4" in out.ours
    assert out.why.startswith("Under noise LQG's steady-state error is larger than LQR's in 4 of 4")
    assert out.evidence == "tables/table5_6_lqr_vs_lqg.csv"


def test_lqr_error_claim_is_not_vacuous():
    """C5.9: Ess > 0 holds for any noisy loop; the test asks that LQR's exceed LQG's."""
    tables, _ = ch5(ess={(i, "LQG"): 10.0 for i in INPUTS6})   # LQG worse everywhere, Ess > 0
    out = run("lqr_leaves_steady_state_error", tables)
    assert out.verdict == "does not hold" and "Ess(LQR) > Ess(LQG) in 0 of 4" in out.ours
    assert "LQR's steady-state error is the smaller one" in out.why


def test_deltaE_damping_claim_shows_both_readings_and_takes_the_stricter():
    # (a) δE still best in Ts and J, but (b) its J reduction by switching is the smallest
    out = run("upfc_deltaE_damps_best", ch4(**{"upfc:deltaE/switch": (-0.55, 1.4, 0.0899)}))
    assert "(a) best damped (Ts, J): holds" in out.ours
    assert "(b) largest improvement by switching: does not hold" in out.ours
    assert out.verdict == "does not hold" and "Switching cuts δE's J by 0.111 %" in out.why


def test_table_5_5_claims_show_the_print_and_ours_and_decide_on_the_print():
    tables, comparison = ch5(readings={"deltaB/deltaE": (-0.08, 0.55, 0.01)})  # ours: partly
    printed = comparison.assign(thesis=comparison["reproduced"])   # the print: mB/deltaB best
    out = run("pss_mB_deltaB_switch_best_in_case_ii", tables, printed)
    assert out.verdict == "holds" and "printed: holds" in out.ours and "ours: holds partly" in out.ours
    assert out.why == ""
    worse = printed.copy()
    worse.loc[worse["id"] == "T5.5/Switch PSS+mB / PSS+deltaB/J", "thesis"] = 0.5
    out = run("pss_mB_deltaB_switch_best_in_case_ii", tables, worse)
    assert out.verdict == "holds partly" and out.why.startswith("printed: It fails in 1 of 3")
    # without a printed column (or with its cells lost) the verdict is ours
    assert run("pss_mB_deltaB_switch_best_in_case_ii", tables, comparison).verdict == "holds partly"


def test_every_claim_that_fails_says_why():
    for ch in ("chapter4", "chapter5", "chapter6", "chapter7"):
        g = pd.read_csv(ROOT / "tests/golden" / ch / "claims.csv", keep_default_na=False)
        failing = g[g["verdict"].isin(["holds partly", "does not hold"])]
        assert (failing["why"].str.len() > 20).all(), ch


def test_missing_table_or_column_is_not_testable():
    out = claims.evaluate("chapter6", {}, claims=claims.load_claims())
    assert set(out.verdict) == {"not testable"}
    assert "tables/mp_ts_j_6_8-6_13.csv is missing" in out.loc[out.id == "C6.1", "ours"].iloc[0]
    broken = ch6()
    broken[chapter6.PERF6] = broken[chapter6.PERF6].drop(columns="Ts2")
    out = run("scenario_switching_improves_mp_ts", broken)
    assert out.verdict == "not testable" and "no column 'Ts2'" in out.ours


# -- the two tests that run loops themselves ------------------------------------------------
def _point(name, A, B, inputs):
    return Model(name, np.array(A, float), np.array(B, float), ("d_delta", "d_omega"), inputs)


def _coordinated_tables(point):
    """performance.csv of a chapter 4 run on ``point`` (its coordinated K1 rows as the
    chapter makes them: LQR Q = I, R = I on both inputs, unit initial states, 10 s)."""
    A_cl = design_loop(point, ("PSS", "deltaE"), Lqr("custom")).A_cl
    tables = ch4()
    perf = tables["performance"]
    for out, x0 in (("d_delta", [1.0, 0.0]), ("d_omega", [0.0, 1.0])):
        m = single_response(out, A_cl, point.output_row(out), np.array(x0), 10.0).metrics
        perf.loc[(perf.study == "coordinated") & (perf.run == f"K1/{out}"),
                 ["Mp", "Ts2", "J"]] = [m["Mp"], m["Ts2"], m["J"]]
    return tables


OSC = [[0.0, 1.0], [-1.0, -0.1]]


@pytest.mark.parametrize("B, verdict", [
    ([[1.0, 0.0], [0.0, 1.0]], "holds"),           # each input on its own state
    ([[0.0, 0.0], [1.0, 3.0]], "holds partly"),    # parallel inputs: δE alone settles sooner
])
def test_coordinated_beats_each_alone_runs_the_single_input_loops(B, verdict):
    point = _point("coordinated_pss_deltaE", OSC, B, ("PSS", "deltaE"))
    models = {"coordinated_pss_deltaE": point}
    out = run("coordinated_beats_each_alone", _coordinated_tables(point), models=models)
    assert out.verdict == verdict, out.ours
    concl = claims.evaluate("conclusions", {f"chapter4/{k}": v for k, v in
                                            _coordinated_tables(point).items()},
                            models={"chapter4": models})
    assert concl.loc[concl.id == "C8.3", "verdict"].iloc[0] == verdict


def test_recomputed_loop_must_match_the_table():
    point = _point("coordinated_pss_deltaE", OSC, [[1.0, 0.0], [0.0, 1.0]], ("PSS", "deltaE"))
    out = run("coordinated_beats_each_alone", ch4(), models={"coordinated_pss_deltaE": point})
    assert out.verdict == "not testable" and "set-up has changed" in out.ours
    out = run("coordinated_beats_each_alone", ch4(), models={})
    assert out.verdict == "not testable" and "no model 'coordinated_pss_deltaE'" in out.ours


def test_multistage_stage4_against_the_earlier_stages():
    point = _point("light", [[0.0, 1.0], [-4.0, -0.2]], [[0.0], [1.0]], ("deltaB",))
    stages = {}
    for out, x0 in (("d_delta", [1.0, 0.0]), ("d_omega", [0.0, 1.0])):
        for i in range(1, 5):
            A_cl = design_loop(point, "deltaB", Multistage(i)).A_cl
            stages[(out, i)] = single_response(i, A_cl, point.output_row(out),
                                               np.array(x0), 30.0).metrics
    rows = [("light", "multistage", out, stages[(out, 4)]["Mp"], stages[(out, 4)]["Ts2"],
             stages[(out, 4)]["Ts2"], stages[(out, 4)]["J"]) for out in ("d_delta", "d_omega")]
    table = {chapter7.PRELIM7: _frame(rows, ["load", "design", "output", "Mp", "Ts2", "Ts5", "J"])}
    out = run("multistage_stage4_best", table, models={"light": point})
    ok = 0
    for o in ("d_delta", "d_omega"):
        for q in ("Mp", "Ts2", "J"):
            val = (lambda m: abs(m["Mp"]) if q == "Mp" else m[q])
            ok += val(stages[(o, 4)]) <= min(val(stages[(o, i)]) for i in (1, 2, 3)) * (1 + 1e-8)
    assert f"in {ok} of 6 comparisons" in out.ours
    assert out.verdict == _verdict(ok, 6)
    table[chapter7.PRELIM7]["J"] *= 1.01
    assert run("multistage_stage4_best", table, models={"light": point}).verdict == "not testable"


# -- whole chapters, the conclusions, collect -------------------------------------------------
def _all_tables():
    t5, cmp5 = ch5()
    return {"chapter4": (ch4(), None), "chapter5": (t5, cmp5), "chapter6": (ch6(), None),
            "chapter7": (ch7(), None)}


def test_conclusions_aggregate_the_chapters():
    everything = {}
    for ch, (tables, comparison) in _all_tables().items():
        everything.update({f"{ch}/{k}": v for k, v in tables.items()})
        if comparison is not None:
            everything[f"{ch}/comparison"] = comparison
    out = claims.evaluate("conclusions", everything).set_index("id")
    for cid in ("C8.1", "C8.2", "C8.4", "C8.5"):
        assert out.loc[cid, "verdict"] == "holds", out.loc[cid, "ours"]
    assert "chapter5/comparison.csv" in out.loc["C8.1", "evidence"]
    assert "by chapter: ch. 4 10 of 10, ch. 5 12 of 12, ch. 6 24 of 24, ch. 7 6 of 6" in \
        out.loc["C8.1", "ours"]
    everything["chapter7/" + chapter7.CASES7] = ch7(
        cases={("I", "d_delta", "switch"): (0.01, 0.1, 1.0)})[chapter7.CASES7]
    out = claims.evaluate("conclusions", everything).set_index("id")
    assert out.loc["C8.1", "verdict"] == "holds partly"
    assert "ch. 7 case I/d_delta J" in out.loc["C8.1", "ours"]


def test_collect_reads_the_report_folders(tmp_path):
    for ch, (tables, comparison) in _all_tables().items():
        (tmp_path / ch / "tables").mkdir(parents=True)
        for stem, df in tables.items():
            df.to_csv(tmp_path / ch / "tables" / f"{stem}.csv", index=False,
                      float_format="%.10g")
        if comparison is not None:
            comparison.to_csv(tmp_path / ch / "comparison.csv", index=False)
    first = claims.collect(tmp_path)
    assert list(first.columns) == claims.COLUMNS
    assert list(first.id) == [c.id for c in sorted(claims.load_claims(), key=lambda c: c.order)]
    assert set(first.verdict) <= set(claims.VERDICTS)
    row = first.set_index("id").loc["C4.1"]
    assert row.verdict == "holds" and row.evidence == "chapter4/tables/performance.csv"
    # the same verdicts as from the frames in memory, and the same bytes twice
    t4, _ = _all_tables()["chapter4"]
    mem = claims.evaluate("chapter4", t4, prefix="chapter4/")
    assert mem.equals(first[first.chapter == "4"].reset_index(drop=True))
    assert claims.collect(tmp_path).to_csv(index=False) == first.to_csv(index=False)


def test_evaluate_refuses_an_unknown_chapter():
    with pytest.raises(ValueError, match="unknown chapter 'chapter9'"):
        claims.evaluate("chapter9", {})
