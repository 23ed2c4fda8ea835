# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Chapter 7 — Bryson, Boudarel and multistage LQR per load, then switching between two
#
# Input δB at light, normal and heavy load (the ch. 6 models, reprinted in §7.2). Three LQR
# designs per load: Bryson (Q = I, R = 1), Boudarel (Q = CᵀC, R = BᵀB; C = the Δδ row,
# the C that reproduces the printed gains) and multistage LQR (stages 1–4, our
# reconstruction: `pipeline.control.design.multistage_lqr_gains`). §7.3 switches between two of
# them per load with Algorithm II (Bryson is the master A1 in every case).

# %%
import pandas as pd

import numpy as np

from pipeline.present import figures
from pipeline.replication import implied
from pipeline.control import metrics
from pipeline.replication.chapter import ChapterRun
from pipeline.replication.compare import count_reproduced, parse_printed, row
from pipeline.control.design import multistage_weights
from pipeline.study import (Gain, Lqr, Multistage, design_loop, single_response,
                            switched_responses)
from pipeline.control.switching import output_gramian, switching_matrix
from pipeline.study.selection import choose_pair

run = ChapterRun("chapter7", "Chapter 7 — multi-LQR designs and switching between them",
                 model_file="data/models/chapter7.toml",
                 printed_file="data/thesis/chapter7.toml", script="chapters/chapter7.py")
ledger, art = run.ledger, run.artifacts

LOADS = ["light", "normal", "heavy"]
INPUT = "deltaB"
DESIGNS = ["bryson", "boudarel", "multistage"]
STAGES = 4                                  # "the 4th stage provides better performance"
BOUDAREL_OUTPUT = "d_delta"                 # C = [1 0 0 0] reproduces the printed gains
EXPERIMENTS = {"d_delta": [1.0, 0.0, 0.0, 0.0], "d_omega": [0.0, 1.0, 0.0, 0.0]}
# §7.3: the pair each case switches (K1 master, K2 alternate). Case III is printed both
# ways (heading: Boudarel; discussion and summary: multistage) — both are run.
CASES = {"I": ("light", "bryson", "multistage"), "II": ("normal", "bryson", "boudarel"),
         "III": ("heavy", "bryson", "multistage"), "III-heading": ("heavy", "bryson", "boudarel")}
PRINTED_CASE = {1: "I", 2: "II", 3: "III"}
THESIS_PAIRS = {"light": "bryson / multistage", "normal": "bryson / boudarel",
                "heavy": "bryson / multistage (discussion, summary); bryson / boudarel "
                         "(case heading)"}  # which run each printed S is compared with
T_END, T_SHOW = 30.0, 3.0           # the δB loops settle within about 1 s
models = dict(zip(LOADS, run.need(LOADS)))
STATES = list(models["light"].states)

art.report.text(
    "**Set-up.** Models: `data/models/chapter7.toml` (δB columns, Ch. 7 §7.2). Designs per "
    "load: Bryson (Q = I, R = 1), Boudarel (Q = CᵀC with C = [1 0 0 0], R = BᵀB), "
    f"multistage LQR with {STAGES} stages (our reconstruction, see `pipeline.control.design."
    "multistage_lqr_gains`). Switching: Algorithm II with Bryson as the master loop A1. "
    "Δδ experiments from x(0) = [1 0 0 0]' with output Δδ, Δω experiments from "
    "x(0) = [0 1 0 0]' with output Δω (chapter 7 prints no initial state; §4.4's). "
    f"Horizon T = {T_END:g} s. Case III is printed with two different pairs; both are run "
    "('III' = Bryson/multistage as the discussion and summary say, 'III-heading' = "
    "Bryson/Boudarel as the case heading says), and the printed case-III matrices are "
    "compared with the first.")

# %% [markdown]
# ## §7.2 — Bryson, Boudarel and multistage gains (printed in the text)

# %%
stages = {load: [design_loop(models[load], INPUT, Multistage(i)) for i in range(1, STAGES + 1)]
          for load in LOADS}
designs = {}
for load in LOADS:
    designs[(load, "bryson")] = design_loop(models[load], INPUT, Lqr("bryson"))
    designs[(load, "boudarel")] = design_loop(models[load], INPUT,
                                              Lqr("boudarel", output=BOUDAREL_OUTPUT))
    designs[(load, "multistage")] = stages[load][-1]
