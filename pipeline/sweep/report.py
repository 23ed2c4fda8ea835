"""What a sweep writes: the table (CSV and Parquet), maps of where switching helps, and a
report that names the sweep file and its SHA-256."""
from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.present import figures
from pipeline.present.artifacts import Artifacts

HELPS = "J switched / best loop"


def write_sweep(sweep, table, stats, out, script="python -m pipeline sweep"):
    """Write ``table`` (from :func:`pipeline.sweep.run.run_sweep`) into ``out``."""
    art = Artifacts(f"Sweep {sweep.name}: where switching helps", script, sweep.name)
    sample = sweep.sample
    drawn = (f" {sample['n']} random points over " + ", ".join(
        f"{k} ∈ [{a:g}, {b:g}]" for k, (a, b) in sample["ranges"].items()) +
        f" (numpy default_rng, seed {sample['seed']})." if sample else "")
    art.report.text(f"**Sweep file:** `{sweep.source}` (SHA-256 `{sweep.sha256}`); plant "
                    f"`{sweep.plant}` of `{sweep.plant_file}`. {stats['tasks']} tasks "
                    f"({stats['computed']} computed, {stats['cached']} from the cache)."
                    + drawn)
    ok = table[table.error == ""] if "error" in table else table
    art.report.heading("Findings")
    art.report.text(_findings(sweep, table, ok))
    if len(ok):                         # (a sweep whose every point failed has no results)
        art.add_table("summary", _summary(ok), "Per input and pair: the share of grid points "
                      "where switching lowered J below both loops, and the median ratio; the "
                      "critical-clearing-time gain (switched − best single), if computed",
                      "pipeline.sweep.report", verdict_column="")
        axes = [k for k, v in sweep.grid.items() if len(v) > 1][:2]
        grid_rows = ok[ok.task < _grid_size(sweep) * len(sweep.inputs) * len(sweep.pairs)]
        if axes:
            _maps(sweep, grid_rows, axes, art)
    if len(ok):
        _optimality(sweep, ok, art)
    art.add_csv("sweep.csv", table)
    params = list(sweep.grid) + list((sweep.sample or {}).get("ranges", {}))
    art.add_table("errors", table[table.error != ""][["task", *params, "input", "pair",
                                                     "error"]],
                  "Points where the physics or a design failed (the sweep went on)",
                  "pipeline.sweep.task.evaluate", verdict_column="")
    art.report.heading("Definitions")
    art.report.text(
        f"- **{HELPS}** — the switched loop's J = ∫₀^T y² dt (linear model, exact) over the "
        "smaller J of its two loops alone, from the same x0: below 1, switching helped.\n"
        "- **CCT gain** — the switched controller's critical clearing time minus the better "
        "of the two single controllers' (nonlinear plant, bisection to 2 ms over whole samples; "
        "criterion in the `cct_criterion` column: no pole slip and back at the post-fault "
        "equilibrium by the end of `cct_horizon_s`, rechecked over twice that; no CCT (NaN, "
        "status `no stable equilibrium`) where the loop at the post-fault equilibrium is "
        "not asymptotically stable).\n"
        "- **sliding share** — the fraction of the horizon the exact switched motion slides "
        "along xᵀSx = 0.")
    # Parquet beside the CSV (pyarrow comes with rerun), staged with the rest
    art.add_written_file("sweep.parquet", lambda path: table.to_parquet(path, index=False))
    return art.write(out, sweep.name)


