"""Issue 20: the certified lower bound on J over all switching, and the laws that do better.

The bound holds for every switching signal whose state tends to 0, so it must sit below J of
every law here (each loop alone, Algorithm II, min-switching), on hundreds of random stable
pairs; it is tight where one loop is optimal from every x₀ (A₂ = A₁, or A₂ = A₁ slowed down);
min-switching never does worse than the better loop; a 2-state case has a known answer.
"""
import numpy as np
import pytest

pytest.importorskip("cvxpy")

from pipeline.control import optimality as opt                       # noqa: E402
from pipeline.control.simulate import simulate_switched              # noqa: E402
from pipeline.control.switching import switching_matrix             # noqa: E402


def _stable(rng, n):
    A = rng.normal(size=(n, n))
    return A - (np.linalg.eigvals(A).real.max() + rng.uniform(0.2, 1.5)) * np.eye(n)


def _pairs(seed, count, n=2):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield _stable(rng, n), _stable(rng, n), rng.normal(size=(1, n)), rng.normal(size=n)


def test_bound_is_certified_and_below_each_loop_on_hundreds_of_pairs():
    for A1, A2, C, x0 in _pairs(1, 200, n=3):
        b = opt.lower_bound([A1, A2], C, x0)
        assert opt.check_certificate([A1, A2], C, b.D, b.Pz)
        J1, J2 = opt.single_J_infinite(A1, C, x0), opt.single_J_infinite(A2, C, x0)
        assert b.value <= min(J1, J2) * (1 + 1e-12)
        assert b.value <= b.solver_value + 1e-12 * abs(b.solver_value)


def test_bound_below_switched_laws_and_min_switching_below_best_loop():
    for A1, A2, C, x0 in _pairs(2, 100):
        b = opt.lower_bound([A1, A2], C, x0)
        J1, J2 = opt.single_J_infinite(A1, C, x0), opt.single_J_infinite(A2, C, x0)
        S, (P1, P2) = opt.min_switching_matrix(A1, A2, C)
        ms = opt.infinite_horizon_J(A1, A2, S, C, x0, lambda x: min(x @ P1 @ x, x @ P2 @ x),
                                    t_start=20.0)
        assert ms.tail <= 1e-9 * ms.J_T + 1e-300
        assert b.value <= ms.J_T * (1 + 1e-9)
        assert ms.J_T <= min(J1, J2) * (1 + 1e-7) + 1e-12
        S2, T0 = switching_matrix(A1, A2, C)
        a2 = opt.infinite_horizon_J(A1, A2, S2, C, x0, lambda x: x @ T0 @ x, t_start=20.0)
        assert b.value <= a2.J_T * (1 + 1e-9)
        assert a2.J_T <= J1 * (1 + 1e-7) + 1e-12     # Algorithm II's own guarantee


def test_bound_is_tight_where_one_loop_is_optimal_for_every_x0():
    rng = np.random.default_rng(3)
    for _ in range(20):
        n = 3
        A1, C, x0 = _stable(rng, n), rng.normal(size=(1, n)), rng.normal(size=n)
        J1 = opt.single_J_infinite(A1, C, x0)
        for A2 in (A1, 0.5 * A1):      # the same loop; the same loop at half speed (J doubles)
            b = opt.lower_bound([A1, A2], C, x0)
            assert abs(b.value - J1) <= 1e-6 * J1


def test_two_state_case_with_a_known_answer():
    """A₁ = −I, A₂ = −2I, C = e₁ᵀ: faster decay always costs less, so J* = x₁²/4 (loop 2
    throughout); the bound, min-switching and Algorithm II all find it."""
    A1, A2, C = -np.eye(2), -2 * np.eye(2), np.array([[1.0, 0.0]])
    x0 = np.array([0.7, -1.3])
    b = opt.lower_bound([A1, A2], C, x0)
    assert abs(b.value - 0.7 ** 2 / 4) <= 1e-8
    S, (P1, P2) = opt.min_switching_matrix(A1, A2, C)
    assert np.allclose(P1, [[0.5, 0], [0, 0]]) and np.allclose(P2, [[0.25, 0], [0, 0]])
    run = simulate_switched(A1, A2, S, C, x0, 40.0)
    assert abs(run.J - 0.7 ** 2 / 4) <= 1e-9


def test_stiff_loops_are_scaled_and_still_certified():
    """Chapter 4's coordinated loop has an eigenvalue near −1e4: the bound stays certified
    and below each loop."""
    rng = np.random.default_rng(4)
    T = np.diag([1.0, 30.0, 1e-2, 1e3])
    for _ in range(10):
        A1 = T @ _stable(rng, 4) @ np.linalg.inv(T) - np.diag([0, 0, 0, 1e4])
        A2 = T @ _stable(rng, 4) @ np.linalg.inv(T)
        assert np.all(np.linalg.eigvals(A1).real < 0)
        C, x0 = rng.normal(size=(1, 4)) @ np.linalg.inv(T), T @ rng.normal(size=4)
        b = opt.lower_bound([A1, A2], C, x0)
        assert opt.check_certificate([A1, A2], C, b.D, b.Pz)
        assert b.value <= min(opt.single_J_infinite(A, C, x0) for A in (A1, A2)) * (1 + 1e-9)
        assert b.value > 0


