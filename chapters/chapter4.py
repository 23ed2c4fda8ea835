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

from pipeline.present import figures
from pipeline.control import metrics
from pipeline.replication.chapter import ChapterRun, experiment_name
from pipeline.replication.compare import count_reproduced, parse_printed
from pipeline.control.design import (diagonal_q_for_gain, fit_input_to_gains, lqr_gain, place_gain,
                             precision_box, r_for_pair_real_part)
from pipeline.control.simulate import simulate_fixed_step, simulate_switched
from pipeline.study import Lqr, design_loop, single_response, switched_responses
from pipeline.control.switching import (fit_gain_difference_form, fit_master_gain,
                                kept_poles_from_vectors, santarelli_matrix, santarelli_vectors,
                                switching_matrix)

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


def tols(entry, key="printed"):
    """Tolerances (half a unit of the last digit) of a printed vector's entries."""
    return np.array([parse_printed(v)[1] for v in entry[key]])


def matrix(entry):
    """A printed matrix as floats (times its printed factor) and its tolerances."""
    f = float(entry.get("factor", "1"))
    parsed = [[parse_printed(v) for v in row] for row in entry["printed"]]
    return (np.array([[v for v, _ in row] for row in parsed]) * f,
            np.array([[t for _, t in row] for row in parsed]) * f)


def reproduced(entry_or_values, ours):
    """How many printed entries ``ours`` reproduces (a vector entry or a matrix entry)."""
    e = entry_or_values
    printed_rows = e["printed"] if isinstance(e["printed"][0], list) else [e["printed"]]
    return count_reproduced({**e, "printed": printed_rows}, np.atleast_2d(ours))["reproduced"]


hard = []        # what was tried on each hard case (issue 14): the hard_cases table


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
              "pipeline.control.design.r_for_pair_real_part")
K1_pss, K2_pss = best["_K"], best["_K2"]
A1_pss, A2_pss = pss.A - B_pss @ K1_pss, pss.A - B_pss @ K2_pss
art.report.text(f"**§4.2 K1.** Weights used: {best['weights']}, R = {best['R']:.6g} "
                "(the family whose Riccati matrix matches the printed P best; no family "
                "reproduces every printed entry — see the search table).")
F1, F2 = santarelli_vectors(A2_pss)
S_pss = {out: switching_matrix(A1_pss, A2_pss, pss.output_row(out))[0] for out in EXPERIMENTS}
M_pss = santarelli_matrix(F1, F2)

# %% [markdown]
# ### §4.2 readings from the printed inputs
#
# K1 is not printed, but Santarelli's F1 and F2 are built from the stable eigenvalues of A2:
# the two poles A2 keeps from A1 and −1. The printed F1, F2 therefore fix K1's kept poles
# whatever Q was (`kept_poles_from_vectors`). With the printed moved pair they fix K1
# (single input: four poles, one gain), and with the printed targets ±1 they fix K2.

# %%
S_NAMES = {"d_delta": "4.2/S_dd", "d_omega": "4.2/S_dw"}
F1_e, F2_e = printed["4.2/F1"], printed["4.2/F2"]
K2_printed = values(printed["4.2/K2"])[None, :]
KEPT_FROM = {"F1, F2": {"F1": values(F1_e), "tol1": tols(F1_e),
                        "F2": values(F2_e), "tol2": tols(F2_e)},
             "F1": {"F1": values(F1_e), "tol1": tols(F1_e)},
             "F2": {"F2": values(F2_e), "tol2": tols(F2_e)}}
