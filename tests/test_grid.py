"""Grids on ANDES with our UPFC model (pipeline.physics.grid): the SMIB + UPFC rebuilt in
ANDES against pipeline.physics.plant, linear models against ANDES's eigenvalues and a
finite-difference B, Kundur's two-area system with a UPFC on a tie line.

Skipped when ANDES is not installed (the ``peers`` extra). The first run on a machine
generates ANDES's code with our models into the temp dir (~15 s).
"""
import math
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("andes")

from pipeline.physics import plant as physics                       # noqa: E402
from pipeline.physics.grid import cases, linear                      # noqa: E402
from pipeline.replication.chapter import ROOT                        # noqa: E402

OURS = ("GENROU G1 delta", "GENROU G1 omega", "GENROU G1 e1q", "SEXS E1 LAW_y")


@pytest.fixture(scope="module")
def wang():
    plant = physics.load_plant(ROOT / "data/physics/plants.toml", "wang")
    # same base speed as ANDES (2 pi f)
    plant = replace(plant, machine=replace(plant.machine, omega0=2 * math.pi * 60.0))
    op = physics.operating_point(plant)
    return plant, op, physics.linearize(plant, op)


@pytest.fixture(scope="module")
def smib(wang):
    plant, op, _ = wang
    ss = cases.smib_upfc_case(plant, op)
    return ss, linear.linearize_case(ss, lines=["LB"])


def _rel(got, want):
    """Entrywise |got − want| / |want| (structural zeros must come out zero to 1e-12)."""
    scale = np.where(want != 0, np.abs(want), 1.0)
    return np.abs(got - want) / scale


def test_smib_operating_point_is_ours(wang, smib):
    plant, op, _ = wang
    ss, _ = smib
    assert ss.GENROU.delta.v[0] == pytest.approx(op.x[0], abs=1e-9)
    assert ss.GENROU.e1q.v[0] == pytest.approx(op.x[2], abs=1e-9)
    assert ss.GENROU.vf.v[0] == pytest.approx(op.x[3], abs=1e-8)


def test_smib_upfc_in_andes_reproduces_our_A_and_B(wang, smib):
    """GENROU's fast circuits eliminated (their limit is the one-axis machine), the rotor
    frame for the converter angles, Vdc held: A (4 × 4) and the four UPFC columns of B
    agree to 1e-6 relative (seen: 1e-8 on A, 3e-8 on B)."""
    _, _, lin = wang
    _, g = smib
    red = linear.eliminate(g.model, OURS)
    assert np.all(_rel(red.A, lin.A) < 1e-6), _rel(red.A, lin.A)
    assert np.all(_rel(red.B, lin.B[:, :4]) < 1e-6), _rel(red.B, lin.B[:, :4])
    assert red.inputs == ("U1 mE", "U1 dE", "U1 mB", "U1 dB")


def test_smib_heffron_phillips_constants(wang, smib):
    """K1…K6 and the UPFC constants kp/kq/kv of the ANDES case against linearize's
    (to 1e-6 relative; seen: 3e-8 at worst)."""
    plant, _, lin = wang
    _, g = smib
    K = cases.smib_constants(g.model, plant)
    assert set(K) == set(lin.K)
    bad = {k: (K[k], lin.K[k]) for k in K if abs(K[k] - lin.K[k]) > 1e-6 * abs(lin.K[k])}
    assert not bad, bad


def test_smib_eigenvalues_and_finite_difference_B(smib):
    ss, g = smib
    ss.EIG.run()
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(g.A)),
                               np.sort_complex(ss.EIG.mu), rtol=1e-8)
    Bfd = linear.fd_input_columns(ss)
    scale = np.max(np.abs(g.B), axis=0)
    assert np.all(np.max(np.abs(Bfd - g.B), axis=0) < 1e-6 * scale)


def test_smib_outputs_against_finite_differences(smib):
    """Bus voltages, angles and the UPFC line's power (its series source included) against
    ANDES's algebraic equations solved again around state perturbations; the rotor speed
    is a state row."""
    ss, g = smib
    k = g.outputs.index("GENROU G1 omega")
    assert g.C[k, g.model.states.index("GENROU G1 omega")] == 1.0
    states = ["GENROU G1 delta", "GENROU G1 e1q"]
    rows, Cfd = linear.fd_output_columns(ss, g, states)
    assert "Line LB P" in [g.outputs[r] for r in rows]
    cols = [g.model.states.index(s) for s in states]
    # zeros (the infinite bus's v and a) to 1e-6 of the matrix's scale, as every other entry:
    # the reduction leaves ~2e-8 there where the re-solved differences give exactly 0
    np.testing.assert_allclose(g.C[np.ix_(rows, cols)], Cfd, rtol=1e-6,
                               atol=1e-6 * np.abs(Cfd).max())


