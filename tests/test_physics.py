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


@pytest.mark.parametrize("P, Vt", [(0.3, 1.0), (0.8, 1.0), (1.1, 1.02)])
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
    run = nl.simulate(plant, op, law, nl.Fault(0.1, 0.05, "E"), t_end=8.0)
    assert run.stable() and run.decaying()
    assert np.abs(run.deviation()[-1, :2]).max() < 1e-3
    assert np.abs(run.deviation()[:, 0]).max() > 0.05          # the fault did swing it
    # held inputs, a fault long enough to lose synchronism
    lost = nl.simulate(plant, op, None, nl.Fault(0.1, 0.6, "E"), t_end=3.0)
    assert not lost.stable()


def test_small_disturbance_follows_the_linear_model(plant):
    """A 1 ms fault: the nonlinear deviation matches the linearization's prediction."""
    from scipy.linalg import expm
    op = ph.operating_point(plant, P=0.8, Vt=1.0)
    lin = ph.linearize(plant, op)
    K = design_loop(lin.to_model("here"), "deltaB", Lqr()).K
    law = nl.FeedbackLaw((K,), ("deltaB",))
    run = nl.simulate(plant, op, law, nl.Fault(0.0, 0.001, "E"), t_end=2.0, step=1e-4)
    k0 = 10                                                       # first sample after clearing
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