kept_read, kept_rows = {}, []
for source, given in KEPT_FROM.items():
    kept_f, _, misfit = kept_poles_from_vectors(**given)
    K1_r = place_gain(pss.A, B_pss, np.concatenate([pair, kept_f]))
    K2_r = place_gain(pss.A, B_pss, np.concatenate([kept_f, target]))
    A1_r = pss.A - B_pss @ K1_r
    F_r = santarelli_vectors(pss.A - B_pss @ K2_r)
    S_r = {(out, k2): switching_matrix(A1_r, pss.A - B_pss @ K2, pss.output_row(out))[0]
           for out in EXPERIMENTS for k2, K2 in (("place", K2_r), ("printed", K2_printed))}
    kept_read[source] = {"kept": kept_f.real, "K1": K1_r, "K2": K2_r, "F": F_r, "S": S_r}
    kept_rows.append({"kept poles from": source, "kept_1": kept_f[0].real,
                      "kept_2": kept_f[1].real, "worst F misfit/tol": np.abs(misfit).max(),
                      "K1_1": K1_r[0, 0], "K1_2": K1_r[0, 1], "K1_3": K1_r[0, 2],
                      "K1_4": K1_r[0, 3],
                      "K2 reproduced (of 4)": reproduced(printed["4.2/K2"], K2_r),
                      "F1 reproduced (of 4)": reproduced(F1_e, F_r[0]),
                      "F2 reproduced (of 4)": reproduced(F2_e, F_r[1]),
                      **{f"{S_NAMES[out][4:]} reproduced, K2 {k2} (of 16)":
                         reproduced(printed[S_NAMES[out]], S) for (out, k2), S in S_r.items()}})
kept_rows.append({"kept poles from": "ours (Q fitted, see pss_weight_search)",
                  "kept_1": best["kept_1"], "kept_2": best["kept_2"],
                  "K1_1": K1_pss[0, 0], "K1_2": K1_pss[0, 1], "K1_3": K1_pss[0, 2],
                  "K1_4": K1_pss[0, 3],
                  "K2 reproduced (of 4)": reproduced(printed["4.2/K2"], K2_pss),
                  "F1 reproduced (of 4)": reproduced(F1_e, F1),
                  "F2 reproduced (of 4)": reproduced(F2_e, F2),
                  **{f"{S_NAMES[out][4:]} reproduced, K2 place (of 16)":
                     reproduced(printed[S_NAMES[out]], S_pss[out]) for out in EXPERIMENTS}})
art.add_table("pss_kept_pole_readings", pd.DataFrame(kept_rows),
              "§4.2: K1 and K2 from the kept poles the printed F1, F2 fix (instead of the "
              "fitted Q): K1 = place(A, B, [printed moved pair, kept]), K2 = place(A, B, "
              "[kept, printed ±1]); F from that K2; S with that K2 and with the printed K2. "
              "The F1/F2 counts of a row that used F1 or F2 are not independent",
              "pipeline.control.switching.kept_poles_from_vectors")
read = kept_read["F1, F2"]

# What the printed S matrices say about K1 when nothing else is assumed: a 4-parameter fit
# of K1 to their 32 entries (20 distinct) with the printed K2 — a fit, not a reading.
S_print = {out: matrix(printed[S_NAMES[out]]) for out in EXPERIMENTS}
K1_fit, fit_res = fit_master_gain(pss.A, B_pss, K2_printed,
                                  [pss.output_row(out) for out in EXPERIMENTS],
                                  [S_print[out][0] for out in EXPERIMENTS],
                                  [S_print[out][1] for out in EXPERIMENTS], read["K1"])
E_fit = np.linalg.eigvals(pss.A - B_pss @ K1_fit)
E_fit = E_fit[np.argsort(E_fit.real)]
pair_fit = E_fit[np.abs(E_fit.imag) > 1e-9]
kept_fit = np.sort(E_fit[np.abs(E_fit.imag) <= 1e-9].real)

# P depends on the unprinted Q; the one Q the K1 of the reading admits among diagonal
# ones (inverse LQR), with R chosen to fit P[2,2] (so P[2,2] is used, not checked).
P_unit, q_unit, _ = diagonal_q_for_gain(pss.A, B_pss, read["K1"], np.eye(1))
P_val, P_tol = matrix(P_printed)
R_diag = P_val[1, 1] / P_unit[1, 1]
P_diag = R_diag * P_unit

