"""The "how far from optimal" section of a report — a chapter's, a study's, a
sweep's: the gap table of its switched experiments and its one-sentence summary.

Each row is :func:`pipeline.control.optimality.gap_row` of one (pair of loops, x₀, output):
the certified lower bound on J over [0, ∞) for *every* switching signal between the two loops,
each loop alone, Algorithm II, min-switching and the Lyapunov–Metzler law (J over the thesis's
horizon and over [0, ∞)), the best of them, and the certified gaps (J − bound)/bound.
"""
from __future__ import annotations

import os

import pandas as pd

from pipeline.control.optimality import gap_row
from pipeline.runtime.parallel import in_parallel

__all__ = ["gap_table", "summary_sentence", "gap_summary", "add_optimality_section", "COLUMNS",
           "n_loop_table", "thorough", "convergence_table", "gap_tables",
           "figure_series"]

THOROUGH_ENV = "PIPELINE_OPTIMALITY"     # = "thorough": the heavier searches (make optimality)


def thorough():
    """True when the heavier searches are asked for (``PIPELINE_OPTIMALITY=thorough``, as
    ``make optimality`` sets it): the timed open-loop schedules and 22 γ for
    Lyapunov–Metzler (about 1 s more per row)."""
    return os.environ.get(THOROUGH_ENV, "") == "thorough"


COLUMNS = {
    "bound": "lower bound (certified)",
    "loop1_J_inf": "J∞ A1 alone",
    "loop2_J_inf": "J∞ A2 alone",
    "II_J_horizon": "J_T Algorithm II",
    "II_J_inf": "J∞ Algorithm II",
    "min_J_horizon": "J_T min-switching",
    "min_J_inf": "J∞ min-switching",
    "I_J_horizon": "J_T Algorithm I",
    "I_J_inf": "J(8T) Algorithm I",
    "LM_gamma": "Lyapunov–Metzler γ",
    "LM_guaranteed": "Lyapunov–Metzler guaranteed J∞",
    "LM_J_inf": "J∞ Lyapunov–Metzler",
    "DP_value": "DP value V(x0) (value iteration)",
    "DP_J_horizon": "J_T DP law",
    "DP_J_inf": "J∞ DP law",
    "DP_steps": "DP steps",
    "timed_J_inf": "J∞ best timed schedule (≤ 3 switches, open loop)",
    "timed_schedule": "timed schedule",
    "best": "best law",
    "best_J_inf": "J∞ best",
    "found_by": "law found by",
    "gap_II": "gap Algorithm II",
    "gap_I": "gap Algorithm I",
    "gap_DP": "gap DP law",
    "gap_best": "gap best",
    "backoff": "back-off δ",
    "bound_solver": "SDP value (before certification)",
    "note": "note",
}


TEXT = ("best", "note", "timed_schedule", "found_by")
THOROUGH_ONLY = ("timed_J_inf", "timed_schedule")


def gap_table(cases, horizon):
    """The gap table of :func:`gap_tables` alone."""
    return gap_tables(cases, horizon)[0]


def gap_tables(cases, horizon):
    """``cases``: a list of ``(labels, A1, A2, C, x0)``, optionally followed by M, Algorithm
    I's matrix where the thesis uses it (or None), and the case's own horizon (labels: a dict
    of the row's key columns); returns the gap table, one row per case, in order, and the
    DP law's convergence table (:func:`convergence_table`). The Algorithm I columns appear
    only when some case has M."""
    full = thorough()
    args = [(c[1], c[2], c[3], c[4], c[6] if len(c) > 6 else horizon, True,
             c[5] if len(c) > 5 else None, full) for c in cases]
    import cvxpy  # noqa: F401  (imported once here, not again in every forked worker)
    rows = in_parallel(gap_row, args, what="optimality gaps")
    with_I = any(len(c) > 5 and c[5] is not None for c in cases)
    keys = [k for k in COLUMNS if (with_I or k not in ("I_J_horizon", "I_J_inf", "gap_I"))
            and (full or k not in THOROUGH_ONLY)]
    out = []
    for (labels, *_), row in zip(cases, rows):
        out.append({**labels, **{COLUMNS[k]: (row[k] if k in TEXT else
                                              float(row.get(k, float("nan"))))
                                 for k in keys}})
    return pd.DataFrame(out), convergence_table(cases, rows)


