"""Switched control through faults on the nonlinear grid (pipeline.physics.grid.faults,
controller_model, the study file's [[faults]] / [nonlinear]): the controller's switching
logic on a tiny case, the fault section's checks, a short fault run on Kundur in ANDES.

The ANDES-dependent tests are skipped without ANDES (the ``peers`` extra).
"""
import importlib.util
import types

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.physics.grid import controller_model as cm
from pipeline.physics.grid.study import fault_plan

needs_andes = pytest.mark.skipif(importlib.util.find_spec("andes") is None,
                                 reason="needs ANDES (the peers extra)")

GRID = {"case": "kundur_full", "points": {"heavy": {"load": 1.0}, "light": {"load": 0.9}}}
DEVICE = [{"kind": "upfc", "line": "Line_5"}]


def _doc(**extra):
    doc = {"schema": 1, "grid": GRID, "devices": DEVICE, "faults": [{"bus": 8, "t_clear": 0.1}]}
    doc.update(extra)
    return doc


# -- the study file's fault section (no ANDES needed) ------------------------------------
def test_fault_plan_reads_defaults_and_values():
    plan = fault_plan(_doc(nonlinear={"horizon": 6.0, "controller": {"dwell": 0.1,
                                                                     "limits": {"mB": 0.2}}}),
                      "s.toml")
    (name, fault), = plan.faults
    assert (name, fault.bus, fault.duration, fault.t_fault) == ("bus 8, 100 ms", 8, 0.1, 1.0)
    assert plan.points == ("heavy",) and plan.horizon == 6.0 and plan.line == "Line_5"
    assert plan.controller.dwell == 0.1 and plan.controller.limits == {"mB": 0.2}
    assert fault_plan({"schema": 1, "grid": GRID, "devices": DEVICE}, "s.toml") is None


@pytest.mark.parametrize("change, key", [
    ({"faults": [{"bus": 8}]}, "faults[0].t_clear"),
    ({"faults": [{"t_clear": 0.1}]}, "faults[0].bus"),
    ({"faults": [{"bus": 8, "t_clear": -0.1}]}, "faults[0].t_clear"),
    ({"faults": [{"bus": 8, "t_clear": 0.1, "when": 2}]}, "faults[0].when"),
    ({"faults": [{"bus": 8.5, "t_clear": 0.1}]}, "faults[0].bus"),
    ({"faults": [{"bus": 8, "t_clear": 0.1}, {"bus": 8, "t_clear": 0.1}]}, "faults"),
    ({"faults": []}, "faults"),
    ({"nonlinear": {"points": ["noon"]}}, "nonlinear.points"),
    ({"nonlinear": {"machines": ["GENROU_1"]}}, "nonlinear.machines"),
    ({"nonlinear": {"horizon": 1.05}}, "nonlinear.horizon"),
    ({"nonlinear": {"cct": "yes"}}, "nonlinear.cct"),
    ({"nonlinear": {"controller": {"Ts": 0}}}, "nonlinear.controller.Ts"),
    ({"nonlinear": {"controller": {"dwell": -1}}}, "nonlinear.controller.dwell"),
    ({"nonlinear": {"controller": {"limits": {"mX": 0.1}}}}, "nonlinear.controller.limits.mX"),
    ({"nonlinear": {"speed": 1}}, "nonlinear.speed"),
])
def test_fault_plan_errors_name_file_and_key(change, key):
    with pytest.raises(DataError) as err:
        fault_plan(_doc(**change), "s.toml")
    assert err.value.key == key and str(err.value).startswith(f"s.toml: {key}: ")
    assert "\n" not in str(err.value)


def test_fault_section_without_a_grid_or_faults():
    with pytest.raises(DataError, match="fault runs need a \\[grid\\] case"):
        fault_plan({"schema": 1, "faults": [{"bus": 8, "t_clear": 0.1}]}, "s.toml")
    with pytest.raises(DataError, match="s.toml: nonlinear: given without"):
        fault_plan({"schema": 1, "grid": GRID, "devices": DEVICE, "nonlinear": {}}, "s.toml")


def test_a_bad_fault_section_is_refused_before_the_grid_is_built(tmp_path):
    """load_study checks [[faults]] before linearizing the grid (which needs ANDES and
    seconds): a typo is one line at once."""
    from pipeline.study.file import load_study
    f = tmp_path / "bad.toml"
    f.write_text('schema = 1\n[grid]\ncase = "kundur_full"\n[grid.points.a]\nload = 1.0\n'
                 '[[devices]]\nkind = "upfc"\nline = "Line_5"\n[[faults]]\nbus = 8\n')
    with pytest.raises(DataError, match=r"bad.toml: faults\[0\].t_clear: missing"):
        load_study(f)


# -- the controller's switching logic on a tiny case (ANDES's Discrete base) -------------
def _par(value):
    return types.SimpleNamespace(v=np.array([float(value)]))