ledger.compare_matrix(P_printed, best["_P"], f"P ({best['weights']})")
ledger.compare_vector("4.2/A1/eig_moved/imag", printed["4.2/A1/eig_moved"]["location"],
                      "imag of the moved pair", printed["4.2/A1/eig_moved"]["imag"][:1],
                      [best["_E"].imag.max()])
# compare_matrix (not compare_vector) so that the entry's errata apply
ledger.compare_matrix({**printed["4.2/K2"], "printed": [printed["4.2/K2"]["printed"]]}, K2_pss,
                      "K2 = place", [("place with the kept poles the printed F1, F2 fix",
                                      read["K2"])], index_1d=True)
# F cross-readings: each vector from the kept poles the *other* printed vector fixes
for name, ours, other, k in (("4.2/F1", F1, "F2", 0), ("4.2/F2", F2, "F1", 1)):
    ledger.compare_vector(name, printed[name]["location"], name[4:], printed[name]["printed"],
                          ours, [(f"from the kept poles the printed {other} fixes",
                                  kept_read[other]["F"][k])])
for out, name in S_NAMES.items():
    ledger.compare_matrix(printed[name], S_pss[out], f"S({out})", [
        ("K1 from the printed pair and the kept poles of the printed F1, F2; K2 as printed",
         read["S"][(out, "printed")])])
n_S_fit = sum(int((np.abs(r) <= 1 + 1e-9).sum()) for r in fit_res)
P_rep = int((np.abs(P_diag - P_val) <= P_tol * (1 + 1e-9)).sum())
hard += [
    {"item": "4.2/K2", "tried": "our K2 = place with the kept poles of the fitted-Q LQR; "
     "place with the kept poles the printed F1, F2 (jointly, F1 alone, F2 alone) fix",
     "finding": f"the kept poles {read['kept'].round(5).tolist()} from F1, F2 give "
     f"{reproduced(printed['4.2/K2'], read['K2'])} of 4 (ours "
     f"{reproduced(printed['4.2/K2'], K2_pss)}); K2[4] = (trace A − Σ poles)/B[4] = "
     f"{read['K2'][0, 3]:.6g} for every pole set the text allows"},
    {"item": "4.2/F1, 4.2/F2", "tried": "ours (santarelli_vectors of our A2); each vector "
     "from the kept poles the other printed vector fixes",
     "finding": f"ours {reproduced(F1_e, F1) + reproduced(F2_e, F2)} of 8; the cross-readings "
     f"{reproduced(F1_e, kept_read['F2']['F'][0]) + reproduced(F2_e, kept_read['F1']['F'][1])}"
     " of 8: the printed F1 and F2 differ in the 4th decimal of the kept-pole sum"},
    {"item": "4.2/S_dd, 4.2/S_dw", "tried": "ours; K1 = place(printed pair, kept poles of "
     "F1, F2) with the printed K2 and with K2 = place; a free 4-parameter fit of K1 to the "
     "32 printed entries (with the printed K2)",
     "finding": f"ours {sum(reproduced(printed[n], S_pss[o]) for o, n in S_NAMES.items())}/32; "
     f"the reading {sum(reproduced(printed[n], read['S'][(o, 'printed')]) for o, n in S_NAMES.items())}/32"
     f" (K2 printed), {sum(reproduced(printed[n], read['S'][(o, 'place')]) for o, n in S_NAMES.items())}/32"
     f" (K2 = place); the fit {n_S_fit}/32 with K1 = {K1_fit[0].round(6).tolist()}, poles "
     f"{pair_fit[0].real:.5f} ± {abs(pair_fit[0].imag):.5f}i, {kept_fit[0]:.5f}, "
     f"{kept_fit[1]:.5f}: not the printed pair's imaginary part nor the kept poles F fixes"},
    {"item": "4.2/A1/eig_moved/imag", "tried": "ours (R puts the pair at the printed real "
     "part, per weight family); the K1 the printed S matrices imply (fit above)",
     "finding": f"ours {best['_E'].imag.max():.5f}, from the S fit {abs(pair_fit[0].imag):.5f}; "
     "no computation gives the printed value without taking it as input"},
    {"item": "4.2/P", "tried": "ours (weight families); inverse LQR with a diagonal Q for the "
     "K1 of the reading, R scaled to P[2,2]",
     "finding": f"ours {reproduced(P_printed, best['_P'])}/16; diagonal Q: q/R = "
     f"{q_unit.round(5).tolist()} (q ≥ 0: {bool(np.all(q_unit >= 0))}, P > 0: "
     f"{bool(np.all(np.linalg.eigvalsh(P_unit) > 0))}), R = {R_diag:.4g}, P {P_rep}/16 (P[2,2] used), "
     f"P[2,3] = {P_diag[1, 2]:.4g}, P[3,3] = {P_diag[2, 2]:.4g}"},
]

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
              "pipeline.control.simulate.simulate_switched")
