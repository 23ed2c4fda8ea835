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
# # Chapter 4 — switching for PSS, for each UPFC input, and for coordinated PSS + δE
#
# Three studies. §4.2–4.3: an LQR master K1 and a pole-placement alternate K2 for the
# SMIB + PSS model, switched by Algorithm II (Sw1) and Algorithm I (Sw2, Santarelli's
# F1, F2). §4.3: two LQR designs (Q = I with R = 1 and R = 0.01) for each UPFC input,
# switched by Algorithm II. §4.4–4.6: coordinated PSS + δE, LQR master and a `place`
# alternate with an eigenvalue near −10⁴, switched by Algorithm I.

# %%
import numpy as np
import pandas as pd

from pipeline import figures, metrics
from pipeline.chapter import ChapterRun, experiment_name
from pipeline.compare import count_reproduced, parse_printed
from pipeline.design import lqr_gain, place_gain, r_for_pair_real_part
from pipeline.simulate import simulate_fixed_step, simulate_switched
from pipeline.study import Lqr, design_loop, single_response, switched_responses
from pipeline.switching import santarelli_matrix, santarelli_vectors, switching_matrix

run = ChapterRun("chapter4", "Chapter 4 — PSS, UPFC and coordinated PSS + UPFC switching",
                 model_file="data/models/chapter4.toml",
                 printed_file="data/thesis/chapter4.toml", script="chapters/chapter4.py")
ledger, art = run.ledger, run.artifacts
pss, upfc, coord = run.need(["smib_pss", "upfc", "coordinated_pss_deltaE"])
printed = {e["id"]: e for key in ("gains", "vectors", "matrices", "tables")
           for e in run.printed_list(key)}
EXPERIMENTS = {"d_delta": [1.0, 0.0, 0.0, 0.0], "d_omega": [0.0, 1.0, 0.0, 0.0]}
STATES = list(pss.states)
T_END, T_SHOW = 10.0, 5.0
T_UPFC = 40.0                         # s: the §4.3 loops keep a lightly damped mode (−0.1 ± 4.6j)
# §4.2: Q and R of K1 are not printed ("from the existing approach of [44]"); we search
# these weight families for the R that gives the printed damping of the moved pair.
Q_FAMILIES = {"Q = I": [1, 1, 1, 1], "Q = diag(1,1,1,0)": [1, 1, 1, 0],
              "Q = diag(1,1,0,0)": [1, 1, 0, 0], "Q = diag(1,0,0,0)": [1, 0, 0, 0],
              "Q = diag(0,1,0,0)": [0, 1, 0, 0]}
UPFC_INPUTS = ["mE", "deltaE", "mB", "deltaB"]
UPFC_R = {"K1": 1.0, "K2": 0.01}
FIXED_STEPS = (1e-3, 1e-4)            # Simulink-like runs beside the exact one
SLIDING_RTOLS = (1e-10, 1e-11, 1e-12)  # sensitivity check of the switched PSS runs


def values(entry, key="printed"):
    """A printed vector as floats (for targets the thesis states, e.g. pole lists)."""
    return np.array([parse_printed(v)[0] for v in entry[key]])


art.report.text(
    "**Set-up.** Models: `data/models/chapter4.toml`. Δδ experiments from x(0) = [1 0 0 0]' "
    "with output Δδ, Δω experiments from x(0) = [0 1 0 0]' with output Δω (the initial "
    "states §4.4 states). §4.3's responses 'after the fault at 1 seconds' are drawn from "
    "t = 1 s with the same unit Δω deviation there (the size of the fault is not printed). "
    f"Horizon T = {T_END:g} s ({T_UPFC:g} s for §4.3). Algorithm I uses F1, F2 on the physical state x — the "
    "reading under which the printed Table 4.8/4.9 J values come out.")

# %% [markdown]
# ## §4.2 — PSS: K1 (LQR, weights searched), K2 (place), F1/F2, S