CONVERGENCE_COLUMNS = ("step", "quadratics", "new quadratics", "residual")


def convergence_table(cases, rows):
    """The value iteration's convergence per row: quadratics kept and the residual
    ``max (V_{k−1} − V_k)/V_k`` over the directions at each step (0 at the last: nothing
    lowered V any more)."""
    out = []
    for (labels, *_), row in zip(cases, rows):
        for r in row.get("DP_residuals", []):
            out.append({**labels, "step": r["step"], "quadratics": r["quadratics"],
                        "new quadratics": r["new"], "residual": r["residual"]})
    return pd.DataFrame(out)


def summary_sentence(df, what="experiments"):
    """"Algorithm II leaves at most X % of J above the certified optimum; law Y gets within
    Z %" — one sentence over the table."""
    g2, gb = df[COLUMNS["gap_II"]], df[COLUMNS["gap_best"]]
    worst = df.loc[g2.idxmax()]
    near = int((g2 <= 0.05).sum())
    laws = df[COLUMNS["best"]].value_counts()
    above = df[COLUMNS["II_J_inf"]] / df[COLUMNS["best_J_inf"]] - 1
    law_text = ", ".join(f"{_law_name(k)} {v}" for k, v in laws.items())
    g1 = df.get(COLUMNS["gap_I"])
    alg_I = ("" if g1 is None or not g1.notna().any() else
             f" (Algorithm I, where the thesis uses it: at most {100 * g1.max():.1f} %, J over "
             "8T)")
    return (f"**How far from optimal.** Over the {len(df)} {what}, Algorithm II's J over "
            f"[0, ∞) is at most {100 * g2.max():.1f} % above the certified lower bound "
            f"(median {100 * g2.median():.1f} %; within 5 % in {near} of {len(df)}; the worst: "
            f"{_key(worst)}){alg_I}; the best switching found (best per row: {law_text}) is within "
            f"{100 * gb.max():.1f} % (median {100 * gb.median():.1f} %)."
            + f" So J* lies between the bound and the best found, and Algorithm II is at most "
            f"{100 * above.max():.1f} % above the best switching found (median "
            f"{100 * above.median():.1f} %)."
            + (f" The bound is not certified in {int(g2.isna().sum())} of {len(df)} (see the "
               "note column)." if g2.isna().any() else "")
            + " The bound is a "
            "quadratic certificate, so a gap is an upper bound on the distance to the "
            "optimum, not the distance itself.")


def gap_summary(df):
    """The numbers of :func:`summary_sentence` as one row (percentages to 0.1): Algorithm II
    above the certified bound (max, median, within 5 %), the best switching found above it,
    Algorithm II above the best found."""
    g2, gb = df[COLUMNS["gap_II"]], df[COLUMNS["gap_best"]]
    above = df[COLUMNS["II_J_inf"]] / df[COLUMNS["best_J_inf"]] - 1
    pct = lambda v: round(100 * float(v), 1)  # noqa: E731
    return {"cases": len(df), "bound not certified": int(g2.isna().sum()),
            "Algorithm II above the bound, max %": pct(g2.max()),
            "median %": pct(g2.median()), "within 5 %": int((g2 <= 0.05).sum()),
            "best found above the bound, max %": pct(gb.max()),
            "best found, median %": pct(gb.median()),
            "Algorithm II above the best found, max %": pct(above.max()),
            "Algorithm II above the best found, median %": pct(above.median()),
            "best law (rows)": ", ".join(f"{_law_name(k)} {v}" for k, v in
                                         df[COLUMNS["best"]].value_counts().items())}