def _tiny(S, K1, K2, Ts=0.1, band=0.0, dwell=0.0, IEmax=0.0, iE2=0.0, IBmax=0.0, iB2=0.0):
    """The feedback block alone on a 2-state 'system' whose x we set by hand."""
    block = cm._discrete_class()(_par(Ts), _par(band), _par(dwell), _par(IEmax), _par(IBmax))
    block.list2array(1)
    dae = types.SimpleNamespace(x=np.zeros(2), y=np.array([iE2, iB2]))
    block.owner = types.SimpleNamespace(system=types.SimpleNamespace(dae=dae))
    K = np.zeros((2, 4, 2))
    K[0, 2], K[1, 2] = K1, K2                     # both loops drive mB
    block.laws[0] = cm.Law(np.array([0, 1]), np.zeros(2), K, np.asarray(S, float),
                           iaddr=(0, 1))
    block.reset()
    return block, dae


def _step(block, dae, t, x):
    dae.x[:] = x
    block.check_var(dae_t=np.array(t))
    return int(block.sig[0]), float(block.umB[0])


S_DIAG = np.diag([1.0, -1.0])                        # x'Sx = x1² − x2²


@needs_andes
def test_sigma_by_the_sign_of_xSx_and_u_is_minus_K_sigma_x():
    block, dae = _tiny(S_DIAG, [1.0, 0.0], [0.0, 2.0])
    assert _step(block, dae, 0.0, [0, 0]) == (1, 0.0)
    assert _step(block, dae, 0.1, [0.2, 0.1]) == (2, -0.2)      # z > 0: alternate, −K2 x
    assert _step(block, dae, 0.2, [0.1, 0.3]) == (1, -0.1)      # z < 0: master, −K1 x
    assert [r[1] for r in block.laws[0].log] == [1, 2, 1]


@needs_andes
def test_samples_are_held_between_sampling_instants():
    block, dae = _tiny(S_DIAG, [1.0, 0.0], [0.0, 2.0], Ts=0.1)
    _step(block, dae, 0.0, [0, 0])
    assert _step(block, dae, 0.05, [0.2, 0.1]) == (1, 0.0)      # not a sampling instant
    assert _step(block, dae, 0.1, [0.2, 0.1]) == (2, -0.2)
    assert _step(block, dae, 0.1, [5.0, 0.0]) == (2, -0.2)      # a Newton iteration again
    assert len(block.laws[0].log) == 2


@needs_andes
def test_hysteresis_band_and_dwell_time_hold_sigma():
    block, dae = _tiny(S_DIAG, [1.0, 0.0], [0.0, 2.0], band=0.5)
    _step(block, dae, 0.0, [0, 0])
    assert _step(block, dae, 0.1, [0.11, 0.1])[0] == 1          # z = 0.0021 < 0.5·x'x
    assert _step(block, dae, 0.2, [1.0, 0.1])[0] == 2           # z well above the band
    assert _step(block, dae, 0.3, [0.1, 0.11])[0] == 2          # z < 0 but inside the band
    block, dae = _tiny(S_DIAG, [1.0, 0.0], [0.0, 2.0], dwell=0.25)
    _step(block, dae, 0.0, [0, 0])
    assert _step(block, dae, 0.1, [1.0, 0.0])[0] == 2
    assert _step(block, dae, 0.2, [0.0, 1.0])[0] == 2           # 0.1 s after: dwell holds
    assert _step(block, dae, 0.4, [0.0, 1.0])[0] == 1           # 0.3 s after: switches


@needs_andes
def test_a_current_above_its_limit_backs_that_converter_off():
    block, dae = _tiny(S_DIAG, [1.0, 0.0], [0.0, 2.0], IBmax=1.0, iB2=4.0)
    _step(block, dae, 0.0, [0, 0])
    assert _step(block, dae, 0.1, [0.2, 0.1]) == (2, 0.0)       # series current 2 > 1
    assert block.laws[0].log[-1][-1] is True
    block, dae = _tiny(S_DIAG, [1.0, 0.0], [0.0, 2.0], IEmax=1.0, iE2=4.0)
    _step(block, dae, 0.0, [0, 0])
    assert _step(block, dae, 0.1, [0.2, 0.1]) == (2, -0.2)      # shunt: mB keeps acting


# -- a short fault run on Kundur in ANDES -------------------------------------------------
@pytest.fixture(scope="module")
def kundur_law():
    from pipeline.physics.grid.faults import point_settings
    from pipeline.physics.grid.linear import state_names
    from pipeline.physics.grid.faults import fault_case, GridFault
    settings = point_settings("kundur_full", "Line_5")
    ss = fault_case("kundur_full", "Line_5", {}, GridFault(8, 0.05, 0.05), settings=settings)
    states = [s for s in state_names(ss) if s.endswith(" omega")]
    # a speed-difference damping gain for each loop (master 20, alternate 40) and
    # S = diag(1, −1, 0, 0) on ω1, ω2: the law switches on |Δω1| vs |Δω2|
    K1 = np.zeros((1, 4))
    K1[0, 0], K1[0, 2] = 20.0, -20.0
    S = np.diag([1.0, -1.0, 0.0, 0.0])
    return settings, (states, K1, 2 * K1, S, ["UPFC_1 mB"])