# %%
B_pss = pss.input_column("PSS")
pair = values(printed["4.2/A1/eig_moved"]) + 1j * values(printed["4.2/A1/eig_moved"], "imag")
target = values(printed["4.2/A2/eig_targets"])
P_printed = printed["4.2/P"]
search = []
for name, q in Q_FAMILIES.items():
    Q = np.diag(np.array(q, float))
    R = r_for_pair_real_part(pss.A, B_pss, Q, pair[0].real)
    if R is None:
        search.append({"weights": name, "R": np.nan})
        continue
    K, P, E = lqr_gain(pss.A, B_pss, Q, np.atleast_2d(R))
    kept = np.sort(E[np.abs(E.imag) < 1e-9].real)
    K2 = place_gain(pss.A, B_pss, np.concatenate([kept, target]))
    score = count_reproduced(P_printed, P)
    k2_score = count_reproduced({"printed": [printed["4.2/K2"]["printed"]]}, K2)
    search.append({"weights": name, "R": R, "pair_imag": E.imag.max(),
                   "kept_1": kept[0], "kept_2": kept[1],
                   "P_reproduced": score["reproduced"], "P_worst": score["worst diff/tol"],
                   "K2_reproduced": k2_score["reproduced"], "K2_worst": k2_score["worst diff/tol"],
                   "_K": K, "_P": P, "_E": E, "_K2": K2})
search_df = pd.DataFrame(search)
best = search_df.sort_values(["P_reproduced", "P_worst"], ascending=[False, True]).iloc[0]
art.add_table("pss_weight_search", search_df.drop(columns=["_K", "_P", "_E", "_K2"]),
              "§4.2: weight families for K1 — R puts the oscillatory pair at the printed real "
              "part; how many printed P and K2 entries each reproduces (the best P is used)",
              "pipeline.design.r_for_pair_real_part")
K1_pss, K2_pss = best["_K"], best["_K2"]
A1_pss, A2_pss = pss.A - B_pss @ K1_pss, pss.A - B_pss @ K2_pss
art.report.text(f"**§4.2 K1.** Weights used: {best['weights']}, R = {best['R']:.6g} "
                "(the family whose Riccati matrix matches the printed P best; no family "
                "reproduces every printed entry — see the search table).")
ledger.compare_matrix(P_printed, best["_P"], f"P ({best['weights']})")
ledger.compare_vector("4.2/A1/eig_moved/imag", printed["4.2/A1/eig_moved"]["location"],
                   "imag of the moved pair", printed["4.2/A1/eig_moved"]["imag"][:1],
                   [best["_E"].imag.max()])
ledger.compare_vector("4.2/K2", printed["4.2/K2"]["location"], "K2 = place",
                   printed["4.2/K2"]["printed"], K2_pss[0])
F1, F2 = santarelli_vectors(A2_pss)
for name, ours in (("4.2/F1", F1), ("4.2/F2", F2)):
    ledger.compare_vector(name, printed[name]["location"], name[4:], printed[name]["printed"], ours)
S_pss = {out: switching_matrix(A1_pss, A2_pss, pss.output_row(out))[0] for out in EXPERIMENTS}
for name, out in (("4.2/S_dd", "d_delta"), ("4.2/S_dw", "d_omega")):
    ledger.compare_matrix(printed[name], S_pss[out], f"S({out})")
M_pss = santarelli_matrix(F1, F2)

# %% [markdown]
# ## Figs 4.4–4.7, Table 4.1 — K1, K2, Sw1 (Algorithm II), Sw2 (Algorithm I)

# %%
pss_runs = {}
for out, x0 in EXPERIMENTS.items():
    C = pss.output_row(out)
    pss_runs[("K1", out)] = single_response(("pss", "K1", out), A1_pss, C, x0, T_END)
    pss_runs[("K2", out)] = single_response(("pss", "K2", out), A2_pss, C, x0, 3.0)
LAWS = {"Sw1": S_pss, "Sw2": {out: M_pss for out in EXPERIMENTS}}   # Alg. II, Alg. I
pss_runs.update(switched_responses({
    (law, out): (A1_pss, A2_pss, rule[out], pss.output_row(out), x0, T_END)
    for law, rule in LAWS.items() for out, x0 in EXPERIMENTS.items()}))
for (law, out), resp in pss_runs.items():
    if law in LAWS:       # K2 alone is unstable: its run (and curve) stops at 3 s
        art.record_switched(f"/pss/{law}/{out}", resp,
                            {k: pss_runs[(k, out)] for k in ("K1", "K2")},
                            ("PSS", f"{law} · {out}"), STATES, S=LAWS[law][out], window=T_SHOW)
art.record_design("§4.2 PSS: K1 (LQR), K2 (place)", {"K1": K1_pss, "K2": K2_pss}, STATES)
art.record_design("§4.2 PSS: F1, F2 (Algorithm I, ascending powers of s)", {"F1": F1, "F2": F2},
                  ["s⁰", "s¹", "s²", "s³"])
