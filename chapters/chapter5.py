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
# # Chapter 5 — switching between UPFC inputs (with and without PSS), LQG under noise
#
# Normal-load model of §5.2 with its PSS column; output Δω throughout (§5.2: "simulations
# are carried … for … rotor speed deviation"). Case I.(i): switch between two UPFC inputs,
# each with its own LQR gain. Case I.(ii): the PSS loop always on, switch between two
# coordinated PSS + UPFC designs. Case II.(i): LQR vs LQG under process and measurement
# noise. Case II.(ii): switching between two LQG controllers sharing one Kalman filter.

# %%
import numpy as np
import pandas as pd

from pipeline.present import figures
from pipeline.replication import implied
from pipeline.control import metrics
from pipeline.control import stochastic
from pipeline.replication.chapter import ChapterRun
from pipeline.control.design import kalman_gain, lqg_loop, lqr_gain
from pipeline.control.simulate import simulate_fixed_step
from pipeline.replication.compare import count_reproduced, parse_printed
from pipeline.study import Lqr, design_loop, grid, single_response, switched_responses
from pipeline.control.switching import output_gramian, switching_matrix

run = ChapterRun("chapter5", "Chapter 5 — switching between UPFC inputs, and LQG under noise",
                 model_file="data/models/chapter5.toml",
                 printed_file="data/thesis/chapter5.toml", script="chapters/chapter5.py")
ledger, art = run.ledger, run.artifacts
(model,) = run.need(["normal"])
printed = {e["id"]: e for key in ("gains", "kalman_gains", "switching_matrices", "tables")
           for e in run.printed_list(key)}
UPFC = ["mB", "deltaB", "mE", "deltaE"]
PAIRS = [("mB", "deltaB"), ("mE", "deltaE"), ("mB", "mE"), ("deltaB", "deltaE")]
PAIR_LABEL = {("mB", "deltaB"): "A", ("mE", "deltaE"): "B", ("mB", "mE"): "C",
              ("deltaB", "deltaE"): "D"}
COORD_GAIN = {"mB": "Ka", "deltaB": "Kb", "mE": "Kc", "deltaE": "Kd"}
OUT = "d_omega"
X0 = np.array([0.0, 1.0, 0.0, 0.0])    # the Δω experiment of §4.4 (ch. 5 states none)
T_END, T_SHOW = 30.0, 8.0
# Case II: noise as printed (§5.2 Case II.(i)): W = 10·B'B, V = 0.1·C·C', from 1 s on.
W_SCALE, V_SCALE, NOISE_ONSET = 10.0, 0.1, 1.0
T_NOISE, H_NOISE = 10.0, 1e-3         # horizon and exact sampling step of the noisy runs
SEEDS = list(range(20))               # every noisy statistic is over these seeds
ESS_WINDOW = 2.0                      # s: Ess = RMS of Δω over the last 2 s
R_CASE2 = {"K1": 1.0, "K2": 0.01}     # §5.2 Case II.(ii): Q = I with R = 1 and R = 0.01
HYSTERESIS = 1e-3                     # our addition, labelled: |x̂'Sx̂| band / (|x̂|²‖S‖)
C = model.output_row(OUT)
STATES = list(model.states)
t = grid(T_END)

art.report.text(
    "**Set-up.** Model `data/models/chapter5.toml` (normal load with PSS column). Output "
    "Δω; x(0) = [0 1 0 0]' for the deterministic cases (chapter 5 prints no initial "
    f"state). Horizon {T_END:g} s. Case I.(i): Kα = [K_α; 0], Kβ = [0; K_β] from the "
    "individual LQR gains (Q = I, R = 1), Algorithm II on Δω. Case I.(ii): the coordinated "
    "LQR gains Ka–Kd (Q = I, R = I on [B_PSS B_x]), Algorithm II on Δω. Case II: "
    f"W = {W_SCALE:g}·BᵀB and V = {V_SCALE:g}·CCᵀ with B the input's column and C the Δω "
    f"row (the reading that reproduces the printed L), noise from {NOISE_ONSET:g} s, "
    f"sampled exactly (Van Loan) every {H_NOISE:g} s, seeds {SEEDS[0]}–{SEEDS[-1]} "
    "(numpy default_rng).")

# %% [markdown]
# ## §5.2 — individual, coordinated and Kalman gains

# %%
indiv = {x: design_loop(model, x, Lqr("custom", np.eye(4), np.eye(1)), f"K{x}")
         for x in ["PSS"] + UPFC}
for x, d in indiv.items():
    e = printed[f"5.2/K{x}"]
    ledger.compare_vector(e["id"], e["location"], f"K{x}", e["printed"][0], d.K[0])


def printed_matrix(entry):
    """A printed gain as numbers (4 decimals as printed): the input of the readings below."""
    rows = entry["printed"] if isinstance(entry["printed"][0], list) else [entry["printed"]]
    return np.array([[parse_printed(v)[0] for v in r] for r in rows])


