"""The nonlinear SMIB + UPFC plant: operating point, linearization, faults."""
import math

import numpy as np
import pytest

from pipeline.physics import nonlinear as nl
from pipeline.physics import plant as ph
from pipeline.replication.chapter import ROOT
from pipeline.errors import DataError
from pipeline.study import Lqr, design_loop


@pytest.fixture(scope="module")
def plant():
    return ph.load_plant(ROOT / "data/physics/plants.toml", "wang")


@pytest.mark.parametrize("P, Vt", [(0.6, 1.0), (0.8, 1.0), (1.1, 1.02)])
def test_analytic_constants_equal_the_complex_step_jacobian(plant, P, Vt):
    op = ph.operating_point(plant, P=P, Vt=Vt)
    lin = ph.linearize(plant, op)
    A, B = ph.numerical_jacobian(plant, op)
    scale = np.abs(np.hstack([lin.A, lin.B])).max()
    assert np.abs(A - lin.A).max() <= 1e-12 * scale
    assert np.abs(B - lin.B).max() <= 1e-12 * scale


def test_without_a_upfc_the_constants_are_de_mello_concordias():
    """Machine behind x_e = x_tE + x_B + x_BV: the textbook closed forms."""
    m = ph.Machine(xd=1.6, xd1=0.32, xq=1.55, Td0=6.0, M=10.0)
    plant = ph.Plant(m, ph.Exciter(25.0, 0.06), ph.Network(0.1, 0.1, 0.1, 0.2, 1.0))
    op = ph.operating_point(plant, P=0.8, Vt=1.0)
    lin = ph.linearize(plant, op)
    xe, Vb = 0.4, 1.0
    delta, Eq1 = op.x[0], op.x[2]
    # currents and voltages at the operating point, then the closed forms
    iq = Vb * math.sin(delta) / (m.xq + xe)
    id_ = (Eq1 - Vb * math.cos(delta)) / (m.xd1 + xe)
    vd, vq = m.xq * iq, Eq1 - m.xd1 * id_
    Vt = math.hypot(vd, vq)
    Eq = Eq1 + (m.xq - m.xd1) * id_       # voltage behind x_q
    K1 = (Vb * iq * (m.xq - m.xd1) * math.sin(delta) / (m.xd1 + xe) +
          Eq * Vb * math.cos(delta) / (m.xq + xe))
    K2 = Vb * math.sin(delta) / (m.xd1 + xe)
    K3 = (m.xd1 + xe) / (m.xd + xe)
    K4 = (m.xd - m.xd1) * Vb * math.sin(delta) / (m.xd1 + xe)
    K5 = (vd / Vt * m.xq * Vb * math.cos(delta) / (m.xq + xe) -
          vq / Vt * m.xd1 * Vb * math.sin(delta) / (m.xd1 + xe))
    K6 = vq / Vt * xe / (m.xd1 + xe)
    for name, value in dict(K1=K1, K2=K2, K3=K3, K4=K4, K5=K5, K6=K6).items():
        assert lin.K[name] == pytest.approx(value, rel=1e-10), name


def test_operating_point_balances_power(plant):
    op = ph.operating_point(plant, P=0.8, Vt=1.0)
    Pe, Vt, i_d, Q = ph.electrical(plant, op.x, op.u)
    assert Pe == pytest.approx(0.8, abs=1e-12) and Vt == pytest.approx(1.0, abs=1e-12)
    assert np.abs(ph.rhs(plant, op.x, op.u, op.Pm, op.Vref)).max() < 1e-10
    # the same point asked for by its reactive power
    again = ph.operating_point(plant, P=0.8, Q=Q)
    np.testing.assert_allclose(again.x, op.x, atol=1e-9)


def test_no_operating_point_is_a_one_line_error(plant):
    with pytest.raises(ph.PhysicsError, match="no operating point with P = 50"):
        ph.operating_point(plant, P=50.0, Vt=1.0)


def test_bad_plant_file_names_file_and_key(tmp_path):
    text = (ROOT / "data/physics/plants.toml").read_text().replace("xq = 0.6", "xq = \"0.6\"")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(DataError, match=r"bad\.toml: plants\.wang\.machine\.xq: must be"):
        ph.load_plant(bad, "wang")