art.record_design("§4.2 PSS: switching matrices", {
    **{f"S({out}), Algorithm II (Sw1)": S_pss[out] for out in EXPERIMENTS},
    "M = −sym(F1ᵀF2), Algorithm I (Sw2)": M_pss}, STATES)
# How far J of each switched PSS run moves when only the sliding tolerance changes: the
# alternate loop has an eigenvalue at +1, and the switched motion can amplify rounding.
robust = []
for law, rule in LAWS.items():
    for out, x0 in EXPERIMENTS.items():
        for rtol in SLIDING_RTOLS:
            r = simulate_switched(A1_pss, A2_pss, rule[out], pss.output_row(out), x0, T_END,
                                  sliding_rtol=rtol)
            robust.append({"law": law, "output": out, "sliding_rtol": rtol, "J": r.J,
                           "switches": r.n_switches})
robust = pd.DataFrame(robust)
robust["J spread over tolerances"] = robust.groupby(["law", "output"])["J"].transform(
    lambda j: (j.max() - j.min()) / j.min())
art.add_table("pss_switched_sensitivity", robust, "§4.2: J of the switched PSS runs for three "
              "sliding tolerances — a large spread means the switched motion amplifies "
              "rounding (its Mp, Ts and J are then not robust numbers)",
              "pipeline.simulate.simulate_switched")
t = pss_runs[("K1", "d_delta")].t
art.add_figure("fig4_4_pss", figures.response_grid,
               ([(f"{out[2:]} experiment", out, {lab: pss_runs[(lab, out)].y
                                                 for lab in ("K1", "Sw1", "Sw2")})
                 for out in EXPERIMENTS], t, T_SHOW, "PSS: LQR K1, Sw1 (Alg. II), Sw2 (Alg. I)"),
               "Fig. 4.4: Δδ and Δω for K1 and both switching laws",
               "pipeline.simulate.simulate_switched")
art.add_figure("fig4_5_pss_place", figures.response_grid,
               ([(f"{out[2:]} experiment", out, {"K2 (place, unstable)": pss_runs[("K2", out)].y})
                 for out in EXPERIMENTS], pss_runs[("K2", "d_delta")].t, 3.0, "PSS: K2 alone"),
               "Fig. 4.5: the pole-placement loop alone (eigenvalue +1: unstable)",
               "pipeline.simulate.simulate_linear")
for n, out in ((6, "d_delta"), (7, "d_omega")):
    art.add_figure(f"fig4_{n}_pss_sigma_{out}", figures.sigma_grid,
                   ([(f"{law} {out[2:]}", pss_runs[(law, out)].run.sigma(t))
                     for law in ("Sw1", "Sw2")], t, T_SHOW, f"σ(t), {out[2:]} experiment"),
                   f"Fig. 4.{n}: switching signals of Sw1 and Sw2, {out[2:]} experiment",
                   "pipeline.simulate.Run.sigma")
for key in ("K1", "Sw1", "Sw2"):
    for out in EXPERIMENTS:
        for q in ("Mp", "Ts2"):
            ledger.not_printed(f"T4.1/{key}/{out}/{q}", "Ch. 4, Table 4.1 (cells lost)", q,
                            pss_runs[(key, out)].metrics[q])

# %% [markdown]
# ## §4.3 — UPFC: K1 (R = 1), K2 (R = 0.01) per input, Algorithm II

# %%
upfc_designs = {(inp, k): design_loop(upfc, inp, Lqr("custom", np.eye(4), np.atleast_2d(r)), k)
                for inp in UPFC_INPUTS for k, r in UPFC_R.items()}
for (inp, k), d in upfc_designs.items():
    e = printed[f"4.3/{inp}/{k}"]
    ledger.compare_vector(e["id"], e["location"], f"{k} ({inp})", e["printed"], d.K[0])
upfc_S, which_output = {}, []
for inp in UPFC_INPUTS:
    A1, A2 = upfc_designs[(inp, "K1")].A_cl, upfc_designs[(inp, "K2")].A_cl
    for out in EXPERIMENTS:
        upfc_S[(inp, out)] = switching_matrix(A1, A2, upfc.output_row(out))[0]
        which_output.append({"matrix": f"4.3/S/{inp}", "output": out,
                             **count_reproduced(printed[f"4.3/S/{inp}"], upfc_S[(inp, out)])})
