"""The comparisons a claim makes and the verdict they give.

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

import numpy as np

from pipeline.replication.claims.registry import Check, Missing, Outcome

__all__ = ["REL_TOL", "MATCH_TOL", "ALMOST_ALL", "MEASURES"]

REL_TOL = 1e-8
MATCH_TOL = 1e-6          # a recomputed loop must give the table's J to this relative size
ALMOST_ALL = 0.75         # "almost all" holds from three quarters of the comparisons on
MEASURES = ("|Mp|", "Ts", "J")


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
    return Outcome(text, _verdict(k, n, holds_at), evidence, why=_why(checks, unit))


def _why(checks, unit="comparisons"):
    """One plain sentence on why a claim does not hold (fully), from its checks: how many
    fail and the worst failure with its ratio; ``""`` when every check holds."""
    fails = [c for c in checks if not c.ok]
    if not fails:
        return ""
    rated = [c for c in fails if not math.isnan(c.ratio)]
    worst = max(rated, key=lambda c: c.ratio) if rated else fails[0]
    text = (f"It fails in {len(fails)} of {len(checks)} {unit}; the worst is {worst.case}"
            + (f", where the value is {worst.ratio:.4g} times the one it should not exceed"
               if rated and math.isfinite(worst.ratio) else "") + ".")
    return text


def combine(readings, statement="", evidence=""):
    """One outcome from the outcomes of several readings of a claim ``{name: Outcome}``:
    every reading shown, the verdict the strictest of them (the worst), the why that of
    the reading that gives it."""
    order = {v: i for i, v in enumerate(("holds", "holds partly", "does not hold",
                                         "not testable"))}
    tested = {k: o for k, o in readings.items() if o.verdict != "not testable"}
    pool = tested or readings
    name, worst = max(pool.items(), key=lambda kv: order[kv[1].verdict])
    ours = (statement + " " if statement else "") + "; ".join(
        f"{k}: {o.verdict} — {o.ours}" for k, o in readings.items())
    why = f"{name}: {worst.why}" if worst.why else ""
    links = ", ".join(dict.fromkeys(
        l.strip() for o in readings.values() for l in o.evidence.split(",") if l.strip()))
    return Outcome(ours, worst.verdict, evidence or links, why=why)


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


def _unit_state(point, state):
    x0 = np.zeros(len(point.states))
    x0[point.states.index(state)] = 1.0
    return x0
