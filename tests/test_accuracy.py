"""Error estimates of the exact simulator against 50-digit references (issue 26).

The cases and references are ``tests/data/accuracy_cases.npz``, made once by
``tests/data/make_accuracy_cases.py`` (mpmath, 50 digits): high-gain LQR loops (R = 1 … 1e-8,
2–30 states), Jordan-like blocks (plain and rotated), the rebuilt 60-state study and an
80-state one.
"""
from pathlib import Path

import numpy as np
import pytest

from pipeline.control import accuracy
from pipeline.errors import SimulationError
from pipeline.control.simulate import (ModePiece, Run, output_energy_matrix, simulate_linear,
                                       simulate_switched)

DATA = np.load(Path(__file__).parent / "data" / "accuracy_cases.npz")
# The flag rule, exactly: a run is flagged if and only if its J estimate is above
# accuracy.FLAG_THRESHOLD (1e-6) or not a number. Every case whose true error is above the
# threshold is flagged (the estimate bounds the error); these are the cases flagged although
# their true error is below it (the estimate within a factor 10 above the threshold):
NEAR_THRESHOLD = {"lqr n=30 R=0.0001"}


def _cases():
    for i, name in enumerate(DATA["name"]):
        n = int(DATA["n"][i])
        yield (str(name), DATA["A"][i][:n, :n], DATA["C"][i][:n][None, :], DATA["x0"][i][:n],
               float(DATA["T"][i]), float(DATA["J_ref"][i]))


@pytest.fixture(scope="module")
def results():
    out = {}
    for i, (name, A, C, x0, T, J_ref) in enumerate(_cases()):
        run = simulate_linear(A, C, x0, T, label=name)
        W, _ = output_energy_matrix(A, C.T @ C, T)
        xr = DATA["xT_ref"][i][:x0.size]
        x_err = np.linalg.norm(run.pieces[0].states([T])[0] - xr) / max(np.linalg.norm(xr),
                                                                          1e-300)
        out[name] = (abs(run.J / J_ref - 1.0), run.accuracy,
                     abs(float(x0 @ W @ x0) / J_ref - 1.0), x_err)
    return out


def test_estimate_bounds_true_error_on_every_case(results):
    under = {k: (r[0], r[1].rel_error_estimate) for k, r in results.items()
             if not r[1].rel_error_estimate >= r[0]}
    assert not under


def test_state_estimate_bounds_the_state_error_on_every_case(results):
    under = {k: (r[3], r[1].state_error_estimate) for k, r in results.items()
             if not r[1].state_error_estimate >= r[3]}
    assert not under


def test_reported_value_never_worse_than_the_default(results):
    """Where the default route is accurate it is kept (plain Jordan blocks: the balanced
    stepped routes are the worse ones there); the stepped value is reported only where it
    is the closer one."""
    worse = {k: (r[0], r[2]) for k, r in results.items() if r[0] > r[2] * (1 + 1e-9) + 1e-15}
    assert not worse
    for k in ("jordan n=4 a=100", "jordan n=8 a=100", "jordan n=4 a=10000"):
        assert results[k][1].route == "vanloan"


def test_flagged_set_is_the_cases_above_the_threshold(results):
    for k, r in results.items():                              # the rule
        assert r[1].flagged == (not r[1].rel_error_estimate <= accuracy.FLAG_THRESHOLD)
    above = {k for k, r in results.items() if r[0] > accuracy.FLAG_THRESHOLD}
    flagged = {k for k, r in results.items() if r[1].flagged}
    assert above <= flagged                                   # nothing wrong goes unflagged
    assert flagged - above == NEAR_THRESHOLD
    for k in NEAR_THRESHOLD:                                  # and those only just
        assert results[k][1].rel_error_estimate < 10 * accuracy.FLAG_THRESHOLD


def test_families_span_the_regimes(results):
    errors = [r[0] for r in results.values()]
    assert min(errors) < 1e-14 and max(errors) > 1e-3
    assert {r[1].route for r in results.values()} == {"vanloan", "stepped"}


def test_study60_is_improved_and_flagged(results):
    err, acc, err_default, _ = results["study60"]
    assert acc.route == "stepped" and acc.flagged
    assert err < 2e-6 < acc.rel_error_estimate and err_default > 5e-5


def test_default_route_unchanged_where_well_conditioned():
    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    run = simulate_linear(A, np.array([[1.0, 0.0]]), np.array([1.0, 0.0]), 10.0)
    assert run.route == "vanloan" and run.accuracy.how == "screen"
    assert run.rel_error_estimate < 1e-12 and not run.accuracy.flagged


def test_switched_run_carries_accuracy():
    A1 = np.array([[0.0, 1.0], [-2.0, -0.5]])
    A2 = np.array([[0.0, 1.0], [-1.0, -2.0]])
    S = np.array([[1.0, 0.0], [0.0, -1.0]])
    run = simulate_switched(A1, A2, S, np.array([[1.0, 0.0]]), np.array([1.0, 0.3]), 5.0)
    acc = run.accuracy
    assert 0 < acc.rel_error_estimate < accuracy.FLAG_THRESHOLD and not acc.flagged
    assert all(p.accuracy is not None for p in run.pieces if isinstance(p, ModePiece))


def _run_with(J, x0=(1.0, 0.0)):
    A = -np.eye(2)
    return Run([ModePiece(1, 0.0, 1.0, np.array(x0), J, A)], 1.0, np.array([[1.0, 0.0]]),
               label="loop/exp")


@pytest.mark.parametrize("J, x0, what", [(-0.033, (1.0, 0.0), "< 0"),
                                         (np.nan, (1.0, 0.0), "not finite"),
                                         (1.0, (np.inf, 0.0), "non-finite")])