which = pd.DataFrame(which_output)
art.add_table("upfc_S_output", which, "§4.3: printed S entries reproduced with C = Δδ and "
              "with C = Δω (the text does not say which output S is for)",
              "pipeline.switching.switching_matrix")
for inp in UPFC_INPUTS:
    rows = which[which.matrix == f"4.3/S/{inp}"]
    out = rows.sort_values(["reproduced", "worst diff/tol"],
                           ascending=[False, True]).iloc[0]["output"]
    ledger.compare_matrix(printed[f"4.3/S/{inp}"], upfc_S[(inp, out)], f"S ({inp}, C = {out})")

upfc_runs = {}
x0 = EXPERIMENTS["d_omega"]
C = upfc.output_row("d_omega")
for inp in UPFC_INPUTS:
    for k in UPFC_R:
        upfc_runs[(inp, k)] = single_response(("upfc", inp, k), upfc_designs[(inp, k)].A_cl,
                                              C, x0, T_UPFC)
upfc_runs.update(switched_responses({
    (inp, "switch"): (upfc_designs[(inp, "K1")].A_cl, upfc_designs[(inp, "K2")].A_cl,
                      upfc_S[(inp, "d_omega")], C, x0, T_UPFC) for inp in UPFC_INPUTS}))
for (inp, k), resp in upfc_runs.items():
    if k == "switch":
        art.record_switched(f"/upfc/{inp}", resp, {c: upfc_runs[(inp, c)] for c in UPFC_R},
                            ("UPFC", f"{inp} · d_omega"), STATES, S=upfc_S[(inp, "d_omega")],
                            window=T_SHOW)
art.record_design("§4.3 UPFC: K1 (R = 1), K2 (R = 0.01)",
                  {f"{k} · {inp}": d.K for (inp, k), d in upfc_designs.items()}, STATES)
art.record_design("§4.3 UPFC: switching matrices of the runs (C = Δω)",
                  {f"S · {inp}": upfc_S[(inp, "d_omega")] for inp in UPFC_INPUTS}, STATES)
t_upfc = upfc_runs[("mE", "K1")].t
t_fault = t_upfc + 1.0               # the disturbance enters at 1 s
for n, pair_inputs in ((10, UPFC_INPUTS[:2]), (11, UPFC_INPUTS[2:])):
    art.add_figure(f"fig4_{n}_upfc", figures.response_grid,
                   ([(inp, "d_omega", {"K1": upfc_runs[(inp, "K1")].y, "K2": upfc_runs[(inp, "K2")].y,
                                       "Switch K1 and K2": upfc_runs[(inp, "switch")].y})
                     for inp in pair_inputs], t_fault, T_SHOW + 1, "UPFC: Δω after the fault at 1 s"),
                   f"Fig. 4.{n}: Δω for K1, K2 and the switched loop ({', '.join(pair_inputs)})",
                   "pipeline.simulate.simulate_switched")
    art.add_figure(f"fig4_{n + 2}_upfc_sigma", figures.sigma_grid,
                   ([(inp, upfc_runs[(inp, "switch")].run.sigma(t_upfc)) for inp in pair_inputs],
                    t_fault, T_SHOW + 1, "σ(t) after the fault"),
                   f"Fig. 4.{n + 2}: switching signals ({', '.join(pair_inputs)})",
                   "pipeline.simulate.Run.sigma")
for inp in UPFC_INPUTS:
    for k in ("K1", "K2", "switch"):
        m = upfc_runs[(inp, k)].metrics
        ledger.not_printed(f"T4.2/{inp}/{k}/Mp", "Ch. 4, Table 4.2 (cells lost)", "Mp", m["Mp"])
        ledger.not_printed(f"T4.3/{inp}/{k}/Ts", "Ch. 4, Table 4.3 (cells lost)", "Ts2", m["Ts2"])
        ledger.not_printed(f"T4.4/{inp}/{k}/J", "Ch. 4, Table 4.4 (cells lost)", "J", m["J"])

# Table 4.5: "J = ∫0^ts |Mp²| dt" of the switched loop. Candidates from our unit
# disturbance; the printed values need the fault size, which the text does not give.
cand = []
for inp in UPFC_INPUTS:
    m = upfc_runs[(inp, "switch")].metrics
    cand.append({"input": inp, "Mp": m["Mp"], "Ts2": m["Ts2"], "Mp^2*Ts2": m["Mp"] ** 2 * m["Ts2"],
                 "printed": parse_printed(printed[f"T4.5/proposed/{inp}"]["printed"])[0]
                 * float(printed[f"T4.5/proposed/{inp}"]["factor"])})
