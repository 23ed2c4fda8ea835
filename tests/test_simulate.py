import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pipeline.control.simulate import (SLIDING, SimulationError, simulate_fixed_step,
                               simulate_linear, simulate_switched)
from pipeline.control.switching import switching_matrix
from conftest import E1, E2

# A 2-D loop with a known sliding motion. g = x1·x2. Mode 2 (x1·x2 > 0) from [1, 0.5]:
# x1 = e^-t, x2 = (0.5 − t) e^-t, which reaches x2 = 0 at t = 0.5. There mode 1 pushes x2 up
# and mode 2 pushes it down, so the motion slides on x2 = 0 with γ = 1/2 and x1 = e^-t for
# ever. With y = x1, J(T) = (1 − e^{−2T}) / 2.
A1_2D = np.array([[-1.0, 0.0], [1.0, -1.0]])
A2_2D = np.array([[-1.0, 0.0], [-1.0, -1.0]])
S_2D = np.array([[0.0, 0.5], [0.5, 0.0]])
C_2D = np.array([[1.0, 0.0]])


def test_known_sliding_motion():
    run = simulate_switched(A1_2D, A2_2D, S_2D, C_2D, np.array([1.0, 0.5]), 4.0)
    assert [s[0] for s in run.segments()] == [2, SLIDING]
    assert run.sliding_intervals[0][0] == pytest.approx(0.5, abs=1e-12)
    assert run.sliding_intervals[0][1] == pytest.approx(4.0)
    t = np.linspace(0.6, 4.0, 9)
    X = run.states(t)
    assert np.allclose(X[:, 0], np.exp(-t), rtol=1e-8)
    assert np.abs(X[:, 1]).max() < 1e-10
    assert np.allclose(run.sigma(t), 1.5)
    assert run.J == pytest.approx((1 - np.exp(-8.0)) / 2, rel=1e-9)


def test_fixed_step_chatters_where_the_exact_motion_slides():
    run = simulate_fixed_step(A1_2D, A2_2D, S_2D, C_2D, np.array([1.0, 0.5]), 4.0, 1e-3)
    assert run.n_switches > 1000          # it flips mode nearly every step while sliding
    assert run.J == pytest.approx((1 - np.exp(-8.0)) / 2, rel=1e-3)


def test_switched_cost_never_exceeds_the_master_cost(ch6_models, ch6_loop):
    # Algorithm II's theorem: J_switch <= J1 = x0' T0 x0
    for a, b, inp in [("light", "normal", "mB"), ("normal", "heavy", "mE"),
                      ("light", "heavy", "deltaB"), ("light", "normal", "deltaE")]:
        for out, x0 in (("d_delta", E1), ("d_omega", E2)):
            A1, A2 = ch6_loop(a, inp), ch6_loop(b, inp)
            C = ch6_models[a].output_row(out)
            S, T0 = switching_matrix(A1, A2, C)
            run = simulate_switched(A1, A2, S, C, x0, 30.0)
            assert run.J <= x0 @ T0 @ x0 * (1 + 1e-9), (a, b, inp, out)


def test_homogeneity(ch6_models, ch6_loop):
    A1, A2 = ch6_loop("light", "mB"), ch6_loop("normal", "mB")
    C = ch6_models["light"].output_row("d_delta")
    S, _ = switching_matrix(A1, A2, C)
    r1 = simulate_switched(A1, A2, S, C, E1, 5.0)
    r3 = simulate_switched(A1, A2, S, C, 3.0 * E1, 5.0)
    assert np.allclose(r1.switch_times, r3.switch_times, atol=1e-9)
    assert r3.J == pytest.approx(9.0 * r1.J, rel=1e-8)
    t = np.linspace(0, 5, 11)
    assert np.allclose(r3.states(t), 3.0 * r1.states(t), atol=1e-9)