# Evidence only: the last stage's weights applied to the open-loop plant.
last_on_plant = {load: design_loop(models[load], INPUT,
                                   Lqr("custom", *multistage_weights(STAGES, len(STATES))),
                                   f"Q{STAGES} on the plant") for load in LOADS}
for entry in run.printed_list("gains"):
    d = designs[(entry["load"], entry["design"])]
    alt = [(f"by lqr(A, B, Q{STAGES}, R) on the open-loop plant",
            last_on_plant[entry["load"]].K[0])] if entry["design"] == "multistage" else []
    ledger.compare_vector(entry["id"], entry["location"], f"K ({entry['design']}, "
                       f"{entry['load']})", entry["printed"], d.K[0], alternatives=alt)
art.add_table("gains_7_2", pd.DataFrame(
    [{"load": load, "design": name, **{f"k{j + 1}": d.K[0, j] for j in range(d.K.shape[1])}}
     for (load, name), d in designs.items()] +
    [{"load": load, "design": f"multistage stage {i + 1}",
      **{f"k{j + 1}": d.K[0, j] for j in range(d.K.shape[1])}}
     for load in LOADS for i, d in enumerate(stages[load])]),
    "§7.2: gains of the three designs per load (u = −Kx) and of every multistage stage",
    "pipeline.control.design.lqr_gain, pipeline.control.design.multistage_lqr_gains")

# %% [markdown]
# ## Figs 7.1–7.6, Tables 7.1–7.4 — the designs alone

# %%
single = {}
for load in LOADS:
    for out, x0 in EXPERIMENTS.items():
        C = models[load].output_row(out)
        for name in DESIGNS:
            key = (load, name, out)
            single[key] = single_response(key, designs[(load, name)].A_cl, C, x0, T_END)
            art.record_output(f"/designs/{load}/{out}", name, single[key], "designs alone",
                              f"{load} load · {out}", T_SHOW)
        for i, d in enumerate(stages[load]):
            key = (load, f"stage{i + 1}", out)
            single[key] = single_response(key, d.A_cl, C, x0, T_END)
t = single[("light", "bryson", "d_delta")].t
for n, load in zip((1, 2, 3), LOADS):
    panels = [(f"{out[2:]} experiment", out,
               {f"stage {i + 1}": single[(load, f"stage{i + 1}", out)].y
                for i in range(STAGES)}) for out in EXPERIMENTS]
    art.add_figure(f"fig7_{n}_multistage_{load}", figures.response_grid,
                   (panels, t, T_SHOW, f"Multistage LQR stages, {load} load"),
                   f"Fig. 7.{n}: responses of multistage stages 1–{STAGES}, {load} load",
                   "pipeline.control.design.multistage_lqr_gains")
for n, load in zip((4, 5, 6), LOADS):
    panels = [(f"{out[2:]} experiment", out,
               {name: single[(load, name, out)].y for name in DESIGNS})
              for out in EXPERIMENTS]
    art.add_figure(f"fig7_{n}_designs_{load}", figures.response_grid,
                   (panels, t, T_SHOW, f"Bryson / Boudarel / multistage, {load} load"),
                   f"Fig. 7.{n}: the three LQR designs at {load} load",
                   "pipeline.control.simulate.simulate_linear")

run.add_pole_map("poles_designs", {f"{name}, {load}": designs[(load, name)].A_cl
                                   for load in LOADS for name in DESIGNS},
                 "Bryson, Boudarel and multistage loops per load",
                 "Pole map of the three §7.2 designs at each load: the loops §7.3 switches "
                 "between")
prelim = pd.DataFrame([{"load": load, "design": name, "output": out,
                        **single[(load, name, out)].metrics}
                       for load in LOADS for name in DESIGNS for out in EXPERIMENTS])
for r in prelim.itertuples():
    table = f"7.{1 + LOADS.index(r.load)}"
    for q in ("Mp", "Ts2"):
        ledger.not_printed(f"T{table}/{r.design}/{r.output}/{q}",
                        f"Ch. 7, Table {table} (cells lost in the text)", q, getattr(r, q))
art.add_table("mp_ts_7_1-7_3", prelim, "Tables 7.1–7.3: Mp and Ts of each design alone",
              "pipeline.control.metrics")
choice = choose_pair(prelim, by=("load",))
choice["thesis"] = choice["load"].map(THESIS_PAIRS)
art.add_table("pair_7_4", choice, "Table 7.4 derived from our Tables 7.1–7.3: the design "
              "with the smallest mean |Mp| (K1) and, of the others, the one with the "
              "smallest mean Ts2 (K2); `thesis` is the pair the text names",
              "pipeline.study.selection.choose_pair")