def test_cleared_fault_returns_to_the_pre_fault_point_under_a_stable_design(plant):
    op = ph.operating_point(plant, P=0.8, Vt=1.0)
    model = ph.linearize(plant, op).to_model("here")
    K = design_loop(model, "deltaB", Lqr()).K
    law = nl.FeedbackLaw((K,), ("deltaB",))
    run = nl.simulate(plant, op, law, nl.Fault(0.1, 0.05, "E"), t_end=20.0)
    assert run.stable() and run.decaying()
    assert np.abs(run.deviation()[-1, :2]).max() < 5e-3          # swing mode -0.24 1/s
    assert np.abs(run.deviation()[:, 0]).max() > 0.05          # the fault did swing it
    # held inputs, a fault long enough to lose synchronism
    lost = nl.simulate(plant, op, None, nl.Fault(0.1, 0.6, "E"), t_end=3.0)
    assert not lost.stable()


def test_small_disturbance_follows_the_linear_model(plant):
    """A 0.5 ms fault: the nonlinear deviation matches the linearization's prediction."""
    from scipy.linalg import expm
    op = ph.operating_point(plant, P=0.8, Vt=1.0)
    lin = ph.linearize(plant, op)
    K = design_loop(lin.to_model("here"), "deltaB", Lqr()).K
    law = nl.FeedbackLaw((K,), ("deltaB",))
    run = nl.simulate(plant, op, law, nl.Fault(0.0, 0.0005, "E"), t_end=2.0, step=1e-4)
    k0 = 5                                                        # the clearing sample
    dx0 = run.deviation()[k0]
    A_cl = lin.A - lin.B[:, [3]] @ K
    pred = np.array([expm(A_cl * (t - run.t[k0])) @ dx0 for t in run.t[k0::1000]])
    err = np.abs(run.deviation()[k0::1000] - pred).max()
    assert err < 2e-3 * np.abs(dx0).max()


@pytest.mark.parametrize("bus", ["E", "terminal"])
def test_compiled_run_equals_the_python_reference(plant, bus):
    from pipeline.control.switching import switching_matrix
    op = ph.operating_point(plant, P=0.8, Vt=1.0)
    model = ph.linearize(plant, op).to_model("here")
    K1 = design_loop(model, "deltaB", Lqr()).K
    K2 = design_loop(model, "deltaB", Lqr("custom", np.eye(4), [[0.01]])).K
    B = model.input_column("deltaB")
    S = switching_matrix(model.A - B @ K1, model.A - B @ K2, model.output_row("d_omega"))[0]
    law = nl.FeedbackLaw((K1, K2), ("deltaB",), S, {"deltaB": (-0.3, 0.3)})
    fault = nl.Fault(0.1, 0.08, bus)
    fast = nl.simulate(plant, op, law, fault, 3.0, compiled=True)
    slow = nl.simulate(plant, op, law, fault, 3.0, compiled=False)
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-12)
    assert (fast.sigma == slow.sigma).all() and fast.n_switches() > 0
    np.testing.assert_allclose(fast.du, slow.du, rtol=0, atol=1e-12)
    assert np.abs(slow.du).max() == pytest.approx(0.3)          # the limit was reached


def test_linearized_models_write_a_model_file_every_study_reads(plant, tmp_path):
    from pipeline.io.model_file import load_models, models_toml
    op = ph.operating_point(plant, P=0.8, Vt=1.0)
    m = ph.linearize(plant, op).to_model("normal", inputs=ph.UPFC_INPUTS, location="P = 0.8")
    path = tmp_path / "models.toml"
    path.write_text(models_toml([m], "from the physics"))
    back = load_models(path)["normal"]
    assert (back.A == m.A).all() and (back.B == m.B).all() and back.inputs == m.inputs
    assert back.location == "P = 0.8"


def test_a_plant_without_inertia_has_no_model(plant):
    from dataclasses import replace
    with pytest.raises(ph.PhysicsError, match="machine.M = 0 must be positive"):
        ph.operating_point(replace(plant, machine=replace(plant.machine, M=0.0)), P=0.8, Vt=1.0)


def test_a_fault_through_a_reactance_is_cleared_later_than_a_bolted_one(plant):
    op = ph.operating_point(plant, P=0.8, Vt=1.0)
    K = design_loop(ph.linearize(plant, op).to_model("here"), "deltaB", Lqr()).K
    law = nl.FeedbackLaw((K,), ("deltaB",))
    bolted = nl.critical_clearing_time(plant, op, law, t_end=3.0, upper=1.0, resolution=2e-3).cct
    through = nl.critical_clearing_time(plant, op, law, t_end=3.0, upper=1.0, resolution=2e-3,
                                        x_f=0.2).cct
    assert 0.0 < bolted < through
    with pytest.raises(ValueError, match="leaves less than 1 s"):
        nl.critical_clearing_time(plant, op, law, t_end=1.5, upper=1.0)