t = pss_runs[("K1", "d_delta")].t
art.add_figure("fig4_4_pss", figures.response_grid,
               ([(f"{out[2:]} experiment", out, {lab: pss_runs[(lab, out)].y
                                                 for lab in ("K1", "Sw1", "Sw2")})
                 for out in EXPERIMENTS], t, T_SHOW, "PSS: LQR K1, Sw1 (Alg. II), Sw2 (Alg. I)"),
               "Fig. 4.4: Δδ and Δω for K1 and both switching laws",
               "pipeline.control.simulate.simulate_switched")
art.add_figure("fig4_5_pss_place", figures.response_grid,
               ([(f"{out[2:]} experiment", out, {"K2 (place, unstable)": pss_runs[("K2", out)].y})
                 for out in EXPERIMENTS], pss_runs[("K2", "d_delta")].t, 3.0, "PSS: K2 alone"),
               "Fig. 4.5: the pole-placement loop alone (eigenvalue +1: unstable)",
               "pipeline.control.simulate.simulate_linear")
for n, out in ((6, "d_delta"), (7, "d_omega")):
    art.add_figure(f"fig4_{n}_pss_sigma_{out}", figures.sigma_grid,
                   ([(f"{law} {out[2:]}", pss_runs[(law, out)].run.sigma(t))
                     for law in ("Sw1", "Sw2")], t, T_SHOW, f"σ(t), {out[2:]} experiment"),
                   f"Fig. 4.{n}: switching signals of Sw1 and Sw2, {out[2:]} experiment",
                   "pipeline.control.simulate.Run.sigma")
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
              "pipeline.control.switching.switching_matrix")
S_output = {inp: which[which.matrix == f"4.3/S/{inp}"].sort_values(
    ["reproduced", "worst diff/tol"], ascending=[False, True]).iloc[0]["output"]
    for inp in UPFC_INPUTS}

# %% [markdown]
# ### §4.3 readings: the printed gains, and B within its printed digits
#
# S from the printed, rounded K1 and K2. B is printed with 2–4 significant digits: the
# column of each input is fitted, inside the interval its printed digits allow, to the eight
# printed gain entries (LQR with R = 1 and R = 0.01); the printed S is *not* used in the fit,
# so S from the fitted column is a check. Two readings of the digits: rounded (± half a
# unit) and chopped (the thesis truncates elsewhere, e.g. §4.3's 7.53e-3 is §4.5's 7.533e-3).
# Last, whether each printed S can come from its printed K1, K2 at all:
# S = −(ΔKᵀg + gᵀΔK) for some g, whatever B, C and T0 (`fit_gain_difference_form`).