@pytest.fixture(scope="module")
def kundur():
    ss = cases.add_upfc("kundur_full", "Line_5")
    return ss, linear.linearize_case(ss, lines=["Line_5"], buses=[7, 8])


def test_kundur_with_upfc_eigenvalues_match_andes(kundur):
    ss, g = kundur
    ss.EIG.run()
    assert g.A.shape == (52, 52) and g.B.shape == (52, 4)
    np.testing.assert_allclose(g.A, np.asarray(ss.EIG.As), rtol=0, atol=1e-10)
    mu, ref = np.sort_complex(np.linalg.eigvals(g.A)), np.sort_complex(ss.EIG.mu)
    assert np.max(np.abs(mu - ref) / np.maximum(np.abs(ref), 1.0)) < 1e-8
    assert g.model.states[4] == "GENROU GENROU_1 omega"


def test_kundur_B_and_C_against_finite_differences(kundur):
    ss, g = kundur
    Bfd = linear.fd_input_columns(ss)
    scale = np.max(np.abs(g.B), axis=0)
    assert np.all(np.max(np.abs(Bfd - g.B), axis=0) < 1e-6 * scale)
    states = ["GENROU GENROU_1 delta", "GENROU GENROU_3 delta"]
    rows, Cfd = linear.fd_output_columns(ss, g, states)
    assert {"UPFC_1 iE2", "UPFC_1 iB2", "UPFC_1 pdc", "Line Line_5 P"} <= \
        {g.outputs[r] for r in rows}
    cols = [g.model.states.index(s) for s in states]
    np.testing.assert_allclose(g.C[np.ix_(rows, cols)], Cfd, rtol=1e-5, atol=1e-7)


def test_kundur_inter_area_mode_and_its_controllability(kundur):
    _, g = kundur
    mu = g.mode(0.65, tol=0.1)
    assert 0.55 < mu.imag / (2 * math.pi) < 0.75 and mu.real < 0
    ctrb = g.controllability(mu)
    assert set(ctrb) == {"UPFC_1 mE", "UPFC_1 dE", "UPFC_1 mB", "UPFC_1 dB"}
    assert all(v > 1e-3 for v in ctrb.values()), ctrb


def test_registration_leaves_andes_as_it_was(kundur):
    from andes.models import file_classes
    from pipeline.physics.grid.upfc_model import MODULE
    assert all(name != MODULE for name, _ in file_classes)


@pytest.mark.filterwarnings("ignore::FutureWarning", "ignore::DeprecationWarning",
                            "ignore:An ill-conditioned matrix")
def test_ieee39_reduction_matches_andes():
    """IEEE 39 (ANDES's full dynamic case) has 50 zero-time-constant states, 10 dead
    algebraic variables and 10 state constraints: the reduction carrying B along is
    ANDES's, so A and the eigenvalues agree (to 1e-8) and the states are the same."""
    ss = cases.add_upfc("ieee39_full", "Line_1")
    g = linear.linearize_case(ss, buses=[], speeds=False)
    ss.EIG.run()
    assert g.extra == {"n_zero_Tf": 50, "n_dead": 10, "n_constraints": 10}
    As = np.asarray(ss.EIG.As)
    assert g.A.shape == As.shape == (160, 160) and g.B.shape == (160, 4)
    assert np.max(np.abs(g.A - As)) < 1e-8 * np.max(np.abs(As))
    mu, ref = np.linalg.eigvals(g.A), np.asarray(ss.EIG.mu)
    from scipy.optimize import linear_sum_assignment
    D = np.abs(mu[:, None] - ref[None, :])
    r, c = linear_sum_assignment(D)
    assert np.max(D[r, c] / np.maximum(np.abs(ref[c]), 1.0)) < 1e-8
    assert np.abs(g.B).max() > 0


