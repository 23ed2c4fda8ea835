"""The thesis's qualitative claims about its results, tested on our tables.

``data/thesis/claims.toml`` lists each claim: where the thesis makes it, a verbatim quote,
our one-line reading, and the name of the test function here that checks it (or why it
cannot be checked). A test reads the tables a chapter writes — the frames of
``reports/chapterN/tables/*.csv``, keyed by file stem — and, for per-run numbers that only
the ledger holds (chapter 5's Tables 5.4 and 5.5), the chapter's ``comparison.csv``. Two
claims need runs no table holds (the single-input loops of Tables 4.6/4.7 and the
multistage stages of Figs 7.1-7.3); their tests run them through ``pipeline.study`` from
the chapter's models and first check that the loop the table does hold comes out the same.

Verdicts, over the comparisons a claim makes (each test's docstring says which):

* ``holds`` — in every comparison (a test may say "almost all": three quarters);
* ``holds partly`` — in more than half of them;
* ``does not hold`` — in half or fewer;
* ``not testable`` — the claim names nothing we compute, or a table it needs is missing.

Every measure is better when smaller: ``|Mp|``, ``Ts`` (the 2 % band, column ``Ts2``) and
``J``. "No worse than" is ``≤`` up to a relative :data:`REL_TOL` (the CSV tables keep 10
significant digits, so a tie stays a tie after a round trip through a file); a ratio in
the text is ours over the reference.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.errors import DataError
from pipeline.io.model_file import load_models
from pipeline.io.values import read_toml
from pipeline.study import Lqr, Multistage, design_loop, single_response

__all__ = ["Claim", "CLAIMS_FILE", "COLUMNS", "VERDICTS", "CHAPTERS", "TESTS", "load_claims",
           "evaluate", "collect"]

ROOT = Path(__file__).resolve().parents[2]
CLAIMS_FILE = ROOT / "data/thesis/claims.toml"
COLUMNS = ["id", "chapter", "location", "claim", "test", "ours", "verdict", "evidence"]
VERDICTS = ("holds", "holds partly", "does not hold", "not testable")
CHAPTERS = ("chapter4", "chapter5", "chapter6", "chapter7")
CONCLUSIONS = "conclusions"
REL_TOL = 1e-8
MATCH_TOL = 1e-6          # a recomputed loop must give the table's J to this relative size
ALMOST_ALL = 0.75         # "almost all" holds from three quarters of the comparisons on
CLAIM_KEYS = ("id", "chapter", "location", "quote", "claim", "test", "untestable")
ID_PATTERN = re.compile(r"C([4-8])\.([1-9][0-9]*)")
MEASURES = ("|Mp|", "Ts", "J")


@dataclass(frozen=True)
class Claim:
    """One claim of ``claims.toml``; ``chapter`` is ``"4"`` … ``"7"`` or ``"conclusions"``."""

    id: str
    chapter: str
    location: str
    quote: str
    claim: str
    test: str
    untestable: str = ""

    @property
    def order(self):
        """Sort key: ``C4.2`` before ``C4.10``."""
        return tuple(int(g) for g in ID_PATTERN.fullmatch(self.id).groups())


@dataclass(frozen=True)
class Check:
    """One comparison a claim makes: which runs, whether it holds, ours / reference."""

    case: str
    ok: bool
    ratio: float = math.nan


@dataclass(frozen=True)
class Outcome:
    ours: str
    verdict: str
    evidence: str


class Missing(Exception):
    """A table, column, row or model a test needs is not there: the claim is not testable."""

    def __init__(self, what, evidence=""):
        super().__init__(what)
        self.what, self.evidence = what, evidence


class ChapterData:
    """What one chapter's tests read.

    Parameters
    ----------
    chapter : str
        ``"chapter4"`` … ``"chapter7"``.
    tables : dict of str to DataFrame
        The chapter's tables by file stem.
    comparison : DataFrame, optional
        The chapter's ``comparison.csv``.
    models : dict of str to Model, optional
        The chapter's models (default: read ``data/models/<chapter>.toml`` when a test
        needs them).
    prefix : str
        Put before every evidence link (``"chapter4/"`` when the links are relative to
        ``reports/``).
    """

    def __init__(self, chapter, tables, comparison=None, models=None, prefix=""):
        self.chapter, self.tables, self.comparison = chapter, dict(tables), comparison
        self._models, self.prefix = models, prefix

    def link(self, stem):
        return f"{self.prefix}tables/{stem}.csv"

    def table(self, stem, columns=()):
        """The table ``stem`` with these columns, or :class:`Missing`."""
        df = self.tables.get(stem)
        if df is None:
            raise Missing(f"tables/{stem}.csv is missing", self.link(stem))
        absent = [c for c in columns if c not in df.columns]
        if absent:
            raise Missing(f"tables/{stem}.csv has no column {absent[0]!r}", self.link(stem))
        return df

    def ledger(self):
        """The comparison table, or :class:`Missing`."""
        link = f"{self.prefix}comparison.csv"
        if self.comparison is None:
            raise Missing("comparison.csv is missing", link)
        if not {"id", "reproduced"} <= set(self.comparison.columns):
            raise Missing("comparison.csv has no columns id, reproduced", link)
        return self.comparison, link

    def model(self, name):
        if self._models is None:
            self._models = load_models(ROOT / "data/models" / f"{self.chapter}.toml")
        if name not in self._models:
            raise Missing(f"the chapter's model file has no model {name!r}")
        return self._models[name]


# -- the registry of tests ----------------------------------------------------------------
TESTS = {}      # name -> (scope, function); scope is a chapter or "conclusions"


def _test(scope):
    """Register a claim test; the registered function turns :class:`Missing` into a
    "not testable" outcome naming what is missing."""
    def register(fn):
        def guarded(data):
            try:
                return fn(data)
            except Missing as exc:
                return Outcome(f"not testable here: {exc.what}", "not testable", exc.evidence)
        guarded.__name__, guarded.__doc__ = fn.__name__, fn.__doc__
        TESTS[fn.__name__] = (scope, guarded)
        return fn
    return register


# -- comparisons and outcomes -------------------------------------------------------------
def _ratio(value, reference):
    if reference == 0:
        return 1.0 if value == 0 else math.inf
    if math.isinf(reference):
        return 1.0 if math.isinf(value) else 0.0
    return value / reference


def _no_worse(case, value, reference):
    """``value ≤ reference`` (smaller is better), up to REL_TOL."""
    value, reference = float(value), float(reference)
    if math.isnan(value) or math.isnan(reference):
        return Check(f"{case} (no value)", False)
    return Check(case, bool(value <= reference + REL_TOL * abs(reference)),
                 _ratio(value, reference))


def _larger(case, value, reference):
    """``value > reference`` (the claim says ours is larger; no ratio: the test's note
    gives the numbers)."""
    value, reference = float(value), float(reference)
    if math.isnan(value) or math.isnan(reference):
        return Check(f"{case} (no value)", False)
    return Check(case, bool(value > reference + REL_TOL * abs(reference)))


def _best_of(case, values, claimed):
    """``values[claimed]`` no worse than the best of the others (a dict of name -> value)."""
    others = {k: v for k, v in values.items() if k != claimed}
    if claimed not in values or not others:
        raise Missing(f"no {claimed!r} and others to compare for {case}")
    best = min(others, key=lambda k: (others[k], k))
    return _no_worse(f"{case} ({claimed} vs {best})", values[claimed], others[best])


def _measure(row, measure):
    return abs(float(row["Mp"])) if measure == "|Mp|" else float(
        row["Ts2" if measure == "Ts" else measure])


def _fmt(x):
    return "inf" if math.isinf(x) else f"{x:.4g}"


def _verdict(k, n, holds_at=1.0):
    if n == 0:
        return "not testable"
    if k >= holds_at * n:
        return "holds"
    return "holds partly" if k > n / 2 else "does not hold"


def _outcome(checks, statement, evidence, unit="comparisons", holds_at=1.0, note=""):
    """Our sentence and verdict for these checks: '<statement> in k of n <unit>', the
    failing cases (up to four), and the worst ratio (of the failures, or of all)."""
    n, k = len(checks), sum(c.ok for c in checks)
    evidence = ", ".join(dict.fromkeys(evidence))
    if n == 0:
        return Outcome("no comparison of this kind in the tables", "not testable", evidence)
    text = f"{statement} in {k} of {n} {unit}"
    fails = [c for c in checks if not c.ok]
    if fails:
        text += "; not in " + ", ".join(c.case for c in fails[:4])
        text += f" and {len(fails) - 4} more" if len(fails) > 4 else ""
    rated = [c for c in (fails or checks) if not math.isnan(c.ratio)]
    if rated:
        worst = max(rated, key=lambda c: c.ratio)
        text += f" ({'worst' if fails else 'largest'} ratio {worst.ratio:.6g}: {worst.case})"
    if note:
        text += f". {note}"
    return Outcome(text, _verdict(k, n, holds_at), evidence)


def _row(df, link, **where):
    """The one row of ``df`` with these column values, or :class:`Missing`."""
    mask = np.ones(len(df), bool)
    for col, value in where.items():
        mask &= (df[col] == value).to_numpy()
    if mask.sum() != 1:
        shown = ", ".join(f"{c}={v}" for c, v in where.items())
        raise Missing(f"{link} has {int(mask.sum())} rows with {shown}", link)
    return df[mask].iloc[0]


def _switch_checks(case, switched, loops, measures):
    """The switched run no worse than the best of its loops, per measure."""
    return [_no_worse(f"{case} {m}", _measure(switched, m),
                      min(_measure(r, m) for r in loops)) for m in measures]


# -- chapter 4 ----------------------------------------------------------------------------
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


def _unit_state(point, state):
    x0 = np.zeros(len(point.states))
    x0[point.states.index(state)] = 1.0
    return x0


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
    """Of the four switched UPFC loops, δE's against the best of the others in Ts and in
    J. Holds if no worse in both; does not hold otherwise."""
    df, link = d.table("performance", PERF4), d.link("performance")
    runs = {inp: _row(df, link, study="upfc", run=f"{inp}/switch") for inp in _upfc_inputs(df)}
    checks = [_best_of(m, {inp: _measure(r, m) for inp, r in runs.items()}, "deltaE")
              for m in ("Ts", "J")]
    gains = {inp: 1 - float(r["J"]) / float(_row(df, link, study="upfc", run=f"{inp}/K1")["J"])
             for inp, r in runs.items()}
    note = ("J reduction by switching relative to K1: " +
            ", ".join(f"{inp} {100 * g:.3g} %" for inp, g in gains.items()))
    return _outcome(checks, "δE's switched loop best of the four inputs", [link], note=note)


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


# -- chapter 5 ----------------------------------------------------------------------------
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


# -- chapter 6 ----------------------------------------------------------------------------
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


# -- chapter 7 ----------------------------------------------------------------------------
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


# -- conclusions --------------------------------------------------------------------------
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


# -- the claims file ----------------------------------------------------------------------
def load_claims(path=CLAIMS_FILE):
    """Read and check ``claims.toml``; a problem is a one-line :class:`DataError` naming
    the file and the key (``claims[3].test``).

    Returns
    -------
    list of Claim
        In the file's order.
    """
    doc = read_toml(path)
    unknown = sorted(set(doc) - {"schema", "claims"})
    if unknown:
        raise DataError(path, unknown[0], "unknown key (expected schema, claims)")
    if doc.get("schema", 1) != 1:
        raise DataError(path, "schema", f"schema {doc['schema']!r} is not 1")
    items = doc.get("claims")
    if not isinstance(items, list) or not items:
        raise DataError(path, "claims", "missing or not a list of claims ([[claims]])")
    claims, seen = [], set()
    for i, item in enumerate(items):
        claims.append(_claim(path, f"claims[{i}]", item, seen))
    return claims


def _claim(path, key, item, seen):
    if not isinstance(item, dict):
        raise DataError(path, key, "not a table")
    for field in item:
        if field not in CLAIM_KEYS:
            raise DataError(path, f"{key}.{field}", "unknown key (expected "
                            + ", ".join(CLAIM_KEYS) + ")")
    for field in CLAIM_KEYS:
        if field == "untestable" and field not in item:
            continue
        if field not in item:
            raise DataError(path, f"{key}.{field}", "missing")
        if field != "chapter" and not isinstance(item[field], str):
            raise DataError(path, f"{key}.{field}", "not a string")
    cid = item["id"]
    m = ID_PATTERN.fullmatch(cid)
    if not m:
        raise DataError(path, f"{key}.id", f"{cid!r} is not of the form C<chapter 4-8>.<n>")
    if cid in seen:
        raise DataError(path, f"{key}.id", f"duplicate id {cid!r}")
    seen.add(cid)
    chapter = item["chapter"]
    if chapter == CONCLUSIONS:
        expected = "8"
    elif isinstance(chapter, int) and not isinstance(chapter, bool) and 4 <= chapter <= 7:
        expected = str(chapter)
    else:
        raise DataError(path, f"{key}.chapter",
                        f"{chapter!r} is not 4, 5, 6, 7 or 'conclusions' (claim {cid})")
    if m.group(1) != expected:
        raise DataError(path, f"{key}.id", f"{cid!r} does not match its chapter {chapter!r}")
    for field in ("location", "quote", "claim"):
        if not item[field].strip():
            raise DataError(path, f"{key}.{field}", f"empty (claim {cid})")
    test, untestable = item["test"], item.get("untestable", "")
    if test:
        scope = CONCLUSIONS if chapter == CONCLUSIONS else f"chapter{chapter}"
        if test not in TESTS:
            raise DataError(path, f"{key}.test",
                            f"{test!r} is not a test of pipeline.replication.claims (claim {cid})")
        if TESTS[test][0] != scope:
            raise DataError(path, f"{key}.test", f"{test!r} tests {TESTS[test][0]}, not "
                            f"{scope} (claim {cid})")
        if untestable:
            raise DataError(path, f"{key}.untestable",
                            f"given although the claim names a test (claim {cid})")
    elif not isinstance(untestable, str) or not untestable.strip():
        raise DataError(path, f"{key}.untestable",
                        f"test is empty: say why the claim cannot be tested (claim {cid})")
    return Claim(cid, str(chapter), item["location"], item["quote"], item["claim"], test,
                 untestable)


# -- evaluation ---------------------------------------------------------------------------
def evaluate(chapter, tables, comparison=None, *, models=None, claims=None, prefix=""):
    """Test the claims of one chapter on its tables.

    Parameters
    ----------
    chapter : str
        ``"chapter4"`` … ``"chapter7"``, or ``"conclusions"``.
    tables : dict of str to DataFrame
        The chapter's tables keyed by file stem (what it writes to ``tables/*.csv``). For
        ``"conclusions"``: every chapter's, keyed ``"chapterN/<stem>"``, with each
        chapter's comparison under ``"chapterN/comparison"``.
    comparison : DataFrame, optional
        The chapter's ``comparison.csv`` (chapter 5's Tables 5.4/5.5 runs are only there).
    models : dict, optional
        The chapter's models (name to Model), for the two claims whose runs no table holds
        (default: read ``data/models/<chapter>.toml``). For ``"conclusions"``: chapter to
        such a dict.
    claims : list of Claim, optional
        Default: :func:`load_claims` of :data:`CLAIMS_FILE`.
    prefix : str
        Put before every evidence link (default: links relative to the chapter folder,
        e.g. ``tables/performance.csv``; for ``"conclusions"`` they start ``chapterN/``).

    Returns
    -------
    DataFrame
        Columns :data:`COLUMNS`, one row per claim of the chapter, sorted by id.
    """
    if chapter not in CHAPTERS + (CONCLUSIONS,):
        raise ValueError(f"unknown chapter {chapter!r} (expected one of "
                         f"{', '.join(CHAPTERS + (CONCLUSIONS,))})")
    claims = load_claims() if claims is None else claims
    if chapter == CONCLUSIONS:
        data = {ch: ChapterData(ch, {k.split("/", 1)[1]: v for k, v in tables.items()
                                     if k.startswith(f"{ch}/") and k != f"{ch}/comparison"},
                                tables.get(f"{ch}/comparison"), (models or {}).get(ch),
                                prefix=f"{prefix}{ch}/")
                for ch in CHAPTERS}
        wanted = CONCLUSIONS
    else:
        data = ChapterData(chapter, tables, comparison, models, prefix)
        wanted = chapter.removeprefix("chapter")
    rows = []
    for c in sorted((c for c in claims if c.chapter == wanted), key=lambda c: c.order):
        out = (TESTS[c.test][1](data) if c.test
               else Outcome(c.untestable, "not testable", ""))
        rows.append({"id": c.id, "chapter": c.chapter, "location": c.location,
                     "claim": c.claim, "test": c.test, "ours": out.ours,
                     "verdict": out.verdict, "evidence": out.evidence})
    return pd.DataFrame(rows, columns=COLUMNS)


def _read_csv(path):
    try:
        return pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise DataError(path, "", f"cannot read as CSV ({type(exc).__name__})") from None


def collect_conclusions(report_dir, claims=None):
    """The claims of the thesis's conclusions, tested on every chapter's tables read from
    ``<report_dir>/chapterN/`` (evidence links relative to ``report_dir``)."""
    report_dir = Path(report_dir)
    claims = load_claims() if claims is None else claims
    everything = {}
    for ch in CHAPTERS:
        folder = report_dir / ch
        everything.update({f"{ch}/{p.stem}": _read_csv(p)
                           for p in sorted((folder / "tables").glob("*.csv"))})
        if (folder / "comparison.csv").is_file():
            everything[f"{ch}/comparison"] = _read_csv(folder / "comparison.csv")
    return evaluate(CONCLUSIONS, everything, claims=claims)


def collect(report_dir, claims=None):
    """Read ``<report_dir>/chapterN/tables/*.csv`` and ``comparison.csv`` from disk and
    test every claim; evidence links are relative to ``report_dir``.

    Returns
    -------
    DataFrame
        Columns :data:`COLUMNS`, chapters 4-7 then the conclusions, sorted by id.
    """
    report_dir = Path(report_dir)
    claims = load_claims() if claims is None else claims
    frames, everything = [], {}
    for ch in CHAPTERS:
        folder = report_dir / ch
        tables = {p.stem: _read_csv(p) for p in sorted((folder / "tables").glob("*.csv"))}
        cmp_path = folder / "comparison.csv"
        comparison = _read_csv(cmp_path) if cmp_path.is_file() else None
        frames.append(evaluate(ch, tables, comparison, claims=claims, prefix=f"{ch}/"))
        everything.update({f"{ch}/{k}": v for k, v in tables.items()})
        if comparison is not None:
            everything[f"{ch}/comparison"] = comparison
    frames.append(evaluate(CONCLUSIONS, everything, claims=claims))
    return pd.concat(frames, ignore_index=True)