# KδE (not reproduced): can the printed B column's own rounding explain it? Each entry of
# the δE column moves within half a unit of its last printed digit.
e = printed["5.2/KdeltaE"]
kde_target = [parse_printed(v) for v in e["printed"][0]]
b_de = model.input_column("deltaE")[:, 0]
kde_box = np.array([0.0, 5e-4, 5e-5, 5e-3])          # B = [0, 0.001, -0.0011, -4.80]'
kde_fit = implied.closest_in_box(
    lambda b: lqr_gain(model.A, b[:, None], np.eye(4), np.eye(1))[0][0], b_de, kde_box,
    [v for v, _ in kde_target], [t for _, t in kde_target], starts=10, seed=0)
kde_rows = [{"reading": "ours: printed B column, lqr(Q = I, R = 1)", "B_col": str(b_de),
             **{f"k{j + 1}": v for j, v in enumerate(indiv["deltaE"].K[0])}},
            {"reading": "B column anywhere within its printed rounding (closest found, "
                        "bounded least squares, 11 starts, seed 0)",
             "B_col": str(np.round(kde_fit.x, 6)),
             **{f"k{j + 1}": v for j, v in enumerate(kde_fit.value)}},
            {"reading": "B[2] with the chapter-5 print's sign (-0.001)",
             "B_col": str(b_de * [1, -1, 1, 1]),
             **{f"k{j + 1}": v for j, v in enumerate(
                 lqr_gain(model.A, (b_de * [1, -1, 1, 1])[:, None], np.eye(4), np.eye(1))[0][0])}}]
for r in kde_rows:
    r["reproduced"] = sum(abs(r[f"k{j + 1}"] - v) <= t * (1 + 1e-9)
                          for j, (v, t) in enumerate(kde_target))
art.add_table("kdeltaE_readings", pd.DataFrame(kde_rows),
              "KδE (printed [-0.711 1142.92 -37.911 -0.4112]) under readings of the printed "
              f"δE column of B; worst |diff|/tol within the rounding box {kde_fit.worst:.4g}",
              "pipeline.replication.implied.closest_in_box")
B_pss = model.input_column("PSS")
coord_B = {x: np.hstack([B_pss, model.input_column(x)]) for x in UPFC}
coord_K = {x: lqr_gain(model.A, coord_B[x], np.eye(4), np.eye(2))[0] for x in UPFC}
for x, K in coord_K.items():
    ledger.compare_matrix(printed[f"5.2/{COORD_GAIN[x]}"], K, f"{COORD_GAIN[x]} (PSS + {x})")
kalman = {}
for x in UPFC:
    G = model.input_column(x)
    kalman[x] = kalman_gain(model.A, G, C, W_SCALE * G.T @ G, V_SCALE * C @ C.T)[0]
    e = printed[f"L/{x}"]
    ledger.compare_vector(e["id"], e["location"], f"L ({x})", e["printed"], kalman[x][:, 0],
                          alternatives=[("as MATLAB's format-short display (common factor, "
                                         "4 decimals)", implied.matlab_display(kalman[x][:, 0]))])

# %% [markdown]
# ## Case I.(i) and I.(ii) — switching matrices, responses, Table 5.5

# %%
loops = {**{("I.i", x): model.A - model.input_column(x) @ indiv[x].K for x in UPFC},
         **{("I.ii", x): model.A - coord_B[x] @ coord_K[x] for x in UPFC}}
S = {(case, a, b): switching_matrix(loops[(case, a)], loops[(case, b)], C)[0]
     for case in ("I.i", "I.ii") for a, b in PAIRS}
# The same loops from the gains as printed (4 decimals): evidence only.
printed_loops = {**{("I.i", x): model.A - model.input_column(x) @ printed_matrix(
                        printed[f"5.2/K{x}"]) for x in UPFC},
                 **{("I.ii", x): model.A - coord_B[x] @ printed_matrix(
                        printed[f"5.2/{COORD_GAIN[x]}"]) for x in UPFC}}
FROM_PRINTED = "from the printed gains"
from_printed_counts = []
for (a, b), label in PAIR_LABEL.items():
    alt = switching_matrix(printed_loops[("I.i", a)], printed_loops[("I.i", b)], C)[0]
    ledger.compare_matrix(printed[f"S/I.i/{label}"], S[("I.i", a, b)], f"S {a}/{b}",
                          alternatives=[(FROM_PRINTED, alt)])
    from_printed_counts.append({"item": f"S/I.i/{label}",
                                "ours": count_reproduced(printed[f"S/I.i/{label}"],
                                                         S[("I.i", a, b)])["reproduced"],
                                FROM_PRINTED: count_reproduced(printed[f"S/I.i/{label}"],
                                                               alt)["reproduced"], "of": 16})
# The two unlabelled matrices: which switched pair (either case, either order) are they?
candidates = {(case, a, b): S[(case, a, b)] for case, a, b in S}
candidates.update({(case, b, a): switching_matrix(loops[(case, b)], loops[(case, a)], C)[0]
                   for case, a, b in S})
hunt = []
for name in ("S/unlabelled-1", "S/unlabelled-2"):
    for (case, a, b), M in candidates.items():
        hunt.append({"matrix": name, "case": case, "master": a, "alternate": b,
                     **count_reproduced(printed[name], M)})
hunt = pd.DataFrame(hunt)
art.add_table("unlabelled_S_candidates", hunt, "The two unlabelled switching matrices "
              "against every switched pair of Cases I.(i) and I.(ii), both orders",
              "pipeline.control.switching.switching_matrix")
