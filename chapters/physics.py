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
# # Physics — from machine and network data to the thesis's models, and the switched
# # designs through a fault on the nonlinear plant
#
# The thesis takes its A and B from other papers and prints no machine data. Here the
# nonlinear SMIB + UPFC plant of `pipeline.physics.plant` (H. F. Wang's model) regenerates the
# models where data can be found, ANDES cross-checks the linearization, and the thesis's
# kind of designs (Bryson LQR per load, switched between loads by Algorithm II) run through
# a three-phase fault on the nonlinear plant: linear prediction against nonlinear result,
# and the critical clearing time with and without switching.

# %%
from dataclasses import replace

import numpy as np
import pandas as pd

from pipeline.present import figures
from pipeline.physics import nonlinear
from pipeline.physics import plant as physics
from pipeline.replication import physics_fits
from pipeline.present.artifacts import Artifacts
from pipeline.present.document import Heading, Table, Text
from pipeline.replication.chapter import OPTIONS, ROOT
from pipeline.replication import compare
from pipeline.replication.compare import Ledger, scoreboard
from pipeline.io.model_file import load_models, models_toml
from pipeline.runtime import progress
from pipeline.runtime.outputs import OutputDir
from pipeline.study import Lqr, Place, design_loop
from pipeline.control.switching import santarelli_matrix, santarelli_vectors, switching_matrix

SCRIPT = "chapters/physics.py"
progress.set_context("physics")     # the prefix of its progress lines
PLANTS = ROOT / "data/physics/plants.toml"
out = OutputDir(OPTIONS.out or ROOT / "reports" / "physics", ("physics", ""))
art = Artifacts("Physics — machine data, the thesis's models, and faults on the nonlinear "
                "plant", SCRIPT, "physics")
ledger = Ledger(PLANTS)
printed_models = {ch: load_models(ROOT / f"data/models/{ch}.toml")
                  for ch in ("chapter4", "chapter6")}

# The light / normal / heavy operating points of the nonlinear study (P at Vt = 1.0; the
# thesis prints none: these bracket its loads, and give Q = 0.00, 0.13, 0.34).
LOADS = {"light": 0.2, "normal": 0.8, "heavy": 1.2}
VT = 1.0
INPUTS = ["mB", "deltaB", "mE", "deltaE"]
SCENARIOS = {1: ("light", "normal"), 2: ("normal", "heavy")}
OUTPUT = "d_omega"                 # J = ∫ Δω² dt after clearing; S for Δω
FAULT = nonlinear.Fault(t_on=0.1, duration=0.05, bus="E")   # the small fault
T_END = 5.0                        # s
STEP = 1e-3                        # s, controller sampling
DWELL = 0.02                       # s, minimum dwell of the sampled switched controller's runs
LIMITS = {"mB": (-0.07, 0.9), "deltaB": (-0.6, 0.6), "mE": (-0.5, 0.05),
          "deltaE": (-0.6, 0.6)}   # input deviations: modulation indices stay in [0, 1]