# %%
BOX_MODES = {"round": "rounded (± half a unit)", "chop": "chopped (truncated)"}
upfc_read, box_rows = {}, []
for j, inp in enumerate(UPFC_INPUTS):
    b_printed = upfc.input_column(inp)
    Kp = {k: values(printed[f"4.3/{inp}/{k}"])[None, :] for k in UPFC_R}
    out = S_output[inp]
    C = upfc.output_row(out)
    S_val, S_tol = matrix(printed[f"4.3/S/{inp}"])
    read_inp = {"S printed K": switching_matrix(upfc.A - b_printed @ Kp["K1"],
                                                upfc.A - b_printed @ Kp["K2"], C)[0]}
    g, g_res = fit_gain_difference_form(S_val, Kp["K1"] - Kp["K2"], S_tol)
    distinct = np.abs(g_res[np.triu_indices(4)])
    for mode in BOX_MODES:
        lo, hi = precision_box(b_printed[:, 0], mode)
        designs = [(np.eye(4), r, Kp[k], tols(printed[f"4.3/{inp}/{k}"])[None, :])
                   for k, r in UPFC_R.items()]
        b_fit, k_res = fit_input_to_gains(upfc.A, lo, hi, designs)
        K_fit = {k: lqr_gain(upfc.A, b_fit, np.eye(4), np.atleast_2d(r))[0]
                 for k, r in UPFC_R.items()}
        S_fit = switching_matrix(upfc.A - b_fit @ K_fit["K1"], upfc.A - b_fit @ K_fit["K2"], C)[0]
        read_inp[mode] = {"b": b_fit, "K": K_fit, "S": S_fit,
                          "holds": bool(np.all(np.abs(k_res) <= 1 + 1e-9))}
        box_rows.append({
            "input": inp, "digits read as": mode,
            **{f"B[{i + 1}] printed": b_printed[i, 0] for i in range(1, 4)},
            **{f"B[{i + 1}] fitted": b_fit[i, 0] for i in range(1, 4)},
            **{f"B[{i + 1}] position in box": (2 * b_fit[i, 0] - lo[i] - hi[i]) / (hi[i] - lo[i])
               for i in range(1, 4)},
            "K reproduced (of 8, fitted)": int((np.abs(k_res) <= 1 + 1e-9).sum()),
            "K worst misfit/tol": np.abs(k_res).max(),
            "K reproduced with printed B (of 8)": sum(
                reproduced(printed[f"4.3/{inp}/{k}"], upfc_designs[(inp, k)].K) for k in UPFC_R),
            "S output": out,
            "S reproduced (of 16, check)": reproduced(printed[f"4.3/S/{inp}"], S_fit),
            "S reproduced with printed B (of 16)": reproduced(printed[f"4.3/S/{inp}"],
                                                             upfc_S[(inp, out)]),
            "S reproduced from printed K (of 16)": reproduced(printed[f"4.3/S/{inp}"],
                                                             read_inp["S printed K"]),
            "S = −(ΔKᵀg+gᵀΔK) fits (of 10 distinct)": int((distinct <= 1 + 1e-9).sum()),
            "that fit's worst misfit/tol": distinct.max()})
    upfc_read[inp] = read_inp
box = pd.DataFrame(box_rows)
art.add_table("upfc_B_within_print", box, "§4.3: the input column of B fitted within its "
              "printed digits to the printed K1 (R = 1) and K2 (R = 0.01) — position −1…1 "
              "across the interval; S from the fitted column is an independent check (S was "
              "not used); the last two columns test whether the printed S can come from the "
              "printed K1, K2 at all (any B, C, T0)", "pipeline.control.design.fit_input_to_gains")

# A box reading stands for an input only if its one column reproduces all eight printed
# gain entries (a reading of the whole item, not entry by entry).
holding = {inp: [m for m in BOX_MODES if upfc_read[inp][m]["holds"]] for inp in UPFC_INPUTS}
for (inp, k), d in upfc_designs.items():
    e = printed[f"4.3/{inp}/{k}"]
    ledger.compare_vector(e["id"], e["location"], f"{k} ({inp})", e["printed"], d.K[0], [
        (f"LQR on a B column within its printed digits, {BOX_MODES[m]}, fitted to the "
         "printed K1, K2 (3 entries for 8 numbers)", upfc_read[inp][m]["K"][k][0])
        for m in holding[inp]])
