"""Chapter 4's hard cases (issue 14): the inverse computations behind its readings — kept
poles from Santarelli's vectors, the gain-difference form of Algorithm II's S, a master gain
fitted to printed S, B within its printed digits, inverse LQR with a diagonal Q."""
import numpy as np
import pytest

from pipeline.replication.chapter import ROOT
from pipeline.replication.compare import parse_printed
from pipeline.control.design import (diagonal_q_for_gain, fit_input_to_gains, lqr_gain, place_gain,
                             precision_box, printed_half_width)
from pipeline.io.model_file import load_models
from pipeline.io.values import read_toml
from pipeline.control.switching import (SwitchingError, fit_gain_difference_form, fit_master_gain,
                                kept_poles_from_vectors, santarelli_vectors, switching_matrix)


@pytest.fixture(scope="module")
def ch4():
    return load_models(ROOT / "data/models/chapter4.toml")


@pytest.fixture(scope="module")
def ch4_printed():
    p = read_toml(ROOT / "data/thesis/chapter4.toml")
    return {e["id"]: e for k in ("gains", "vectors", "matrices") for e in p[k]}


def printed_vector(entry):
    parsed = [parse_printed(v) for v in entry["printed"]]
    return np.array([v for v, _ in parsed]), np.array([t for _, t in parsed])


def test_kept_poles_invert_santarelli_vectors(ch4):
    m = ch4["smib_pss"]
    B = m.input_column("PSS")
    kept = np.array([-9.5, -3.25])
    A2 = m.A - B @ place_gain(m.A, B, np.r_[kept, 1.0, -1.0])
    F1, F2 = santarelli_vectors(A2)
    for given in ({"F1": F1}, {"F2": F2}, {"F1": F1, "F2": F2}):
        poles, q, misfit = kept_poles_from_vectors(**given)
        assert np.allclose(poles, kept, rtol=1e-9)
        assert q[-1] == 1.0 and np.abs(misfit).max() < 1e-6
    with pytest.raises(SwitchingError):
        kept_poles_from_vectors()


def test_kept_poles_weigh_entries_by_their_tolerance():
    # F1 of kept poles {-2, -3} is [6, 11, 6, 1]; a wrong entry with a huge tolerance is ignored
    poles, _, misfit = kept_poles_from_vectors(F1=[6.0, 11.0, 9.0, 1.0],
                                               tol1=[1e-4, 1e-4, 1e6, 1.0])
    assert np.allclose(poles, [-3.0, -2.0], atol=1e-6)
    assert abs(misfit[2]) < 1e-5


def test_gain_difference_form_holds_for_any_output_and_fails_for_a_foreign_s(ch4):
    m = ch4["upfc"]
    b = m.input_column("mE")
    K1 = lqr_gain(m.A, b, np.eye(4), np.eye(1))[0]
    K2 = lqr_gain(m.A, b, np.eye(4), 0.01 * np.eye(1))[0]
    for out in ("d_delta", "d_omega"):
        S, T0 = switching_matrix(m.A - b @ K1, m.A - b @ K2, m.output_row(out))
        tol = 1e-6 * np.abs(S).max()
        g, res = fit_gain_difference_form(S, K1 - K2, tol)
        assert np.abs(res).max() < 1e-3
        assert np.allclose(g, b.T @ T0, rtol=1e-6, atol=1e-12 * np.abs(g).max())
    S_foreign = S.copy()
    S_foreign[3, 3] += 1e3 * tol                       # breaks the rank-2 structure
    assert np.abs(fit_gain_difference_form(S_foreign, K1 - K2, tol)[1]).max() > 10


def test_master_gain_fit_recovers_printed_like_s(ch4):
    m = ch4["smib_pss"]
    B = m.input_column("PSS")
    pair = np.array([-0.5 + 6.0j, -0.5 - 6.0j])
    K1 = place_gain(m.A, B, np.r_[pair, -12.0, -3.0])
    K2 = place_gain(m.A, B, [-12.0, -3.0, 1.0, -1.0])
    Cs = [m.output_row("d_delta"), m.output_row("d_omega")]
    S = [switching_matrix(m.A - B @ K1, m.A - B @ K2, C)[0] for C in Cs]
    tol = [1e-6 * np.abs(s).max() for s in S]
    start = K1 * (1 + 1e-3 * np.array([1.0, -1.0, 1.0, -1.0]))
    K1_fit, res = fit_master_gain(m.A, B, K2, Cs, S, tol, start)
    assert max(np.abs(r).max() for r in res) < 1.0
    assert np.abs(K1_fit - K1).max() < 1e-3 * np.abs(K1).max()