art.report.text(
    "**Set-up.** Plant data: `data/physics/plants.toml`. The nonlinear study uses Wang's "
    "machine and network with KA = 50, TA = 0.05 (plant `wang_ka50`) at P = "
    + ", ".join(f"{p:g} ({n})" for n, p in LOADS.items()) + f" with Vt = {VT:g}; the UPFC "
    "settings at each point are the ones that exchange no power there "
    "(`pipeline.physics.plant.idle_upfc`). Fault: three-phase at bus E, on at "
    f"{FAULT.t_on:g} s for {FAULT.duration * 1e3:g} ms, then cleared with the network "
    f"restored. Controller: sampled every {STEP * 1e3:g} ms, u = u₀ − K_σ(x − x₀), input "
    "deviations clipped to " + ", ".join(f"{k} ∈ [{a:g}, {b:g}]" for k, (a, b) in LIMITS.items())
    + "; exciter ceiling ±6 pu (windup-free: the field voltage is clamped after every RK4 "
    f"substep). Horizon {T_END:g} s; J = ∫ Δω² dt from clearing to the end. The fault acts "
    "on whole controller samples (50 ms = 50 samples), and the linear prediction starts at "
    "the clearing instant.\n\n"
    f"**Stability.** A run is *stable* when it returns to the post-fault equilibrium (the "
    f"pre-fault point: the network is restored): {nonlinear.RETURN_CRITERION}. The columns "
    "`end Δδ centre`, `end Δδ swing` and `end Δω` say where each run ends up; `pole slip` is "
    "the first-swing test alone.\n\n"
    "**CCT.** The longest fault (whole samples, bisection to 2 ms) whose run is stable by "
    "the same criterion over the horizon in `cct_horizon_s` (`cct_criterion`); `CCT holds "
    "at 2× horizon` repeats the run at the CCT over twice the horizon. A loop whose "
    "linearization at the post-fault equilibrium (a switched law: its master loop) has an "
    "eigenvalue with real part ≥ 0 gets no CCT (status `no stable equilibrium`): a run that "
    "keeps synchronism over the horizon would only slip a pole later (the open-loop plants "
    "here: see the findings).\n\n"
    "**Convergence.** Every nonlinear run reported is repeated with twice the RK4 substeps "
    f"(h/2, same sampling); `converged` is False where Δδ differs by more than "
    f"{nonlinear.CONVERGENCE_TOL['d_delta']:g} rad anywhere or J by more than "
    f"{nonlinear.CONVERGENCE_TOL['J']:g} relative. Such runs are flagged, and left out of the "
    "summary numbers of the findings.\n\n"
    "**Switch counts.** `σ changes, sampled` counts every sample at which the sampled "
    "controller picked the other gain (at 1 ms it chatters where the exact motion slides); "
    "`motion changes, sampled` counts it as the exact switched solution counts its own "
    "`motion changes, linear` — a mode change, or an entry into or exit from sliding, with "
    f"a stretch of σ holds shorter than {nonlinear.CHATTER * 1e3:g} ms counted as one sliding "
    "episode. Only these two are of the same kind. The switched laws are also run with a "
    f"minimum dwell of {DWELL * 1e3:g} ms (`… {DWELL * 1e3:g} ms dwell` columns).")

# %% [markdown]
# ## The chapter-4 PSS-only model from textbook data

# %%
art.report.heading("The chapter-4 PSS-only model from textbook data")
smib = physics.load_plant(PLANTS, "textbook_smib")
smib_op = physics.operating_point(smib)
smib_lin = physics.linearize(smib, smib_op)
printed_pss = printed_models["chapter4"]["smib_pss"]


for (i, j), value in np.ndenumerate(printed_pss.A):
    if value != 0.0:                     # zeros are structural: nothing to regenerate
        ledger.add(compare.row(f"ch4/smib_pss/A[{i + 1},{j + 1}]", printed_pss.location,
                               "A regenerated from textbook data", repr(float(value)),
                               smib_lin.A[i, j]))
art.add_table("ch4_pss_constants", pd.DataFrame(
    [{"constant": k, "value": v} for k, v in smib_lin.K.items() if k.startswith("K")]),
    f"Heffron–Phillips constants of the textbook SMIB at P = {smib_op.P:g}, "
    f"Q = {smib_op.Q:g} (terminal), Vt = {smib_op.Vt:.5g}", "pipeline.physics.plant.linearize",
    verdict_column="")

# %% [markdown]
# ## The chapter-4 UPFC and chapter-6 models: what the physics can and cannot explain

# %%
art.report.heading("The chapter-4 UPFC and chapter-6 models: what the physics can and cannot explain")
fits = physics_fits.stored_fits()     # the search's outcome (make physics-search), re-verified
art.add_table("fits", physics_fits.summary(fits),
              "Best fits of Wang's SMIB + UPFC model to each printed model (every machine, "
              "network, UPFC and operating-point parameter free; all 384 column "
              "assignments searched), and joint fits of the three chapter-6 loads (the "
              f"search's outcome is stored in `{physics_fits.SEARCH_FILE}`, made by "
              f"`{physics_fits.SEARCH_COMMAND}`; this report rebuilds each fit from it and "
              "checks its errors)",
              "pipeline.replication.physics_fits.thesis_fits, stored_fits", verdict_column="")