# A printed S that no g fits in S = −(ΔKᵀg + gᵀΔK) with the printed ΔK (worst misfit over
# two tolerances) is proven not to be Algorithm II's matrix of the printed gains: its rows
# are *inconsistent* (cause unknown), unless a declared reading reproduces them.
for r in box_rows:
    if r["digits read as"] == "chop" and r["that fit's worst misfit/tol"] > 2:
        ledger.evidence(f"4.3/S/{r['input']}", "inconsistent",
                        "fit_gain_difference_form: no g makes S = −(ΔKᵀg + gᵀΔK) with the "
                        f"printed K1 − K2 (best {r['S = −(ΔKᵀg+gᵀΔK) fits (of 10 distinct)']} of "
                        f"10 distinct entries, worst {r['that fit' + chr(39) + 's worst misfit/tol']:.3g}"
                        " × the tolerance; table upfc_B_within_print)")
for inp in UPFC_INPUTS:
    out = S_output[inp]
    ledger.compare_matrix(printed[f"4.3/S/{inp}"], upfc_S[(inp, out)], f"S ({inp}, C = {out})", [
        ("from the printed K1, K2", upfc_read[inp]["S printed K"]),
        *[(f"from a B column within its printed digits, {BOX_MODES[m]}, fitted to the printed "
           "K1, K2 (S not used)", upfc_read[inp][m]["S"]) for m in holding[inp]]])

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
                   "pipeline.control.simulate.simulate_switched")
    art.add_figure(f"fig4_{n + 2}_upfc_sigma", figures.sigma_grid,
                   ([(inp, upfc_runs[(inp, "switch")].run.sigma(t_upfc)) for inp in pair_inputs],
                    t_fault, T_SHOW + 1, "σ(t) after the fault"),
                   f"Fig. 4.{n + 2}: switching signals ({', '.join(pair_inputs)})",
                   "pipeline.control.simulate.Run.sigma")
run.add_pole_map("poles_upfc", {f"{inp} {k}": upfc_designs[(inp, k)].A_cl
                                for inp in UPFC_INPUTS for k in UPFC_R},
                 "§4.3 UPFC loops (K1: R = 1, K2: R = 0.01)",
                 "Pole map of the §4.3 UPFC loops, two LQR designs per input")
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
              "pipeline.control.metrics")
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
               "pipeline.control.simulate.simulate_switched")
art.add_figure("fig4_16_coordinated_sigma", figures.sigma_grid,
               ([(f"{out[2:]} experiment", coord_runs[("switch", out)].run.sigma(t))
                 for out in EXPERIMENTS], t, 3.0, "σ(t), coordinated"),
               "Fig. 4.16: switching signals of the coordinated switched loop",
               "pipeline.control.simulate.Run.sigma")
run.add_pole_map("poles_pss_coordinated",
                 {"§4.2 K1 (LQR)": A1_pss, "§4.2 K2 (place)": A2_pss,
                  "§4.6 K1 (LQR, PSS + δE)": A1c, "§4.6 K2 (place, PSS + δE)": A2c},
                 "PSS and coordinated PSS + δE loops",
                 "Pole map of the §4.2 PSS loops and the §4.4–4.6 coordinated loops: the LQR "
                 "masters and the pole-placement alternates Algorithm I switches to")

fixed_runs = {(out, h): simulate_fixed_step(A1c, A2c, Mc, coord.output_row(out), x0, T_END, h)
              for out, x0 in EXPERIMENTS.items() for h in FIXED_STEPS}
ROW_OF = {"K1": "K1", "Switch K1 / K2": "switch"}
QUANTITY = {"Mp": "Mp", "Ts": "Ts2", "J": "J"}
TS_BANDS = (0.10, 0.05, 0.02, 0.01, 0.005, 0.002)   # definitions tried, not chosen per cell