# %% [markdown]
# ## §7.3 — the six printed switching matrices

# %%
switching = {}
for case, (load, k1, k2) in CASES.items():
    for out in EXPERIMENTS:
        C = models[load].output_row(out)
        switching[(case, out)] = switching_matrix(designs[(load, k1)].A_cl,
                                                  designs[(load, k2)].A_cl, C)[0]
# Evidence only: the same matrices computed from the gains as printed (4 decimals).
printed_loops = {(e["load"], e["design"]): design_loop(
                     models[e["load"]], INPUT, Gain([[parse_printed(v)[0] for v in e["printed"]]]))
                 for e in run.printed_list("gains")}
from_printed_counts = []
for entry in run.printed_list("switching_matrices"):
    case = PRINTED_CASE[entry["case"]]
    load, k1, k2 = CASES[case]
    from_printed = switching_matrix(printed_loops[(load, k1)].A_cl,
                                    printed_loops[(load, k2)].A_cl,
                                    models[load].output_row(entry["output"]))[0]
    ledger.compare_matrix(entry, switching[(case, entry["output"])],
                       f"S({entry['output']}) case {case}",
                       alternatives=[("from the printed gains", from_printed)])
    from_printed_counts.append({"item": entry["id"], "ours": count_reproduced(
        entry, switching[(case, entry["output"])])["reproduced"],
        "from the printed gains": count_reproduced(entry, from_printed)["reproduced"],
        "of": 16})
art.add_table("S_from_printed_gains", pd.DataFrame(from_printed_counts),
              "§7.3 switching matrices: printed entries reproduced by ours and by the same "
              "computation from the gains as printed (4 decimals)",
              "pipeline.control.switching.switching_matrix")
# Which pair did the thesis use? Count the printed entries each candidate reproduces.
candidates = {1: [("bryson / multistage", "light", "multistage"),
                  ("bryson / boudarel", "light", "boudarel")],
              2: [("bryson / boudarel", "normal", "boudarel"),
                  ("bryson / multistage", "normal", "multistage")],
              3: [("bryson / multistage", "heavy", "multistage"),
                  ("bryson / boudarel", "heavy", "boudarel")]}
evidence = []
for entry in run.printed_list("switching_matrices"):
    for label, load, k2 in candidates[entry["case"]]:
        C = models[load].output_row(entry["output"])
        for source, loops in (("our gains", designs), ("printed gains", printed_loops)):
            S = switching_matrix(loops[(load, "bryson")].A_cl, loops[(load, k2)].A_cl, C)[0]
            evidence.append({"matrix": entry["id"], "pair": label, "gains": source,
                             **count_reproduced(entry, S)})
art.add_table("switching_pair_evidence", pd.DataFrame(evidence),
              "Printed S entries reproduced by each candidate pair (A1 = Bryson), from our "
              "gains and from the printed gains", "pipeline.control.switching.switching_matrix")
# Cases I and III do not reproduce, even from the printed gains. Search wider: every ordered
# pair of printed gains (any design, any load) closed around each load's plant, either
# output row, and two conventions for T0 (ours, A1ᵀT0 + T0A1 = −CᵀC, and MATLAB's
# lyap(A1, CᵀC), A1T0 + T0A1ᵀ = −CᵀC, a common slip). The best 5 per printed matrix are kept.
def switching_conventions(A1, A2, C):
    T_ours = output_gramian(A1, C)
    T_lyap = output_gramian(A1.T, C)        # the transposed equation
    return {"ours": -(A2.T @ T_ours + T_ours @ A2 + C.T @ C),
            "lyap(A1, C'C)": -(A2.T @ T_lyap + T_lyap @ A2 + C.T @ C),
            "sign flipped": A2.T @ T_ours + T_ours @ A2 + C.T @ C}


gain_keys = sorted(printed_loops)
search = []
for entry in run.printed_list("switching_matrices"):
    found = []
    for plant in LOADS:
        B = models[plant].input_column(INPUT)
        for g1 in gain_keys:
            A1 = models[plant].A - B @ printed_loops[g1].K
            if not np.all(np.linalg.eigvals(A1).real < 0):
                continue
            for g2 in gain_keys:
                if g2 == g1:
                    continue
                A2 = models[plant].A - B @ printed_loops[g2].K
                for out in EXPERIMENTS:
                    for conv, S in switching_conventions(A1, A2, models[plant].output_row(out)).items():
                        found.append({"matrix": entry["id"], "plant": plant,
                                      "A1 gain": "/".join(g1), "A2 gain": "/".join(g2),
                                      "output": out, "T0 convention": conv,
                                      **count_reproduced(entry, (S + S.T) / 2)})
    found.sort(key=lambda r: (-r["reproduced"], r["worst diff/tol"]))
    search.extend(found[:5])