def _optimality(sweep, ok, art, picks=3):
    """How far from optimal at a few points (cheap): the lowest, the median and the highest
    J ratio of the first input and pair, their gap rows recomputed from the tasks' loops."""
    from pipeline.physics.plant import load_plant
    from pipeline.study.optimality import add_optimality_section
    from pipeline.sweep.spec import tasks
    from pipeline.sweep.task import task_loops, task_spec
    first = ok[(ok.input == ok.input.iloc[0]) & (ok.pair == ok.pair.iloc[0])].dropna(
        subset=[HELPS]).sort_values([HELPS, "task"], kind="stable")
    if not len(first):
        return
    chosen = sorted({int(first.task.iloc[i]) for i in (0, len(first) // 2, len(first) - 1)})
    base = load_plant(sweep.plant_file, sweep.plant)
    cases = []
    for index, point, inp, pair in tasks(sweep):
        if index in chosen and inp == first.input.iloc[0] and pair.name == first.pair.iloc[0]:
            spec = task_spec(sweep, base, point, inp, pair)
            *_, A1, A2, C = task_loops(spec, base)
            cases.append(({"task": index, **dict(point), "input": inp, "pair": pair.name},
                          A1, A2, C, np.array(spec["x0"]), None, spec["horizon"]))
    art.report.heading("How far from optimal")
    add_optimality_section(art, cases[:picks], cases[0][-1], "sweep points (the lowest, "
                           "median and highest J ratio of the first input and pair)")


def _grid_size(sweep):
    return int(np.prod([len(v) for v in sweep.grid.values()])) if sweep.grid else 0


def _findings(sweep, table, ok):
    lines = [f"- {len(ok)} of {len(table)} tasks ran; "
             f"{len(table) - len(ok)} failed (see the errors table)."]
    for (inp, pair), g in ok.groupby(["input", "pair"], sort=False):
        helped = (g[HELPS] < 1).mean()
        text = (f"- **{inp}, {pair}:** switching lowered J below both loops at "
                f"{helped:.0%} of the points (median ratio {g[HELPS].median():.3f})")
        if "CCT gain" in g:
            text += (f"; it raised the critical clearing time at "
                     f"{(g['CCT gain'] > 2e-3).mean():.0%} of them "
                     f"(largest gain {g['CCT gain'].max() * 1e3:.0f} ms)")
        lines.append(text + ".")
    return "\n".join(lines)


def _summary(ok):
    agg = {"points": (HELPS, "size"), "share J lowered": (HELPS, lambda v: (v < 1).mean()),
           "median J ratio": (HELPS, "median"), "min J ratio": (HELPS, "min"),
           "median sliding share": ("sliding share", "median")}
    if "CCT gain" in ok:
        agg.update({"share CCT raised": ("CCT gain", lambda v: (v > 2e-3).mean()),
                    "max CCT gain (s)": ("CCT gain", "max")})
    return ok.groupby(["input", "pair"], sort=False).agg(**agg).reset_index()


def _maps(sweep, ok, axes, art):
    x_name = axes[0]
    y_name = axes[1] if len(axes) > 1 else None
    x_values = sweep.grid[x_name]
    y_values = sweep.grid[y_name] if y_name else [0.0]
    others = [k for k in sweep.grid if k not in axes]
    fixed = {k: sweep.grid[k][0] for k in others}
    sel = ok
    for k, v in fixed.items():
        sel = sel[sel[k] == v]
    for (inp, pair), g in sel.groupby(["input", "pair"], sort=False):
        def grid(column):
            if y_name is None:
                return g.set_index(x_name)[column].reindex(x_values).to_numpy()[None, :]
            return g.pivot_table(index=y_name, columns=x_name, values=column,
                                 aggfunc="first").reindex(index=y_values,
                                                          columns=x_values).to_numpy()
        panels = [("J switched / best loop", grid(HELPS), "RdBu_r", 1.0)]
        if "CCT gain" in g:
            # pale within 5 steps of the 2 ms bisection: such gains are its resolution
            panels.append(("CCT gain (ms)", 1000 * grid("CCT gain"), "RdBu", 0.0, 10.0))
        panels.append(("sliding share", grid("sliding share"), "viridis", None))
        number = [p.name for p in sweep.pairs].index(pair) + 1   # names are unique, files too
        name = f"map_{inp}_pair{number}"
        art.add_figure(name, figures.sweep_maps,
                       (panels, x_name, x_values, y_name or "", y_values,
                        f"{inp}, {pair}" + (f" ({', '.join(f'{k} = {v:g}' for k, v in fixed.items())})"
                                            if fixed else "")),
                       f"Where switching helps: {inp}, pair {pair}, over {x_name}"
                       + (f" and {y_name}" if y_name else ""), "pipeline.present.figures.sweep_maps")
