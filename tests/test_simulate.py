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


# ---- issue 24: time always advances ----------------------------------------------------------
# Sweep task 80 of data/sweeps/default.toml (P = 1.2, xBV = 0.2, input mB): S has rank 2, so
# xᵀSx = 0 is a pair of hyperplanes; the slide from t = 0.2508 s passes their common edge
# (Sx = 0, where d1 and d2 both change sign) inside one DOP853 step.
_T80_A1 = np.array([
    [0.0, 377.0, 0.0, 0.0],
    [-0.1188547548509141, -9.814408572238298, 0.40854297201985673, 0.017658509823004608],
    [-0.1327251174735064, -9.641288925773429, 0.08795519271047975, 0.21560237833667031],
    [79.92194166015862, 3592.9964293729286, -527.9181396555072, -26.464675102437933]])
_T80_A2 = np.array([
    [0.0, 377.0, 0.0, 0.0],
    [-1.2811069656441278, -81.12353654779332, 8.058759834019416, 0.3005368396442396],
    [-1.2744759714753708, -79.69257126203378, 7.603227312112382, 0.49349092236584546],
    [505.41554248937575, 29698.842778852322, -3328.616894631446, -130.02474410849896]])
# task 84 (P = 1.2, xBV = 0.4, mB): the same at t = 7.153 s, after a 6.7-s mode
_T84_A1 = np.array([
    [0.0, 377.0, 0.0, 0.0],
    [-0.095606017579545, -9.35793817023236, 0.3518520998314109, 0.016878848761557857],
    [-0.11661286067978419, -9.705858374864093, 0.05779195863343145, 0.2157617429379626],
    [95.75524945492829, 5509.785025780508, -631.307161164458, -29.937961382847668]])
_T84_A2 = np.array([
    [0.0, 377.0, 0.0, 0.0],
    [-1.0479317040720095, -79.7690423064466, 6.8886962867013555, 0.26901418887591527],
    [-1.1043452085214853, -82.73478764667757, 6.837670468424647, 0.47727126115989993],
    [656.4674182736323, 46966.57178383538, -4480.082987793165, -178.39069703472975]])


def test_an_exit_and_return_within_one_sliding_step_is_seen():
    # Before: the compiled slide took one 11.5-ms step across the edge; d2 rose through 0 at
    # 0.25208 s (the exit to mode 2) and fell back before the step's end, so the slide ran
    # on to the edge (0.25952 s), "exited" to mode 1 there and stalled (next test). Now the
    # exit functions are probed inside each step. Reference: the frozen-mode run at
    # h = 1e-7 s (J 2.07865718535e-8 on [0, 0.3]; 1.87e-17 from h = 1e-6, so ~1e-9 rel),
    # whose chattering ends at 0.252054 s.
    C = np.array([[0.0, 1.0, 0.0, 0.0]])
    S = switching_matrix(_T80_A1, _T80_A2, C)[0]
    for engine in sim.ENGINES:
        run = simulate_switched(_T80_A1, _T80_A2, S, C, E2 * 1e-3, 0.3, engine=engine)
        assert [s[0] for s in run.segments()] == [2, 1, SLIDING, 2]
        assert run.sliding_intervals[0][1] == pytest.approx(0.2520835316, abs=1e-8)
        assert run.J == pytest.approx(2.0786571853525678e-08, rel=1e-8)


@pytest.mark.parametrize("A1, A2, t_stall", [(_T80_A1, _T80_A2, 0.259518),
                                             (_T84_A1, _T84_A2, 7.15319)])
def test_the_default_sweeps_stuck_runs_finish(A1, A2, t_stall):
    # Both stalled at t_stall with any event cap: a slide's exit to mode 1 on the edge of the
    # cone, where one Newton step leaves g slightly positive and mode 1's trajectory goes on
    # into g > 0: the scanner returned τ = 0, the piece was dropped and, mode 2 pushing down
    # (dg2 < −tol), mode 1 was kept again. Now a motion that advances no time is not chosen
    # again at that state.
    C = np.array([[0.0, 1.0, 0.0, 0.0]])
    S = switching_matrix(A1, A2, C)[0]
    runs = [simulate_switched(A1, A2, S, C, E2 * 1e-3, 10.0, max_events=50, engine=e)
            for e in sim.ENGINES]
    assert runs[0].n_switches == runs[1].n_switches <= 6
    assert runs[0].J == pytest.approx(runs[1].J, rel=1e-9)
    assert runs[0].pieces[-1].t1 == 10.0