for name in ("S/unlabelled-1", "S/unlabelled-2"):
    best = hunt[hunt.matrix == name].sort_values(["reproduced", "worst diff/tol"],
                                                 ascending=[False, True]).iloc[0]
    key = (best["case"], best["master"], best["alternate"])
    alt = switching_matrix(printed_loops[(key[0], key[1])], printed_loops[(key[0], key[2])],
                           C)[0]
    ledger.compare_matrix(printed[name], candidates[key],
                       f"best candidate: case {key[0]}, {key[1]} / {key[2]}",
                       alternatives=[(FROM_PRINTED, alt)])
    from_printed_counts.append({"item": name,
                                "ours": count_reproduced(printed[name], candidates[key])["reproduced"],
                                FROM_PRINTED: count_reproduced(printed[name], alt)["reproduced"],
                                "of": 16})
art.add_table("S_from_printed_gains", pd.DataFrame(from_printed_counts),
              "Switching matrices: printed entries reproduced by ours and by the same "
              "computation from the gains as printed (4 decimals)",
              "pipeline.control.switching.switching_matrix")

single = {key: single_response(key, A, C, X0, T_END) for key, A in loops.items()}
switched = switched_responses({(case, a, b): (loops[(case, a)], loops[(case, b)],
                                              S[(case, a, b)], C, X0, T_END)
                               for case, a, b in S})
art.record_design("§5.2 individual LQR gains (Q = I, R = 1)",
                  {f"K{x}": d.K for x, d in indiv.items()}, STATES)
art.record_design("§5.2 coordinated LQR gains (Q = I, R = I on [B_PSS B_x])",
                  {f"{COORD_GAIN[x]} · {r}": K[i] for x, K in coord_K.items()
                   for i, r in enumerate(("PSS", x))}, STATES)
art.record_design("§5.2 Kalman gains L", {f"L · {x}": kalman[x][:, 0] for x in UPFC}, STATES)
run.add_pole_map("poles_case_I", {f"{x} (I.i)" if case == "I.i" else f"PSS+{x} (I.ii)": A_cl
                                  for (case, x), A_cl in loops.items()},
                 "Case I.(i) individual and I.(ii) coordinated loops",
                 "Pole map of the loops Case I switches between: the individual LQR loop of "
                 "each UPFC input (I.i) and the coordinated PSS + input loops (I.ii)")
art.record_design("Switching matrices of cases I.(i) and I.(ii) (Algorithm II, C = Δω)",
                  {f"{case} · {a} / {b}": M for (case, a, b), M in S.items()}, STATES)
for (case, a, b), resp in switched.items():
    art.record_switched(f"/{case}/{a}/{b}", resp, {a: single[(case, a)], b: single[(case, b)]},
                        (f"case {case}", f"{a} / {b}"), STATES, S=S[(case, a, b)],
                        window=T_SHOW)
for n, case in ((3, "I.i"), (5, "I.ii")):
    art.add_figure(f"fig5_{n}_case{case}", figures.response_grid,
                   ([(f"{a} / {b}", OUT, {a: single[(case, a)].y, b: single[(case, b)].y,
                                          "Switch": switched[(case, a, b)].y})
                     for a, b in PAIRS], t, T_SHOW, f"Case {case}: Δω"),
                   f"Figs 5.{n}–5.{n + 1}: case {case}, the two loops alone and switched",
                   "pipeline.control.simulate.simulate_switched")
    art.add_figure(f"fig5_{n + 8}_sigma_case{case}", figures.sigma_grid,
                   ([(f"{a} / {b}", switched[(case, a, b)].run.sigma(t))
                     for a, b in PAIRS], t, T_SHOW, f"σ(t), case {case}"),
                   f"Figs 5.{n + 8}: switching signals, case {case}", "pipeline.control.simulate.Run.sigma")
for case, x in single:
    if case == "I.i":
        for q in ("Mp", "Ts2", "J"):
            ledger.not_printed(f"T5.4/{x}/{q}", "Ch. 5, Table 5.4 (cells lost)", q,
                            single[(case, x)].metrics[q])
for a, b in PAIRS:
    for q in ("Mp", "Ts2", "J"):
        ledger.not_printed(f"T5.4/{a}/{b}/{q}", "Ch. 5, Table 5.4 (cells lost)", q,
                        switched[("I.i", a, b)].metrics[q])

# Table 5.5, printed in full: coordinated designs and switched pairs of Case I.(ii); its
# comparison rows follow the readings below.


def block_loops(a, b):
    """Table 5.3's reading: Kα = [KPSS; K_α; 0], Kβ = [KPSS; 0; K_β] on B = [B_PSS B_α B_β]."""
    B = np.hstack([B_pss, model.input_column(a), model.input_column(b)])
    Ka = np.vstack([indiv["PSS"].K, indiv[a].K, np.zeros_like(indiv[b].K)])
    Kb = np.vstack([indiv["PSS"].K, np.zeros_like(indiv[a].K), indiv[b].K])
    return model.A - B @ Ka, model.A - B @ Kb


blocks = {(a, b): block_loops(a, b) for a, b in PAIRS}
blocks_runs = switched_responses({("blocks", a, b): (*blocks[(a, b)],
                                                    switching_matrix(*blocks[(a, b)], C)[0],
                                                    C, X0, T_END) for a, b in PAIRS})