def test_event_times_match_a_fine_reference(ch6_models, ch6_loop):
    # A case without sliding (deltaE, light/normal): every switch is a transversal crossing.
    A1, A2 = ch6_loop("light", "deltaE"), ch6_loop("normal", "deltaE")
    C = ch6_models["light"].output_row("d_delta")
    S, _ = switching_matrix(A1, A2, C)
    run = simulate_switched(A1, A2, S, C, E1, 4.0)
    assert not run.sliding_intervals
    # Reference: integrate each mode with a tiny max_step and locate the sign change.
    times, t, x, m = [], 0.0, E1.copy(), 1 if E1 @ S @ E1 <= 0 else 2
    while True:
        A = A1 if m == 1 else A2
        ev = lambda _, z: float(z @ S @ z)
        ev.terminal = True
        sol = solve_ivp(lambda _, z: A @ z, (t, 4.0), x, method="DOP853", rtol=1e-12,
                        atol=1e-14, max_step=2e-4, events=ev)
        if sol.status != 1:
            break
        # the event at the start (on the surface) is not a new one
        te = [s for s in sol.t_events[0] if s > t + 1e-9]
        if not te:
            break
        t, x = te[0], sol.sol(te[0]) if sol.sol else sol.y_events[0][-1]
        x = sol.y_events[0][-1]
        times.append(t)
        m = 3 - m
        x = x + 1e-13 * (A2 if m == 2 else A1) @ x      # step off the surface
    assert len(times) >= 5 and len(times) == len(run.switch_times)
    assert np.allclose(times, run.switch_times, atol=1e-7)


def test_event_cap_raises_instead_of_hanging():
    with pytest.raises(SimulationError, match="more than 1 switching events"):
        simulate_switched(A1_2D, A2_2D, S_2D, C_2D, np.array([1.0, 0.5]), 4.0, max_events=1)


def test_exact_energy_for_an_unstable_loop():
    # W(T) = ∫ e^{2t} dt = (e^{2T} - 1)/2 for A = 1, including lambda_i + lambda_j = 0 cases
    run = simulate_linear(np.array([[1.0]]), np.array([[1.0]]), np.array([1.0]), 3.0)
    assert run.J == pytest.approx((np.exp(6.0) - 1) / 2, rel=1e-12)
    A = np.diag([1.0, -1.0])
    run = simulate_linear(A, np.array([[1.0, 1.0]]), np.array([1.0, 1.0]), 2.0)
    expected = (np.exp(4) - 1) / 2 + 2 * 2.0 + (1 - np.exp(-4)) / 2
    assert run.J == pytest.approx(expected, rel=1e-12)


# ---- the compiled engine against the Python reference ----------------------------------------
from pipeline.control import simulate as sim
from pipeline.replication.chapter import ROOT
from pipeline.control.design import lqr_gain, place_gain
from pipeline.io.model_file import load_models
from pipeline.io.values import read_toml
from pipeline.control.switching import santarelli_matrix, santarelli_vectors