def test_a_motion_that_advances_no_time_is_not_tried_again():
    # mode 1 left its region at once: mode 2, then (if it too) sliding; a slide that exits
    # where it entered gives way to the side's mode; with all three tried, an error that
    # names the simulator (never a stall, never a design or physics failure)
    assert sim._next_untried(sim.MODE1, {sim.MODE1}, 0.0, 1.0) == sim.MODE2
    assert sim._next_untried(sim.MODE1, {sim.MODE1, sim.MODE2}, 0.0, 1.0) == SLIDING
    assert sim._next_untried(sim.MODE2, {sim.MODE2}, 0.0, 1.0) == sim.MODE1
    assert sim._next_untried(SLIDING, {SLIDING}, 1e-20, 1.0) == sim.MODE2
    assert sim._next_untried(SLIDING, {SLIDING, sim.MODE2}, 1e-20, 1.0) == sim.MODE1
    assert sim._next_untried(sim.MODE2, set(), 0.0, 1.0) == sim.MODE2
    with pytest.raises(SimulationError, match="no motion advances"):
        sim._next_untried(sim.MODE1, {sim.MODE1, sim.MODE2, SLIDING}, 0.0, 1.0)


def _random_stable_pair(rng, n):
    """Two LQR loops of a random plant (badly scaled, like the machine's 377), S, C."""
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    B = rng.standard_normal((n, 1))
    D = np.diag(10.0 ** rng.uniform(-1.0, 1.0, n))           # a diagonal similarity
    A, B = D @ A @ np.linalg.inv(D), D @ B
    C = rng.standard_normal((1, n)) @ np.linalg.inv(D)
    A1 = A - B @ lqr_gain(A, B, np.eye(n), np.eye(1))[0]
    A2 = A - B @ lqr_gain(A, B, np.eye(n), 10.0 ** rng.uniform(-3, 0) * np.eye(1))[0]
    if max(np.linalg.eigvals(A1).real.max(), np.linalg.eigvals(A2).real.max()) >= 0:
        raise ArithmeticError("an LQR loop of this draw is not stable (rounding)")
    return A1, A2, switching_matrix(A1, A2, C)[0], C


def _starts(rng, A1, A2, S):
    """Initial states: random; on the surface; on its edge (Sx = 0: S has rank 2 for one
    input); near the edge; and the states where a first run's slides ended (tangential:
    d1 or d2 = 0 there)."""
    n = S.shape[0]
    a, b = rng.standard_normal(n), rng.standard_normal(n)
    # on the surface: g(a + s b) = 0
    qa, qab, qb = a @ S @ a, a @ S @ b, b @ S @ b
    disc = qab ** 2 - qa * qb
    out = [a]
    if disc >= 0 and qb != 0:
        out.append(a + (-qab + np.sqrt(disc)) / qb * b)
    w, V = np.linalg.eigh(S)
    edge = V[:, np.argsort(np.abs(w))[:max(1, n - 2)]] @ rng.standard_normal(max(1, n - 2))
    out += [edge, edge + 1e-9 * np.linalg.norm(edge) * a / np.linalg.norm(a)]
    return [x / np.linalg.norm(x) for x in out]


def _no_stall(n_pairs, seed):
    rng = np.random.default_rng(seed)
    failures = []
    for k in range(n_pairs):
        n = int(rng.integers(2, 31)) if k % 3 else int(rng.integers(2, 7))
        try:
            A1, A2, S, C = _random_stable_pair(rng, n)
        except Exception:                  # a draw LQR cannot design for: not the simulator's
            continue
        T = 3.0
        for i, x0 in enumerate(_starts(rng, A1, A2, S)):
            engine = "python" if (k + i) % 4 == 0 else "compiled"
            try:
                run = simulate_switched(A1, A2, S, C, x0, T, max_events=2000, engine=engine)
            except SimulationError as exc:     # a failure left is the simulator's, not a stall
                assert "switching events" not in str(exc) and "no motion" not in str(exc), \
                    f"seed {seed} pair {k} n {n} start {i} {engine}: {exc}"
                if "is not finite" not in str(exc):   # an overflowing loop's J (was a silent
                    failures.append(str(exc))        # NaN; issue 26): not a stall either
                continue
            assert run.pieces[-1].t1 == T          # (J itself: not this test's subject)
            ends = [p.t1 for p in run.pieces if p.kind == SLIDING and p.t1 < T]
            for t_exit in ends[:2]:        # restart on the exits: tangential states
                x = run.states([t_exit])[0]
                try:
                    r2 = simulate_switched(A1, A2, S, C, x, 1.0, max_events=2000,
                                           engine=engine)
                except SimulationError as exc:
                    assert "switching events" not in str(exc) and "no motion" not in str(exc)
                    failures.append(str(exc))
                    continue
                assert r2.pieces[-1].t1 == 1.0
    return failures


def test_random_pairs_never_stall():
    # seeded random stable pairs of 2–30 states, starts random, on the surface, on the cone's
    # edge and near it, and at slide exits (tangential). PIPELINE_RANDOM_PAIRS=2000 for the
    # long version.
    import os
    failures = _no_stall(int(os.environ.get("PIPELINE_RANDOM_PAIRS", "12")), 24)
    assert len(failures) <= 0.01 * int(os.environ.get("PIPELINE_RANDOM_PAIRS", "12")) * 6
