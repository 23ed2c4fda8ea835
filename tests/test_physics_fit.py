"""Fits of the physical SMIB + UPFC plant to linear models (pipeline.physics.fit)."""
import math

import numpy as np
import pytest

from pipeline.physics import fit as pf
from pipeline.replication.chapter import ROOT
from pipeline.control.model import Model
from pipeline.io.model_file import load_models
from pipeline.physics.plant import Exciter, Machine, Network, Plant, Upfc, linearize

TRUE = Plant(Machine(xd=1.1, xd1=0.28, xq=0.62, Td0=5.2, M=7.0),
             Exciter(KA=60.0, TA=0.04), Network(0.12, 0.09, 0.11, 0.28, 1.02),
             Upfc(0.9, 1.4, 0.1, 0.3, 2.2))
DELTA, EQ = 0.9, 1.05          # P = 0.43, Q = 0.18, Vt = 1.0
FREE = ("P", "Vt", "mE", "deltaE", "mB", "deltaB", "Vdc", "KA", "xd")


def target_model(inputs=("mB", "deltaB", "mE", "deltaE"), signs=(1, 1, 1, 1), labels=None):
    """A 'print' generated from TRUE: columns ``signs * B[:, inputs]``, labelled
    ``labels`` (default: ``inputs``)."""
    op = pf.state_point(TRUE, DELTA, EQ)
    lin = linearize(TRUE, op)
    B = lin.B[:, [pf.OUR_INPUTS.index(c) for c in inputs]] * np.array(signs, float)
    return Model("generated", lin.A.copy(), B, ("d_delta", "d_omega", "d_Eq", "d_Efd"),
                 tuple(labels or inputs)), op


def start_plant():
    """TRUE with the free parameters moved away from their values (the base of a fit)."""
    return Plant(Machine(xd=1.0, xd1=0.28, xq=0.62, Td0=5.0, M=7.0),
                 Exciter(KA=45.0, TA=0.05), Network(0.12, 0.09, 0.11, 0.28, 1.02),
                 Upfc(0.8, 1.3, 0.15, 0.2, 2.0))


def test_read_constants_inverts_the_structure():
    target, _ = target_model()
    c = pf.read_constants(target)
    assert c["Td0"] == pytest.approx(5.2, rel=1e-14)
    assert c["TA"] == pytest.approx(0.04, rel=1e-14)
    assert c["omega0"] == 377.0 and c["D_over_M"] == 0.0


def test_eq_row_identities_hold_for_any_plant():
    target, op = target_model(inputs=pf.UPFC_INPUTS)
    cE, cB = pf.eq_row_coefficients(TRUE)
    mE, dE, mB, dB = TRUE.upfc.inputs()
    h = TRUE.upfc.Vdc / 2
    B, A = target.B, target.A
    np.testing.assert_allclose(B[2], [cE * math.sin(dE), cE * mE * math.cos(dE),
                                      cB * math.sin(dB), cB * mB * math.cos(dB)], rtol=1e-12)
    assert A[2, 0] == pytest.approx(-cB / h * TRUE.network.Vb * math.sin(op.x[0]), rel=1e-12)
    assert (cE + cB) / h == pytest.approx(-A[2, 2] - A[2, 3], rel=1e-12)
    feas = pf.eq_row_feasibility(target, pf.labelled_assignment(target), TRUE.upfc.Vdc,
                                 TRUE.network.Vb)
    assert feas["slack"] >= 0


def test_rank_test_passes_generated_and_catches_a_changed_entry():
    target, _ = target_model()
    assert pf.rank_test(target)["sv"][2] < 1e-12
    rounded = Model("r", np.array([[float(f"{v:.4g}") for v in r] for r in target.A]),
                    np.array([[float(f"{v:.4g}") for v in r] for r in target.B]),
                    target.states, target.inputs)
    assert pf.rank_test(rounded)["max_units"] < 2.0       # 4-digit rounding is allowed
    B = rounded.B.copy()
    B[3, 1] *= 1.05
    bad = Model("b", rounded.A, B, target.states, target.inputs)
    assert pf.rank_test(bad)["max_units"] > 20.0


def test_fit_recovers_the_generating_parameters():
    target, op = target_model()
    res = pf.fit(target, start_plant(), FREE)
    assert res.max_rel < 1e-9
    assert np.max(np.abs(res.table["abs_err"])) < 1e-9 * np.max(np.abs(target.B))
    true = {"mE": 0.9, "deltaE": 1.4, "mB": 0.1, "deltaB": 0.3, "Vdc": 2.2, "KA": 60.0,
            "xd": 1.1, "P": op.P, "Vt": op.Vt, "delta": DELTA, "Eq": EQ}
    for k, v in true.items():
        assert res.params[k] == pytest.approx(v, rel=1e-6, abs=1e-8), k
    assert res.params["Td0"] == pytest.approx(5.2) and res.params["TA"] == pytest.approx(0.04)
    np.testing.assert_allclose(res.B, target.B, rtol=1e-9, atol=1e-12)