cand = pd.DataFrame(cand)
cand["printed / candidate"] = cand["printed"] / cand["Mp^2*Ts2"]
art.add_table("table4_5_candidates", cand, "Table 4.5: the proposed row read as Mp²·Ts of "
              "the switched Δω response (unit disturbance); if the reading holds, "
              "printed/candidate is the same number (the squared fault size) for every input",
              "pipeline.metrics")
for e in run.printed_list("tables"):
    if e["table"] != "4.5":
        continue
    quoted = not e["id"].startswith("T4.5/proposed")
    note = ("quoted literature value (" + e["row"] + "), not a result of the thesis"
            if quoted else "the fault size is not printed: see table4_5_candidates")
    ledger.add(ledger.cell_row(e, None, note))

# %% [markdown]
# ## §4.4–4.6 — coordinated PSS + δE: KPSS, KUPFC, Kβ, K1, K2, F1/F2, Tables 4.8–4.9

# %%
kpss = design_loop(coord, "PSS", Lqr("custom", np.eye(4), np.eye(1)), "KPSS")
kupfc = design_loop(coord, "deltaE", Lqr("custom", np.eye(4), np.eye(1)), "KUPFC")
K1c, Pc, Ec = lqr_gain(coord.A, coord.B, np.eye(4), np.eye(2))
for name, ours in (("4.5/KPSS", kpss.K[0]), ("4.5/KUPFC", kupfc.K[0])):
    ledger.compare_vector(name, printed[name]["location"], name[4:], printed[name]["printed"], ours)
for name, ours in (("4.5/Kbeta", K1c), ("4.6/K1", K1c), ("4.6/P", Pc)):
    ledger.compare_matrix(printed[name], ours, name[4:])
lam = printed["4.6/A1/lambda"]
order = np.lexsort((-Ec.imag, -np.abs(Ec)))   # printed from the fastest, +imag first
ledger.compare_vector("4.6/A1/lambda/real", lam["location"], "eig(A1) real", lam["printed"],
                   Ec[order].real)
ledger.compare_vector("4.6/A1/lambda/imag", lam["location"], "eig(A1) imag", lam["imag"],
                   Ec[order].imag)
poles = values(printed["4.6/place_poles"])
K2c = place_gain(coord.A, coord.B, poles)
ledger.compare_matrix(printed["4.6/K2"], K2c, "K2 = place (multi-input: not unique)")
A1c, A2c = coord.A - coord.B @ K1c, coord.A - coord.B @ K2c
F1c, F2c = santarelli_vectors(A2c)
for name, ours in (("4.6/F1", F1c), ("4.6/F2", F2c)):
    ledger.compare_vector(name, printed[name]["location"], name[4:], printed[name]["printed"], ours)
Mc = santarelli_matrix(F1c, F2c)

coord_runs = {}
for out, x0 in EXPERIMENTS.items():
    coord_runs[("K1", out)] = single_response(("coord", "K1", out), A1c, coord.output_row(out),
                                              x0, T_END)
coord_runs.update(switched_responses({("switch", out): (A1c, A2c, Mc, coord.output_row(out), x0, T_END)
                                    for out, x0 in EXPERIMENTS.items()}))
for (k, out), resp in coord_runs.items():
    if k == "switch":     # K2 alone (eigenvalue +1) only for the recording, 3 s as in §4.2
        alone = single_response(("coord", "K2", out), A2c, coord.output_row(out),
                                EXPERIMENTS[out], 3.0)
        art.record_switched(f"/coordinated/{out}", resp,
                            {"K1": coord_runs[("K1", out)], "K2": alone},
                            ("coordinated", f"Alg. I · {out}"), STATES, S=Mc, window=3.0)
art.record_design("§4.4–4.6 coordinated PSS + δE: gains", {
    "KPSS": kpss.K, "KUPFC": kupfc.K, "K1 · PSS": K1c[0], "K1 · δE": K1c[1],
    "K2 · PSS": K2c[0], "K2 · δE": K2c[1]}, STATES)
art.record_design("§4.6 F1, F2 (ascending powers of s)", {"F1": F1c, "F2": F2c},
                  ["s⁰", "s¹", "s²", "s³"])