art.add_table("rank_test", pd.DataFrame(
    [{"model": k, "max change (printed digits)": r["max_units"],
      "rms change (printed digits)": r["rms_units"], "third singular value": r["sv"][2]}
     for k, r in fits["rank"].items()]),
    "A test no parameter can pass or fail: in this model [A[2:4,1] B[2:4,UPFC]] has rank 2 "
    "for every plant, operating point and labelling; the smallest change of the print that "
    "makes it so, in units of the last printed digit (above about 1: the print cannot come "
    "from this model)", "pipeline.physics.fit.rank_test", verdict_column="")
FIT_LOCATION = {"upfc": ("chapter4", "ch4/upfc"), "light": ("chapter6", "ch6/light"),
                "normal": ("chapter6", "ch6/normal"), "heavy": ("chapter6", "ch6/heavy")}
for name, search in fits["search"].items():
    chapter, id = FIT_LOCATION[name]
    model, best = printed_models[chapter][name], search.labelled
    note = (f"best fit of the physics (labelled columns): max relative error "
            f"{best.max_rel:.3g}; the rank test needs a change of "
            f"{fits['rank'][name]['max_units']:.3g} printed digits")
    # Only the entries a fit had to match: printed zeros are structural, and A[1][2],
    # A[3][4], A[4][4] set ω0, T'do and TA (read, not fitted).
    for e in best.table[best.table.kind == "fitted"].itertuples():
        rec = compare.row(f"{id}/{e.matrix}[{e.row + 1},{e.col + 1}]", model.location,
                          f"{e.matrix} regenerated by the best fit", repr(e.printed),
                          e.regenerated)
        if rec["verdict"] != "reproduced":
            rec["note"] = note
        ledger.add(rec)

# %% [markdown]
# ## ANDES, a peer simulator, on the same data

# %%
art.report.heading("ANDES, a peer simulator, on the same data")
progress.say("ANDES: the chapter-4 SMIB's modes from the peer simulator")
try:
    from pipeline.physics.andes_smib import andes_smib_modes, sort_eigenvalues
    like = replace(smib, machine=replace(smib.machine, omega0=2 * np.pi * 60.0))
    ours = sort_eigenvalues(np.linalg.eigvals(
        physics.linearize(like, physics.operating_point(like)).A))
    theirs = andes_smib_modes(smib, smib_op).kept
    printed_eig = sort_eigenvalues(np.linalg.eigvals(printed_pss.A))
    text = lambda z: f"{z.real:.6f} {z.imag:+.6f}j"
    art.add_table("andes_eigenvalues", pd.DataFrame(
        {"ANDES (GENROU + SEXS)": map(text, theirs),
         "ours (same data, ω0 = 2π·60)": map(text, ours),
         "|ANDES − ours| / |ours|": np.abs(theirs - ours) / np.abs(ours),
         "eig(printed A)": map(text, printed_eig)}),
        "Eigenvalues of the chapter-4 SMIB: ANDES 2.0.0 against our linearization on the same "
        "data, and the printed model's", "pipeline.physics.andes_smib.andes_smib_modes",
        verdict_column="")
except ImportError:
    art.report.text("ANDES is not installed (the `peers` extra): cross-check skipped.")

# %% [markdown]
# ## Designs through a fault: light / normal / heavy, switched by Algorithm II

# %%
art.report.heading("Designs through a fault: light / normal / heavy, switched by Algorithm II")
base = physics.load_plant(PLANTS, "wang_ka50")
plants, ops, models = {}, {}, {}
for load, P in LOADS.items():
    plants[load], ops[load] = physics.idle_upfc(base, P=P, Vt=VT)
    models[load] = physics.linearize(plants[load], ops[load]).to_model(
        load, inputs=INPUTS, location=f"pipeline.physics.plant: plant wang_ka50 at P = "
        f"{LOADS[load]:g}, Vt = {VT:g}, idle UPFC (Q = {ops[load].Q:.4g})")
