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
# # Chapter 6 — switching between operating points (light, normal, heavy load)
#
# For each UPFC input (mB, δB, mE, δE) one LQR gain per load (Bryson: Q = I, R = 1 —
# ch. 7 §7.1 says chapter 6 uses a "single LQR (Bryson Approach)"). Each scenario switches
# between the closed loops of two loads with Algorithm II: A1 = A_α − B_α k_α (master),
# A2 = A_β − B_β k_β, σ = 1 if xᵀSx ≤ 0 else 2 (§6.3: Scenario 1 α = light, β = normal;
# 2: normal/heavy; 3: light/heavy). The printed S1…S6 confirm which loop is the master:
# computed with A1 = the first-named load they agree to 4 digits.
#
# Initial states: chapter 6 does not print them; we use the only ones the thesis states
# (§4.4–4.6): x(0) = [1 0 0 0]' for the Δδ experiments (output Δδ, S1/S3/S5) and
# x(0) = [0 1 0 0]' for the Δω experiments (output Δω, S2/S4/S6).

# %%
import pandas as pd

from pipeline.present import figures
from pipeline.replication.chapter import ChapterRun
from pipeline.errors import DataError
from pipeline.study import Lqr, design_loop, single_response, switched_responses
from pipeline.control.switching import switching_matrix

run = ChapterRun("chapter6", "Chapter 6 — switching between operating points",
                 model_file="data/models/chapter6.toml",
                 printed_file="data/thesis/chapter6.toml", script="chapters/chapter6.py")
ledger, art = run.ledger, run.artifacts

LOADS = ["light", "normal", "heavy"]
INPUTS = ["mB", "deltaB", "mE", "deltaE"]
RULE = "bryson"                      # Q = I, R = 1
EXPERIMENTS = {"d_delta": [1.0, 0.0, 0.0, 0.0], "d_omega": [0.0, 1.0, 0.0, 0.0]}
SCENARIOS = {1: ("light", "normal"), 2: ("normal", "heavy"), 3: ("light", "heavy")}
S_NAMES = {(1, "d_delta"): "S1", (1, "d_omega"): "S2", (2, "d_delta"): "S3",
           (2, "d_omega"): "S4", (3, "d_delta"): "S5", (3, "d_omega"): "S6"}
GAIN_TABLES = {"mB": "6.4", "deltaB": "6.5", "mE": "6.6", "deltaE": "6.7"}
T_END = 30.0                         # s, horizon of every run (J is ∫₀^T y² dt)
T_SHOW = 10.0                        # s shown in the figures
models = dict(zip(LOADS, run.need(LOADS)))
STATES = list(models["light"].states)

art.report.text(__doc__ or "")
art.report.text(
    "**Set-up.** Models: `data/models/chapter6.toml` (Ch. 6 §6.2). Design: LQR with "
    "Q = I, R = 1 per load and input. Switching: Algorithm II, σ = 1 where xᵀSx ≤ 0. "
    "Scenarios 1–3 switch light/normal, normal/heavy, light/heavy, the first-named load's "
    "loop being the master A1. Δδ experiments start from x(0) = [1 0 0 0]' with output Δδ "
    "(S1, S3, S5); Δω experiments from x(0) = [0 1 0 0]' with output Δω (S2, S4, S6) — "
    "chapter 6 prints no initial state, these are the ones §4.4 states. Horizon "
    f"T = {T_END:g} s; figures show the first {T_SHOW:g} s. Captions of Tables 6.8–6.13 "
    "are lost: we take 6.8–6.11 as Mp/Ts per input (mB, δB, mE, δE) and 6.12/6.13 as J "
    "for Δδ/Δω; Figs 6.8–6.19 as σ(t) for scenario 1–3 × input (scenario-major).")

# %% [markdown]
# ## Tables 6.4–6.7 — LQR gains per load and input

# %%
designs = {(load, inp): design_loop(models[load], inp, Lqr(RULE))
           for load in LOADS for inp in INPUTS}
for entry in run.printed_list("gains"):
    d = designs[(entry["load"], entry["input"])]
    ledger.compare_vector(entry["id"], entry["location"], f"k ({entry['load']}, {entry['input']})",
                       entry["printed"], d.K[0])
gains = pd.DataFrame([{"table": GAIN_TABLES[inp], "input": inp, "load": load,
                       **{f"k{j + 1}": d.K[0, j] for j in range(d.K.shape[1])}}
                      for (load, inp), d in designs.items()])
art.add_table("gains_6_4-6_7", gains, "Tables 6.4–6.7: LQR gains (u = −kx, Q = I, R = 1)",
              "pipeline.control.design.lqr_gain")

# %% [markdown]
# ## S1…S6 — switching matrices of the three scenarios

