"""The claim tests of chapter 4: PSS and UPFC switching, and the coordinated PSS + δE
design (whose single-input loops of Tables 4.6/4.7 are run here)."""
from __future__ import annotations

from pipeline.replication.claims.checks import (MATCH_TOL, combine, MEASURES, _best_of, _measure,
                                                _no_worse, _outcome, _row, _switch_checks,
                                                _unit_state)
from pipeline.replication.claims.registry import Missing, Outcome, _test
from pipeline.study import Lqr, design_loop, single_response

PERF4 = ("study", "run", "Mp", "Ts2", "J")
COORDINATED_MODEL = "coordinated_pss_deltaE"    # §4.4: PSS + δE on one model
COORDINATED_INPUTS = ("PSS", "deltaE")
COORDINATED_T_END = 10.0                        # s, chapter 4's horizon for this study


def _experiments(df, study, prefix):
    """The experiments of ``study`` in the order of the table, from runs ``prefix/<exp>``."""
    runs = df.loc[df.study == study, "run"]
    exps = [r.split("/", 1)[1] for r in runs if r.startswith(prefix + "/")]
    if not exps:
        raise Missing(f"tables/performance.csv has no {study} run {prefix}/…")
    return exps


def _pss_checks(d, measures):
    df, link = d.table("performance", PERF4), d.link("performance")
    checks = []
    for law in ("Sw1", "Sw2"):
        for exp in _experiments(df, "pss", law):
            sw = _row(df, link, study="pss", run=f"{law}/{exp}")
            k1 = _row(df, link, study="pss", run=f"K1/{exp}")
            checks += _switch_checks(f"{law}/{exp}", sw, [k1], measures)
    return checks, link


def _upfc_inputs(df):
    runs = df.loc[df.study == "upfc", "run"]
    inputs = [r.split("/")[0] for r in runs if r.endswith("/switch")]
    if not inputs:
        raise Missing("tables/performance.csv has no upfc …/switch run")
    return inputs


def _upfc_checks(d, measures, inputs=None):
    df, link = d.table("performance", PERF4), d.link("performance")
    checks = []
    for inp in inputs or _upfc_inputs(df):
        sw = _row(df, link, study="upfc", run=f"{inp}/switch")
        loops = [_row(df, link, study="upfc", run=f"{inp}/{k}") for k in ("K1", "K2")]
        checks += _switch_checks(inp, sw, loops, measures)
    return checks, link


def _coordinated_switch_checks(d, measures):
    df, link = d.table("performance", PERF4), d.link("performance")
    checks = []
    for exp in _experiments(df, "coordinated", "switch"):
        sw = _row(df, link, study="coordinated", run=f"switch/{exp}")
        k1 = _row(df, link, study="coordinated", run=f"K1/{exp}")
        checks += _switch_checks(f"switch/{exp}", sw, [k1], measures)
    return checks, link


def _coordinated_alone(d):
    """Tables 4.6/4.7's runs: PSS alone, δE alone and both (LQR, Q = I, R = I) from a unit
    Δδ and a unit Δω, as chapter 4 runs its coordinated K1. The coordinated run must give
    performance.csv's J, or the set-up has drifted from the chapter's."""
    df, link = d.table("performance", PERF4), d.link("performance")
    point = d.model(COORDINATED_MODEL)
    names = {"PSS": COORDINATED_INPUTS[:1], "deltaE": COORDINATED_INPUTS[1:],
             "coordinated": COORDINATED_INPUTS}
    loops = {k: design_loop(point, inputs, Lqr("custom")).A_cl for k, inputs in names.items()}
    runs = {}
    for exp in _experiments(df, "coordinated", "K1"):
        for k, A in loops.items():
            runs[(k, exp)] = single_response((k, exp), A, point.output_row(exp),
                                             _unit_state(point, exp), COORDINATED_T_END).metrics
        table_J = float(_row(df, link, study="coordinated", run=f"K1/{exp}")["J"])
        if abs(runs[("coordinated", exp)]["J"] - table_J) > MATCH_TOL * abs(table_J):
            raise Missing(f"the coordinated loop run here does not give {link}'s J for "
                          f"K1/{exp}: the chapter's set-up has changed", link)
    return runs, link


def _coordinated_alone_checks(d):
    runs, link = _coordinated_alone(d)
    checks, j_checks = [], []
    for exp in dict.fromkeys(e for _, e in runs):
        alone = [runs[("PSS", exp)], runs[("deltaE", exp)]]
        checks += _switch_checks(f"{exp}", runs[("coordinated", exp)], alone, ("|Mp|", "Ts"))
        j_checks += _switch_checks(f"{exp}", runs[("coordinated", exp)], alone, ("J",))
    k = sum(c.ok for c in j_checks)
    note = (f"J (not a measure of Tables 4.6/4.7): coordinated no larger than both alone in "
            f"{k} of {len(j_checks)} experiments. The PSS-only and δE-only loops are run "
            f"here (pipeline.replication.claims, LQR Q = I, R = 1, T = {COORDINATED_T_END:g} s)")
    return checks, link, note