def _law_name(key):
    return {"II": "Algorithm II", "I": "Algorithm I", "min": "min-switching", "LM": "Lyapunov–Metzler",
            "DP": "the DP law",
            "loop1": "A1 alone", "loop2": "A2 alone",
            "timed": "a timed open-loop schedule"}.get(key, key)


def _key(row):
    keys = [c for c in row.index if c not in COLUMNS.values()]
    return ", ".join(f"{c} {row[c]}" for c in keys)


def add_optimality_section(art, cases, horizon, what="experiments", name="optimality"):
    """Compute the gap table, add it as ``tables/optimality.csv`` with the value iteration's
    convergence (``tables/optimality_dp_convergence.csv``), the figure of J per law against
    the bound and the summary to the report; returns the table."""
    df, conv = gap_tables(cases, horizon)
    full = thorough()
    art.report.text(
        "For each switched experiment: a certified lower bound on J over [0, ∞) for every "
        "switching signal between the same two loops (the best x₀ᵀPx₀ with AᵢᵀP + PAᵢ + "
        "CᵀC ⪰ 0 for both loops, a quadratic certificate: an SDP solved by Clarabel and "
        "certified in floating point), each loop alone, Algorithm II, min-switching (σ = "
        "argmin xᵀPᵢx), the Lyapunov–Metzler law (Geromel & Colaneri; γ by line search over "
        f"{'22' if full else '7'} values from {'1e-3' if full else '1e-2'} to 1e4, and 0) "
        "and the DP law (value iteration over a minimum of quadratics on the unit sphere, "
        "exact mode propagation, switching on a 10 ms grid, the modes being the two loops "
        + ("and their Filippov combinations γ = ¼, ½, ¾" if full else "and their Filippov "
           "midpoint") + " — the limit of fast switching; its V(x₀) is an "
        "achievable cost and its own motion is simulated exactly; convergence per step in "
        f"[tables/{name}_dp_convergence.csv](tables/{name}_dp_convergence.csv)), J over the "
        "horizon "
        f"(T = {horizon:g} s unless the row says) and over [0, ∞) (the tail bracketed by each "
        "law's Lyapunov value), and the gap (J∞ − bound)/bound. "
        + ("The best timed open-loop schedule (≤ 3 switches, Nelder–Mead) is included "
           "(`make optimality`)." if full else
           "The heavier searches (the best timed open-loop schedule with ≤ 3 switches, 22 γ "
           "for Lyapunov–Metzler) run with `make optimality`, about 1 s more per row; the "
           "'best' here is the best of the laws above.")
        + " Made by `pipeline.control.optimality`.")
    art.report.text(summary_sentence(df, what))
    labels, series = figure_series(df)
    from pipeline.present.optimality_figure import laws_against_bound
    art.add_figure(name, laws_against_bound, (labels, series,
                                               "J∞ per law against the certified bound"),
                   "J∞ per law divided by the certified lower bound (1: the bound; J* lies "
                   "between it and the lowest marker)", "pipeline.present.optimality_figure")
    art.add_table(name, df, "How far from optimal: certified lower bound, each loop, "
                  "Algorithm II, min-switching, Lyapunov–Metzler, the DP law; gap = (J∞ − "
                  "bound)/bound", "pipeline.control.optimality.gap_row")
    if len(conv):
        art.add_csv(f"tables/{name}_dp_convergence.csv", conv)
        keys = [c for c in conv.columns if c not in CONVERGENCE_COLUMNS]
        slowest = conv.groupby(keys, sort=False)["step"].transform("max") == conv["step"].max()
        art.add_table(f"{name}_dp_convergence_slowest", conv[slowest].reset_index(drop=True),
                      "The DP law's value iteration on its slowest row: quadratics kept and "
                      "the residual max (V_{k−1} − V_k)/V_k over the directions per step (every "
                      f"row: tables/{name}_dp_convergence.csv)",
                      "pipeline.control.optimality.value_iteration.dp_law", fold=True)
    return df