# -- issue 24: nonlinear runs and physics data ---------------------------------------------
PLANTS = ROOT / "data/physics/plants.toml"


@pytest.mark.parametrize("compiled", [True, False])
def test_a_50_ms_fault_lasts_50_samples(plant, compiled):
    """0.1 + 0.05 = 0.15000000000000002: a float gate took a 51st sample."""
    op = ph.operating_point(plant)
    run = lambda d: nl.simulate(plant, op, None, nl.Fault(0.1, d, "E"), 0.3, compiled=compiled)
    fifty, also_fifty, fifty_one = run(0.05), run(0.0499), run(0.051)
    np.testing.assert_array_equal(fifty.x, also_fifty.x)        # both 50 samples
    assert np.abs(fifty.x - fifty_one.x).max() > 1e-6
    assert nl.Fault(0.1, 0.05).samples(1e-3) == (100, 150) and fifty.k_clear == 150


def test_linear_prediction_starts_at_the_clearing_instant(plant):
    op = ph.operating_point(plant)
    K = design_loop(ph.linearize(plant, op).to_model("here"), "deltaB", Lqr()).K
    law = nl.FeedbackLaw((K,), ("deltaB",))
    run = nl.simulate(plant, op, law, nl.Fault(0.1, 0.05, "E"), 1.0)
    _, k0 = nl.linear_prediction(plant, op, law, run, "d_omega")
    assert k0 == 150 and run.t[k0] == pytest.approx(0.15, abs=1e-15)


@pytest.mark.parametrize("compiled", [True, False])
def test_the_field_voltage_never_passes_its_ceiling(compiled):
    """Zeroing the rate only once past the limit let RK4 carry Efd to 6.24 against 6."""
    plant, op = ph.idle_upfc(ph.load_plant(PLANTS, "wang_ka50"))
    run = nl.simulate(plant, op, None, nl.Fault(0.1, 0.1, "E"), 0.5, compiled=compiled)
    assert run.x[:, 3].max() == plant.exciter.Efd_max           # reached, never passed


def test_the_compiled_run_equals_the_reference_at_the_ceiling_and_with_dwell(plant):
    from pipeline.control.switching import switching_matrix
    op = ph.operating_point(plant)
    model = ph.linearize(plant, op).to_model("here")
    K1 = design_loop(model, "deltaB", Lqr()).K
    K2 = design_loop(model, "deltaB", Lqr("custom", np.eye(4), [[0.01]])).K
    B = model.input_column("deltaB")
    S = switching_matrix(model.A - B @ K1, model.A - B @ K2, model.output_row("d_omega"))[0]
    law = nl.FeedbackLaw((K1, K2), ("deltaB",), S, {"deltaB": (-0.3, 0.3)}, hysteresis=1e-3,
                         dwell=0.02)
    fault = nl.Fault(0.1, 0.08, "E")
    fast = nl.simulate(plant, op, law, fault, 3.0, compiled=True)
    slow = nl.simulate(plant, op, law, fault, 3.0, compiled=False)
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-12)
    assert (fast.sigma == slow.sigma).all() and fast.n_switches() > 0
    assert fast.x[:, 3].max() <= plant.exciter.Efd_max


def test_every_plants_nominal_point_is_an_equilibrium_with_the_dc_link_balanced():
    """Wang's quoted settings drove 7.6 pu through the shunt converter, left 0.48 pu on the
    DC link and asked Q = 6.38 pu; wang_ka50's had no operating point."""
    from pipeline.io.values import read_toml
    for name in read_toml(PLANTS)["plants"]:
        p = ph.load_plant(PLANTS, name)
        op = ph.operating_point(p)
        assert np.abs(ph.rhs(p, op.x, op.u, op.Pm, op.Vref)).max() < 1e-9, name
        assert op.P == pytest.approx(p.nominal["P"], abs=1e-9), name
        if p.upfc is None:
            continue
        run = nl.NonlinearRun(np.zeros(1), op.x[None, :], np.ones(1, int), np.zeros((1, 0)),
                              op, nl.Fault(1.0, 0.0, "E"))
        assert abs(nl.dc_link_power(p, run)[0]) < 1e-8, name          # Vdc balanced
        assert abs(op.Q) < 1.0, name


def test_no_cct_without_a_stable_post_fault_equilibrium(plant):
    """Open loop the swing mode is in the right half plane: the "CCT" was the time to a pole
    slip within the horizon."""
    op = ph.operating_point(plant)
    assert nl.loop_eigenvalue(plant, op, None) > 0.1
    c = nl.critical_clearing_time(plant, op, None, t_end=3.0)
    assert math.isnan(c.cct) and c.status == "no stable equilibrium" and c.horizon == 3.0
    # a short fault does not slip a pole within 3 s (the old "CCT" counted it stable), but
    # the swing grows: not stable by the return criterion either
    run = nl.simulate(plant, op, None, nl.Fault(0.1, 0.05, "E"), 3.0)
    assert not run.pole_slip() and not run.stable()


