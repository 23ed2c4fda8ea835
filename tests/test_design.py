import numpy as np
import pytest

from pipeline.control.design import DesignError, lqr_gain, place_gain, weights


def test_lqr_gain_solves_the_riccati_equation(ch6_models):
    m = ch6_models["normal"]
    for inp in m.inputs:
        B = m.input_column(inp)
        Q, R = weights("bryson", m.A, B)
        K, P, E = lqr_gain(m.A, B, Q, R)
        residual = m.A.T @ P + P @ m.A - P @ B @ np.linalg.solve(R, B.T @ P) + Q
        assert np.abs(residual).max() < 1e-8 * np.abs(P).max()
        assert np.allclose(K, np.linalg.solve(R, B.T @ P))
        assert np.all(np.linalg.eigvals(m.A - B @ K).real < 0)


def test_lqr_reproduces_a_printed_gain(ch6_models):
    # Table 6.5 row kL (deltaB, light): 1.0730 63.1563 -4.1411 0.0980
    m = ch6_models["light"]
    B = m.input_column("deltaB")
    K, _, _ = lqr_gain(m.A, B, *weights("bryson", m.A, B))
    assert np.round(K[0], 4).tolist() == [1.0730, 63.1563, -4.1411, 0.0980]


def test_boudarel_weights():
    A, B, C = np.eye(2), np.array([[1.0], [2.0]]), np.array([[1.0, 0.0]])
    Q, R = weights("boudarel", A, B, C)
    assert np.array_equal(Q, C.T @ C) and R[0, 0] == 5.0
    with pytest.raises(DesignError):
        weights("nobody", A, B)


def test_unstabilizable_pair_is_refused():
    A = np.array([[1.0, 0.0], [0.0, -1.0]])
    B = np.array([[0.0], [1.0]])          # the unstable mode is not reachable
    with pytest.raises(DesignError, match="not stabilizable"):
        lqr_gain(A, B, np.eye(2), np.eye(1))


def test_place_gain_places_the_poles():
    A = np.array([[0.0, 1.0], [2.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    K = place_gain(A, B, [-1.0, 1.0])
    assert np.allclose(np.sort(np.linalg.eigvals(A - B @ K).real), [-1.0, 1.0])


def test_every_model_file_loads_and_ch7_reprints_the_ch6_deltaB_columns():
    from pipeline.replication.chapter import ROOT
    from pipeline.io.model_file import load_models
    files = sorted((ROOT / "data/models").glob("chapter*.toml"))
    assert [f.stem for f in files] == ["chapter4", "chapter5", "chapter6", "chapter7"]
    models = {f.stem: load_models(f) for f in files}
    for load in ("light", "normal", "heavy"):
        ch6, ch7 = models["chapter6"][load], models["chapter7"][load]
        assert np.array_equal(ch6.A, ch7.A)
        assert np.array_equal(ch6.input_column("deltaB"), ch7.input_column("deltaB"))


def test_multistage_reconstruction_is_a_chain_of_single_gains():
    # Stage i+1 is the LQR of A - B k_i with Q = diag(10^i, 1, 1, 1): check the recursion
    # against direct calls, and that the printed normal-load 4th stage (§7.2) comes out.
    from pipeline.replication.chapter import ROOT
    from pipeline.control.design import multistage_lqr_gains, multistage_weights
    from pipeline.io.model_file import load_models
    m = load_models(ROOT / "data/models/chapter7.toml")["normal"]
    ks = multistage_lqr_gains(m.A, m.B, 4)
    k2, _, _ = lqr_gain(m.A - m.B @ ks[0], m.B, *multistage_weights(2, 4))
    assert np.allclose(ks[1], k2)
    assert np.allclose(ks[0], lqr_gain(m.A, m.B, np.eye(4), np.eye(1))[0])
    assert np.round(ks[3][0], 4).tolist() == [24.4860, 208.4555, 0.5622, 0.0216]
