"""The claim tests of chapter 5: input switching (Cases I.(i) and I.(ii), per-run numbers
from the ledger) and LQR against LQG under noise (Cases II.(i) and II.(ii))."""
from __future__ import annotations

import numpy as np

from pipeline.replication.claims.checks import (MEASURES, _best_of, _fmt, _larger, _measure,
                                                _no_worse, _outcome, _ratio, _row,
                                                _switch_checks)
from pipeline.replication.claims.registry import Check, Missing, _test

I_II_READING = "coordinated gains Ka-Kd, exact"     # table5_5_readings: the chapter's run
LQG_SWITCH = "switch K1/K2, thesis rule"            # table5_7_switched_lqg rows
LQG_LOOPS = ("LQG K1", "LQG K2")
LEDGER_QUANTITY = {"Mp": "Mp", "Ts2": "Ts2", "Ts": "Ts2", "J": "J"}


def _ledger_runs(d):
    """Per-run Mp, Ts2, J of Cases I.(i) (Table 5.4 rows) and I.(ii) (Table 5.5 rows) from
    the ledger: ``{(case, system): {quantity: value}}``; a pair's system is ``"a/b"``."""
    cmp, link = d.ledger()
    runs = {}
    for id_, value in zip(cmp["id"].astype(str), cmp["reproduced"]):
        if id_.startswith("T5.4/"):
            case, body = "I.i", id_[5:]
        elif id_.startswith("T5.5/"):
            case, body = "I.ii", id_[5:]
        else:
            continue
        body, q = body.rsplit("/", 1)
        if case == "I.ii":
            body = body.replace("Coordinated ", "").replace("Switch ", "")
            body = "/".join(p.strip().replace("PSS+", "") for p in body.split(" / "))
        if q in LEDGER_QUANTITY:
            runs.setdefault((case, body), {})[LEDGER_QUANTITY[q]] = float(value)
    if not runs:
        raise Missing("comparison.csv has no Table 5.4/5.5 rows", link)
    return runs, link


def _pair_checks(d, case, measures, pairs=None):
    runs, link = _ledger_runs(d)
    checks = []
    for (c, system), m in runs.items():
        if c != case or "/" not in system or (pairs and system not in pairs):
            continue
        a, b = system.split("/")
        if (case, a) not in runs or (case, b) not in runs:
            raise Missing(f"comparison.csv has no single-input rows for {case} {system}", link)
        checks += _switch_checks(f"{case} {system}", m, [runs[(case, a)], runs[(case, b)]],
                                 measures)
    return checks, link


def _switched_lqg_checks(d):
    stem = "table5_7_switched_lqg"
    df, link = d.table(stem, ("input", "controller", "J_mean")), d.link(stem)
    checks = []
    for inp in dict.fromkeys(df["input"]):
        sw = _row(df, link, input=inp, controller=LQG_SWITCH)
        loops = [_row(df, link, input=inp, controller=k) for k in LQG_LOOPS]
        checks.append(_no_worse(f"{inp} J", sw["J_mean"], min(r["J_mean"] for r in loops)))
    return checks, link


@_test("chapter5")
def input_switching_improves_mp_ts(d):
    """Case I.(i): each switched pair against the better of its two inputs alone in |Mp|
    and Ts (Table 5.4 rows of comparison.csv). Holds if no worse in every comparison;
    partly in most."""
    checks, link = _pair_checks(d, "I.i", ("|Mp|", "Ts"))
    return _outcome(checks, "switch ≤ min(input alone)", [link])


@_test("chapter5")
def input_switching_J_below_both_inputs(d):
    """Case I.(i): J of each switched pair against min(J) of its two inputs alone. Holds if
    no larger for every pair; partly for most."""
    checks, link = _pair_checks(d, "I.i", ("J",))
    return _outcome(checks, "J(switch) ≤ min(J(input alone))", [link], unit="pairs")


@_test("chapter5")
def mB_deltaB_switch_lowest_J(d):
    """Case I.(i): J of mB/δB against the smallest J of the other three switched pairs.
    Holds if no larger; does not hold otherwise."""
    runs, link = _ledger_runs(d)
    js = {s: m["J"] for (c, s), m in runs.items() if c == "I.i" and "/" in s}
    return _outcome([_best_of("J", js, "mB/deltaB")], "mB/δB has the smallest J",
                    [link], unit="comparison",
                    note=", ".join(f"J({s}) = {_fmt(v)}" for s, v in js.items()))


