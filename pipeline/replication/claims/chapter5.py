"""The claim tests of chapter 5: input switching (Cases I.(i) and I.(ii), per-run numbers
from the ledger) and LQR against LQG under noise (Cases II.(i) and II.(ii))."""
from __future__ import annotations

import numpy as np

from pipeline.replication.claims.checks import (MEASURES, combine, _best_of, _fmt, _larger, _measure,
                                                _no_worse, _outcome, _ratio, _row,
                                                _switch_checks)
from pipeline.replication.claims.registry import Check, Missing, Outcome, _test

I_II_READING = "coordinated gains Ka-Kd, exact"     # table5_5_readings: the chapter's run
LQG_SWITCH = "switch K1/K2, thesis rule"            # table5_7_switched_lqg rows
LQG_LOOPS = ("LQG K1", "LQG K2")
LEDGER_QUANTITY = {"Mp": "Mp", "Ts2": "Ts2", "Ts": "Ts2", "J": "J"}


def _ledger_runs(d, column="reproduced"):
    """Per-run Mp, Ts2, J of Cases I.(i) (Table 5.4 rows) and I.(ii) (Table 5.5 rows) from
    the ledger: ``{(case, system): {quantity: value}}``; a pair's system is ``"a/b"``.
    ``column``: ``reproduced`` (ours) or ``thesis`` (the print; NaN where lost)."""
    cmp, link = d.ledger()
    if column not in cmp.columns:
        raise Missing(f"comparison.csv has no column {column}", link)
    runs = {}
    for id_, value in zip(cmp["id"].astype(str), cmp[column]):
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


def _guarded(fn):
    """``fn(d)`` with :class:`Missing` turned into a not-testable outcome."""
    def run(d):
        try:
            return fn(d)
        except Missing as exc:
            return Outcome(f"not testable: {exc.what}", "not testable", exc.evidence)
    return run


@_test("chapter5")
def pss_coordinated_switching_J_below_uncoordinated(d):
    """Per pair, J of the Case I.(ii) switched loop against J of the Case I.(i) one, on
    ours (switching_events.csv) and on the printed Tables 5.4/5.5 (comparison.csv's
    ``thesis``); both shown, the verdict on the stricter of those that can be tested.
    Holds if no larger for every pair; partly for most."""
    df, link = d.table("switching_events", ("experiment", "J")), d.link("switching_events")
    j = dict(zip(df["experiment"], df["J"]))
    pairs = [e[len("I.ii/"):] for e in df["experiment"] if e.startswith("I.ii/")]
    checks = []
    for pair in pairs:
        if f"I.i/{pair}" not in j:
            raise Missing(f"{link} has no I.i/{pair} row", link)
        checks.append(_no_worse(pair, j[f"I.ii/{pair}"], j[f"I.i/{pair}"]))
    ours = _outcome(checks, "J(I.(ii)) ≤ J(I.(i))", [link], unit="pairs")
    return combine({"ours": ours, "printed": _printed_pair_J(d)})


@_guarded
def _printed_pair_J(d):
    runs, link = _ledger_runs(d, "thesis")
    checks = []
    for (case, system), m in runs.items():
        if case != "I.ii" or "/" not in system:
            continue
        other = runs.get(("I.i", system), {}).get("J", np.nan)
        if np.isnan(m.get("J", np.nan)) or np.isnan(other):
            raise Missing(f"the printed J of {system} is lost in Table 5.4 or 5.5", link)
        checks.append(_no_worse(system, m["J"], other))
    return _outcome(checks, "J(I.(ii)) ≤ J(I.(i)) as printed", [link], unit="pairs")


def _case_ii_pairs(d):
    stem = "table5_5_readings"
    df, link = d.table(stem, ("pair", "reading", "Mp", "Ts2", "J")), d.link(stem)
    rows = df[df["reading"] == I_II_READING]
    if rows.empty:
        raise Missing(f"{link} has no reading {I_II_READING!r}", link)
    pairs = {"/".join(p.strip().replace("PSS+", "") for p in r["pair"].split("/")): r
             for _, r in rows.iterrows()}
    return pairs, link


def _printed_case_ii(d):
    """The printed Table 5.5 switched rows ``{pair: {measure: value}}`` (comparison.csv's
    ``thesis``), or :class:`Missing` where a cell is lost."""
    runs, link = _ledger_runs(d, "thesis")
    out = {s: {m: _measure(v, m) for m in MEASURES} for (c, s), v in runs.items()
           if c == "I.ii" and "/" in s}
    if not out or any(np.isnan(x) for v in out.values() for x in v.values()):
        raise Missing("the printed Table 5.5 switched rows are incomplete", link)
    return out, link


def _best_pair(systems, claimed, link, statement):
    checks = [_best_of(m, {s: v[m] for s, v in systems.items()}, claimed) for m in MEASURES]
    return _outcome(checks, statement, [link], unit="measures")


