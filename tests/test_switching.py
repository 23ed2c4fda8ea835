import numpy as np
import pytest

from pipeline.control.simulate import simulate_linear
from pipeline.control.switching import SwitchingError, mode, switching_matrix
from conftest import E1


def test_switching_matrix_is_symmetric_and_t0_gives_the_master_cost(ch6_models, ch6_loop):
    A1, A2 = ch6_loop("light", "mB"), ch6_loop("normal", "mB")
    C = ch6_models["light"].output_row("d_delta")
    S, T0 = switching_matrix(A1, A2, C)
    assert np.allclose(S, S.T)
    assert np.allclose(A1.T @ T0 + T0 @ A1, -C.T @ C, atol=1e-9)
    # J of the master loop alone equals x0' T0 x0 (Eq. 3.37), from the exact simulator
    run = simulate_linear(A1, C, E1, 60.0)
    assert run.J == pytest.approx(E1 @ T0 @ E1, rel=1e-9)


def test_switching_matrix_equals_its_rank_structured_form(ch6_models, ch6_loop):
    # S = (A1 - A2)' T0 + T0 (A1 - A2): a check of the formula independent of the code path
    A1, A2 = ch6_loop("normal", "deltaB"), ch6_loop("heavy", "deltaB")
    C = ch6_models["normal"].output_row("d_omega")
    S, T0 = switching_matrix(A1, A2, C)
    dA = A1 - A2
    assert np.allclose(S, dA.T @ T0 + T0 @ dA, atol=1e-9 * np.abs(S).max())


def test_master_loop_must_be_hurwitz():
    A1 = np.array([[0.5, 0.0], [0.0, -1.0]])
    with pytest.raises(SwitchingError, match="not Hurwitz"):
        switching_matrix(A1, -np.eye(2), np.array([[1.0, 0.0]]))


def test_rule_is_homogeneous_and_closed_on_mode_1():
    S = np.array([[1.0, 0.0], [0.0, -1.0]])
    rng = np.random.default_rng(0)
    for x in rng.normal(size=(50, 2)):
        for c in (1e-6, 0.3, 7.0, -2.0):
            assert mode(c * x, S) == mode(x, S)
    assert mode(np.array([1.0, 1.0]), S) == 1       # x'Sx = 0 -> mode 1