def _thesis_case(name):
    """(A1, A2, S, C, x0, T) of the cases bench/benchmark.py times, and a random stable pair."""
    e2 = np.array([0.0, 1.0, 0.0, 0.0])
    if name == "ch4 coordinated":            # Algorithm I, an eigenvalue near −1e4
        m = load_models(ROOT / "data/models/chapter4.toml")["coordinated_pss_deltaE"]
        K1 = lqr_gain(m.A, m.B, np.eye(4), np.eye(2))[0]
        poles = [float(v) for e in read_toml(ROOT / "data/thesis/chapter4.toml")["vectors"]
                 if e["id"] == "4.6/place_poles" for v in e["printed"]]
        A1, A2 = m.A - m.B @ K1, m.A - m.B @ place_gain(m.A, m.B, poles)
        return A1, A2, santarelli_matrix(*santarelli_vectors(A2)), m.output_row("d_omega"), \
            e2, 10.0
    if name == "ch5 mB/mE":
        m = load_models(ROOT / "data/models/chapter5.toml")["normal"]
        loops = []
        for x in ("mB", "mE"):
            B = np.hstack([m.input_column("PSS"), m.input_column(x)])
            loops.append(m.A - B @ lqr_gain(m.A, B, np.eye(4), np.eye(2))[0])
        C = m.output_row("d_omega")
        return (*loops, switching_matrix(*loops, C)[0], C, e2, 30.0)
    if name == "ch6 scenario 1 mB":          # 29 sliding motions
        m = load_models(ROOT / "data/models/chapter6.toml")
        loops = []
        for load in ("light", "normal"):
            B = m[load].input_column("mB")
            loops.append(m[load].A - B @ lqr_gain(m[load].A, B, np.eye(4), np.eye(1))[0])
        C = m["light"].output_row("d_delta")
        return (*loops, switching_matrix(*loops, C)[0], C, E1, 30.0)
    rng = np.random.default_rng(6)           # a random stable pair that slides 4 times
    A, B = rng.standard_normal((4, 4)), rng.standard_normal((4, 1))
    A1 = A - B @ lqr_gain(A, B, np.eye(4), np.eye(1))[0]
    A2 = A - B @ lqr_gain(A, B, np.diag([10.0, 1, 1, 1]), 0.1 * np.eye(1))[0]
    C = rng.standard_normal((1, 4))
    return A1, A2, switching_matrix(A1, A2, C)[0], C, rng.standard_normal(4), 10.0


def _big_segments(run, x0):
    """Segments whose start is a switch above 1e-6 |x0| (grazing below it may differ)."""
    segs = run.segments()
    keep = [segs[0]]
    for s in segs[1:]:
        if np.linalg.norm(run.states([s[1]])[0]) >= 1e-6 * np.linalg.norm(x0):
            keep.append(s)
    return keep


@pytest.mark.parametrize("case", ["ch4 coordinated", "ch5 mB/mE", "ch6 scenario 1 mB",
                                  "random pair"])
def test_compiled_engine_matches_the_python_reference(case):
    A1, A2, S, C, x0, T = _thesis_case(case)
    fast = simulate_switched(A1, A2, S, C, x0, T)
    ref = simulate_switched(A1, A2, S, C, x0, T, engine="python")
    assert fast.engine == "compiled" and ref.engine == "python"
    assert fast.J == pytest.approx(ref.J, rel=1e-10, abs=0)
    big_fast, big_ref = _big_segments(fast, x0), _big_segments(ref, x0)
    assert [s[0] for s in big_fast] == [s[0] for s in big_ref]
    assert np.allclose([s[1] for s in big_fast], [s[1] for s in big_ref], atol=1e-7)
    assert fast.sliding_intervals                  # every case slides
    t = np.linspace(0.0, T, 2001)
    scale = np.abs(x0).max()
    assert np.abs(fast.states(t) - ref.states(t)).max() <= 1e-8 * scale
    away = np.min(np.abs(t[:, None] - np.array(ref.switch_times)[None, :]), axis=1) > 1e-6
    assert np.allclose(fast.sigma(t)[away], ref.sigma(t)[away], atol=1e-6)


def test_ch4_coordinated_slide_ends_on_its_ray_in_closed_form():
    A1, A2, S, C, x0, T = _thesis_case("ch4 coordinated")
    run = simulate_switched(A1, A2, S, C, x0, T)
    tail = run.pieces[-1]
    assert isinstance(tail, sim.RayPiece) and tail.t1 == T and tail.t0 < 2.0
    ray = tail.direction
    # a fixed direction of the Filippov field on the surface, strictly inside (0, 1)
    M = (1 - ray.gamma) * A1 + ray.gamma * A2
    assert np.linalg.norm(M @ ray.u - ray.mu * ray.u) <= 1e-10 * np.linalg.norm(M, 2)
    assert abs(ray.u @ S @ ray.u) <= 1e-12 * np.abs(S).max()
    assert 0.0 < ray.gamma < 1.0 and ray.gap > 0.0 and ray.mu < 0.0
    assert ray.gamma == pytest.approx(sim.filippov_weight(ray.u @ S @ A1 @ ray.u,
                                                          ray.u @ S @ A2 @ ray.u), rel=1e-12)
    # the closed form carries on the integrated motion without a jump
    before = run.pieces[-2].states([tail.t0])[0]
    assert np.linalg.norm(tail.x0 - before) <= 1e-9 * np.linalg.norm(before)
    # and the whole slide integrated instead gives the same J and states
    ref = simulate_switched(A1, A2, S, C, x0, T, engine="python")
    assert run.J == pytest.approx(ref.J, rel=1e-10)
    t = np.linspace(tail.t0, T, 501)
    assert np.abs(run.states(t) - ref.states(t)).max() <= 1e-9 * np.abs(ref.states(t)).max()