@_test("chapter5")
def mB_deltaB_switch_settles_slower_than_deltaB(d):
    """Case I.(i): Ts of mB/δB against Ts of δB alone. Holds if strictly larger."""
    runs, link = _ledger_runs(d)
    if ("I.i", "mB/deltaB") not in runs or ("I.i", "deltaB") not in runs:
        raise Missing("comparison.csv has no Table 5.4 rows for mB/deltaB and deltaB", link)
    sw, alone = runs[("I.i", "mB/deltaB")]["Ts2"], runs[("I.i", "deltaB")]["Ts2"]
    return _outcome([_larger("Ts", sw, alone)], "Ts(mB/δB) > Ts(δB)", [link],
                    unit="comparison", note=f"Ts {_fmt(sw)} s vs {_fmt(alone)} s")


@_test("chapter5")
def deltaB_deltaE_switch_improves_mp_ts_J(d):
    """Case I.(i): δB/δE against the better of δB alone and δE alone in |Mp|, Ts and J.
    Holds if no worse in all three; partly in two."""
    checks, link = _pair_checks(d, "I.i", MEASURES, pairs={"deltaB/deltaE"})
    return _outcome(checks, "δB/δE ≤ min(δB, δE)", [link])


@_test("chapter5")
def pss_coordinated_switching_J_below_uncoordinated(d):
    """Per pair, J of the Case I.(ii) switched loop against J of the Case I.(i) one
    (switching_events.csv). Holds if no larger for every pair; partly for most."""
    df, link = d.table("switching_events", ("experiment", "J")), d.link("switching_events")
    j = dict(zip(df["experiment"], df["J"]))
    pairs = [e[len("I.ii/"):] for e in df["experiment"] if e.startswith("I.ii/")]
    checks = []
    for pair in pairs:
        if f"I.i/{pair}" not in j:
            raise Missing(f"{link} has no I.i/{pair} row", link)
        checks.append(_no_worse(pair, j[f"I.ii/{pair}"], j[f"I.i/{pair}"]))
    return _outcome(checks, "J(I.(ii)) ≤ J(I.(i))", [link], unit="pairs")


def _case_ii_pairs(d):
    stem = "table5_5_readings"
    df, link = d.table(stem, ("pair", "reading", "Mp", "Ts2", "J")), d.link(stem)
    rows = df[df["reading"] == I_II_READING]
    if rows.empty:
        raise Missing(f"{link} has no reading {I_II_READING!r}", link)
    pairs = {"/".join(p.strip().replace("PSS+", "") for p in r["pair"].split("/")): r
             for _, r in rows.iterrows()}
    return pairs, link


@_test("chapter5")
def pss_mB_deltaB_switch_best_in_case_ii(d):
    """Case I.(ii): PSS+mB / PSS+δB against the best of the other three switched pairs in
    |Mp|, Ts and J (table5_5_readings, the chapter's reading). Holds if no worse in all
    three; partly in two."""
    pairs, link = _case_ii_pairs(d)
    checks = [_best_of(m, {p: _measure(r, m) for p, r in pairs.items()}, "mB/deltaB")
              for m in MEASURES]
    return _outcome(checks, "PSS+mB / PSS+δB best of the Case I.(ii) pairs", [link],
                    unit="measures")


@_test("chapter5")
def pss_mB_deltaB_switch_best_of_all(d):
    """PSS+mB / PSS+δB against the best of the other seven switched pairs of Cases I.(i)
    (comparison.csv) and I.(ii) (table5_5_readings) in |Mp|, Ts and J. Holds if no worse
    in all three; partly in two."""
    pairs, link = _case_ii_pairs(d)
    runs, cmp_link = _ledger_runs(d)
    systems = {f"I.ii {p}": {m: _measure(r, m) for m in MEASURES} for p, r in pairs.items()}
    systems.update({f"I.i {s}": {m: _measure(v, m) for m in MEASURES}
                    for (c, s), v in runs.items() if c == "I.i" and "/" in s})
    checks = [_best_of(m, {s: v[m] for s, v in systems.items()}, "I.ii mB/deltaB")
              for m in MEASURES]
    return _outcome(checks, "PSS+mB / PSS+δB best of all switched pairs", [link, cmp_link],
                    unit="measures")