# Table 5.5's switched rows (0 of 4 J reproduce) under every reading tried: which loop is
# the master, the gains as printed, a Simulink-like fixed step, other loops, x(0), horizon.
def measured(t, y, J):
    return {"Mp": metrics.peak_overshoot(t, y), "Ts2": metrics.settling_time(t, y, 0.02),
            "Ts5": metrics.settling_time(t, y, 0.05), "J": J}


def exact(A1, A2, x0=X0, t_end=T_END, law=None):
    law = switching_matrix(A1, A2, C)[0] if law is None else law
    return switched_responses({("r",): (A1, A2, law, C, x0, t_end)})[("r",)].metrics


def stepped(A1, A2, h):
    f = simulate_fixed_step(A1, A2, switching_matrix(A1, A2, C)[0], C, X0, T_END, h)
    return measured(f.t, (f.X @ C.T)[:, 0], f.J)


case_i_loops = {x: loops[("I.i", x)] for x in UPFC}
T55_READINGS = {
    "coordinated gains Ka-Kd, exact": lambda a, b: switched[("I.ii", a, b)].metrics,
    "coordinated, master and alternate swapped": lambda a, b: exact(loops[("I.ii", b)],
                                                                     loops[("I.ii", a)]),
    "coordinated, from the printed Ka-Kd": lambda a, b: exact(printed_loops[("I.ii", a)],
                                                               printed_loops[("I.ii", b)]),
    **{f"coordinated gains, fixed step {h * 1e3:g} ms": (lambda h: lambda a, b: stepped(
        loops[("I.ii", a)], loops[("I.ii", b)], h))(h) for h in (1e-3, 1e-2, 5e-2, 1e-1)},
    "coordinated, x(0) = [1 0 0 0]'": lambda a, b: exact(loops[("I.ii", a)],
                                                         loops[("I.ii", b)],
                                                         x0=np.array([1.0, 0, 0, 0])),
    "coordinated, horizon 10 s": lambda a, b: exact(loops[("I.ii", a)], loops[("I.ii", b)],
                                                    t_end=10.0),
    "coordinated, law from the Δδ row (C = [1 0 0 0])": lambda a, b: exact(
        loops[("I.ii", a)], loops[("I.ii", b)],
        law=switching_matrix(loops[("I.ii", a)], loops[("I.ii", b)],
                             model.output_row("d_delta"))[0]),
    "coordinated, min-switching on the loops' own costs x'T1x vs x'T2x": lambda a, b: exact(
        loops[("I.ii", a)], loops[("I.ii", b)],
        law=output_gramian(loops[("I.ii", a)], C) - output_gramian(loops[("I.ii", b)], C)),
    "individual-gain blocks (Table 5.3), exact": lambda a, b: blocks_runs[("blocks", a, b)].metrics,
    "individual-gain blocks, swapped": lambda a, b: exact(*blocks[(a, b)][::-1]),
    "Case I.(i) loops (no PSS), exact": lambda a, b: switched[("I.i", a, b)].metrics,
    "Case I.(i) loops, swapped": lambda a, b: exact(case_i_loops[b], case_i_loops[a]),
}
t55 = {(e["row"], e["quantity"]): e for e in run.printed_list("tables") if e["table"] == "5.5"}
readings = []
for reading, how in T55_READINGS.items():
    for a, b in PAIRS:
        label = f"Switch PSS+{a} / PSS+{b}".replace("delta", "δ")
        m = how(a, b)
        ok = {f"{q}_ok": ledger.cell_row(t55[(label, p)], m[q])["verdict"] == "reproduced"
              for q, p in (("Mp", "Mp"), ("Ts2", "Ts"), ("Ts5", "Ts"), ("J", "J"))}
        readings.append({"pair": f"PSS+{a} / PSS+{b}", "reading": reading,
                         **{q: m[q] for q in ("Mp", "Ts2", "Ts5", "J")}, **ok})
readings = pd.DataFrame(readings)
# The comparison rows: ours; a switched cell that a reading reproduces says which.
for e in run.printed_list("tables"):
    if e["table"] != "5.5":
        continue
    q = {"Mp": "Mp", "Ts": "Ts2", "J": "J"}[e["quantity"]]
    names = e["row"].replace("δ", "delta").replace("Coordinated ", "").replace("Switch ", "")
    parts = [p.strip().replace("PSS+", "") for p in names.split("/")]
    if len(parts) == 1:
        row = ledger.cell_row(e, single[("I.ii", parts[0])].metrics[q])
    else:
        a, b = parts
        row = ledger.cell_row(e, switched[("I.ii", a, b)].metrics[q])
        if row["verdict"] != "reproduced":
            mine = readings[readings.pair == f"PSS+{a} / PSS+{b}"]
            hits = [f"reproduced {r.reading} ({getattr(r, q):.6g})" for r in mine.itertuples()
                    if getattr(r, f"{q}_ok")]
            row["note"] = "; ".join(hits) or "not reproduced under any reading of table5_5_readings"
    ledger.add(row)
art.add_table("table5_5_readings", readings,
              "Table 5.5 switched rows under the readings tried; *_ok: the printed cell "
              "(Mp, Ts against Ts2 and Ts5, J) is reproduced under that reading (printed "
              "values in comparison.csv). No reading reproduces all four pairs",
              "pipeline.control.simulate.simulate_switched, pipeline.control.simulate.simulate_fixed_step")