art.add_table("switching_search_7_3", pd.DataFrame(search),
              "Printed S of §7.3 against every ordered pair of printed gains on every load's "
              "plant, both output rows, three T0 conventions: the best 5 per matrix",
              "pipeline.control.switching.output_gramian")

# What gain change does each printed S imply? With A2 = A1 − BΔK, S = T0BΔK + ΔKᵀBᵀT0
# (rank 2): least squares over the 16 printed entries gives ΔK, and the residual says
# whether the print has Algorithm II's structure with that master.
implied_rows = []
for entry in run.printed_list("switching_matrices"):
    load = entry["load"]
    P = [[parse_printed(v)[0] for v in r] for r in entry["printed"]]
    tol = [[parse_printed(v)[1] for v in r] for r in entry["printed"]]
    for master, weighting in ((m, w) for m in DESIGNS for w in ("printed precision", "none")):
        A1 = printed_loops[(load, master)].A_cl
        fit = implied.implied_gain_change(P, output_gramian(A1, models[load].output_row(
            entry["output"])), models[load].input_column(INPUT),
            tol if weighting == "printed precision" else None)
        K2 = printed_loops[(load, master)].K[0] + fit.dK[0]
        nearest = min(((name, float(np.abs(K2 - printed_loops[(load, name)].K[0]).max()))
                       for name in DESIGNS if name != master), key=lambda r: r[1])
        implied_rows.append({"matrix": entry["id"], "load": load, "A1 (printed gain)": master,
                             "weights": weighting,
                             **{f"K2 k{j + 1}": v for j, v in enumerate(K2)},
                             "residual": fit.residual,
                             **count_reproduced(entry, fit.fitted),
                             "nearest printed K2": nearest[0],
                             "max |K2 - nearest|": nearest[1]})
implied_table = pd.DataFrame(implied_rows)

# In-sample fits (issue 21): where the alternate gain fitted to a printed S (with the case's
# own printed master) reproduces all but at most one of its 16 entries, the entries it
# reproduces are an in-sample fit — four parameters fitted to these very numbers, no
# printed gain to confirm them. A poorer fit (Case I S(dd): 11 of 16) explains nothing.
for entry in run.printed_list("switching_matrices"):
    load, master = entry["load"], CASES[PRINTED_CASE[entry["case"]]][1]
    P = [[parse_printed(v)[0] for v in r] for r in entry["printed"]]
    gram = output_gramian(printed_loops[(load, master)].A_cl,
                          models[load].output_row(entry["output"]))
    fits = [implied.implied_gain_change(P, gram, models[load].input_column(INPUT), w)
            for w in ([[parse_printed(v)[1] for v in r] for r in entry["printed"]], None)]
    best = max(fits, key=lambda f: count_reproduced(entry, f.fitted)["reproduced"])
    hits = [f"[{i + 1},{j + 1}]" for i in range(4) for j in range(4)
            if row("", "", "", entry["printed"][i][j], float(best.fitted[i, j]))["verdict"]
            == "reproduced"]
    if len(hits) >= 15:
        ledger.evidence(entry["id"], "in-sample fit",
                        f"implied_gain_change: an alternate gain fitted to this printed S with "
                        f"the printed {master} master reproduces {len(hits)} of 16 entries "
                        "(table implied_alternate_gain_7_3); no printed gain confirms it",
                        entries=hits)
art.add_table("implied_alternate_gain_7_3", implied_table,
              "The alternate gain K2 each printed S implies for a given master A1 (printed "
              "gain at the case's load): ΔK by least squares on S = T0BΔK + ΔKᵀBᵀT0, each "
              "entry weighted by 1/its printed precision or unweighted; "
              "'reproduced' counts the printed entries the fitted S reproduces",
              "pipeline.replication.implied.implied_gain_change")