@_test("chapter5")
def lqr_leaves_steady_state_error(d):
    """Case II.(i): the LQR loop's mean Ess under noise (table5_6_lqr_vs_lqg) against 0,
    per input. Holds if positive for every input."""
    stem = "table5_6_lqr_vs_lqg"
    df, link = d.table(stem, ("input", "controller", "Ess_mean")), d.link(stem)
    rows = df[df["controller"] == "LQR"]
    checks = [_larger(f"{r['input']} Ess", r["Ess_mean"], 0.0) for _, r in rows.iterrows()]
    return _outcome(checks, "Ess(LQR) > 0", [link], unit="inputs",
                    note="Ess = " + ", ".join(f"{r['input']} {_fmt(r['Ess_mean'])}"
                                              for _, r in rows.iterrows()))


def _as_bool(value):
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    text = str(value).strip().lower()
    if text in ("true", "1", "yes"):
        return True
    if text in ("false", "0", "no"):
        return False
    raise Missing(f"lqg_better is not true or false: {value!r}")


@_test("chapter5")
def lqg_beats_lqr_under_noise(d):
    """Case II.(i). With lqg_vs_lqr_readings (one row per reading of the LQR loop and
    input): its lqg_better column, over every row. Without it: mean Ess of LQG against
    LQR per input (table5_6_lqr_vs_lqg). Holds if LQG is better in every row (no worse in
    every input); partly in most."""
    stem = "lqg_vs_lqr_readings"
    if stem in d.tables:
        df, link = d.table(stem, ("reading", "input", "J_lqr", "J_lqg", "lqg_better")), d.link(stem)
        checks = [Check(f"{r['reading']}/{r['input']}", _as_bool(r["lqg_better"]),
                        _ratio(float(r["J_lqg"]), float(r["J_lqr"]))) for _, r in df.iterrows()]
        by_reading = {}
        for c, reading in zip(checks, df["reading"]):
            by_reading.setdefault(reading, []).append(c.ok)
        note = "by reading: " + "; ".join(f"{reading} {sum(v)} of {len(v)}"
                                           for reading, v in by_reading.items())
        return _outcome(checks, "LQG better than LQR", [link], unit="(reading, input) rows",
                        note=note)
    stem = "table5_6_lqr_vs_lqg"
    df, link = d.table(stem, ("input", "controller", "Ess_mean")), d.link(stem)
    checks = []
    for inp in dict.fromkeys(df["input"]):
        lqg = _row(df, link, input=inp, controller="LQG")["Ess_mean"]
        lqr = _row(df, link, input=inp, controller="LQR")["Ess_mean"]
        checks.append(_no_worse(f"{inp} Ess", lqg, lqr))
    return _outcome(checks, "Ess(LQG) ≤ Ess(LQR)", [link], unit="inputs")


@_test("chapter5")
def switched_lqg_J_below_both_lqg(d):
    """Case II.(ii): mean J of the switched LQG loop (the thesis's rule) against the
    smaller mean J of LQG K1 and LQG K2, per input. Holds if no larger for every input;
    partly for most."""
    checks, link = _switched_lqg_checks(d)
    return _outcome(checks, "J(switch) ≤ min(J(LQG K1), J(LQG K2))", [link], unit="inputs")


@_test("chapter5")
def switched_lqg_deltaB_lowest_J(d):
    """Case II.(ii): mean J of δB's switched LQG loop against the smallest of the other
    inputs'. Holds if no larger; does not hold otherwise."""
    stem = "table5_7_switched_lqg"
    df, link = d.table(stem, ("input", "controller", "J_mean")), d.link(stem)
    rows = df[df["controller"] == LQG_SWITCH]
    js = dict(zip(rows["input"], rows["J_mean"].astype(float)))
    return _outcome([_best_of("J", js, "deltaB")], "δB's switched LQG has the smallest J",
                    [link], unit="comparison",
                    note=", ".join(f"J({k}) = {_fmt(v)}" for k, v in js.items()))