@_test("chapter4")
def pss_switching_no_worse_than_lqr(d):
    """Sw1 (Alg. II) and Sw2 (Alg. I) against LQR K1, per experiment, in |Mp|, Ts and J
    (performance.csv, study pss). Holds if no worse in every comparison; partly in most."""
    checks, link = _pss_checks(d, MEASURES)
    return _outcome(checks, "switched ≤ K1", [link])


@_test("chapter4")
def pss_algorithm_ii_beats_algorithm_i(d):
    """Sw1 against Sw2 per experiment in |Mp| and Ts (Table 4.1's measures). Holds if Sw1
    is no worse in every comparison; partly in most."""
    df, link = d.table("performance", PERF4), d.link("performance")
    checks = []
    for exp in _experiments(df, "pss", "Sw1"):
        sw1 = _row(df, link, study="pss", run=f"Sw1/{exp}")
        sw2 = _row(df, link, study="pss", run=f"Sw2/{exp}")
        checks += [_no_worse(f"{exp} {m}", _measure(sw1, m), _measure(sw2, m))
                   for m in ("|Mp|", "Ts")]
    return _outcome(checks, "Sw1 ≤ Sw2", [link])


@_test("chapter4")
def upfc_switching_no_worse_than_both_loops(d):
    """Per UPFC input, the switched loop against the better of K1 and K2 in |Mp|, Ts and J.
    Holds if no worse in every comparison; partly in most."""
    checks, link = _upfc_checks(d, MEASURES)
    return _outcome(checks, "switch ≤ min(K1, K2)", [link])


@_test("chapter4")
def upfc_deltaE_switching_improves_mp_ts(d):
    """δE: the switched loop against the better of K1 and K2 in |Mp| and Ts. Holds if no
    worse in both; does not hold otherwise (one of two is not 'most')."""
    checks, link = _upfc_checks(d, ("|Mp|", "Ts"), inputs=["deltaE"])
    return _outcome(checks, "switch ≤ min(K1, K2)", [link])


@_test("chapter4")
def upfc_switching_J_below_both_loops(d):
    """Per UPFC input, J of the switched loop against min(J(K1), J(K2)). Holds if no
    larger for every input; partly for most."""
    checks, link = _upfc_checks(d, ("J",))
    return _outcome(checks, "J(switch) ≤ min(J(K1), J(K2))", [link], unit="inputs")


@_test("chapter4")
def upfc_deltaE_damps_best(d):
    """Of the four switched UPFC loops, δE's, read two ways, the verdict on the stricter:
    (a) the best damped — no worse than the best of the others in Ts and in J; (b) the
    largest improvement by switching — J reduction relative to its own K1 no smaller than
    any other input's. Holds if (a) and (b) hold; otherwise the verdict of the one that
    fails."""
    df, link = d.table("performance", PERF4), d.link("performance")
    runs = {inp: _row(df, link, study="upfc", run=f"{inp}/switch") for inp in _upfc_inputs(df)}
    checks = [_best_of(m, {inp: _measure(r, m) for inp, r in runs.items()}, "deltaE")
              for m in ("Ts", "J")]
    gains = {inp: 1 - float(r["J"]) / float(_row(df, link, study="upfc", run=f"{inp}/K1")["J"])
             for inp, r in runs.items()}
    note = ("J reduction by switching relative to K1: " +
            ", ".join(f"{inp} {100 * g:.3g} %" for inp, g in gains.items()))
    damped = _outcome(checks, "δE's switched loop best of the four inputs", [link])
    # (b): the reduction, larger is better — compared as the shortfall 1 - reduction.
    improved = _outcome([_best_of("J reduction", {k: 1 - g for k, g in gains.items()},
                                  "deltaE")], "δE's J reduction by switching largest of the four",
                        [link], unit="comparison", note=note)
    if improved.verdict != "holds":
        best = max(gains, key=gains.get)
        improved = Outcome(improved.ours, improved.verdict, improved.evidence,
                           why=f"Switching cuts δE's J by {100 * gains['deltaE']:.3g} % against "
                               f"{100 * gains[best]:.3g} % for {best}.")
    return combine({"(a) best damped (Ts, J)": damped,
                    "(b) largest improvement by switching": improved})


@_test("chapter4")
def coordinated_beats_each_alone(d):
    """Coordinated PSS + δE (2 x 4 LQR gain) against the better of PSS alone and δE alone,
    per experiment, in |Mp| and Ts (the measures of Tables 4.6/4.7); the single-input loops
    are run here. Holds if no worse in every comparison; partly in most."""
    checks, link, note = _coordinated_alone_checks(d)
    return _outcome(checks, "coordinated ≤ min(PSS alone, δE alone)", [link], note=note)


@_test("chapter4")
def coordinated_switching_improves_mp_ts(d):
    """Coordinated study: the Algorithm I switched loop against LQR K1, per experiment, in
    |Mp| and Ts. Holds if no worse in every comparison; partly in most."""
    checks, link = _coordinated_switch_checks(d, ("|Mp|", "Ts"))
    return _outcome(checks, "switch ≤ K1", [link])


@_test("chapter4")
def coordinated_switching_J_below_lqr(d):
    """Coordinated study: J of the switched loop against J of K1, per experiment. Holds if
    no larger in every experiment; partly in most."""
    checks, link = _coordinated_switch_checks(d, ("J",))
    return _outcome(checks, "J(switch) ≤ J(K1)", [link], unit="experiments")
