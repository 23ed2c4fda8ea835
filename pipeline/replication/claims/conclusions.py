"""The claim tests of the thesis's conclusions: the chapters' comparisons taken together."""
from __future__ import annotations

from pipeline.replication.claims.chapter4 import (_coordinated_switch_checks, _pss_checks,
                                                  _upfc_checks, coordinated_beats_each_alone)
from pipeline.replication.claims.chapter5 import _pair_checks, _switched_lqg_checks
from pipeline.replication.claims.chapter6 import _scenario_checks
from pipeline.replication.claims.chapter7 import DISCUSSED_CASES, _case_checks
from pipeline.replication.claims.checks import MEASURES, _outcome
from pipeline.replication.claims.registry import CHAPTERS, CONCLUSIONS, Check, _test


def _chapter_checks(chapters, measures):
    """Every switched loop of chapters 4-7 against the loops it switches between (chapter 4
    PSS: against K1 only, K2 being unstable; chapter 5 Case II.(ii): J only)."""
    parts = []
    c4, c5, c6, c7 = (chapters[ch] for ch in CHAPTERS)
    parts.append(("ch. 4",) + _pss_checks(c4, measures))
    parts.append(("ch. 4",) + _upfc_checks(c4, measures))
    parts.append(("ch. 4",) + _coordinated_switch_checks(c4, measures))
    parts.append(("ch. 5",) + _pair_checks(c5, "I.i", measures))
    parts.append(("ch. 5",) + _pair_checks(c5, "I.ii", measures))
    if "J" in measures:
        parts.append(("ch. 5",) + _switched_lqg_checks(c5))
    parts.append(("ch. 6",) + _scenario_checks(c6, measures))
    parts.append(("ch. 7",) + _case_checks(c7, DISCUSSED_CASES, measures))
    checks, links, per = [], [], {}
    for chapter, cs, link in parts:
        checks += [Check(f"{chapter} {c.case}", c.ok, c.ratio) for c in cs]
        links.append(link)
        k, n = per.get(chapter, (0, 0))
        per[chapter] = (k + sum(c.ok for c in cs), n + len(cs))
    note = "by chapter: " + ", ".join(f"{ch} {k} of {n}" for ch, (k, n) in per.items())
    return checks, links, note


@_test(CONCLUSIONS)
def switching_lowers_J_everywhere(chapters):
    """Every switched loop of chapters 4-7 against its loops in J (as the chapters' J
    tests). Holds if no larger in every run; partly in most."""
    checks, links, note = _chapter_checks(chapters, ("J",))
    return _outcome(checks, "J(switch) ≤ J of its loops", links, unit="runs", note=note)


@_test(CONCLUSIONS)
def switching_lowers_mp_ts_everywhere(chapters):
    """Every switched loop of chapters 4-7 against its loops in |Mp| and Ts. Holds if no
    worse in every comparison; partly in most."""
    checks, links, note = _chapter_checks(chapters, ("|Mp|", "Ts"))
    return _outcome(checks, "switch ≤ its loops", links, note=note)


@_test(CONCLUSIONS)
def coordinated_design_beats_uncoordinated(chapters):
    """Chapter 4's coordinated_beats_each_alone on chapter 4's tables (the same
    comparisons; holds if no worse in every one, partly in most)."""
    return coordinated_beats_each_alone(chapters["chapter4"])


@_test(CONCLUSIONS)
def operating_point_switching_better_at_all_loads(chapters):
    """Chapter 6: each scenario's switched loop against the better of its two loads in
    |Mp|, Ts and J. Holds if no worse in every comparison; partly in most."""
    checks, link = _scenario_checks(chapters["chapter6"], MEASURES)
    return _outcome(checks, "switch ≤ min(two loads)", [link])


@_test(CONCLUSIONS)
def multi_lqr_switching_better_all_measures(chapters):
    """Chapter 7, Cases I-III: the switched loop against the better design alone in |Mp|,
    Ts and J. Holds if no worse in every comparison; partly in most."""
    checks, link = _case_checks(chapters["chapter7"], DISCUSSED_CASES, MEASURES)
    return _outcome(checks, "switch ≤ min(K1, K2)", [link])