art.add_table("table5_5_readings_summary", readings.groupby("reading", sort=False)[
                  ["Mp_ok", "Ts2_ok", "Ts5_ok", "J_ok"]].sum().reset_index(),
              "Table 5.5 switched rows: printed cells reproduced per reading (of 4 pairs)",
              "chapters/chapter5.py")

# The coordinated rows' Mp and Ts (6 of 8 differ): the settling band and the gains as printed.
coord_readings = []
for x in UPFC:
    label = f"Coordinated PSS+{x}".replace("delta", "δ")
    for source, A_cl in (("ours", loops[("I.ii", x)]), ("printed Ka-Kd", printed_loops[("I.ii", x)])):
        r = single_response(("coord", source, x), A_cl, C, X0, T_END)
        row = {"row": label, "gains": source, "Mp": r.metrics["Mp"],
               "Mp_ok": ledger.cell_row(t55[(label, "Mp")], r.metrics["Mp"])["verdict"]
               == "reproduced"}
        for band in (0.005, 0.01, 0.02, 0.05):
            ts = metrics.settling_time(r.t, r.y, band)
            row[f"Ts {band:.1%}"] = ts
            row[f"Ts {band:.1%} ok"] = ledger.cell_row(t55[(label, "Ts")], ts)["verdict"] == "reproduced"
        coord_readings.append(row)
art.add_table("table5_5_coordinated_readings", pd.DataFrame(coord_readings),
              "Table 5.5 coordinated rows: Mp and the settling time for bands of 0.5-5 % of "
              "max|Δω| (= |Δω(0)| = 1), from our gains and from the printed Ka-Kd; *_ok: the "
              "printed cell is reproduced under that reading", "pipeline.control.metrics")

# %% [markdown]
# ## Case II.(i) — LQR vs LQG under noise (Table 5.6); Case II.(ii) — switched LQG (5.7)

# %%
steps, onset = int(round(T_NOISE / H_NOISE)), int(round(NOISE_ONSET / H_NOISE))
tn = np.arange(steps + 1) * H_NOISE
noisy, noisy_stats = {}, []
for x in UPFC:
    Bx = model.input_column(x)
    W, V = W_SCALE * Bx.T @ Bx, V_SCALE * C @ C.T
    K = indiv[x].K
    # LQR: the true state is fed back; only the process noise acts.
    Phi, Qd = stochastic.discretize(model.A - Bx @ K, Bx, W, H_NOISE)
    Z, _ = stochastic.simulate(Phi, stochastic.noise_factor(Qd), X0, steps, SEEDS, onset)
    noisy[(x, "LQR")] = Z[:, 1, :]
    F, N = lqg_loop(model.A, Bx, C, Bx, K, kalman[x])
    Phi, Qd = stochastic.discretize(F, N, np.block([[W, np.zeros((1, 1))],
                                                    [np.zeros((1, 1)), V]]), H_NOISE)
    Z, _ = stochastic.simulate(Phi, stochastic.noise_factor(Qd), np.concatenate([X0, X0]),
                               steps, SEEDS, onset)
    noisy[(x, "LQG")] = Z[:, 1, :]
    for ctrl in ("LQR", "LQG"):
        y = noisy[(x, ctrl)]
        ess = stochastic.steady_state_error(tn, y, ESS_WINDOW)
        mp = np.array([metrics.peak_overshoot(tn, y[:, s]) for s in range(len(SEEDS))])
        noisy_stats.append({"input": x, "controller": ctrl, "Ess_mean": ess.mean(),
                            "Ess_std": ess.std(ddof=1), "Mp_mean": mp.mean(),
                            "Mp_std": mp.std(ddof=1), "seeds": len(SEEDS)})
        ledger.not_printed(f"T5.6/{x}/{ctrl}/Ess", "Ch. 5, Table 5.6 (cells lost)",
                        "Ess (mean over seeds)", ess.mean())
art.add_table("table5_6_lqr_vs_lqg", pd.DataFrame(noisy_stats),
              f"Table 5.6: LQR vs LQG under noise — Ess = RMS of Δω over the last "
              f"{ESS_WINDOW:g} s, Mp; mean and standard deviation over {len(SEEDS)} seeds",
              "pipeline.control.stochastic")


def shown_zero(z, floor=1e-9):
    """A transmission zero as text, rounding off what is below ``floor`` (the structural
    zero at the origin comes out as ±1e-14 and would differ between machines)."""
    re_, im = (0.0 if abs(v) < floor else v for v in (z.real, z.imag))
    return f"{re_:.4g}" if im == 0 else f"{re_:.4g}{im:+.4g}j"