def fixed_step_metrics(fs, C):
    """Mp, Ts (2 % band) and J of a fixed-step run, on its own grid."""
    y = fs.X @ np.ravel(C)
    return {"Mp": metrics.peak_overshoot(fs.t, y), "Ts2": metrics.settling_time(fs.t, y),
            "J": fs.J}


fixed_metrics = {(out, h): fixed_step_metrics(fs, coord.output_row(out))
                 for (out, h), fs in fixed_runs.items()}
# Readings: the printed K1 (rounded; §4.6) for the K1 rows; for the switched rows the
# Simulink-like fixed-step runs (the thesis simulates in Simulink).
K1c_printed = matrix(printed["4.6/K1"])[0]
printed_K1_runs = {out: single_response(("coord", "K1 printed", out),
                                        coord.A - coord.B @ K1c_printed,
                                        coord.output_row(out), x0, T_END)
                   for out, x0 in EXPERIMENTS.items()}
definitions = []
for e in run.printed_list("tables"):
    if e["table"] not in ("4.8", "4.9"):
        continue
    resp = coord_runs[(ROW_OF[e["row"]], e["output"])]
    q = QUANTITY[e["quantity"]]
    if e["row"] == "K1":
        readings = [("the printed K1 of §4.6", printed_K1_runs[e["output"]].metrics[q])]
    else:
        readings = [(f"Simulink-like fixed-step run, h = {h:g} s",
                     fixed_metrics[(e["output"], h)][q]) for h in FIXED_STEPS]
    ledger.add(ledger.cell_row(e, resp.metrics[q], readings=readings))

    def tried(definition, value):
        definitions.append({"cell": e["id"], "printed": e["printed"],
                            "definition": definition, "ours": value,
                            "verdict": ledger.cell_row(e, value)["verdict"]})

    if e["quantity"] == "Ts":
        for band in TS_BANDS:
            tried(f"Ts, {100 * band:g}% band", metrics.settling_time(resp.t, resp.y, band))
    if e["quantity"] == "Mp":
        tried("Mp, after first zero crossing", resp.metrics["Mp"])
        tried("Mp, min y", float(resp.y.min()))
    if e["quantity"] in ("Mp", "Ts"):
        for label, value in readings:
            tried(f"{e['quantity']} ({'2% band, ' if q == 'Ts2' else ''}{label})", value)
defs = pd.DataFrame(definitions)
art.add_table("table4_8_4_9_definitions", defs,
              "Tables 4.8/4.9: which definition of Mp and Ts, and which reading (printed K1; "
              "Simulink-like fixed-step runs of the switched loop), reproduces each printed "
              "cell", "pipeline.control.metrics")
ts_cells = defs[defs.definition.str.contains("band") & ~defs.definition.str.contains("(",
                                                                                   regex=False)]
band_fits = {d: int((g.verdict == "reproduced").sum()) for d, g in ts_cells.groupby(
    "definition", sort=False)}
hard += [
    {"item": "T4.8/K1/Mp", "tried": "Mp after the first zero crossing, min y; the printed K1",
     "finding": "; ".join(f"{r.definition}: {r.ours:.4g}" for r in defs[defs.cell == "T4.8/K1/Mp"]
                          .itertuples())},
    {"item": "T4.8/K1/Ts, T4.8/switch/Ts, T4.9/K1/Ts",
     "tried": "bands " + ", ".join(f"{100 * b:g}%" for b in TS_BANDS) + "; the printed K1; "
     "fixed-step runs of the switched loop",
     "finding": "cells (of 4) each band reproduces: " + ", ".join(
         f"{d[4:-5]}: {n}" for d, n in band_fits.items())
     + "; no band reproduces all four Ts cells"},
]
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
              "pipeline.control.simulate.simulate_fixed_step")