def test_impossible_numbers_raise_naming_the_run(J, x0, what):
    with pytest.raises(SimulationError, match=f"'loop/exp'.*{what}"):
        accuracy.check_run(_run_with(J, x0))


def test_flag_prints_one_line(capsys):
    name, A, C, x0, T, _ = next(c for c in _cases() if c[0] == "study60")
    run = simulate_linear(A, C, x0, T, label=name)
    assert accuracy.warn_if_flagged(run)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "study60" in err and "FLAGGED" in err


def test_study_tables_carry_the_estimate_and_route_and_flag_in_one_line(monkeypatch, capsys,
                                                                         tmp_path):
    """StudyResult.performance has J_rel_error_estimate and route; a run above the threshold
    is one line on stderr (and a line in the report's findings, study.report)."""
    from test_study import two_point_study

    import pipeline.study as st
    result = st.run_study(two_point_study())
    perf = result.performance()
    assert {"J_rel_error_estimate", "route"} <= set(perf.columns)
    assert (perf.J_rel_error_estimate < accuracy.FLAG_THRESHOLD).all()
    assert all(set(r.split("+")) <= set(accuracy.ROUTES) for r in perf.route)
    assert capsys.readouterr().err.count("accuracy:") == 0
    monkeypatch.setattr(accuracy, "FLAG_THRESHOLD", 0.0)        # every run above it
    flagged = st.run_study(two_point_study())
    lines = [l for l in capsys.readouterr().err.splitlines() if l.startswith("accuracy:")]
    assert len(lines) == len(perf) + sum(perf.kind == "switched") * 2   # + the pair's loops
    monkeypatch.setattr("pipeline.study.report.FLAG_THRESHOLD", 0.0)
    flagged.write(tmp_path / "out")
    text = "".join(p.read_text() for p in (tmp_path / "out").rglob("*.md"))
    assert text.count("**Accuracy flag:**") == len(perf)


def test_sliding_kind_is_the_simulators():
    from pipeline.control import simulate
    assert accuracy.SLIDING_KIND == simulate.SLIDING


def test_stepped_states_on_a_sampling_grid_stay_within_the_estimate(results):
    """ModePiece.states on the stepped route: a 1 ms grid broken by two switching-like
    instants, blocks of steps no longer than the route's; the end state's error within the
    piece's state estimate on every stepped case."""
    for i, (name, A, C, x0, T, _) in enumerate(_cases()):
        acc = results[name][1]
        if acc.route != "stepped" or not np.isfinite(acc.state_error_estimate):
            continue
        t = np.sort(np.concatenate([np.linspace(0.0, T, 5001), [0.1234, T / 3]]))
        X = accuracy.propagate_stepped(A, x0, t, T)
        xr = DATA["xT_ref"][i][:x0.size]
        assert np.linalg.norm(X[-1] - xr) / np.linalg.norm(xr) <= acc.state_error_estimate
        single = accuracy.propagate_stepped(A, x0, [T / 3], T)[0]
        k = int(np.searchsorted(t, T / 3))
        assert np.linalg.norm(X[k] - single) <= acc.state_error_estimate * np.linalg.norm(single)


THESIS = Path(__file__).parent / "data" / "thesis_pieces.npz"


@pytest.mark.skipif(not THESIS.exists(), reason="tests/data/make_thesis_pieces.py not run")
def test_thesis_pieces_that_fail_the_screen_against_their_references():
    """The chapters' 4-state pieces that fail the screen (an eigenvalue near −1e4 over
    30–40 s): the estimate bounds the true error, the reported J is never further from the
    50-digit reference than the default's, and every estimate is far below the threshold.
    These decide the golden cells of chapters 4 and 5 that moved (README, "The simulator")."""
    D = np.load(THESIS)
    for i in range(len(D["tau"])):
        A, Q, tau, x0 = D["A"][i], D["Q"][i], float(D["tau"][i]), D["x0"][i]
        W, Phi = output_energy_matrix(A, Q, tau)
        J, x1, acc = accuracy.assess_energy(A, Q, tau, x0, W, Phi,
                                            energy=output_energy_matrix)
        err = abs(J / D["J_ref"][i] - 1.0)
        err_default = abs(float(x0 @ W @ x0) / D["J_ref"][i] - 1.0)
        xr = D["xT_ref"][i]
        assert err <= acc.rel_error_estimate < 1e-8
        assert np.linalg.norm(x1 - xr) / np.linalg.norm(xr) <= acc.state_error_estimate
        assert err <= err_default * (1 + 1e-9) + 1e-15


def test_filippov_weight_and_sliding_share_outside_0_1_raise_naming_the_run():
    from types import SimpleNamespace as NS
    good = ModePiece(1, 0.0, 1.0, np.array([1.0, 0.0]), 0.5, -np.eye(2))

    def ray(gamma, t0=1.0, t1=2.0):
        return NS(kind=accuracy.SLIDING_KIND, t0=t0, t1=t1, J=0.1, x0=np.array([0.5, 0.0]),
                  direction=NS(gamma=gamma))

    C = np.array([[1.0, 0.0]])
    accuracy.check_run(Run([good, ray(0.3)], 2.0, C, label="ok"))
    with pytest.raises(SimulationError, match=r"'loop/w'.*Filippov weight 1\.2 outside"):
        accuracy.check_run(Run([good, ray(1.2)], 2.0, C, label="loop/w"))
    with pytest.raises(SimulationError, match=r"'loop/s'.*sliding share 2 outside"):
        accuracy.check_run(Run([good, ray(0.3, 0.0, 4.0)], 2.0, C, label="loop/s"))