def test_cct_reports_horizon_criterion_and_its_check_at_twice_the_horizon(plant):
    """By pole slip alone the CCT was 0.177 s over 3 s and shrank with the horizon (the runs
    above 0.063 s swing up and slip later); by return it is the same over 3, 6 and 12 s."""
    op = ph.operating_point(plant)
    K = design_loop(ph.linearize(plant, op).to_model("here"), "deltaB", Lqr()).K
    law = nl.FeedbackLaw((K,), ("deltaB",))
    c = nl.critical_clearing_time(plant, op, law, t_end=3.0, resolution=2e-3)
    cols = c.columns()
    assert c.status == "bracketed" and 0 < c.cct < 1.0 and c.confirmed is True
    assert cols["cct_horizon_s"] == 3.0 and cols["cct_criterion"] == nl.CRITERION
    assert round(c.cct / 1e-3) == pytest.approx(c.cct / 1e-3, abs=1e-9)    # whole samples
    longer = nl.simulate(plant, op, law, nl.Fault(0.1, c.cct + 2e-3, "E"), 3.0)
    assert not longer.stable() and not longer.pole_slip()    # swinging up, not yet slipped
    far = nl.critical_clearing_time(plant, op, law, t_end=12.0, resolution=2e-3, confirm=False)
    assert far.horizon == 12.0 and abs(far.cct - c.cct) <= 2e-3


def test_a_run_that_settles_off_the_equilibrium_is_not_stable():
    """The coordinated PSS + δE Algorithm I run settles near Δδ = −0.17 rad and chatters:
    no pole slip, 'decaying', but not back at the equilibrium; nor converged."""
    from pipeline.control.switching import santarelli_matrix, santarelli_vectors
    from pipeline.study import Place
    wang, op = ph.idle_upfc(ph.load_plant(PLANTS, "wang"), P=0.8, Vt=1.0)
    model = ph.linearize(wang, op).to_model("wang", inputs=("PSS", "deltaE"))
    K1 = design_loop(model, ("PSS", "deltaE"), Lqr("custom", np.eye(4), np.eye(2)))
    ev = np.linalg.eigvals(K1.A_cl)
    kept = np.sort(ev[np.abs(ev.imag) < 1e-9].real)
    K2 = design_loop(model, ("PSS", "deltaE"), Place(tuple(kept[:2]) + (-1.0, 1.0)))
    M = santarelli_matrix(*santarelli_vectors(K2.A_cl))
    lim = {"PSS": (-0.1, 0.1), "deltaE": (-0.6, 0.6)}
    law = nl.FeedbackLaw((K1.K, K2.K), ("PSS", "deltaE"), M, lim)
    r = nl.fault_response(wang, op, law, nl.Fault(0.1, 0.05, "E"), 5.0, 1e-3, "d_omega",
                          cct=False)
    m = r.metrics()
    assert r.run.decaying() and not m["pole slip"]
    assert not m["stable"] and m["end Δδ centre (rad)"] == pytest.approx(-0.17, abs=0.02)
    assert not m["converged"] and m["max |δ − δ(2× substeps)| (rad)"] > 0.05
    single = nl.fault_response(wang, op, nl.FeedbackLaw((K1.K,), ("PSS", "deltaE"), None, lim),
                               nl.Fault(0.1, 0.05, "E"), 5.0, 1e-3, "d_omega", cct=False)
    assert single.metrics()["stable"] and single.metrics()["converged"]


