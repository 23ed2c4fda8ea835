"""Grids on ANDES (pipeline.physics.grid): timings and the SMIB fault cross-check.

    .venv/bin/python bench/grid_benchmark.py            # linear-model timings
    .venv/bin/python bench/grid_benchmark.py --fault    # + δ(t) through a fault, ANDES vs ours
    .venv/bin/python bench/grid_benchmark.py --switched # + 10-s Kundur runs, switched control

Timings: loading a case with a UPFC on a line (two loads: the case's own power flow gives the
idle settings), the linear model (A, B, C), and ANDES's own eigenvalue routine, for Kundur's
two-area system and IEEE 39. The fault check runs Wang's SMIB + UPFC (rotor frame, Vdc
held) through a 50-ms fault at bus E in ANDES's time-domain simulation and in
pipeline.physics.nonlinear.simulate at several of our steps.
"""
import math
import sys
import time

import numpy as np


def timings():
    t0 = time.perf_counter()
    from pipeline.physics.grid.cases import add_upfc
    from pipeline.physics.grid.linear import linearize_case
    from pipeline.physics.grid.upfc_model import pycode_path
    pycode_path()
    print(f"import + generated code: {time.perf_counter() - t0:.2f} s")
    for case, line in (("kundur_full", "Line_5"), ("ieee39_full", "Line_1")):
        t = time.perf_counter()
        ss = add_upfc(case, line)
        tc = time.perf_counter() - t
        t = time.perf_counter()
        g = linearize_case(ss, lines=[line])
        tl = time.perf_counter() - t
        t = time.perf_counter()
        ss.EIG.run()
        te = time.perf_counter() - t
        print(f"{case}: {g.A.shape[0]} states; case with UPFC {tc:.2f} s, linear model "
              f"{tl:.3f} s (ANDES EIG {te:.3f} s); total {tc + tl:.2f} s")


def fault():
    from dataclasses import replace
    from pipeline.physics import plant as physics, nonlinear as nl
    from pipeline.physics.grid import cases
    from pipeline.replication.chapter import ROOT
    plant = physics.load_plant(ROOT / "data/physics/plants.toml", "wang")
    plant = replace(plant, machine=replace(plant.machine, omega0=2 * math.pi * 60))
    op = physics.operating_point(plant)
    f = nl.Fault(0.1, 0.05, "E", 1e-2)
    ss = cases.smib_upfc_case(plant, op, fault=f)
    ss.TDS.config.tf, ss.TDS.config.fixt, ss.TDS.config.tstep = 3.0, 1, 1e-3
    ss.TDS.config.no_tqdm = 1
    t = time.perf_counter()
    ss.TDS.run()
    print(f"ANDES 3-s run at h = 1 ms: {time.perf_counter() - t:.1f} s")
    tt = np.asarray(ss.dae.ts.t)
    d = np.asarray(ss.dae.ts.x[:, ss.GENROU.delta.a[0]])
    for step in (1e-3, 5e-4, 2.5e-4, 1e-4):
        run = nl.simulate(plant, op, None, f, t_end=3.0, step=step)
        gap = np.max(np.abs(d - np.interp(tt, run.t, run.x[:, 0])))
        print(f"our step {step:g} s: max |δ_ANDES − δ_ours| = {gap:.2e} rad "
              f"(swing {np.max(np.abs(run.x[:, 0] - op.x[0])):.3f} rad)")


def switched(repeats=5, t_end=10.0, step=0.01):
    """A 10-s Kundur run through a 50-ms fault at bus 8 with the sampled switched controller
    (SWCTRL on the UPFC's mB; LQR loops Q = I, R = 1 at load 1.0 and 0.9, Algorithm II's S
    for ω1 − ω3): the median of ``repeats`` runs (ANDES's TDS.run only; building the case
    is timed apart), wall and CPU, with the load average."""
    import os
    from pipeline.control.design import lqr_gain
    from pipeline.control.switching import switching_matrix
    from pipeline.physics.grid import faults as F
    from pipeline.physics.grid.cases import add_upfc
    from pipeline.physics.grid.linear import linearize_case
    from pipeline.physics.grid.scaling import scale
    acl, gains = [], []
    for load in (1.0, 0.9):
        g = linearize_case(add_upfc("kundur_full", "Line_5",
                                    prepare=lambda s, x=load: scale(s, x, x)),
                           buses=[], speeds=False)
        B = g.B[:, [g.model.inputs.index("UPFC_1 mB")]]
        K = lqr_gain(g.A, B, np.eye(g.A.shape[0]), np.eye(1))[0]
        acl.append(g.A - B @ K)
        gains.append(K)
    states = g.model.states
    S = switching_matrix(*acl, F.speed_difference_row(states, "GENROU_1", "GENROU_3")[None])[0]
    law = (states, gains[0], gains[1], S, ["UPFC_1 mB"])
    settings = F.point_settings("kundur_full", "Line_5")
    walls, cpus, builds = [], [], []
    for _ in range(repeats):
        t = time.perf_counter()
        ss = F.fault_case("kundur_full", "Line_5", {}, F.GridFault(8, 0.05), settings=settings)
        builds.append(time.perf_counter() - t)
        r = F.run_fault(ss, law, "switched", t_end, step=step)
        walls.append(r.wall_s)
        cpus.append(r.cpu_s)
    print(f"Kundur {t_end:g}-s switched run (h = {step:g} s, {len(r.t)} steps, {r.switches} "
          f"switches): median wall {np.median(walls):.2f} s (all {', '.join(f'{w:.2f}' for w in walls)}), "
          f"median CPU {np.median(cpus):.2f} s; building the case {np.median(builds):.2f} s; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    timings()
    if "--fault" in sys.argv:
        fault()
    if "--switched" in sys.argv:
        switched()