# %%
switching = {}
for sc, (a, b) in SCENARIOS.items():
    for inp in INPUTS:
        for out in EXPERIMENTS:
            C = models[a].output_row(out)
            S, T0 = switching_matrix(designs[(a, inp)].A_cl, designs[(b, inp)].A_cl, C)
            switching[(sc, inp, out)] = S
by_id = {f"{S_NAMES[(sc, out)]}/{inp}": S for (sc, inp, out), S in switching.items()}
for entry in run.printed_list("switching_matrices"):
    if entry["id"] not in by_id:
        raise DataError(run.printed_file, entry["id"], "no such switching matrix in chapter 6")
    ledger.compare_matrix(entry, by_id[entry["id"]], f"{entry['id'].split('/')[0]} entry")
s_table = pd.DataFrame([{"matrix": f"{S_NAMES[(sc, out)]}", "scenario": sc, "input": inp,
                         "output": out, "row": i + 1,
                         **{f"c{j + 1}": S[i, j] for j in range(S.shape[1])}}
                        for (sc, inp, out), S in switching.items() for i in range(S.shape[0])])
art.add_table("switching_matrices_S1-S6", s_table,
              "S1…S6: S = −(A2ᵀT0 + T0A2 + CᵀC), A1ᵀT0 + T0A1 = −CᵀC",
              "pipeline.control.switching.switching_matrix")
art.record_design("LQR gains k (u = −kx, Q = I, R = 1)",
                  {f"{load} · {inp}": d.K for (load, inp), d in designs.items()}, STATES)
for pair in (INPUTS[:2], INPUTS[2:]):
    run.add_pole_map(f"poles_{'_'.join(pair)}", {f"{inp}, {load}": designs[(load, inp)].A_cl
                                                 for inp in pair for load in LOADS},
                     f"LQR loops of {' and '.join(pair)} per load",
                     f"Pole map of the LQR loops (Q = I, R = 1) of {' and '.join(pair)} at each "
                     "load: the loops the scenarios switch between")
art.record_design("Switching matrices S1…S6 (Algorithm II)", {
    f"{S_NAMES[(sc, out)]}: scenario {sc} ({SCENARIOS[sc][0]} / {SCENARIOS[sc][1]}), {inp}, "
    f"output {out}": S for (sc, inp, out), S in switching.items()}, STATES)

# %% [markdown]
# ## Figs 6.2–6.4 — individual loads; Figs 6.5–6.7 — switched scenarios

# %%
single = {}
for load in LOADS:
    for inp in INPUTS:
        for out, x0 in EXPERIMENTS.items():
            key = (load, inp, out)
            single[key] = single_response(key, designs[(load, inp)].A_cl,
                                          models[load].output_row(out), x0, T_END)
            art.record_output(f"/individual/{load}/{out}", inp, single[key], "loads alone",
                              f"{load} load · {out}", T_SHOW)
switched = switched_responses({
    (f"scenario{sc}", inp, out): (designs[(a, inp)].A_cl, designs[(b, inp)].A_cl,
                                  switching[(sc, inp, out)], models[a].output_row(out), x0, T_END)
    for sc, (a, b) in SCENARIOS.items() for inp in INPUTS for out, x0 in EXPERIMENTS.items()})
for (scenario, inp, out), resp in switched.items():
    sc = int(scenario[-1])
    art.record_switched(f"/switched/{scenario}/{inp}/{out}", resp,
                        {f"{load} (A{i + 1})": single[(load, inp, out)]
                         for i, load in enumerate(SCENARIOS[sc])},
                        (f"scenario {sc}", f"{inp} · {out}"), STATES,
                        S=switching[(sc, inp, out)], window=T_SHOW)

for n, load in zip((2, 3, 4), LOADS):
    panels = [(f"{out[2:]} experiment", out,
               {inp: single[(load, inp, out)].y for inp in INPUTS}) for out in EXPERIMENTS]
    art.add_figure(f"fig6_{n}_{load}", figures.response_grid,
                   (panels, single[(load, "mB", "d_delta")].t, T_SHOW,
                    f"{load} load, LQR per input"),
                   f"Fig. 6.{n}: Δδ and Δω responses at {load} load for each UPFC input",
                   "pipeline.control.simulate.simulate_linear")
for n, (sc, (a, b)) in zip((5, 6, 7), SCENARIOS.items()):
    panels = [(f"{inp}", out, {f"{a} (A1)": single[(a, inp, out)].y,
                               f"{b} (A2)": single[(b, inp, out)].y,
                               "Switch": switched[(f"scenario{sc}", inp, out)].y})
              for inp in INPUTS for out in EXPERIMENTS]
    art.add_figure(f"fig6_{n}_scenario{sc}", figures.response_grid,
                   (panels, single[(a, "mB", "d_delta")].t, T_SHOW, f"Scenario {sc}: {a} / {b}"),
                   f"Fig. 6.{n}: scenario {sc} ({a}/{b}) — individual loops and the switched loop",
                   "pipeline.control.simulate.simulate_switched")