art.add_text_file("models_light_normal_heavy.toml", models_toml(
    [models[load] for load in LOADS], "Wang's SMIB + UPFC linearized at the light, normal and "
    "heavy points of reports/physics (idle UPFC settings); made by chapters/physics.py"))
designs = {(load, inp): design_loop(models[load], inp, Lqr("bryson"))
           for load in LOADS for inp in INPUTS}
C = models["light"].output_row(OUTPUT)
S = {(sc, inp): switching_matrix(designs[(a, inp)].A_cl, designs[(b, inp)].A_cl, C)[0]
     for sc, (a, b) in SCENARIOS.items() for inp in INPUTS}


def laws(sc, inp):
    """The three controllers of a scenario on the master's plant: the master's gain, the
    alternate's gain, and the two switched by the scenario's S (as the thesis designs it:
    from the two loads' own closed loops)."""
    a, b = SCENARIOS[sc]
    ka, kb = designs[(a, inp)].K, designs[(b, inp)].K
    lim = {inp: LIMITS[inp]}
    return {f"{a} gain": nonlinear.FeedbackLaw((ka,), (inp,), None, lim),
            f"{b} gain": nonlinear.FeedbackLaw((kb,), (inp,), None, lim),
            "switched": nonlinear.FeedbackLaw((ka, kb), (inp,), S[(sc, inp)], lim)}


def each(fn, arg_tuples, what):
    """``[fn(*a) for a in arg_tuples]`` in this process: a fault response costs about 50 ms,
    less than a worker's start with its compiled kernels (measured: 10 s CPU of the stage
    with workers, see README). ``what`` names the work on the progress line (a bar on a
    terminal, a line per quarter in a log; nothing for work under 2 s)."""
    bar, out = progress.Progress(what, len(arg_tuples)), []
    for a in arg_tuples:
        out.append(fn(*a))
        bar.advance()
    return out


cases = [(sc, inp, name) for sc in SCENARIOS for inp in INPUTS for name in laws(sc, inp)]
responses = dict(zip(cases, each(nonlinear.fault_response, [
    (plants[SCENARIOS[sc][0]], ops[SCENARIOS[sc][0]], laws(sc, inp)[name], FAULT, T_END,
     STEP, OUTPUT) for sc, inp, name in cases], "fault runs")))
switched_cases = [(sc, inp) for sc in SCENARIOS for inp in INPUTS]
dwelled = dict(zip(switched_cases, each(nonlinear.fault_response, [
    (plants[SCENARIOS[sc][0]], ops[SCENARIOS[sc][0]],
     replace(laws(sc, inp)["switched"], dwell=DWELL), FAULT, T_END, STEP, OUTPUT, 2e-3, False)
    for sc, inp in switched_cases], "fault runs with a dwell time")))
rows = []
for (sc, inp, name), r in responses.items():
    row = {"scenario": sc, "input": inp, "controller": name, **r.metrics()}
    if name == "switched":
        d = dwelled[(sc, inp)].metrics()
        row.update({f"J nonlinear, {DWELL * 1e3:g} ms dwell": d["J nonlinear"],
                    f"σ changes, {DWELL * 1e3:g} ms dwell": d["σ changes, sampled"],
                    f"stable, {DWELL * 1e3:g} ms dwell": d["stable"],
                    f"converged, {DWELL * 1e3:g} ms dwell": d["converged"]})
    rows.append(row)
perf = pd.DataFrame(rows)
perf["J nonlinear / linear"] = perf["J nonlinear"] / perf["J linear"]
art.add_table("fault_linear_vs_nonlinear", perf,
              f"A {FAULT.duration * 1e3:g} ms fault at bus E: the nonlinear plant under each "
              "controller against the linear prediction from the clearing instant, where each "
              "run ends up, its convergence check (2× substeps), and the critical clearing "
              "time with its horizon, status and check at twice the horizon (stable, CCT: the "
              "criterion of the set-up)", "pipeline.physics.nonlinear.simulate, critical_clearing_time",
              verdict_column="")