def lqg_noise_scale(x):
    """Why an input's Δω under noise is as large as it is: the size of the process noise
    (W = 10·BᵀB grows with the square of the input's B column), the Kalman filter's slowest
    pole (ours and from the printed L), the zeros of Δω/u the filter's poles approach when
    W/V is large, and Δω's stationary standard deviation (Lyapunov) under LQR and LQG, the
    LQG one also with the process noise alone."""
    Bx, L = model.input_column(x), kalman[x]
    W, V = W_SCALE * Bx.T @ Bx, V_SCALE * C @ C.T
    scale = stochastic.noise_scale(model.A, Bx, C, indiv[x].K, L, W, V, STATES.index(OUT))
    L_printed = np.array([[parse_printed(v)[0]] for v in printed[f"L/{x}"]["printed"]])
    return {"input": x, "BtB": float((Bx.T @ Bx)[0, 0]), "W": float(W[0, 0]),
            "W_over_V": float(W[0, 0] / V[0, 0]),
            "slowest_filter_pole": scale.slowest_filter_pole,
            "slowest_filter_pole_printed_L": float(
                np.linalg.eigvals(model.A - L_printed @ C).real.max()),
            "time_constant_s": -1 / scale.slowest_filter_pole,
            "zeros_dw_over_u": " ".join(
                shown_zero(z) for z in sorted(scale.zeros, key=lambda z: (z.real, z.imag))),
            "slow_mode_direction": " ".join(
                f"{v:.3g}" for v in scale.slow_direction),
            "std_dw_LQR": scale.std_lqr,
            "std_dw_LQG": scale.std_lqg,
            "std_dw_LQG_process_only": scale.std_lqg_process_only,
            f"max_abs_dw_LQR_seed{SEEDS[0]}": float(np.abs(noisy[(x, "LQR")][:, 0]).max()),
            f"max_abs_dw_LQG_seed{SEEDS[0]}": float(np.abs(noisy[(x, "LQG")][:, 0]).max())}


noise_scale = pd.DataFrame([lqg_noise_scale(x) for x in UPFC])
big = noise_scale.loc[noise_scale[f"max_abs_dw_LQG_seed{SEEDS[0]}"].idxmax()]
others = noise_scale[noise_scale.input != big.input]
LQG_SCALE_WHY = (
    f"Why Δω under LQG reaches {big[f'max_abs_dw_LQG_seed{SEEDS[0]}']:.0f} pu for {big.input} "
    f"(Figs 5.7–5.8): the thesis's noise model W = {W_SCALE:g}·BᵀB scales the process noise "
    f"with the square of the input's B column; for {big.input} BᵀB = {big.BtB:.4g} (its field "
    f"entry), against {others.BtB.min():.3g}–{others.BtB.max():.4g} for the other inputs, so "
    f"W/V = {big.W_over_V:.3g}. At that ratio the Kalman filter's poles go to infinity and to "
    f"the zeros of Δω/u mirrored into the left half-plane (the zeros: {big.zeros_dw_over_u}); "
    f"the one at the origin leaves a filter pole at {big.slowest_filter_pole:.3g} s⁻¹ (time "
    f"constant {big.time_constant_s:.0f} s, longer than the {T_NOISE:g} s run; "
    f"{big.slowest_filter_pole_printed_L:.3g} s⁻¹ with the printed L, so it is the thesis's "
    f"filter, not ours), whose estimation error lies in the unmeasured states (direction "
    f"[{big.slow_mode_direction}] in {', '.join(STATES)}) and enters u = −K x̂. Δω's "
    f"stationary standard deviation is {big.std_dw_LQG:.4g} pu under "
    f"LQG ({big.std_dw_LQG_process_only:.4g} from the process noise alone) against "
    f"{big.std_dw_LQR:.4g} under LQR; for the other inputs at most "
    f"{others.std_dw_LQG.max():.3g} pu. The size is the noise model's, taken as printed "
    "(Table 5.6's cells are lost in the extraction, so the thesis's own size cannot be "
    "compared), not a numerical error: the runs are sampled exactly and the filter is the "
    "printed one.")
art.add_table("lqg_noise_scale", noise_scale, "Figs 5.7–5.8, the size of Δω under noise per "
              "input: BᵀB, W = 10·BᵀB and W/V, the Kalman filter's slowest pole (ours and "
              "from the printed L) and its time constant, the zeros of Δω/u, Δω's stationary "
              "standard deviation under LQR and LQG (Lyapunov equation), and the largest "
              f"|Δω| of seed {SEEDS[0]} in the figure", "pipeline.control.stochastic.noise_scale", verdict_column="")
art.report.text(LQG_SCALE_WHY)
art.add_figure("fig5_7_lqr_vs_lqg", figures.response_grid,
               ([(x, OUT, {"LQR": noisy[(x, "LQR")][:, 0], "LQG": noisy[(x, "LQG")][:, 0]})
                 for x in UPFC], tn, T_NOISE, f"Δω under noise from {NOISE_ONSET:g} s (seed {SEEDS[0]})"),
               "Figs 5.7–5.8: LQR and LQG under process and measurement noise. "
               + LQG_SCALE_WHY.split(" (Figs", 1)[0] + ": the process noise W = 10·BᵀB is "
               f"{big.W:.3g} for {big.input} and its Kalman filter's slowest pole "
               f"{big.slowest_filter_pole:.3g} s⁻¹ (table lqg_noise_scale, text above)",
               "pipeline.control.stochastic.simulate")

