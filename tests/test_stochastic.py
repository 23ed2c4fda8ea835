import numpy as np
import pytest

from pipeline.control import stochastic
from pipeline.control.design import kalman_gain


def test_van_loan_matches_the_scalar_closed_form():
    a, g, w, h = -3.0, 2.0, 0.5, 0.01
    Phi, Qd = stochastic.discretize(np.array([[a]]), np.array([[g]]), np.array([[w]]), h)
    assert Phi[0, 0] == pytest.approx(np.exp(a * h), rel=1e-14)
    assert Qd[0, 0] == pytest.approx(g * g * w * (np.exp(2 * a * h) - 1) / (2 * a), rel=1e-12)


def test_sampled_variance_matches_the_stationary_covariance():
    A = np.array([[0.0, 1.0], [-4.0, -1.0]])
    G = np.array([[0.0], [1.0]])
    Phi, Qd = stochastic.discretize(A, G, np.array([[2.0]]), 0.05)
    runs = 4000
    Z, _ = stochastic.simulate(Phi, stochastic.noise_factor(Qd), [0.0, 0.0], 400,
                               range(runs))
    from scipy.linalg import solve_continuous_lyapunov
    P = solve_continuous_lyapunov(A, -G @ G.T * 2.0)
    sample = np.cov(Z[-1])                      # independent runs at t = 20 s (stationary)
    sigma = np.sqrt((P ** 2 + np.outer(np.diag(P), np.diag(P))) / runs)   # std of estimate
    assert np.all(np.abs(sample - P) < 5 * sigma)


def test_runs_repeat_bit_for_bit_and_do_not_depend_on_the_other_seeds():
    Phi, Qd = stochastic.discretize(-np.eye(2), np.eye(2), np.eye(2), 0.01)
    R = stochastic.noise_factor(Qd)
    Z1, _ = stochastic.simulate(Phi, R, [1.0, 0.0], 300, [7, 8, 9])
    Z2, _ = stochastic.simulate(Phi, R, [1.0, 0.0], 300, [9])
    assert np.array_equal(Z1[:, :, 2], Z2[:, :, 0])
    Z3, _ = stochastic.simulate(Phi, R, [1.0, 0.0], 300, [7, 8, 9])
    assert np.array_equal(Z1, Z3)
    Z4, _ = stochastic.simulate(Phi, R, [1.0, 0.0], 300, [7], onset=100)
    z, free = np.array([1.0, 0.0]), [np.array([1.0, 0.0])]
    for _ in range(100):                           # no noise before the onset step
        z = Phi @ z
        free.append(z)
    assert np.allclose(Z4[:101, :, 0], np.stack(free), rtol=1e-13, atol=0)
    assert not np.allclose(Z4[102:, :, 0], Z1[102:, :, 0])


def test_kalman_gain_solves_the_filter_riccati_equation():
    A = np.array([[0.0, 377.0, 0.0, 0.0], [-0.0168, 0.0, -0.1696, 0.0],
                  [-0.0393, 0.0, -0.484, 0.1983], [58.8, 0.0, -333.7, -20.0]])
    G = np.array([[0.0], [0.17], [0.1501], [0.60]])
    C = np.array([[0.0, 1.0, 0.0, 0.0]])
    W, V = 10 * G.T @ G, 0.1 * C @ C.T
    L, P, E = kalman_gain(A, G, C, W, V)
    res = A @ P + P @ A.T - P @ C.T @ np.linalg.solve(V, C @ P) + G @ W @ G.T
    assert np.abs(res).max() < 1e-8 * np.abs(P).max()
    assert np.all(E.real < 0)