run.add_switching_events({**{k: v for k, v in pss_runs.items() if k[0] in LAWS},
                          **{k: v for k, v in upfc_runs.items() if k[1] == "switch"},
                          **{k: v for k, v in coord_runs.items() if k[0] == "switch"}})
art.add_table("performance", pd.DataFrame(
    [{"study": s, "run": experiment_name(k), **r.metrics} for s, runs in (("pss", pss_runs), ("upfc", upfc_runs),
                                                          ("coordinated", coord_runs))
     for k, r in runs.items()]), "Mp, Ts and J of every run", "pipeline.control.metrics")

# %% [markdown]
# ## The hard cases: what was tried on each, and what the readings reproduce

# %%
hard += [
    {"item": "4.3/<input>/K1, K2", "tried": "ours (LQR on the printed B); LQR on the B column "
     "fitted within its printed digits, rounded and chopped (upfc_B_within_print)",
     "finding": "; ".join(f"{r['input']} {r['digits read as']}: {r['K reproduced (of 8, fitted)']}"
                          f"/8 (printed B {r['K reproduced with printed B (of 8)']}/8)"
                          for r in box_rows)},
    {"item": "4.3/S/<input>", "tried": "ours with C = Δδ and Δω; from the printed K1, K2; from "
     "the fitted B columns (S not used in the fit); S = −(ΔKᵀg+gᵀΔK) for any g",
     "finding": "; ".join(f"{r['input']} {r['digits read as']}: {r['S reproduced (of 16, check)']}"
                          f"/16 (printed K {r['S reproduced from printed K (of 16)']}/16, any g "
                          f"{r['S = −(ΔKᵀg+gᵀΔK) fits (of 10 distinct)']}/10)"
                          for r in box_rows)},
]
so_far = ledger.table()
differing = so_far[so_far.verdict == "differs"]
item = differing["id"].str.replace(r"\[.*$", "", regex=True)
by_item = pd.DataFrame({"item": item, "reading": differing["reading"].fillna(""),
                        "explained": differing["explained"]}).groupby("item", sort=False).agg(
    differs=("reading", "size"), with_reading=("reading", lambda r: int((r != "").sum())),
    explained=("explained", lambda e: int((e == "yes").sum())))
art.add_table("hard_cases", pd.DataFrame(hard),
              "Chapter 4's hard cases: what was tried on each and what it gave ("
              "the readings are passed to the comparison, which never counts them as ours)",
              "chapters/chapter4.py", fold=True)
art.add_table("hard_cases_by_item", by_item.reset_index(),
              "Differing rows per printed item: how many a reading reproduces and how many "
              "are explained in the strict sense (class reading, erratum or cause shown; "
              "a note alone explains nothing)",
              "pipeline.replication.compare.Ledger.table")

# %% [markdown]
# ## How far from optimal — certified lower bound and better laws

# %%
from pipeline.replication.optimality import add_optimality_section

optimality = add_optimality_section(art, [
    *[({"study": "4.2 PSS", "input": "PSS", "output": out, "T": T_END}, A1_pss, A2_pss,
       pss.output_row(out), x0, M_pss, T_END) for out, x0 in EXPERIMENTS.items()],
    *[({"study": "4.3 UPFC", "input": inp, "output": "d_omega", "T": T_UPFC},
       upfc_designs[(inp, "K1")].A_cl, upfc_designs[(inp, "K2")].A_cl,
       upfc.output_row("d_omega"), EXPERIMENTS["d_omega"], None, T_UPFC)
      for inp in UPFC_INPUTS],
    *[({"study": "4.6 coordinated", "input": "PSS + deltaE", "output": out, "T": T_END},
       A1c, A2c, coord.output_row(out), x0, Mc, T_END) for out, x0 in EXPERIMENTS.items()]],
    T_END, "switched experiments of chapter 4 (§4.2 PSS, §4.3 UPFC, §4.6 coordinated)")


# %%
comparison = run.finish()