# Case II.(i) claim "LQG minimizes the steady-state error compared to LQR" under readings of
# what the LQR feeds back. Each reading runs LQR and LQG on the same noise path per seed.
READINGS_LQR_FEED = {
    "(0) true state": "u = −Kx (the LQR sees no measurement noise; Table 5.6 above)",
    "(a) measured state x + v": "u = −K(x + v), v white, intensity V on every state "
                                "(V·I₄, the filter's per-channel level)",
    "(b) measured output channel": "u = −K(x + Cᵀv): the noisy Δω the filter sees replaces "
                                   "the true one, the other states exact",
}
lqg_vs_lqr = []
for x in UPFC:
    Bx = model.input_column(x)
    W, V = W_SCALE * Bx.T @ Bx, V_SCALE * C @ C.T
    F_lqg, N_lqg = lqg_loop(model.A, Bx, C, Bx, indiv[x].K, kalman[x])
    for reading in READINGS_LQR_FEED:
        if reading.startswith("(a)"):      # 4 noise channels; the filter sees the Δω one
            E, Vn, to_kf = np.eye(4), V_SCALE * np.eye(4), C
        else:                              # 1 noise channel, the filter's
            E, Vn, to_kf = (np.zeros((4, 1)) if reading.startswith("(0)") else C.T), V, np.eye(1)
        lqr_F, lqr_N = stochastic.lqr_measured_loop(model.A, Bx, Bx, indiv[x].K, E)
        kf_N = np.hstack([N_lqg[:, :1], N_lqg[:, 1:] @ to_kf])
        F, N = stochastic.common_noise((lqr_F, lqr_N), (F_lqg, kf_N))
        noise = np.block([[W, np.zeros((1, Vn.shape[1]))], [np.zeros((Vn.shape[0], 1)), Vn]])
        Phi, Qd = stochastic.discretize(F, N, noise, H_NOISE)
        Z, _ = stochastic.simulate(Phi, stochastic.noise_factor(Qd),
                                   np.concatenate([X0, X0, X0]), steps, SEEDS, onset)
        y_lqr, y_lqg = Z[:, 1, :], Z[:, 5, :]
        J_lqr, J_lqg = (np.trapezoid(y * y, tn, axis=0) for y in (y_lqr, y_lqg))
        ess_lqr, ess_lqg = (stochastic.steady_state_error(tn, y, ESS_WINDOW)
                            for y in (y_lqr, y_lqg))
        lqg_vs_lqr.append({
            "reading": reading, "input": x, "J_lqr": J_lqr.mean(), "J_lqg": J_lqg.mean(),
            "lqg_better": bool(J_lqg.mean() < J_lqr.mean()),
            "note": (f"{READINGS_LQR_FEED[reading]}; LQG lower J in "
                     f"{int(np.sum(J_lqg < J_lqr))}/{len(SEEDS)} seeds; Ess (RMS, last "
                     f"{ESS_WINDOW:g} s) LQR {ess_lqr.mean():.4g}, LQG {ess_lqg.mean():.4g}, "
                     f"LQG lower in {int(np.sum(ess_lqg < ess_lqr))}/{len(SEEDS)} seeds")})
art.add_table("lqg_vs_lqr_readings", pd.DataFrame(lqg_vs_lqr),
              "Case II.(i), 'LQG beats LQR under noise', under three readings of what the "
              f"LQR feeds back. J = ∫₀^{T_NOISE:g} Δω² dt of the true Δω (trapezoid, "
              f"{H_NOISE:g} s grid), mean over seeds {SEEDS[0]}–{SEEDS[-1]}; LQR and LQG "
              "share each seed's noise path (one exactly sampled block-diagonal system). "
              "§5.4 does not say what the LQR is fed. It applies both noises 'to the "
              "system' from 1 s on and has the Kalman filter 'reject the state & output "
              "noises', and its V = 0.1·CCᵀ is one channel, the measured Δω: of these "
              "readings only (b) uses the measurement noise the text defines; (a) needs "
              "noise on states the text never measures, (0) leaves V out of the LQR loop", "pipeline.control.stochastic.lqr_measured_loop, "
              "pipeline.control.stochastic.common_noise")