def test_lyapunov_metzler_guarantee_holds():
    for A1, A2, C, x0 in _pairs(5, 6):
        lm = opt.lyapunov_metzler(A1, A2, C, x0, gammas=[0.0, 0.1, 1.0, 10.0])
        Q1, Q2 = lm.Ps
        r = opt.infinite_horizon_J(A1, A2, lm.S, C, x0, lambda x: min(x @ Q1 @ x, x @ Q2 @ x),
                                   t_start=20.0)
        assert r.J_T <= lm.guaranteed * (1 + 1e-7)
        assert opt.lower_bound([A1, A2], C, x0).value <= lm.guaranteed * (1 + 1e-9)


def test_min_switching_in_a_study_file():
    from pipeline.study.file import _law
    from pipeline.study.spec import MinSwitching
    assert _law({"algorithm": "min"}, "x.toml", "law") == MinSwitching()
    assert _law({"algorithm": "min", "output": "angle"}, "x.toml", "law") == \
        MinSwitching("angle")


def test_sampled_min_switching_agrees_with_the_exact_two_loop_run():
    """The N-loop method on two loops against the exact simulator's min-switching run: the
    sampling error it reports covers the difference (with a factor 4 for a first-order
    method's estimate), and three loops never do worse than the best single loop."""
    for A1, A2, C, x0 in _pairs(6, 5):
        S, (P1, P2) = opt.min_switching_matrix(A1, A2, C)
        exact = simulate_switched(A1, A2, S, C, x0, 10.0).J
        run = opt.min_switching_sampled([A1, A2], C, x0, 10.0, 2.5e-3)
        _, err, runs = opt.min_switching_N([A1, A2], C, x0, 10.0, 1e-2)
        assert abs(runs[-1].J - exact) <= 4 * err + 1e-9 * exact
        assert abs(run.J - runs[-1].J) <= 1e-12 * exact
    rng = np.random.default_rng(7)
    for _ in range(5):
        As = [_stable(rng, 3) for _ in range(3)]
        C, x0 = rng.normal(size=(1, 3)), rng.normal(size=3)
        J, err, _ = opt.min_switching_N(As, C, x0, 20.0, 1e-2)
        assert J <= min(opt.single_J_infinite(A, C, x0) for A in As) + 4 * err + 1e-9
        assert opt.lower_bound(As, C, x0).value <= J + 4 * err


def test_timed_schedules_sit_between_the_bound_and_the_best_loop():
    for A1, A2, C, x0 in _pairs(8, 10):
        t = opt.best_timed_switching([A1, A2], C, x0, max_switches=2)
        assert abs(opt.timed_cost([A1, A2], C, x0, t.modes, t.durations) - t.J) <= 1e-9 * t.J
        assert opt.lower_bound([A1, A2], C, x0).value <= t.J * (1 + 1e-9)
        assert t.J <= min(opt.single_J_infinite(A, C, x0) for A in (A1, A2)) * (1 + 1e-12)


# -- the DP law (value iteration over quadratics) ------------------------------------------
from pipeline.control.optimality.value_iteration import dp_infinite, dp_law, dp_run  # noqa: E402


def _dp_cases(seed, count):
    rng = np.random.default_rng(seed)
    return [(_stable(rng, 2), _stable(rng, 2), rng.normal(size=(1, 2)), rng.normal(size=2))
            for _ in range(count)]


@pytest.mark.parametrize("directions, picks", [(48, range(8)), (360, (1, 3, 4))])
def test_dp_value_agrees_with_the_exact_simulation_of_its_own_law(directions, picks):
    # The law follows the plan of its minimising quadratic, whose tail is kept: V is a
    # Lyapunov value of its own motion, so J <= V(x0) (up to rounding). Re-deciding gains
    # only where the directions do not resolve V: for a smooth function of the angle that
    # is second order in the spacing pi/M, hence the tolerance 2 (pi/M)^2.
    cases = _dp_cases(8, 8)
    for k in picks:
        A1, A2, C, x0 = cases[k]
        law = dp_law([A1, A2], C, [], 10.0, directions=directions)
        r = dp_infinite(law, x0, 10.0)
        V = law.value(x0)
        assert r.J_inf <= V * (1 + 1e-9)
        assert (V - r.J_inf) / V <= 2 * (np.pi / directions) ** 2
        b = opt.lower_bound([A1, A2], C, x0)
        assert b.value <= r.J_inf * (1 + 1e-9)          # a switching signal with x -> 0
        J1, J2 = opt.single_J_infinite(A1, C, x0), opt.single_J_infinite(A2, C, x0)
        assert V <= min(J1, J2) * (1 + 1e-12)            # each loop kept for ever is in H