art.record_design("§4.6 M = −sym(F1ᵀF2) (Algorithm I)", {"M": Mc}, STATES)
art.add_figure("fig4_14_coordinated", figures.response_grid,
               ([(f"{out[2:]} experiment", out, {"K1 (LQR)": coord_runs[("K1", out)].y,
                                                 "Switch (Alg. I)": coord_runs[("switch", out)].y})
                 for out in EXPERIMENTS], t, 3.0, "Coordinated PSS + δE"),
               "Figs 4.14–4.15: Δδ and Δω, LQR K1 and the Algorithm I switched loop",
               "pipeline.simulate.simulate_switched")
art.add_figure("fig4_16_coordinated_sigma", figures.sigma_grid,
               ([(f"{out[2:]} experiment", coord_runs[("switch", out)].run.sigma(t))
                 for out in EXPERIMENTS], t, 3.0, "σ(t), coordinated"),
               "Fig. 4.16: switching signals of the coordinated switched loop",
               "pipeline.simulate.Run.sigma")

fixed_runs = {(out, h): simulate_fixed_step(A1c, A2c, Mc, coord.output_row(out), x0, T_END, h)
              for out, x0 in EXPERIMENTS.items() for h in FIXED_STEPS}
ROW_OF = {"K1": "K1", "Switch K1 / K2": "switch"}
QUANTITY = {"Mp": "Mp", "Ts": "Ts2", "J": "J"}
definitions = []
for e in run.printed_list("tables"):
    if e["table"] not in ("4.8", "4.9"):
        continue
    resp = coord_runs[(ROW_OF[e["row"]], e["output"])]
    row = ledger.cell_row(e, resp.metrics[QUANTITY[e["quantity"]]])
    if row["verdict"] != "reproduced" and e["quantity"] == "J" and e["row"] != "K1":
        hits = [f"{h:g} s ({fixed_runs[(e['output'], h)].J:.6g})" for h in FIXED_STEPS
                if ledger.cell_row(e, fixed_runs[(e["output"], h)].J)["verdict"] == "reproduced"]
        if hits:
            row["note"] = ("reproduced by the Simulink-like fixed-step run with step "
                           + ", ".join(hits) + ": the printed J comes from a chattering run")
    ledger.add(row)
    if e["quantity"] == "Ts":
        for band in (0.02, 0.05, 0.10):
            ts = metrics.settling_time(resp.t, resp.y, band)
            definitions.append({"cell": e["id"], "printed": e["printed"],
                                "definition": f"Ts, {band:.0%} band", "ours": ts,
                                "verdict": ledger.cell_row(e, ts)["verdict"]})
    if e["quantity"] == "Mp":
        for name, mp in (("after first zero crossing", resp.metrics["Mp"]),
                         ("min y", float(resp.y.min()))):
            definitions.append({"cell": e["id"], "printed": e["printed"],
                                "definition": f"Mp, {name}", "ours": mp,
                                "verdict": ledger.cell_row(e, mp)["verdict"]})
art.add_table("table4_8_4_9_definitions", pd.DataFrame(definitions),
              "Tables 4.8/4.9: which definition of Mp and Ts reproduces each printed cell",
              "pipeline.metrics")
fixed = []
for out, x0 in EXPERIMENTS.items():
    exact = coord_runs[("switch", out)]
    fixed.append({"output": out, "method": "exact", "J": exact.run.J,
                  "switches": exact.run.n_switches,
                  "sliding_intervals": len(exact.run.sliding_intervals)})
    for h in FIXED_STEPS:
        fs = fixed_runs[(out, h)]
        fixed.append({"output": out, "method": f"fixed step {h:g} s", "J": fs.J,
                      "switches": fs.n_switches, "sliding_intervals": np.nan})
art.add_table("coordinated_exact_vs_fixed_step", pd.DataFrame(fixed),
              "Coordinated switched loop: the exact simulator (Filippov sliding) beside "
              "Simulink-like fixed-step runs, which chatter where the exact motion slides",
              "pipeline.simulate.simulate_fixed_step")
run.add_switching_events({**{k: v for k, v in pss_runs.items() if k[0] in LAWS},
                          **{k: v for k, v in upfc_runs.items() if k[1] == "switch"},
                          **{k: v for k, v in coord_runs.items() if k[0] == "switch"}})
art.add_table("performance", pd.DataFrame(
    [{"study": s, "run": experiment_name(k), **r.metrics} for s, runs in (("pss", pss_runs), ("upfc", upfc_runs),
                                                          ("coordinated", coord_runs))
     for k, r in runs.items()]), "Mp, Ts and J of every run", "pipeline.metrics")

# %%
comparison = run.finish()