for sc, (a, b) in SCENARIOS.items():
    panels = []
    for inp in INPUTS:
        curves = {}
        for name in laws(sc, inp):
            run = responses[(sc, inp, name)].run
            curves[name] = run.deviation()[:, physics.STATES.index(OUTPUT)]
        panels.append((inp, OUTPUT, curves))
    art.add_figure(f"fault_scenario{sc}", figures.response_grid,
                   (panels, responses[(sc, INPUTS[0], f"{a} gain")].run.t, T_END,
                    f"Scenario {sc} on the {a}-load plant: Δω through the fault"),
                   f"Δω through a {FAULT.duration * 1e3:g} ms fault at bus E, scenario {sc} "
                   f"({a}/{b}): each gain alone and switched", "pipeline.physics.nonlinear.simulate")
    for inp in INPUTS:      # σ as the sampled controller picked it (every STEP)
        runs = {name: responses[(sc, inp, name)].run for name in laws(sc, inp)}
        sw, k0 = runs["switched"], responses[(sc, inp, "switched")].k0
        j = physics.STATES.index(OUTPUT)
        art.record_sampled_switched(
            f"/scenario{sc}/{inp}", sw.t, {name: r.deviation()[:, j] for name, r in runs.items()},
            sw.sigma, sw.deviation(), (f"scenario {sc}", f"{inp} · {OUTPUT}"), physics.STATES,
            S=S[(sc, inp)], energy_from=sw.t[k0], energy_title="running J from clearing")
art.record_design("Bryson LQR gains per load and input (u = −kx)",
                  {f"{load} · {inp}": d.K for (load, inp), d in designs.items()}, physics.STATES)
art.record_design("Switching matrices (Algorithm II, C = Δω)", {
    f"scenario {sc} ({SCENARIOS[sc][0]} / {SCENARIOS[sc][1]}) · {inp}": M
    for (sc, inp), M in S.items()}, physics.STATES)

# %% [markdown]
# ## The chapter-4 coordinated PSS + δE recipe through a fault (Algorithm I)

# %%
art.report.heading("The chapter-4 coordinated PSS + δE recipe through a fault (Algorithm I)")
# §4.4–4.6's recipe on Wang's plant with KA = 100, TA = 0.01 (the printed ch. 4 model
# cannot come from this model: see the rank test): K1 = LQR (Q = I, R = I) on [PSS, δE];
# K2 = place with the two real eigenvalues of A1 - B K1 kept and the complex pair moved to
# -1 and +1 (the thesis's "λ = −10005 −1 −1 1"); Algorithm I's F1, F2 from A2.
wang, wang_op = physics.idle_upfc(physics.load_plant(PLANTS, "wang"), P=0.8, Vt=VT)
coordinated = physics.linearize(wang, wang_op).to_model("wang", inputs=("PSS", "deltaE"))
K1c = design_loop(coordinated, ("PSS", "deltaE"), Lqr("custom", np.eye(4), np.eye(2)))
kept = np.sort(np.linalg.eigvals(K1c.A_cl)[np.abs(np.linalg.eigvals(K1c.A_cl).imag) < 1e-9].real)
K2c = design_loop(coordinated, ("PSS", "deltaE"), Place(tuple(kept[:2]) + (-1.0, 1.0)))
Mc = santarelli_matrix(*santarelli_vectors(K2c.A_cl))
COORD_LIMITS = {"PSS": (-0.1, 0.1), "deltaE": LIMITS["deltaE"]}
coord_laws = {"K1 (LQR)": nonlinear.FeedbackLaw((K1c.K,), ("PSS", "deltaE"), None, COORD_LIMITS),
              "switched K1/K2 (Alg. I)": nonlinear.FeedbackLaw(
                  (K1c.K, K2c.K), ("PSS", "deltaE"), Mc, COORD_LIMITS)}
coord = dict(zip(coord_laws, each(nonlinear.fault_response, [
    (wang, wang_op, law, FAULT, T_END, STEP, OUTPUT) for law in coord_laws.values()],
    "coordinated fault runs")))