case2 = []
for x in UPFC:
    Bx = model.input_column(x)
    W, V = W_SCALE * Bx.T @ Bx, V_SCALE * C @ C.T
    Ks = {k: lqr_gain(model.A, Bx, np.eye(4), np.atleast_2d(r))[0] for k, r in R_CASE2.items()}
    S2 = switching_matrix(model.A - Bx @ Ks["K1"], model.A - Bx @ Ks["K2"], C)[0]
    Phi, fac = {}, {}
    for mode, k in ((1, "K1"), (2, "K2")):
        F, N = lqg_loop(model.A, Bx, C, Bx, Ks[k], kalman[x])
        Phi[mode], Qd = stochastic.discretize(F, N, np.block([[W, np.zeros((1, 1))],
                                                              [np.zeros((1, 1)), V]]), H_NOISE)
        fac[mode] = stochastic.noise_factor(Qd)
    s_norm = np.abs(S2).max()

    def thesis_rule(Z, S2=S2):             # σ = 1 if x̂'Sx̂ ≤ 0, on the estimate
        xh = Z[4:]
        return np.where(np.einsum("is,ij,js->s", xh, S2, xh) <= 0, 1, 2)

    def hysteresis_rule(S2=S2):            # our addition: switch only past a band
        held = {}

        def rule(Z):
            xh = Z[4:]
            g = np.einsum("is,ij,js->s", xh, S2, xh) / (np.einsum("is,is->s", xh, xh) * s_norm)
            prev = held.get("m", np.where(g <= 0, 1, 2))
            held["m"] = np.where(g > HYSTERESIS, 2, np.where(g < -HYSTERESIS, 1, prev))
            return held["m"]
        return rule

    for label, rule in (("thesis rule", thesis_rule),
                        (f"with hysteresis {HYSTERESIS:g} (ours)", hysteresis_rule())):
        Z, sig = stochastic.simulate(Phi, fac, np.concatenate([X0, X0]), steps, SEEDS, onset,
                                     rule=rule)
        y = Z[:, 1, :]
        J = np.trapezoid(y * y, tn, axis=0)
        switches = np.count_nonzero(np.diff(sig[:-1], axis=0), axis=0)
        case2.append({"input": x, "controller": f"switch K1/K2, {label}", "J_mean": J.mean(),
                      "J_std": J.std(ddof=1), "switches_mean": switches.mean(),
                      "switches_max": int(switches.max())})
        if label == "thesis rule":
            noisy[(x, "switch")] = y
            ledger.not_printed(f"T5.7/{x}/switch/J", "Ch. 5, Table 5.7 (cells lost)",
                            "J (mean over seeds)", J.mean())
    for k in ("K1", "K2"):
        mode = 1 if k == "K1" else 2
        Z, _ = stochastic.simulate(Phi[mode], fac[mode], np.concatenate([X0, X0]), steps,
                                   SEEDS, onset)
        J = np.trapezoid(Z[:, 1, :] ** 2, tn, axis=0)
        noisy[(x, k)] = Z[:, 1, :]
        case2.append({"input": x, "controller": f"LQG {k}", "J_mean": J.mean(),
                      "J_std": J.std(ddof=1), "switches_mean": 0.0, "switches_max": 0})
        ledger.not_printed(f"T5.7/{x}/{k}/J", "Ch. 5, Table 5.7 (cells lost)", "J (mean)", J.mean())
art.add_table("table5_7_switched_lqg", pd.DataFrame(case2),
              f"Table 5.7: J = ∫₀^{T_NOISE:g} Δω² dt (trapezoid on the {H_NOISE:g} s grid of "
              f"the exact sampled runs), mean and spread over {len(SEEDS)} seeds; the switching "
              "law is evaluated on the estimate every step", "pipeline.control.stochastic")
art.add_figure("fig5_9_switched_lqg", figures.response_grid,
               ([(x, OUT, {"LQG K1": noisy[(x, "K1")][:, 0], "LQG K2": noisy[(x, "K2")][:, 0],
                           "Switch": noisy[(x, "switch")][:, 0]}) for x in UPFC],
                tn, T_NOISE, f"Switching between two LQG controllers (seed {SEEDS[0]})"),
               "Figs 5.9–5.10: Δω for LQG K1, K2 and the switched LQG loop",
               "pipeline.control.stochastic.simulate")
for (x, ctrl), y in noisy.items():      # seed SEEDS[0], every 10 ms
    art.recording.output(f"/noise/{x}", ctrl, tn[::10], y[::10, 0], "noise",
                         f"{x} · d_omega (seed {SEEDS[0]})")
run.add_switching_events(switched)
ESS_DEFINITION = f" Ess: RMS of Δω over the last {ESS_WINDOW:g} s of a noisy run."

# %% [markdown]
# ## How far from optimal — certified lower bound and better laws

# %%
from pipeline.replication.optimality import add_optimality_section

optimality = add_optimality_section(art, [
    ({"case": case, "master": a, "alternate": b}, loops[(case, a)], loops[(case, b)], C, X0)
    for case, a, b in S], T_END, "switched pairs of chapter 5 (cases I.(i), I.(ii))")

# %% [markdown]
# ### All four UPFC inputs' loops at once (case I.(i))

# %%
from pipeline.replication.optimality import n_loop_table

best_pair = optimality[optimality["case"] == "I.i"]["J∞ best"].min()
four = n_loop_table([({"case": "I.i"}, [loops[("I.i", x)] for x in UPFC], C, X0)], UPFC, T_END,
                    pairwise={("I.i",): best_pair})
art.report.text(
    "Switching among the four single-input loops of case I.(i) (mB, δB, mE, δE) at once: the "
    "certified bound over every switching among the four, min-switching σ = argmin xᵀPᵢx "
    "among them (σ held over steps of h, the modes exact; its error the change from h/2 to "
    "h/4) and the DP law among the four loops and the Filippov midpoint of every pair. "
    f"Min-switching is {100 * four['gap min-switching (all loops)'].iloc[0]:.1f} % and the DP "
    f"law {100 * four['gap DP law (all loops)'].iloc[0]:.1f} % above the four-loop bound; "
    "against the best pairwise law of case I.(i) and the single loops they change J by "
    f"{100 * four['min-switching vs best before'].iloc[0]:+.1f} % and "
    f"{100 * four['DP law vs best before'].iloc[0]:+.1f} %.")
art.add_table("optimality_four_inputs", four,
              "The four UPFC inputs' loops at once: certified bound, each loop, sampled "
              "min-switching, the DP law", "pipeline.replication.optimality.n_loop_table")


# %%
comparison = run.finish(extra_definitions=ESS_DEFINITION)