# The 2-D sliding example with a decoupled third state x3' = a·x3 (C = [1, 0, 1]): on x2 = 0
# the motion is x1 = e^-t, x3 = x3(0)·e^{at}, so the ray e1 attracts when a < −1 (the other
# direction on the surface, e3, then fades) and repels when a > −1.
def _three_d(a):
    A1 = np.array([[-1.0, 0, 0], [1, -1, 0], [0, 0, a]])
    A2 = np.array([[-1.0, 0, 0], [-1, -1, 0], [0, 0, a]])
    S = np.zeros((3, 3))
    S[0, 1] = S[1, 0] = 0.5
    return A1, A2, S, np.array([[1.0, 0.0, 1.0]])


def test_an_attracting_ray_finishes_in_closed_form_and_exactly():
    A1, A2, S, C = _three_d(-2.0)
    T = 40.0
    run = simulate_switched(A1, A2, S, C, np.array([1.0, 0.5, 0.3]), T)
    assert [s[0] for s in run.segments()] == [2, SLIDING]
    tail = run.pieces[-1]
    assert isinstance(tail, sim.RayPiece) and tail.t0 < T - 5
    assert np.allclose(np.abs(tail.direction.u), [1, 0, 0], atol=1e-9)
    assert tail.direction.mu == pytest.approx(-1.0, rel=1e-12)
    assert tail.direction.gap == pytest.approx(1.0, rel=1e-9)     # μ − a
    # y = x1 + x3 = e^-t + 0.3 e^-2t whatever the mode: J in closed form
    exact = (1 - np.exp(-2 * T)) / 2 + 0.6 * (1 - np.exp(-3 * T)) / 3 \
        + 0.09 * (1 - np.exp(-4 * T)) / 4
    assert run.J == pytest.approx(exact, rel=1e-10)
    t = np.linspace(1.0, T, 200)
    X = run.states(t)
    assert np.allclose(X[:, 0], np.exp(-t), rtol=1e-9, atol=0)
    assert np.abs(X[:, 2] - 0.3 * np.exp(-2 * t)).max() <= 1e-9 * np.exp(-t).max()
    assert np.allclose(run.sigma(t), 1.5)


def test_a_repelling_ray_is_never_taken():
    A1, A2, S, C = _three_d(-0.5)
    ray = sim.fixed_direction(A1, A2, S, np.array([1.0, 0.0, 1e-9]))
    assert ray is not None and ray.mu == pytest.approx(-1.0) and ray.gap == pytest.approx(-0.5)
    assert not ray.holds_from(np.array([1.0, 0.0, 1e-13]))        # on it, yet it repels
    run = simulate_switched(A1, A2, S, C, np.array([1.0, 0.5, 1e-6]), 20.0)
    assert not any(isinstance(p, sim.RayPiece) for p in run.pieces)
    t = np.linspace(1.0, 20.0, 100)           # x3 = 1e-6 e^{-t/2} takes over the direction
    assert np.allclose(run.states(t)[:, 2], 1e-6 * np.exp(-0.5 * t), rtol=1e-8)
    assert np.allclose(run.states(t)[:, 0], np.exp(-t), rtol=1e-8)


def test_no_ray_where_the_fields_stop_pushing_in():
    # at e3 both fields are tangent to the surface (d1 = d2 = 0): no fixed sliding direction
    A1, A2, S, _ = _three_d(-0.5)
    assert sim.fixed_direction(A1, A2, S, np.array([1e-9, 0.0, 1.0])) is None


