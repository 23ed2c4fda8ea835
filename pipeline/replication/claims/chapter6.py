"""The claim tests of chapter 6: switching between the loops of two loads (§6.3's
scenarios)."""
from __future__ import annotations

from pipeline.replication.claims.checks import (ALMOST_ALL, _best_of, _measure, _outcome,
                                                _row, _switch_checks)
from pipeline.replication.claims.registry import _test

PERF6 = "mp_ts_j_6_8-6_13"
# §6.3: which two loads each scenario switches between.
SCENARIO_LOADS = {"scenario1": ("light", "normal"), "scenario2": ("normal", "heavy"),
                  "scenario3": ("light", "heavy")}


def _scenario_checks(d, measures):
    df = d.table(PERF6, ("input", "output", "system", "Mp", "Ts2", "J"))
    link = d.link(PERF6)
    checks = []
    for _, sw in df[df["system"].isin(list(SCENARIO_LOADS))].iterrows():
        loads = [_row(df, link, input=sw["input"], output=sw["output"], system=load)
                 for load in SCENARIO_LOADS[sw["system"]]]
        checks += _switch_checks(f"{sw['system']}/{sw['input']}/{sw['output']}", sw, loads,
                                 measures)
    return checks, link


@_test("chapter6")
def deltaB_best_mp_ts_in_scenarios(d):
    """Per scenario and experiment, δB's switched loop against the best of the other three
    inputs in |Mp| and in Ts. Holds if no worse in every comparison; partly in most."""
    df = d.table(PERF6, ("input", "output", "system", "Mp", "Ts2"))
    checks = []
    for (system, out), group in df[df["system"].isin(list(SCENARIO_LOADS))].groupby(
            ["system", "output"], sort=True):
        for m in ("|Mp|", "Ts"):
            values = {r["input"]: _measure(r, m) for _, r in group.iterrows()}
            checks.append(_best_of(f"{system}/{out} {m}", values, "deltaB"))
    return _outcome(checks, "δB best of the four inputs", [d.link(PERF6)])


@_test("chapter6")
def scenario_switching_improves_mp_ts(d):
    """Per scenario, input and experiment, the switched loop against the better of its two
    loads' loops in |Mp| and Ts. Holds if no worse in every comparison; partly in most."""
    checks, link = _scenario_checks(d, ("|Mp|", "Ts"))
    return _outcome(checks, "switch ≤ min(two loads)", [link])


@_test("chapter6")
def scenario_J_below_both_loads_almost_all(d):
    """Per scenario, input and experiment, J of the switched loop against min(J) of its
    two loads. 'Almost all': holds if no larger in at least three quarters of the runs;
    partly in more than half."""
    checks, link = _scenario_checks(d, ("J",))
    return _outcome(checks, "J(switch) ≤ min(J of the two loads)", [link], unit="runs",
                    holds_at=ALMOST_ALL)


@_test("chapter6")
def scenario_J_below_both_loads(d):
    """As scenario_J_below_both_loads_almost_all, but holds only if no larger in every
    run; partly in most."""
    checks, link = _scenario_checks(d, ("J",))
    return _outcome(checks, "J(switch) ≤ min(J of the two loads)", [link], unit="runs")