def test_fit_with_fixed_operating_point_quantity():
    """P fixed at its true value, Vt free: the operating point is solved, not parametrized."""
    target, op = target_model()
    res = pf.fit(target, start_plant(), ("Vt", "mE", "deltaE", "mB", "deltaB", "Vdc", "KA",
                                         "xd"), point={"P": float(op.P), "Vt": 1.0})
    assert res.max_rel < 1e-8
    assert res.params["Vt"] == pytest.approx(op.Vt, rel=1e-7)


def test_assignments_are_all_distinct_and_labelled_first():
    target, _ = target_model()
    cands = pf.all_assignments(target)
    assert len(cands) == 384 and len(set(cands)) == 384
    assert cands[0] == pf.labelled_assignment(target)


def test_search_finds_a_swapped_and_sign_flipped_column():
    # the print's "mB" column is really -mE and its "mE" column is mB
    target, _ = target_model(inputs=("mE", "deltaB", "mB", "deltaE"), signs=(-1, 1, 1, 1),
                             labels=("mB", "deltaB", "mE", "deltaE"))
    truth = pf.Assignment(("mE", "deltaB", "mB", "deltaE"), (-1, 1, 1, 1))
    others = [a for a in pf.all_assignments(target)[1:] if a != truth][::40]
    search = pf.search_assignments(target, start_plant(), FREE, refine=2,
                                   candidates=[truth] + others)
    assert search.best.assignment == truth
    assert search.best.max_rel < 1e-8
    assert search.labelled.max_rel > 1e-2 and search.gain > 1e3
    assert not search.ranking.iloc[0]["labelled"]


def test_fits_are_deterministic():
    target, _ = target_model()
    base = start_plant()
    a = pf.fit(target, base, FREE, starts=[0], max_nfev=5)
    b = pf.fit(target, base, FREE, starts=[0], max_nfev=5)
    assert a.params == b.params
    assert a.table.equals(b.table)


def test_joint_fit_shares_parameters():
    t1, _ = target_model()
    op2 = pf.state_point(TRUE, 0.5, 1.02)
    lin2 = linearize(TRUE, op2)
    t2 = Model("second", lin2.A, lin2.B[:, [2, 3, 0, 1]], t1.states, t1.inputs)
    joint = pf.fit_joint([t1, t2], start_plant(), ("mE", "deltaE", "mB", "deltaB", "Vdc",
                                                   "KA", "xd"), ("P", "Vt"))
    assert joint.max_rel < 1e-8
    r1, r2 = joint.results
    assert r1.params["Vdc"] == r2.params["Vdc"] == pytest.approx(2.2, rel=1e-7)
    assert r2.params["delta"] == pytest.approx(0.5, rel=1e-7)


def test_bad_free_parameters_are_refused():
    target, _ = target_model()
    with pytest.raises(pf.FitError):
        pf.fit(target, start_plant(), ("P", "Vt", "Td0"))
    with pytest.raises(pf.FitError):
        pf.fit(target, start_plant(), ("P", "Vt", "Q"))


def test_ch4_print_fails_the_eq_row_test_with_Vdc_2():
    """The finding that the literal data cannot give the ch. 4 print (row 2 alone)."""
    m = load_models(ROOT / "data/models/chapter4.toml")["upfc"]
    feas = pf.eq_row_feasibility(m, pf.labelled_assignment(m), Vdc=2.0, Vb=1.0)
    assert feas["slack"] < 0 and feas["Vdc_min"] > 2.0


def test_the_stored_search_rebuilds_with_its_errors(tmp_path):
    """Issue 22: the physics stage rebuilds the search's fits from data/physics/fit_search.toml
    (make physics-search) and checks their errors; a stored x that no longer gives them is
    refused."""
    from pipeline.replication import physics_fits as pfits
    fits = pfits.stored_fits()
    assert set(fits["search"]) == {"upfc", "light", "normal", "heavy"}
    for s in fits["search"].values():
        assert s.labelled.max_rel > 1e-3 and s.best.rms_rel <= s.labelled.rms_rel
    assert len(fits["joint"].results) == 3
    text = (ROOT / pfits.SEARCH_FILE).read_text()
    head, sep, tail = text.partition("[search.upfc.labelled]")
    x_line = next(line for line in tail.splitlines() if line.startswith("x = ["))
    first = x_line[5:].split(",")[0]
    bad = tmp_path / "fit_search.toml"
    bad.write_text(head + sep + tail.replace(x_line, x_line.replace(
        first, repr(float(first) + 1e-3), 1), 1))
    with pytest.raises(pf.FitError, match="physics-search"):
        pfits.stored_fits(path=bad)