def test_dwell_cuts_the_sampled_switches_and_counts_compare_like_with_like():
    """Scenario 1 / mE of reports/physics: the 1 ms sampled controller chatters (about 230
    changes of σ); a 20 ms minimum dwell holds each mode at least 20 samples."""
    from pipeline.control.switching import switching_matrix
    base = ph.load_plant(PLANTS, "wang_ka50")
    (pa, oa), (pb, ob) = ph.idle_upfc(base, P=0.2, Vt=1.0), ph.idle_upfc(base, P=0.8, Vt=1.0)
    ma, mb = ph.linearize(pa, oa).to_model("a"), ph.linearize(pb, ob).to_model("b")
    da, db = design_loop(ma, "mE", Lqr("bryson")), design_loop(mb, "mE", Lqr("bryson"))
    S = switching_matrix(da.A_cl, db.A_cl, ma.output_row("d_omega"))[0]
    plain = nl.FeedbackLaw((da.K, db.K), ("mE",), S, {"mE": (-0.5, 0.05)})
    fault = nl.Fault(0.1, 0.05, "E")
    free = nl.simulate(pa, oa, plain, fault, 5.0)
    held = nl.simulate(pa, oa, replace_law(plain, dwell=0.02), fault, 5.0)
    holds = np.diff(np.flatnonzero(np.diff(held.sigma)))
    assert holds.size and holds.min() >= 20                      # 20 samples of 1 ms
    assert free.n_switches() > 100 and held.n_switches() < free.n_switches() / 4
    assert held.motion_changes() <= free.n_switches() / 4
    hyst = nl.simulate(pa, oa, replace_law(plain, hysteresis=1e-2), fault, 5.0)
    assert hyst.n_switches() < free.n_switches()
    # chattering counted as sliding: 1, chatter, 2 -> two changes of motion
    sig = np.r_[np.ones(100, int), np.tile([1, 2], 50), np.full(100, 2)]
    fake = nl.NonlinearRun(np.arange(sig.size) * 1e-3, np.zeros((sig.size, 4)), sig,
                           np.zeros((sig.size, 0)), oa, fault)
    assert fake.n_switches() == 99 and fake.motion_changes() == 2


def replace_law(law, **changes):
    from dataclasses import replace
    return replace(law, **changes)


def test_a_cct_that_moves_with_the_horizon_is_flagged():
    """The textbook machine, inputs held (swing mode -0.036 1/s): by pole slip its CCT was
    0.162 s over 2.5 s and 0.133 s over 5 s, unflagged; the check at twice the horizon now
    says it does not hold."""
    p = ph.load_plant(PLANTS, "textbook_smib")
    op = ph.operating_point(p)
    c = nl.critical_clearing_time(p, op, None, t_end=2.5, bus="terminal")
    assert c.status == "bracketed" and c.confirmed is False and c.cct < 0.133


def test_cct_runs_continue_the_stored_fault_on_motion_sample_for_sample(plant):
    """Issue 22: critical_clearing_time starts each clearing time from one stored fault-on
    run (with the controller's mode and dwell memory there) and stops at a pole slip; the
    samples are simulate's, bit for bit, and so is every stability verdict."""
    from dataclasses import replace
    op = ph.operating_point(plant)
    lin = ph.linearize(plant, op).to_model("here")
    Ka = design_loop(lin, "deltaB", Lqr()).K
    Kb = design_loop(lin, "deltaB", Lqr("custom", np.eye(4), 10 * np.eye(1))).K
    S = np.diag([1.0, -1.0, 0.5, -0.2])
    sw = nl.FeedbackLaw((Ka, Kb), ("deltaB",), S, {"deltaB": (-0.6, 0.6)})
    for law in (nl.FeedbackLaw((Ka,), ("deltaB",)), sw, replace(sw, dwell=0.02)):
        fast = nl._fastest_rate(plant, op, law, nl._split_inputs(law, op.u))
        runs = nl._ClearingRuns(plant, op, law, 0.1, 600, "E", 0.0, 1e-3, fast)
        for k in (1, 40, 150, 600):
            ref = nl.simulate(plant, op, law, nl.Fault(0.1, k * 1e-3, "E"), 2.5, 1e-3, fast)
            assert runs.stable(k, 2.5) == ref.stable(), (law.dwell, k)
        k = 40                                        # a stable one: every sample equal
        ref = nl.simulate(plant, op, law, nl.Fault(0.1, k * 1e-3, "E"), 2.5, 1e-3, fast)
        assert ref.stable()
        fault = nl.Fault(0.1, k * 1e-3, "E")
        k_s = fault.samples(1e-3)[1]
        n = 2500
        X, sig, DU = np.empty((n + 1, 4)), np.ones(n + 1, dtype=np.int64), np.zeros((n + 1, 1))
        X[:k_s + 1], sig[:k_s], DU[:k_s] = runs.X[:k_s + 1], runs.sig[:k_s], runs.DU[:k_s]
        before = runs.changes[runs.changes < k_s]
        filled = runs.kern.run_from(*runs._args(fault, n), X, sig, DU, k_s,
                                    int(runs.sig[k_s - 1]),
                                    int(before[-1]) if before.size else -10 ** 9, nl.POLE_SLIP)
        assert filled == n + 1
        assert np.array_equal(X, ref.x) and np.array_equal(sig, ref.sigma)
        assert np.array_equal(DU, ref.du)