art.add_table("coordinated_fault", pd.DataFrame(
    [{"controller": name, **r.metrics()} for name, r in coord.items()]),
    "Coordinated PSS + δE on Wang's plant (P = 0.8, Vt = 1, KA = 100, TA = 0.01): the "
    "LQR loop and the Algorithm I switched loop through the same fault; K1 = "
    f"{np.array2string(K1c.K, precision=4)}, K2 poles {np.round(kept[:2], 3).tolist()} + "
    "[−1, +1]", "pipeline.physics.nonlinear.fault_response", verdict_column="")
art.add_figure("coordinated_fault", figures.response_grid,
               ([("Δω", OUTPUT, {name: r.run.deviation()[:, 1] for name, r in coord.items()}),
                 ("Δδ", "d_delta", {name: r.run.deviation()[:, 0] for name, r in coord.items()})],
                coord["K1 (LQR)"].run.t, T_END, "Coordinated PSS + δE through the fault"),
               "Coordinated PSS + δE: LQR K1 and the Algorithm I switched loop through the "
               "fault (nonlinear plant)", "pipeline.physics.nonlinear.simulate")

# %% [markdown]
# ## Findings (computed from the tables above)

# %%
cmp = ledger.table()
by_model = cmp.assign(model=cmp.id.str.rsplit("/", n=1).str[0]).groupby("model")
pss_rows = cmp[cmp.id.str.startswith("ch4/smib_pss")]
helps = []
for (sc, inp), g in perf.groupby(["scenario", "input"]):
    single = g[g.controller != "switched"]["CCT (s)"].max()
    switched = g[g.controller == "switched"]["CCT (s)"].iloc[0]
    helps.append(switched > single + 2e-3)
sw = perf[perf.controller == "switched"]
trusted = sw[sw["converged"] & sw["stable"]]
open_loop = {f"{load} (wang_ka50)": nonlinear.loop_eigenvalue(plants[load], ops[load], None)
             for load in LOADS}
open_loop["P = 0.8 (wang)"] = nonlinear.loop_eigenvalue(wang, wang_op, None)
reported = [(plants[SCENARIOS[sc][0]], r) for (sc, _, _), r in responses.items()] + \
    [(plants[SCENARIOS[sc][0]], r) for (sc, _), r in dwelled.items()] + \
    [(wang, r) for r in coord.values()]
dc = [(np.abs(nonlinear.dc_link_power(p, r.run)), r) for p, r in reported]
dc_peak = max(float(P.max()) for P, _ in dc)
dc_peak_trusted = max(float(P.max()) for P, r in dc
                      if r.run.stable() and nonlinear.convergence(r.run, r.fine, OUTPUT)["converged"])
dc_peak_cleared = max(float(P[r.run.k_clear:].max()) for P, r in dc)
unconverged = [f"{r['scenario']}/{r['input']}/{r['controller']}"
               for r in perf.to_dict("records") if not r["converged"]]
unstable = [f"{r['scenario']}/{r['input']}/{r['controller']} (ends at Δδ = "
            f"{r['end Δδ centre (rad)']:.3g} ± {0.5 * r['end Δδ swing (rad)']:.2g} rad)"
            for r in perf.to_dict("records") if not r["stable"]]