def test_dc_link_power_is_the_converters(wang):
    """The UPFC's pdc (real power into the DC link) is our plant's v_Et·i_E + v_Bt·i_B."""
    plant, op, _ = wang
    ss = cases.smib_upfc_case(plant, op)
    N = physics.network_inverse(plant)
    z = N @ physics._sources(plant, op.x[0], op.x[2], op.u)
    h, u = plant.upfc.Vdc / 2, op.u
    vE = u[0] * h * np.array([math.cos(u[1]), math.sin(u[1])])
    vB = u[2] * h * np.array([math.cos(u[3]), math.sin(u[3])])
    assert ss.UPFC.pdc.v[0] == pytest.approx(vE @ z[2:4] + vB @ z[4:6], abs=1e-9)


def test_a_large_dc_capacitor_is_the_held_vdc(wang):
    """With no power through the DC link at the operating point (idle settings), a
    capacitor Cdc = 1e6 s gives the held-Vdc model plus one mode at about −1/Cdc's
    scale, and the same B on our states."""
    plant, _, _ = wang
    idle, op = physics.idle_upfc(plant)
    held = physics.linearize(idle, op)
    ss = cases.smib_upfc_case(idle, op, Cdc=1e6)
    assert abs(ss.UPFC.pdc.v[0]) < 1e-9
    g = linear.linearize_case(ss, buses=[], speeds=False)
    red = linear.eliminate(g.model, OURS + ("UPFCDC U1DC vc",))
    mu = np.sort_complex(np.linalg.eigvals(red.A))
    slow = np.argmin(np.abs(mu))
    assert abs(mu[slow]) < 1e-5
    np.testing.assert_allclose(np.sort_complex(np.delete(mu, slow)),
                               np.sort_complex(np.linalg.eigvals(held.A)), rtol=1e-5)
    assert np.all(_rel(red.B[:4], held.B[:, :4]) < 1e-6)


def test_study_file_grid_section_gives_the_points():
    from pipeline.study.file import load_study
    study = load_study(ROOT / "data/studies/kundur_two_area.toml")
    assert set(study.points) == {"heavy", "light"}
    for p in study.points.values():
        assert p.A.shape == (52, 52) and p.B.shape == (52, 4)
        assert p.inputs == ("UPFC_1 mE", "UPFC_1 dE", "UPFC_1 mB", "UPFC_1 dB")
        assert "GENROU GENROU_1 omega" in p.states
    heavy, light = (np.linalg.eigvals(study.points[k].A) for k in ("heavy", "light"))
    assert not np.allclose(np.sort_complex(heavy), np.sort_complex(light))


def test_study_file_grid_errors_name_the_key(tmp_path):
    from pipeline.errors import DataError
    from pipeline.physics.grid.study import grid_points
    doc = {"grid": {"case": "kundur_full", "points": {"a": {"load": 1.0}}},
           "devices": [{"kind": "tcsc", "line": "Line_5"}]}
    with pytest.raises(DataError, match=r"devices\[0\]\.kind"):
        grid_points(doc, tmp_path / "s.toml")
    doc["devices"] = [{"kind": "upfc", "line": "Line_5"}]
    doc["grid"]["points"]["a"]["load"] = -1
    with pytest.raises(DataError, match=r"grid\.points\.a\.load"):
        grid_points(doc, tmp_path / "s.toml")


def test_kundur_with_a_dc_link_is_an_equilibrium():
    """With a capacitor the power flow solves the shunt angle for no power into the DC
    link: the initialized point is an equilibrium and the capacitor adds one state."""
    ss = cases.add_upfc("kundur_full", "Line_5", Cdc=1.0)
    assert abs(ss.UPFC.pdc.v[0]) < 1e-12
    assert np.max(np.abs(ss.dae.f)) < 1e-10
    g = linear.linearize_case(ss, buses=[], speeds=False)
    assert g.A.shape == (53, 53) and g.model.states[-1] == "UPFCDC UPFC_1_DC vc"
    ss.EIG.run()
    np.testing.assert_allclose(g.A, np.asarray(ss.EIG.As), rtol=0, atol=1e-10)


def test_kundur_pll_frame():
    """Converter angles in a PLL's frame (ANDES's PLL1 on the sending bus): the PLL's
    states join, A is ANDES's, and the inter-area mode is there."""
    ss = cases.add_upfc("kundur_full", "Line_5", rotor="pll")
    g = linear.linearize_case(ss, buses=[], speeds=False)
    assert g.A.shape == (56, 56) and any(s.startswith("PLL1 ") for s in g.model.states)
    ss.EIG.run()
    np.testing.assert_allclose(g.A, np.asarray(ss.EIG.As), rtol=0, atol=1e-10)
    mu = g.mode(0.65, tol=0.1)
    assert mu.real < 0 and all(v > 1e-3 for v in g.controllability(mu).values())