def _short_run(settings, law, mode, t_end=0.3):
    from pipeline.physics.grid.faults import fault_case, GridFault, run_fault, Controller
    ss = fault_case("kundur_full", "Line_5", {}, GridFault(8, 0.05, 0.05), settings=settings,
                    controller=Controller(Ts=0.01, dwell=0.0, limits={"mB": 0.05}))
    return ss, run_fault(ss, law, mode, t_end, step=0.01)


@needs_andes
def test_short_fault_run_with_the_switched_controller_in_andes(kundur_law):
    settings, law = kundur_law
    ss, off = _short_run(settings, law, "off")
    assert off.stable and off.t_reached == pytest.approx(0.3)
    assert ss.UPFC.mB.v[0] == pytest.approx(0.05)               # no control: mB0 held
    ss, sw = _short_run(settings, law, "switched")
    rec = ss.SWCTRL.law.laws[0]
    log = np.array([r[:7] for r in rec.log])
    assert sw.stable and len(log) >= 29                         # every 10 ms
    # σ by the sign of x'Sx at every sample (no band, no dwell), Δu = −K_σ Δx
    z, sig = log[:, 2], log[:, 1]
    assert np.all(sig[z > 0] == 2) and np.all(sig[z < 0] == 1)
    assert sw.switches > 0 and sw.switches == np.count_nonzero(np.diff(sig))
    # the UPFC's mB at the end is mB0 plus the last sample's Δu, limited to ±0.05
    assert ss.UPFC.mB.v[0] == pytest.approx(0.05 + np.clip(log[-1, 5], -0.05, 0.05), abs=1e-9)
    assert not np.allclose(sw.y, np.interp(sw.t, off.t, off.y))  # the control acts


def test_the_damping_fit_finds_a_known_mode_beside_a_faster_one():
    from pipeline.physics.grid.faults import fit_mode
    t = np.linspace(0.0, 10.0, 1001)
    y = 0.3 + 0.01 * t + np.exp(-0.3 * t) * np.cos(2 * np.pi * 0.65 * t + 1.0) \
        + 0.2 * np.exp(-t) * np.cos(2 * np.pi * 1.1 * t)
    fit = fit_mode(t, y, 2.0)
    assert fit["f_hz"] == pytest.approx(0.65, abs=2e-3)
    assert fit["sigma"] == pytest.approx(-0.3, abs=0.01) and fit["r2"] > 0.99


def test_the_log_decrement_of_a_known_swing():
    from pipeline.physics.grid.faults import decrement
    t = np.linspace(0.0, 10.0, 1001)
    y = 0.3 + 0.01 * t + np.exp(-0.3 * t) * np.cos(2 * np.pi * 0.65 * t + 1.0)
    dec = decrement(t, y, 2.0)
    assert dec["sigma"] == pytest.approx(-0.3, abs=0.02)
    assert dec["f_hz"] == pytest.approx(0.65, abs=0.01) and dec["extrema"] >= 8


def test_fault_findings_are_computed_from_the_tables():
    import pandas as pd
    from pipeline.physics.grid.faults import Controller
    from pipeline.study.grid_faults import GridFaultResult, fault_findings, _ratio
    rows = [dict(point="heavy", fault="f", system=s, kind=k, pair=p, stable=True, J=J,
                 zeta=z, decrement_r2=r2, switches=n, max_iE_pu=1.0, max_iB_pu=2.0,
                 limit_hits=0)
            for s, k, p, J, z, r2, n in (("no control", "none", "", 4.0, 0.01, 0.9, 0),
                                         ("a", "loop", "a/b", 2.0, 0.05, 0.9, 0),
                                         ("b", "loop", "a/b", 3.0, 0.04, 0.9, 0),
                                         ("a/b", "switched", "a/b", 1.0, 0.07, 0.5, 9))]
    table = pd.DataFrame(rows)
    _ratio(table, {"a/b": ("a", "b", None)})
    plan = types.SimpleNamespace(controller=Controller(), cct_horizon=5.0,
                                 cct_resolution=0.005)
    text = fault_findings(GridFaultResult(plan, table, None, {}, {}))
    assert "damps the inter-area mode better than either loop alone" in text
    assert "0.500 × the better loop's" in text and "9 switches" in text
    assert "weak estimate" in text and "down to 0.50" in text
    table.loc[table.system == "a/b", "zeta"] = 0.03
    text = fault_findings(GridFaultResult(plan, table, None, {}, {}))
    assert "does not damp the inter-area mode better" in text