def test_precision_box_reads_the_printed_digits():
    assert printed_half_width(-0.056) == pytest.approx(5e-4)
    assert printed_half_width(4591.0) == 0.5
    assert printed_half_width(-0.006612) == pytest.approx(5e-7)
    lo, hi = precision_box([-0.056, 4591.0, 0.0])
    assert np.allclose(lo, [-0.0565, 4590.5, 0.0]) and np.allclose(hi, [-0.0555, 4591.5, 0.0])
    lo, hi = precision_box([-0.056, 4591.0], "chop")
    assert np.allclose(lo, [-0.057, 4591.0]) and np.allclose(hi, [-0.056, 4592.0])


def test_upfc_b_file_values_keep_the_printed_digits(ch4):
    # thesis.txt lines 1229-1233 print B with these digits (7.533e-3 from §4.5, lines 1360ff)
    half = [printed_half_width(v) for v in ch4["upfc"].B[1:].ravel()]
    assert half == pytest.approx([5e-5, 5e-5, 5e-4, 5e-7, 5e-5, 5e-7, 5e-4, 5e-7,
                                  0.5, 0.5, 0.5, 0.5])


def test_fit_input_to_gains_finds_a_column_inside_the_box_and_reports_a_wrong_box(ch4):
    m = ch4["upfc"]
    b_true = np.array([0.0, -0.04741, -0.23057, 4591.3])
    designs = []
    for r in (1.0, 0.01):
        K = lqr_gain(m.A, b_true[:, None], np.eye(4), np.atleast_2d(r))[0]
        designs.append((np.eye(4), r, np.round(K, 4), np.full((1, 4), 5e-5)))
    lo, hi = precision_box([0.0, -0.0474, -0.2305, 4591.0])
    lo[2], hi[2] = -0.23060, -0.23050                   # a box that holds b_true
    b, res = fit_input_to_gains(m.A, lo, hi, designs)
    assert np.all(np.abs(res) <= 1.0)
    assert np.all((b[:, 0] >= lo) & (b[:, 0] <= hi))
    # a box 2 % off in B[3]: the other entries cannot make up for it within their boxes
    lo_w, hi_w = precision_box([0.0, -0.0474, -0.2350, 4591.0])
    assert np.abs(fit_input_to_gains(m.A, lo_w, hi_w, designs)[1]).max() > 10


def test_diagonal_q_for_gain_inverts_lqr(ch4):
    m = ch4["smib_pss"]
    B = m.input_column("PSS")
    Q, R = np.diag([2.0, 3.0, 0.5, 0.1]), np.array([[0.7]])
    K, P, _ = lqr_gain(m.A, B, Q, R)
    P_inv, q, residual = diagonal_q_for_gain(m.A, B, K, R)
    assert residual < 1e-8 * np.abs(P).max()
    assert np.allclose(q, np.diag(Q), rtol=1e-6)
    assert np.allclose(P_inv, P, rtol=1e-6, atol=1e-9 * np.abs(P).max())


def test_printed_f_fix_k2_first_and_third_entries(ch4, ch4_printed):
    """The §4.2 reading: kept poles from the printed F1, F2, then place with ±1."""
    m = ch4["smib_pss"]
    B = m.input_column("PSS")
    (F1, t1), (F2, t2) = (printed_vector(ch4_printed[k]) for k in ("4.2/F1", "4.2/F2"))
    kept, _, _ = kept_poles_from_vectors(F1, F2, t1, t2)
    K2 = place_gain(m.A, B, np.r_[kept.real, 1.0, -1.0])[0]
    K2p, tol = printed_vector(ch4_printed["4.2/K2"])
    ok = np.abs(K2 - K2p) <= tol
    assert ok.tolist() == [True, False, True, False]
    # the 4th entry is fixed by the trace whatever the kept poles: (tr A − Σ poles) / B[4]
    assert K2[3] == pytest.approx((np.trace(m.A) - kept.real.sum()) / B[3, 0], rel=1e-9)


def test_upfc_mb_gains_need_the_chopped_digits_and_deltab_s_is_not_from_its_gains(
        ch4, ch4_printed):
    m = ch4["upfc"]
    b = m.input_column("mB")[:, 0]
    designs = [(np.eye(4), r, *(v[None, :] for v in printed_vector(ch4_printed[f"4.3/mB/{k}"])))
               for k, r in (("K1", 1.0), ("K2", 0.01))]
    worst = {mode: np.abs(fit_input_to_gains(m.A, *precision_box(b, mode), designs)[1]).max()
             for mode in ("round", "chop")}
    assert worst["round"] > 100 and worst["chop"] <= 1.0
    K1p, K2p = (printed_vector(ch4_printed[f"4.3/deltaB/{k}"])[0] for k in ("K1", "K2"))
    S_entry = ch4_printed["4.3/S/deltaB"]
    S = np.array([[parse_printed(v)[0] for v in row] for row in S_entry["printed"]])
    _, res = fit_gain_difference_form(S, K1p - K2p, 5e-5)
    assert np.abs(res).max() > 10
