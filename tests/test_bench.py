"""The benchmark's peer simulator (bench/baseline.py) on cases with known answers."""
import sys

import numpy as np
import pytest
from scipy.linalg import expm, solve_continuous_lyapunov

from pipeline.replication.chapter import ROOT
from pipeline.control.simulate import simulate_switched
from pipeline.control.switching import switching_matrix
from conftest import E1

sys.path.insert(0, str(ROOT / "bench"))
import baseline as bl  # noqa: E402

# The 2-D loop with a known sliding motion (as in test_simulate): g = x1·x2; from [1, 0.5]
# mode 2 reaches x2 = 0 at t = 0.5, then slides with γ = 1/2 and x1 = e^-t, so with y = x1
# J(T) = (1 − e^{−2T}) / 2.
A1_2D = np.array([[-1.0, 0.0], [1.0, -1.0]])
A2_2D = np.array([[-1.0, 0.0], [-1.0, -1.0]])
S_2D = np.array([[0.0, 0.5], [0.5, 0.0]])
C_2D = np.array([[1.0, 0.0]])


def gramian_cost(A, C, x0, T):
    """x0ᵀ(P − e^{AᵀT} P e^{AT})x0 with AᵀP + PA = −CᵀC: ∫₀ᵀ yᵀy dt of one loop."""
    P = solve_continuous_lyapunov(A.T, -C.T @ C)
    E = expm(A * T)
    return float(x0 @ (P - E.T @ P @ E) @ x0)


@pytest.mark.parametrize("method", ["LSODA", "DOP853", "Radau"])
def test_a_loop_that_never_switches_gives_the_gramian_cost(ch6_loop, ch6_models, method):
    A1, A2 = ch6_loop("light", "mB"), ch6_loop("normal", "mB")
    C = ch6_models["light"].output_row("d_delta")
    cfg = bl.Config(method, 1e-12, atol_scale=1e-3)
    T = 2.0 if method == "Radau" else 10.0    # implicit at rtol 1e-12: 20 s over 10 s
    # S = −I: g = −|x|² < 0 everywhere, mode 1 for ever; S = +I: mode 2 for ever
    for S, A in ((-np.eye(4), A1), (np.eye(4), A2)):
        run = bl.simulate(A1, A2, S, C, E1, T, cfg)
        assert run.n_switches == 0
        assert run.J == pytest.approx(gramian_cost(A, C, E1, T), rel=1e-9)


@pytest.mark.parametrize("events", ["quadratic", "factors"])
def test_known_sliding_motion(events):
    run = bl.simulate(A1_2D, A2_2D, S_2D, C_2D, np.array([1.0, 0.5]), 4.0,
                      bl.Config("LSODA", 1e-12, events=events, atol_scale=1e-3))
    assert [s.kind for s in run.segments] == [2, bl.SLIDING]
    assert run.switch_times == [pytest.approx(0.5, abs=1e-9)]
    assert run.sliding_intervals[0][1] == pytest.approx(4.0)
    assert run.J == pytest.approx((1 - np.exp(-8.0)) / 2, rel=1e-9)


def test_factorize_rebuilds_a_rank_two_matrix_and_refuses_others():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=4), rng.normal(size=4)
    S = 0.5 * (np.outer(a, b) + np.outer(b, a))
    fa, fb = bl.factorize(S)
    assert np.allclose(0.5 * (np.outer(fa, fb) + np.outer(fb, fa)), S, atol=1e-12)
    assert bl.factorize(np.diag([1.0, -1.0, 2.0, 0.0])) is None      # rank 3
    assert bl.factorize(np.diag([1.0, 2.0, 0.0, 0.0])) is None       # rank 2, definite
    with pytest.raises(ValueError, match="rank-2"):
        bl.simulate(A1_2D, A2_2D, np.eye(2), C_2D, np.array([1.0, 0.5]), 1.0,
                    bl.Config("LSODA", 1e-8, events="factors"))


def test_agrees_with_our_simulator_on_a_switched_case(ch6_loop, ch6_models):
    # ch. 6 scenario 1, mB, Δδ: 87 switches, ten sliding motions in the first 10 s
    A1, A2 = ch6_loop("light", "mB"), ch6_loop("normal", "mB")
    C = ch6_models["light"].output_row("d_delta")
    S, _ = switching_matrix(A1, A2, C)
    ours = simulate_switched(A1, A2, S, C, E1, 10.0, sliding_rtol=1e-12)
    peer = bl.simulate(A1, A2, S, C, E1, 10.0, bl.Config("LSODA", 1e-12, atol_scale=1e-3))
    assert peer.n_switches == ours.n_switches
    assert len(peer.sliding_intervals) == len(ours.sliding_intervals) >= 9
    assert np.allclose(peer.switch_times, ours.switch_times, rtol=0, atol=1e-8)
    assert peer.J == pytest.approx(ours.J, rel=1e-8)
