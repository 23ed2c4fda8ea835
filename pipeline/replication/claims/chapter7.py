"""The claim tests of chapter 7: the LQR designs per load (Bryson, Boudarel, multistage —
whose stages are run here) and switching between two of them (Cases I-III)."""
from __future__ import annotations

from pipeline.replication.claims.checks import (MATCH_TOL, MEASURES, _best_of, _measure,
                                                _outcome, _row, _switch_checks, _unit_state)
from pipeline.replication.claims.registry import Check, Missing, _test
from pipeline.study import Multistage, design_loop, single_response

PRELIM7 = "mp_ts_7_1-7_3"
CASES7 = "mp_ts_j_7_5-7_13"
INPUT7 = "deltaB"
STAGES7 = 4
T_END7 = 30.0               # s, chapter 7's horizon
# §7.4 summary: the pair it names per load (the claim under test; K1 = better Mp).
SUMMARY_PAIRS = {"light": ("bryson", "multistage"), "normal": ("bryson", "boudarel"),
                 "heavy": ("bryson", "multistage")}
DISCUSSED_CASES = ("I", "II", "III")     # §7.3's discussion (III = Bryson / multistage)


def _prelim(d, columns=("load", "design", "output", "Mp", "Ts2", "J")):
    return d.table(PRELIM7, columns), d.link(PRELIM7)


def _best_design_checks(d, loads, mp_best, ts_best):
    df, link = _prelim(d, ("load", "design", "output", "Mp", "Ts2"))
    checks = []
    for load in loads:
        rows = df[df["load"] == load]
        if rows.empty:
            raise Missing(f"{link} has no {load} rows", link)
        for out, group in rows.groupby("output", sort=False):
            for m, best in (("|Mp|", mp_best), ("Ts", ts_best)):
                values = {r["design"]: _measure(r, m) for _, r in group.iterrows()}
                checks.append(_best_of(f"{load}/{out} {m}", values, best))
    return checks, link


def _case_checks(d, cases, measures):
    df = d.table(CASES7, ("case", "output", "system", "Mp", "Ts2", "J"))
    link = d.link(CASES7)
    checks = []
    for case in cases:
        rows = df[df["case"] == case]
        if rows.empty:
            raise Missing(f"{link} has no case {case} rows", link)
        for out, group in rows.groupby("output", sort=False):
            sw = _row(group, link, system="switch")
            loops = [r for _, r in group.iterrows() if r["system"] != "switch"]
            checks += _switch_checks(f"case {case}/{out}", sw, loops, measures)
    return checks, link


@_test("chapter7")
def multistage_stage4_best(d):
    """Per load and experiment, multistage stage 4 against the best of stages 1-3 in |Mp|,
    Ts and J; the stages are run here (pipeline.study, δB, unit Δδ and Δω, T = 30 s) and
    stage 4 must give the table's multistage J. Holds if no worse in every comparison;
    partly in most."""
    df, link = _prelim(d)
    checks = []
    for load in dict.fromkeys(df["load"]):
        point = d.model(load)
        for out in dict.fromkeys(df.loc[df["load"] == load, "output"]):
            stages = [single_response((load, i, out),
                                      design_loop(point, INPUT7, Multistage(i)).A_cl,
                                      point.output_row(out), _unit_state(point, out),
                                      T_END7).metrics for i in range(1, STAGES7 + 1)]
            table_J = float(_row(df, link, load=load, design="multistage", output=out)["J"])
            if abs(stages[-1]["J"] - table_J) > MATCH_TOL * abs(table_J):
                raise Missing(f"stage {STAGES7} run here does not give {link}'s multistage "
                              f"J at {load}/{out}: the chapter's set-up has changed", link)
            checks += _switch_checks(f"{load}/{out}", stages[-1], stages[:-1], MEASURES)
    return _outcome(checks, f"stage {STAGES7} ≤ min(stages 1-{STAGES7 - 1})", [link],
                    note="the stages are run here (pipeline.replication.claims)")


@_test("chapter7")
def bryson_best_mp_multistage_best_ts_light_heavy(d):
    """Light and heavy load, per experiment: Bryson against the best other design in |Mp|,
    multistage against the best other in Ts. Holds if no worse in every comparison;
    partly in most."""
    checks, link = _best_design_checks(d, ("light", "heavy"), "bryson", "multistage")
    return _outcome(checks, "Bryson best |Mp|, multistage best Ts", [link])


@_test("chapter7")
def bryson_best_mp_boudarel_best_ts_normal(d):
    """Normal load, per experiment: Bryson against the best other design in |Mp|, Boudarel
    against the best other in Ts. Holds if no worse in every comparison; partly in most."""
    checks, link = _best_design_checks(d, ("normal",), "bryson", "boudarel")
    return _outcome(checks, "Bryson best |Mp|, Boudarel best Ts", [link])


@_test("chapter7")
def selected_pairs_match(d):
    """Per load, the pair our selection rule picks (pair_7_4: K1, K2) against the pair
    the §7.4 summary names. Holds if equal at every load; partly at most."""
    stem = "pair_7_4"
    df, link = d.table(stem, ("load", "K1", "K2")), d.link(stem)
    checks = []
    for load, named in SUMMARY_PAIRS.items():
        row = _row(df, link, load=load)
        ours = (row["K1"], row["K2"])
        checks.append(Check(f"{load}: ours {' / '.join(ours)}, thesis {' / '.join(named)}",
                            ours == named))
    return _outcome(checks, "our pair = the thesis's pair", [link], unit="loads")


@_test("chapter7")
def light_switching_improves_mp_ts(d):
    """Case I (light, Bryson / multistage), per experiment: the switched loop against the
    better design alone in |Mp| and Ts. Holds if no worse in every comparison; partly in
    most."""
    checks, link = _case_checks(d, ("I",), ("|Mp|", "Ts"))
    return _outcome(checks, "switch ≤ min(K1, K2)", [link])


@_test("chapter7")
def normal_switching_improves_mp_ts(d):
    """Case II (normal, Bryson / Boudarel), per experiment: the switched loop against the
    better design alone in |Mp| and Ts. Holds if no worse in every comparison; partly in
    most."""
    checks, link = _case_checks(d, ("II",), ("|Mp|", "Ts"))
    return _outcome(checks, "switch ≤ min(K1, K2)", [link])


@_test("chapter7")
def heavy_switching_improves_mp_ts(d):
    """Case III (heavy, Bryson / multistage as the discussion says), per experiment: the
    switched loop against the better design alone in |Mp| and Ts. Holds if no worse in
    every comparison; partly in most."""
    checks, link = _case_checks(d, ("III",), ("|Mp|", "Ts"))
    return _outcome(checks, "switch ≤ min(K1, K2)", [link])


@_test("chapter7")
def multi_lqr_switching_J_below_both(d):
    """Cases I-III (the discussion's pairs), per experiment: J of the switched loop against
    min(J) of the two designs. Holds if no larger in every run; partly in most."""
    checks, link = _case_checks(d, DISCUSSED_CASES, ("J",))
    df = d.table(CASES7)
    note = ""
    if (df["case"] == "III-heading").any():
        heading, _ = _case_checks(d, ("III-heading",), ("J",))
        note = (f"case III with the heading's pair (Bryson / Boudarel): "
                f"{sum(c.ok for c in heading)} of {len(heading)}")
    return _outcome(checks, "J(switch) ≤ min(J(K1), J(K2))", [link], unit="runs", note=note)