coord_table = pd.DataFrame([{"controller": name, **r.metrics()} for name, r in coord.items()])
dwell_col = f"σ changes, {DWELL * 1e3:g} ms dwell"
findings = [
    f"- **Chapter-4 PSS-only model regenerated from textbook data:** "
    f"{(pss_rows.verdict == 'reproduced').sum()} of {len(pss_rows)} non-zero entries of A within "
    "the printed digits; " + "; ".join(
        f"{r.id.split('/')[-1]} = {r.reproduced:.6g} against the printed {r.thesis:g}"
        for r in pss_rows[pss_rows.verdict != "reproduced"].itertuples()) + ".",
    "- **Chapter-4 UPFC and chapter-6 models:** " + "; ".join(
        f"{k}: best fit max relative error {fits['search'][k].labelled.max_rel:.2g}, rank "
        f"test {fits['rank'][k]['max_units']:.2g} printed digits off"
        for k in fits["search"]) + ". No set of machine, network, UPFC and operating-point "
    "data reproduces them to their printed digits; the chapter-6 fits need an infinite bus "
    "near 0.15 pu (see the fits table).",
    f"- **Through a {FAULT.duration * 1e3:g} ms fault:** switching raised the critical "
    f"clearing time by more than the 2 ms resolution in {sum(helps)} of {len(helps)} "
    f"scenario × input cases (CCTs over a {T_END:g} s horizon; "
    f"{int((perf['CCT holds at 2× horizon'] == True).sum())} of "
    f"{int(perf['CCT holds at 2× horizon'].notna().sum())} hold at twice it). "
    f"Stable by the criterion: {int(perf['stable'].sum())} of {len(perf)} runs"
    + (f" (not: {', '.join(unstable)})" if unstable else "") + "; converged at 2× substeps: "
    f"{int(perf['converged'].sum())} of {len(perf)}"
    + (f" (not: {', '.join(unconverged)})" if unconverged else "") + ". "
    + (f"Nonlinear J / linear prediction of the {len(trusted)} stable, converged switched "
       f"runs: {trusted['J nonlinear / linear'].min():.2f}–"
       f"{trusted['J nonlinear / linear'].max():.2f}. " if len(trusted) else "")
    + f"Counted alike (mode changes and sliding entries/exits), the switched runs change "
    f"their motion {int(sw['motion changes, sampled'].sum())} times sampled against "
    f"{int(sw['motion changes, linear'].sum())} times in the exact linear motion; the "
    f"sampled controller itself changes σ {int(sw['σ changes, sampled'].sum())} times "
    f"(chattering where the exact motion slides), {int(sw[dwell_col].sum())} times with a "
    f"{DWELL * 1e3:g} ms minimum dwell.",
    "- **Open loop** (inputs held), the largest real part of the plant's eigenvalues: "
    + ", ".join(f"{k}: {v:+.3f} 1/s" for k, v in open_loop.items()) + f". Where it is ≥ 0 "
    f"({', '.join(k for k, v in open_loop.items() if v >= 0) or 'none'}) the swing mode is in "
    "the right half plane: without control there is no stable post-fault equilibrium, hence "
    "no CCT.",
    "- **Coordinated PSS + δE (Algorithm I):** " + "; ".join(
        f"{r['controller']}: stable {r['stable']}, ends at Δδ = "
        f"{r['end Δδ centre (rad)']:.3g} ± {0.5 * r['end Δδ swing (rad)']:.2g} rad, "
        f"converged {r['converged']} "
        f"(Δδ changes by {r['max |δ − δ(2× substeps)| (rad)']:.2g} rad at 2× substeps, "
        f"σ changes {r['σ changes, sampled']} → {r['switches (2× substeps)']})"
        for r in coord_table.to_dict("records")) + ".",
    "- **Modelling assumptions that drive these results:** (1) the DC-link voltage is held "
    "at Vdc (no DC capacitor dynamics): the converters then exchange real power with the "
    f"network freely — the DC link supplies or absorbs up to {dc_peak:.3g} pu of real power in the runs "
    f"reported ({dc_peak_cleared:.3g} pu after clearing; {dc_peak_trusted:.3g} pu in the "
    "stable, converged ones), where a real UPFC's DC link must balance the two converters "
    "and its voltage would sag; (2) the "
    "converter angles δE, δB are measured in the rotor's d–q frame (they turn with δ), not "
    "against a fixed network reference or the bus voltage, so a held angle is a voltage that "
    "swings with the rotor.",
]
art.report.blocks[:0] = [Heading(2, "Findings"), Text("\n".join(findings)),
                         Table(scoreboard(cmp), "Regenerated model entries by verdict")]
art.report.table(cmp, "Every regenerated entry against the model file (tolerance: half a "
                 "unit of the last digit the file holds)")
art.add_csv("comparison.csv", cmp)
target = art.write(out, "physics")
print(f"physics: {len(cmp)} model entries compared; {len(perf)} fault runs; outputs in {target}")