def figure_series(df):
    """Case labels and J∞ / bound per law, for :func:`laws_against_bound`."""
    keys = [c for c in df.columns if c not in COLUMNS.values()]
    labels = [" ".join(str(r[c]) for c in keys if c != "T") for _, r in df.iterrows()]
    bound = df[COLUMNS["bound"]]
    cols = {"Algorithm II": "II_J_inf", "Algorithm I": "I_J_inf", "min-switching": "min_J_inf",
            "Lyapunov–Metzler": "LM_J_inf", "DP law": "DP_J_inf",
            "best timed schedule": "timed_J_inf"}
    series = {law: [float(v) for v in df[COLUMNS[k]] / bound] for law, k in cols.items()
              if COLUMNS[k] in df.columns}
    better = df[[COLUMNS["loop1_J_inf"], COLUMNS["loop2_J_inf"]]].min(axis=1) / bound
    series["better loop alone"] = [float(v) for v in better]
    return labels, series


def _n_loop_row(As, C, x0, horizon, h, dp=True):
    from pipeline.control.optimality import lower_bound, min_switching_N, single_J_infinite
    from pipeline.control.optimality.value_iteration import dp_infinite, dp_law
    b = lower_bound(As, C, x0, strict=False, scs=thorough())
    J, err, runs = min_switching_N(As, C, x0, horizon, h)
    row = {"bound": b.value, "singles": [single_J_infinite(A, C, x0) for A in As],
           "J": J, "error": err, "h": runs[-1].h, "switches": runs[-1].n_switches,
           "tail": runs[-1].tail}
    if dp:      # among all loops and the Filippov midpoint of every pair
        law = dp_law(As, C, [x0], horizon)
        r = dp_infinite(law, x0, horizon)
        row.update({"DP_value": law.value(x0), "DP_J_inf": r.J_inf, "DP_steps": len(law.residuals),
                    "DP_modes": len(law.mode_info)})
    return row


def n_loop_table(cases, names, horizon, h=1e-2, pairwise=None):
    """All N loops at once: the certified bound over every switching among them, each loop,
    sampled min-switching (:func:`pipeline.control.optimality.min_switching_N`: σ held over
    steps of h/4, its sampling error the change from h/2), and, if given, the best pairwise
    J∞ (``pairwise``: labels tuple → J) for comparison, and the DP law among all the loops
    and the Filippov midpoint of every pair. ``cases``: ``(labels, As, C, x0)``."""
    rows = in_parallel(_n_loop_row, [(As, C, x0, horizon, h) for _, As, C, x0 in cases],
                       what="N-loop min-switching")
    out = []
    for (labels, *_), r in zip(cases, rows):
        row = {**labels, "lower bound (certified, all loops)": r["bound"],
               **{f"J∞ {n} alone": j for n, j in zip(names, r["singles"])},
               "J∞ min-switching (all loops)": r["J"],
               "sampling error": r["error"], "step h": r["h"],
               "switches": r["switches"], "tail bound": r["tail"]}
        if "DP_J_inf" in r:
            row.update({"DP value V(x0) (all loops)": r["DP_value"],
                        "J∞ DP law (all loops)": r["DP_J_inf"], "DP steps": r["DP_steps"],
                        "DP modes (loops and pair midpoints)": r["DP_modes"]})
        best = min(r["singles"])
        if pairwise is not None:
            best = min(best, pairwise[tuple(labels.values())])
            row["J∞ best pairwise law"] = pairwise[tuple(labels.values())]
        row["min-switching vs best before"] = r["J"] / best - 1
        row["gap min-switching (all loops)"] = (r["J"] - r["bound"]) / r["bound"]
        if "DP_J_inf" in r:
            row["DP law vs best before"] = r["DP_J_inf"] / best - 1
            row["gap DP law (all loops)"] = (r["DP_J_inf"] - r["bound"]) / r["bound"]
        out.append(row)
    return pd.DataFrame(out)