# %% [markdown]
# ## Figs 6.8–6.19 — switching signals

# %%
n = 8
for sc in SCENARIOS:
    for inp in INPUTS:
        responses = [switched[(f"scenario{sc}", inp, out)] for out in EXPERIMENTS]
        panels = [(f"{out[2:]} experiment", r.run.sigma(r.t))
                  for out, r in zip(EXPERIMENTS, responses)]
        art.add_figure(f"fig6_{n}_sigma_scenario{sc}_{inp}", figures.sigma_grid,
                       (panels, responses[0].t, T_SHOW, f"σ(t), scenario {sc}, {inp}"),
                       f"Fig. 6.{n}: switching signal, scenario {sc}, input {inp} "
                       "(sliding drawn as 1 + γ, the Filippov weight)",
                       "pipeline.control.simulate.Run.sigma")
        n += 1

# %% [markdown]
# ## Tables 6.8–6.13 — Mp, Ts and J (cells lost in the text: ours only)

# %%
systems = [(load, single) for load in LOADS] + \
          [(f"scenario{sc}", switched) for sc in SCENARIOS]
perf = []
for inp_n, inp in enumerate(INPUTS):
    for out in EXPERIMENTS:
        for system, results in systems:
            m = results[(system, inp, out)].metrics
            perf.append({"input": inp, "output": out, "system": system, **m})
            table = f"6.{8 + inp_n}"
            for q in ("Mp", "Ts2"):
                ledger.not_printed(f"T{table}/{inp}/{out}/{system}/{q}",
                                f"Ch. 6, Table {table} (cells lost in the text)", q, m[q])
            jt = "6.12" if out == "d_delta" else "6.13"
            ledger.not_printed(f"T{jt}/{inp}/{system}/J", f"Ch. 6, Table {jt} (cells lost)",
                            "J", m["J"])
art.add_table("mp_ts_j_6_8-6_13", pd.DataFrame(perf),
              "Tables 6.8–6.13: Mp, Ts (2 %, 5 %) and J = ∫₀^T y² dt",
              "pipeline.control.metrics, pipeline.control.simulate")
run.add_switching_events(switched)

# %% [markdown]
# ## How far from optimal — certified lower bound and better laws

# %%
from pipeline.replication.optimality import add_optimality_section

optimality = add_optimality_section(art, [
    ({"scenario": sc, "input": inp, "output": out}, designs[(a, inp)].A_cl,
     designs[(b, inp)].A_cl, models[a].output_row(out), x0)
    for sc, (a, b) in SCENARIOS.items() for inp in INPUTS for out, x0 in EXPERIMENTS.items()],
    T_END, "switched experiments of chapter 6 (3 scenarios × 4 inputs × Δδ, Δω)")


# %% [markdown]
# ### All three loads at once (light, normal, heavy)

# %%
from pipeline.replication.optimality import n_loop_table

best_pair = optimality.groupby(["input", "output"])["J∞ best"].min()
three = n_loop_table([({"input": inp, "output": out}, [designs[(l, inp)].A_cl for l in LOADS],
                       models["light"].output_row(out), x0)
                      for inp in INPUTS for out, x0 in EXPERIMENTS.items()], LOADS, T_END,
                     pairwise=best_pair.to_dict())
art.report.text(
    "Switching among all three loads' loops at once: the certified bound over every "
    "switching among the three, and min-switching σ = argmin xᵀPᵢx among them, simulated "
    "with σ held over steps of h (the modes exact; the only error is σ's sampling, measured "
    "as the change between h/2 and h/4). Min-switching over three loops is at most "
    f"{100 * three['gap min-switching (all loops)'].max():.1f} % above the three-loop bound; "
    "against the best of any pair's laws and single loops it changes J by "
    f"{100 * three['min-switching vs best before'].min():+.1f} % to "
    f"{100 * three['min-switching vs best before'].max():+.1f} %. The DP law among the "
    "three loops and the Filippov midpoint of every pair is at most "
    f"{100 * three['gap DP law (all loops)'].max():.1f} % above the three-loop bound and "
    f"changes J by {100 * three['DP law vs best before'].min():+.1f} % to "
    f"{100 * three['DP law vs best before'].max():+.1f} % against the best pairwise law.")
art.add_table("optimality_three_loops", three,
              "All three loads' loops: certified bound, each loop, sampled min-switching, "
              "the DP law",
              "pipeline.control.optimality.min_switching_N")

# %%
comparison = run.finish()