@_test("chapter5")
def pss_mB_deltaB_switch_best_in_case_ii(d):
    """Case I.(ii): PSS+mB / PSS+δB against the best of the other three switched pairs in
    |Mp|, Ts and J, on ours (table5_5_readings, the chapter's run) and on the printed
    Table 5.5; both shown, the verdict on the printed table when it can be tested (our
    switched rows do not reproduce it, so a verdict on ours tests other numbers), else on
    ours. Holds if no worse in all three; partly in two."""
    pairs, link = _case_ii_pairs(d)
    ours = _best_pair({p: {m: _measure(r, m) for m in MEASURES} for p, r in pairs.items()},
                      "mB/deltaB", link, "PSS+mB / PSS+δB best of the Case I.(ii) pairs")
    def on_print(d):
        printed, plink = _printed_case_ii(d)
        return _best_pair(printed, "mB/deltaB", plink, "as printed")
    return _printed_first(_guarded(on_print)(d), ours)


def _printed_first(printed, ours):
    """Both outcomes shown; the verdict the printed table's when testable, else ours'."""
    shown = combine({"printed": printed, "ours": ours})
    lead = printed if printed.verdict != "not testable" else ours
    name = "printed" if lead is printed else "ours"
    return Outcome(shown.ours, lead.verdict, shown.evidence,
                   why=f"{name}: {lead.why}" if lead.why else "")


@_test("chapter5")
def pss_mB_deltaB_switch_best_of_all(d):
    """PSS+mB / PSS+δB against the best of the other seven switched pairs of Cases I.(i)
    (comparison.csv) and I.(ii) in |Mp|, Ts and J, on ours (table5_5_readings) and on the
    printed Table 5.5 with our Table 5.4 (its cells are lost in the text); both shown, the
    verdict as :func:`pss_mB_deltaB_switch_best_in_case_ii`. Holds if no worse in all
    three; partly in two."""
    pairs, link = _case_ii_pairs(d)
    runs, cmp_link = _ledger_runs(d)
    case_i = {f"I.i {s}": {m: _measure(v, m) for m in MEASURES}
              for (c, s), v in runs.items() if c == "I.i" and "/" in s}
    systems = {f"I.ii {p}": {m: _measure(r, m) for m in MEASURES} for p, r in pairs.items()}
    ours = _best_pair({**systems, **case_i}, "I.ii mB/deltaB", link,
                      "PSS+mB / PSS+δB best of all switched pairs")
    ours = Outcome(ours.ours, ours.verdict, f"{link}, {cmp_link}", ours.why)

    def on_print(d):
        printed, plink = _printed_case_ii(d)
        return _best_pair({**{f"I.ii {p}": v for p, v in printed.items()}, **case_i},
                          "I.ii mB/deltaB", plink, "as printed (Table 5.4: ours)")
    return _printed_first(_guarded(on_print)(d), ours)


def _ess(d):
    stem = "table5_6_lqr_vs_lqg"
    df, link = d.table(stem, ("input", "controller", "Ess_mean")), d.link(stem)
    out = {}
    for inp in dict.fromkeys(df["input"]):
        out[inp] = (float(_row(df, link, input=inp, controller="LQR")["Ess_mean"]),
                    float(_row(df, link, input=inp, controller="LQG")["Ess_mean"]))
    return out, link


@_test("chapter5")
def lqr_leaves_steady_state_error(d):
    """Case II.(i): "using only LQR control introduces non zero steady state error". Any
    noisy run has some error (LQG's too), so "Ess(LQR) > 0" would hold vacuously; tested:
    the LQR loop's mean Ess under noise (table5_6_lqr_vs_lqg) larger than the LQG loop's,
    per input — the error LQR introduces and LQG removes. Holds if larger for every input."""
    ess, link = _ess(d)
    checks = [Check(f"{inp} Ess", lqr > lqg, _ratio(lqg, lqr)) for inp, (lqr, lqg) in ess.items()]
    out = _outcome(checks, "Ess(LQR) > Ess(LQG)", [link], unit="inputs",
                   note="Ess LQR / LQG = " + ", ".join(f"{inp} {_fmt(a)} / {_fmt(b)}"
                                                      for inp, (a, b) in ess.items()))
    if out.why:
        fails = [inp for inp, (a, b) in ess.items() if not a > b]
        out = Outcome(out.ours, out.verdict, out.evidence,
                      why=f"LQR's steady-state error is the smaller one for "
                          f"{', '.join(fails)} ({len(fails)} of {len(ess)} inputs): under "
                          "noise the LQR loop does not have the larger error.")
    return out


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
    """Case II.(i): "the steady state error is minimized compared to conventional LQR" —
    mean Ess of LQG against LQR per input (table5_6_lqr_vs_lqg). Holds if no larger for
    every input; partly for most."""
    ess, link = _ess(d)
    checks = [_no_worse(f"{inp} Ess", lqg, lqr) for inp, (lqr, lqg) in ess.items()]
    out = _outcome(checks, "Ess(LQG) ≤ Ess(LQR)", [link], unit="inputs",
                   note="Ess LQG / LQR = " + ", ".join(f"{inp} {_fmt(b)} / {_fmt(a)}"
                                                      for inp, (a, b) in ess.items()))
    if out.why:
        worst = max(ess, key=lambda k: ess[k][1] / ess[k][0] if ess[k][0] else np.inf)
        lqr, lqg = ess[worst]
        out = Outcome(out.ours, out.verdict, out.evidence,
                      why=f"Under noise LQG's steady-state error is larger than LQR's in "
                          f"{sum(not c.ok for c in checks)} of {len(checks)} inputs "
                          f"(up to {_fmt(lqg / lqr)} times, {worst}).")
    return out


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