art.add_table("switching_matrices_7_3", pd.DataFrame(
    [{"case": case, "output": out, "row": i + 1,
      **{f"c{j + 1}": S[i, j] for j in range(S.shape[1])}}
     for (case, out), S in switching.items() for i in range(S.shape[0])]),
    "§7.3: S(Δδ), S(Δω) per case (A1 = Bryson loop)", "pipeline.control.switching.switching_matrix")
art.record_design("§7.2 gains (u = −Kx)",
                  {f"{name} · {load}": d.K for (load, name), d in designs.items()}, STATES)
art.record_design("§7.3 switching matrices (A1 = Bryson loop)", {
    f"case {case} ({CASES[case][0]}: {CASES[case][1]} / {CASES[case][2]}) · S({out})": S
    for (case, out), S in switching.items()}, STATES)

# %% [markdown]
# ## Figs 7.8–7.13, Tables 7.5–7.13 — switching between the two designs

# %%
switched = switched_responses({
    (f"case{case}", out): (designs[(load, k1)].A_cl, designs[(load, k2)].A_cl,
                          switching[(case, out)], models[load].output_row(out), x0, T_END)
    for case, (load, k1, k2) in CASES.items() for out, x0 in EXPERIMENTS.items()})
for (case, out), resp in switched.items():
    load, k1, k2 = CASES[case[4:]]
    art.record_switched(f"/switched/{case}/{out}", resp,
                        {f"{k1} (K1)": single[(load, k1, out)],
                         f"{k2} (K2)": single[(load, k2, out)]},
                        ("switched", f"case {case[4:]} · {out}"), STATES,
                        S=switching[(case[4:], out)], window=T_SHOW)
for n, (case, (load, k1, k2)) in zip((8, 9, 10, 10), CASES.items()):
    panels = [(f"{out[2:]} experiment", out,
               {f"{k1} (K1)": single[(load, k1, out)].y,
                f"{k2} (K2)": single[(load, k2, out)].y,
                "Switch": switched[(f"case{case}", out)].y}) for out in EXPERIMENTS]
    art.add_figure(f"fig7_{n}_case{case}", figures.response_grid,
                   (panels, t, T_SHOW, f"Case {case}: {load} load, {k1} / {k2}"),
                   f"Fig. 7.{n}: case {case} — K1, K2 alone and switched",
                   "pipeline.control.simulate.simulate_switched")
    sig = [(f"{out[2:]} experiment", switched[(f"case{case}", out)].run.sigma(t))
           for out in EXPERIMENTS]
    art.add_figure(f"fig7_{n + 3}_sigma_case{case}", figures.sigma_grid,
                   (sig, t, T_SHOW, f"σ(t), case {case}"),
                   f"Fig. 7.{n + 3}: switching signal, case {case} (sliding drawn as 1 + γ)",
                   "pipeline.control.simulate.Run.sigma")

perf = []
for case, (load, k1, k2) in CASES.items():
    for out in EXPERIMENTS:
        for system, resp in ((k1, single[(load, k1, out)]),
                             (k2, single[(load, k2, out)]),
                             ("switch", switched[(f"case{case}", out)])):
            perf.append({"case": case, "output": out, "system": system, **resp.metrics})
            if case == "III-heading":
                continue
            c = ["I", "II", "III"].index(case)
            mt = f"7.{5 + 2 * c + (out == 'd_omega')}"
            for q in ("Mp", "Ts2"):
                ledger.not_printed(f"T{mt}/{system}/{q}", f"Ch. 7, Table {mt} (cells lost)", q,
                                resp.metrics[q])
            ledger.not_printed(f"T7.{11 + c}/{out}/{system}/J",
                            f"Ch. 7, Table 7.{11 + c} (cells lost)", "J", resp.metrics["J"])
art.add_table("mp_ts_j_7_5-7_13", pd.DataFrame(perf),
              "Tables 7.5–7.13: Mp, Ts and J = ∫₀^T y² dt, designs alone and switched",
              "pipeline.control.metrics, pipeline.control.simulate")
run.add_switching_events(switched)

# %% [markdown]
# ## How far from optimal — certified lower bound and better laws

# %%
from pipeline.replication.optimality import add_optimality_section

optimality = add_optimality_section(art, [
    ({"case": case, "output": out}, designs[(load, k1)].A_cl, designs[(load, k2)].A_cl,
     models[load].output_row(out), x0)
    for case, (load, k1, k2) in CASES.items() for out, x0 in EXPERIMENTS.items()],
    T_END, "switched experiments of chapter 7 (cases × Δδ, Δω)")


# %%
comparison = run.finish()