def test_fixed_step_engines_agree():
    for engine in ("compiled", "python"):
        run = simulate_fixed_step(A1_2D, A2_2D, S_2D, C_2D, np.array([1.0, 0.5]), 4.0, 1e-3,
                                  engine=engine)
        if engine == "compiled":
            fast = run
    assert np.array_equal(fast.sig, run.sig) and fast.n_switches == run.n_switches
    assert fast.J == pytest.approx(run.J, rel=1e-12)
    assert np.allclose(fast.X, run.X, rtol=1e-12, atol=1e-15)


def test_an_unknown_engine_is_refused():
    with pytest.raises(ValueError, match="engine must be one of"):
        simulate_switched(A1_2D, A2_2D, S_2D, C_2D, np.array([1.0, 0.5]), 1.0, engine="c")


def test_engines_agree_on_the_known_sliding_motion():
    for engine in sim.ENGINES:
        run = simulate_switched(A1_2D, A2_2D, S_2D, C_2D, np.array([1.0, 0.5]), 4.0,
                                engine=engine)
        assert [s[0] for s in run.segments()] == [2, SLIDING]
        assert run.J == pytest.approx((1 - np.exp(-8.0)) / 2, rel=1e-9)


# Ch. 5's Table 5.3 block loops mB/ΔB (132 switches, most of them grazing): the scanner's
# Hermite screen meets 0/0 here, which compiled code must treat as C and numpy do.
_CH5_BLOCKS_A1 = np.array([
    [0.0, 377.0, 0.0, 0.0],
    [-0.05667055165437543, 3.278781699663335, -0.5730364150157733, -0.044942173691856484],
    [0.1349169757071622, -14.326850470268052, 1.2788417264819663, 0.3946777589578947],
    [-796.2246930015056, 172693.35519508013, -17805.503355242578, -1550.9795553545998]])
_CH5_BLOCKS_A2 = np.array([
    [0.0, 377.0, 0.0, 0.0],
    [-0.4240654859813332, -18.856642299059672, 1.5292868951276002, 0.00039427045500354505],
    [-0.39889146732822417, -16.649305935816805, 1.016017193874428, 0.19864811761938841],
    [-311.24137041570634, 132625.6656040143, -12877.583020655577, -1002.6836447711682]])


def test_engines_agree_on_a_case_with_many_grazing_switches():
    C = np.array([[0.0, 1.0, 0.0, 0.0]])
    S = switching_matrix(_CH5_BLOCKS_A1, _CH5_BLOCKS_A2, C)[0]
    runs = [simulate_switched(_CH5_BLOCKS_A1, _CH5_BLOCKS_A2, S, C, E2, 30.0, engine=e)
            for e in sim.ENGINES]
    assert runs[0].n_switches == runs[1].n_switches > 100
    assert runs[0].J == pytest.approx(runs[1].J, rel=1e-10)
    assert np.allclose(runs[0].switch_times, runs[1].switch_times, atol=1e-7)


def test_sliding_motion_is_the_same_in_both_engines():
    # the public sliding helper (bench/benchmark.py's reference runs use it): from the 2-D
    # example's entry point x = [e^-0.5, 0] at t = 0.5 the slide lasts to the horizon
    x = np.array([np.exp(-0.5), 0.0])
    Q = C_2D.T @ C_2D
    for engine in sim.ENGINES:
        pieces, nxt = sim.sliding_motion(A1_2D, A2_2D, S_2D, Q, x, 0.5, 4.0, 1e-11, engine)
        assert nxt == sim.MODE1 and pieces[0].t0 == 0.5 and pieces[-1].t1 == 4.0
        assert all(p.kind == SLIDING for p in pieces)
        assert sum(p.J for p in pieces) == pytest.approx((np.exp(-1.0) - np.exp(-8.0)) / 2,
                                                         rel=1e-10)
