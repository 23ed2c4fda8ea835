"""The hard cases of chapters 5 and 7: the forensic tools (pipeline.replication.implied), the noisy-LQR
readings (pipeline.control.stochastic) and what the chapter runs record about them."""
import subprocess
import sys
import tomllib

import numpy as np
import pandas as pd
import pytest

from pipeline.replication import implied
from pipeline.control import stochastic
from pipeline.replication.chapter import ROOT
from pipeline.control.switching import output_gramian, switching_matrix

A = np.array([[0.0, 1.0, 0.0], [-2.0, -0.5, 1.0], [0.0, -1.0, -3.0]])
B = np.array([[0.0], [1.0], [0.5]])
C = np.array([[1.0, 0.0, 0.0]])
K1 = np.array([[1.0, 0.5, 0.2]])
K2 = np.array([[3.0, 1.5, -0.4]])


def test_implied_gain_change_recovers_the_alternate_gain():
    A1, A2 = A - B @ K1, A - B @ K2
    S = switching_matrix(A1, A2, C)[0]
    fit = implied.implied_gain_change(S, output_gramian(A1, C), B)
    assert np.allclose(K1 + fit.dK, K2, atol=1e-9) and fit.residual < 1e-9
    tol = np.full(S.shape, 1e-4)
    weighted = implied.implied_gain_change(S, output_gramian(A1, C), B, tol)
    assert np.allclose(K1 + weighted.dK, K2, atol=1e-9)


def test_implied_gain_change_flags_a_matrix_without_the_structure():
    # S = I is not T0BΔK + ΔKᵀBᵀT0 (rank ≤ 2 with one negative eigenvalue) for any ΔK
    fit = implied.implied_gain_change(np.eye(3), output_gramian(A - B @ K1, C), B)
    assert fit.residual > 0.1


def test_closest_in_box_reaches_a_target_inside_and_reports_one_outside():
    f = lambda x: 2.0 * x                                          # noqa: E731
    inside = implied.closest_in_box(f, [1.0, 1.0], [0.1, 0.1], [2.1, 1.9], [1e-6, 1e-6])
    assert inside.worst <= 1.0 and np.allclose(inside.x, [1.05, 0.95])
    outside = implied.closest_in_box(f, [1.0, 1.0], [0.1, 0.0], [3.0, 2.0], [0.01, 0.01])
    assert outside.worst > 1.0 and outside.x[1] == 1.0 and np.isclose(outside.x[0], 1.1)


def test_matlab_display_rounds_to_the_common_factor():
    shown = implied.matlab_display([-1e-7, 277.8173, -31073.03, 1306218.0])
    assert np.allclose(shown, [0.0, 300.0, -31100.0, 1306200.0])
    assert np.allclose(implied.matlab_display([4.346072, -37.62299]), [4.3461, -37.6230])


def test_lqr_measured_loop_feeds_the_noise_through_the_gain():
    F, N = stochastic.lqr_measured_loop(A, B, B, K1, np.eye(3))
    assert np.allclose(F, A - B @ K1)
    assert np.allclose(N[:, :1], B) and np.allclose(N[:, 1:], -B @ K1)
    F0, N0 = stochastic.lqr_measured_loop(A, B, B, K1, np.zeros((3, 1)))
    assert np.allclose(N0[:, 1:], 0.0)


def test_common_noise_drives_two_loops_with_the_same_path():
    loop = stochastic.lqr_measured_loop(A, B, B, K1, C.T)
    F, N = stochastic.common_noise(loop, loop)
    Phi, Qd = stochastic.discretize(F, N, np.diag([2.0, 0.5]), 1e-2)
    Z, _ = stochastic.simulate(Phi, stochastic.noise_factor(Qd), np.ones(6), 200, [3, 4], 10)
    assert np.allclose(Z[:, :3], Z[:, 3:], atol=1e-9)       # identical loops, same noise
    assert np.abs(Z[-1]).max() > 0 and not np.allclose(Z[..., 0], Z[..., 1])
    with pytest.raises(ValueError):
        stochastic.common_noise(loop, (F[:3, :3], N[:3, :1]))


@pytest.fixture(scope="module")
def runs(chapter_runs):
    """The folder holding the shared fresh chapter runs (tests/conftest.py)."""
    return chapter_runs["chapter5"].parent


def test_lqg_vs_lqr_readings_table(runs):
    t = pd.read_csv(runs / "chapter5/tables/lqg_vs_lqr_readings.csv")
    assert list(t.columns) == ["reading", "input", "J_lqr", "J_lqg", "lqg_better", "note"]
    assert len(t) == 12 and t.groupby("reading").size().eq(4).all()
    # with the true state fed back, the LQR sees no measurement noise: it wins everywhere
    assert not t[t.reading.str.startswith("(0)")].lqg_better.any()
    # measurement noise on what the LQR feeds back costs it J on every input
    base = t[t.reading.str.startswith("(0)")].set_index("input").J_lqr
    for r in ("(a)", "(b)"):
        assert (t[t.reading.str.startswith(r)].set_index("input").J_lqr > base).all()


def test_table5_5_readings_name_every_reading_for_every_pair(runs):
    t = pd.read_csv(runs / "chapter5/tables/table5_5_readings.csv")
    assert t.groupby("reading").size().eq(4).all() and t.reading.nunique() >= 10
    ours = t[t.reading == "coordinated gains Ka-Kd, exact"]
    assert not ours.J_ok.any()                  # the finding: no switched J reproduces


def test_printed_gains_reproduce_S_A_and_unlabelled_2(runs):
    t = pd.read_csv(runs / "chapter5/tables/S_from_printed_gains.csv").set_index("item")
    assert t.loc["S/I.i/A", "from the printed gains"] == 16 > t.loc["S/I.i/A", "ours"]
    assert t.loc["S/unlabelled-2", "from the printed gains"] == 16


def test_case_III_prints_imply_one_unprinted_alternate_gain(runs):
    t = pd.read_csv(runs / "chapter7/tables/implied_alternate_gain_7_3.csv")
    t = t[(t["A1 (printed gain)"] == "bryson") & (t.weights == "printed precision")]
    t = t.set_index("matrix")
    k = ["K2 k1", "K2 k2", "K2 k3"]
    dd, dw = t.loc["S_dd/caseIII", k].to_numpy(float), t.loc["S_dw/caseIII", k].to_numpy(float)
    assert np.abs(dd - dw).max() < 0.02                          # two prints, one K2
    assert t.loc["S_dw/caseIII", "reproduced"] == 16
    assert t.loc["S_dd/caseIII", "max |K2 - nearest|"] > 10      # not a printed gain


@pytest.mark.parametrize("chapter", ["chapter5", "chapter7"])
def test_every_differing_item_has_a_note_of_its_cause_or_what_was_tried(runs, chapter):
    cmp = pd.read_csv(runs / chapter / "comparison.csv")
    items = set(cmp.loc[cmp.verdict == "differs", "id"].str.replace(r"\[.*$", "", regex=True))
    doc = tomllib.loads((ROOT / f"data/thesis/{chapter}.toml").read_text())
    noted = {e["id"] for v in doc.values() if isinstance(v, list)
             for e in v if isinstance(e, dict)
             and (e.get("differs_note") or e.get("unexplained_note"))}
    assert items and items <= noted, sorted(items - noted)