def test_dp_run_J_matches_an_independent_integration_of_its_schedule():
    from scipy.integrate import solve_ivp
    A1, A2, C, x0 = _dp_cases(8, 8)[2]
    law = dp_law([A1, A2], C, [x0], 5.0)
    r = dp_run(law, x0, 5.0)
    J, x = 0.0, x0.copy()
    for p in r.run.pieces:         # each stretch integrated with its own matrix
        A = p.A
        sol = solve_ivp(lambda t, z: np.r_[A @ z[:-1], float((C @ z[:-1]) @ (C @ z[:-1]))],
                        (p.t0, p.t1), np.r_[x, 0.0], rtol=1e-11, atol=1e-14, method="DOP853")
        x, J = sol.y[:-1, -1], J + sol.y[-1, -1]
        assert np.allclose(x, r.run.states(np.array([p.t1]))[0], rtol=1e-7, atol=1e-12) or \
            p is r.run.pieces[-1]
    assert abs(J - r.J) <= 1e-7 * r.J


def test_dp_finds_the_known_optimal_law_of_a_2_state_rotation():
    # dx/dt = (-I ± wJ) x, y = x1: |x| decays as e^-t whatever sigma does, and the angle
    # psi moves at speed at most w. Rotating towards the nearest zero of cos(psi) at full
    # speed and then sliding on x1 = 0 (the Filippov midpoint -I) minimises cos^2(psi(t))
    # at every t, so J*(x0) = r^2 int_0^{d/w} e^{-2t} sin^2(d - wt) dt, d the angle to the
    # x2 axis. On a 10 ms grid the DP cannot beat J* and must do at least as well as the best
    # grid schedule "rotate k h, then slide" (k = floor or ceil of d / (w h)).
    from scipy.integrate import quad
    w, h = 2.0, 0.01
    ccw, cw = np.array([[-1.0, -w], [w, -1.0]]), np.array([[-1.0, w], [-w, -1.0]])
    C = np.array([[1.0, 0.0]])
    psis = (0.3, 1.0, 1.4, 2.0, 2.9)
    x0s = [1.7 * np.array([np.cos(psi), np.sin(psi)]) for psi in psis]
    law = dp_law([ccw, cw], C, x0s, 2.0, directions=96, h=h)
    for psi, x0 in zip(psis, x0s):
        d = abs(np.pi / 2 - psi)
        J_star = 1.7 ** 2 * quad(lambda t: np.exp(-2 * t) * np.sin(d - w * t) ** 2, 0, d / w,
                                 epsabs=1e-15, epsrel=1e-13)[0]
        toward = ccw if psi < np.pi / 2 else cw
        k = d / (w * h)
        grid_best = min(opt.timed_cost([toward, -np.eye(2)], C, x0, (0, 1), (m * h,))
                        for m in (np.floor(k), np.ceil(k)))
        V = law.value(x0)
        assert J_star * (1 - 1e-9) <= V <= grid_best * (1 + 1e-9)
        first = int(law.modes[law.decide(x0)])       # the law's first move: towards the axis
        assert first == (0 if psi < np.pi / 2 else 1)


def test_study_files_take_the_lm_and_dp_laws_and_refuse_a_bad_step(tmp_path):
    from pipeline.errors import DataError
    from pipeline.study.file import load_study
    from pipeline.study.spec import LyapunovMetzler, ValueIteration
    text = open("data/studies/two_points.toml", encoding="utf-8").read()
    for algorithm, kind in (("lm", LyapunovMetzler), ("dp", ValueIteration)):
        f = tmp_path / f"{algorithm}.toml"
        f.write_text(text.replace('algorithm = "II"', f'algorithm = "{algorithm}"'), "utf-8")
        assert isinstance(load_study(f).law, kind)
    f = tmp_path / "bad.toml"
    f.write_text(text.replace('algorithm = "II"', 'algorithm = "dp"\nh = -1.0'), "utf-8")
    with pytest.raises(DataError, match=r"bad.toml.*law\.h"):
        load_study(f)


def test_dp_law_in_a_study_does_no_worse_than_algorithm_II_here():
    from pipeline.study.file import load_study
    from pipeline.study.run import run_study
    from pipeline.study.spec import ValueIteration
    import dataclasses
    study = load_study("data/studies/two_points.toml")
    study.experiments = study.experiments[:1]
    ii = run_study(study).performance()
    dp = run_study(dataclasses.replace(study, law=ValueIteration())).performance()
    Jii = ii[ii.kind == "switched"].set_index("system")["J"]
    Jdp = dp[dp.kind == "switched"].set_index("system")["J"]
    assert (Jdp <= Jii * (1 + 1e-3)).all()       # measured: 0.3-0.5 % lower on this study


def test_a_row_of_many_states_leaves_the_dp_and_lm_laws_out_and_says_so():
    from pipeline.control.optimality.gap import DP_MAX_STATES, LM_MAX_STATES, gap_row
    n = max(DP_MAX_STATES, LM_MAX_STATES) + 1
    A1, A2, C, x0 = next(_pairs(7, 1, n=n))
    row = gap_row(A1, A2, C, x0, 10.0)
    assert "DP_J_inf" not in row and not np.isfinite(row.get("LM_J_inf", np.nan))
    assert "DP law not run" in row["note"] and "Lyapunov–Metzler law not run" in row["note"]
    assert row["bound"] <= row["II_J_inf"] * (1 + 1e-9)       # the rest of the row is there
