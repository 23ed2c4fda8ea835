"""The study layer: the API, study files with names the thesis never uses, disturbances,
and one-line errors for bad studies."""
import doctest
import hashlib
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from scipy.linalg import expm, solve_continuous_are

import pipeline
from pipeline import study as st
from pipeline.study import run as study_run
from pipeline.replication.chapter import ROOT
from pipeline.errors import DataError, DesignError, SimulationError, SwitchingError
from pipeline.control.simulate import simulate_switched
from pipeline.control.switching import switching_matrix

A_PEAK = np.array([[0.0, 377.0, 0.0, 0.0], [-0.15, 0.0, -0.2, 0.0],
                   [-0.25, 0.0, -0.4, 0.17], [80.0, 0.0, -500.0, -25.0]])
B_PEAK = np.array([[0.0, 0.0], [-0.05, -0.015], [-0.03, -0.01], [20.0, -12.0]])
STATES, INPUTS = ("angle", "speed", "flux", "field"), ("u1", "u2")

STUDY_FILE = """
schema = 1
name = "evening"
horizon = 8.0
states = ["angle", "speed", "flux", "field"]
inputs = ["u1", "u2"]
[points.peak]
A = {A_peak}
B = {B_peak}
[points.valley]
A = {A_valley}
B = {B_peak}
[points.night]
A = {A_night}
B = {B_peak}
[loops.peak_u1]
point = "peak"
input = "u1"
[loops.valley_u1]
point = "valley"
input = "u1"
R = 0.5
[loops.night_u2]
point = "night"
input = "u2"
method = "place"
poles = ["-1+5j", "-1-5j", -6.0, -20.0]
[[pairs]]
master = "peak_u1"
alternate = "valley_u1"
[[pairs]]
name = "peak to night"
master = "peak_u1"
alternate = "night_u2"
[[experiments]]
name = "kick"
x0 = {{ angle = 0.1 }}
output = "angle"
[[experiments]]
name = "bump"
disturbance = {{ kind = "impulse", input = "u2", size = 0.02 }}
output = "speed"
"""


def toml_matrix(M):
    return "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in M) + "]"


def study_text():
    return STUDY_FILE.format(A_peak=toml_matrix(A_PEAK), B_peak=toml_matrix(B_PEAK),
                             A_valley=toml_matrix(A_PEAK * [[1], [0.7], [1], [1]]),
                             A_night=toml_matrix(A_PEAK * [[1], [0.5], [1], [0.9]]))


@pytest.fixture()
def study_file(tmp_path):
    p = tmp_path / "evening.toml"
    p.write_text(study_text())
    return p


def test_module_docstring_example_runs():
    failures, tried = doctest.testmod(st, optionflags=doctest.ELLIPSIS)[:2]
    assert tried > 5 and failures == 0


def test_public_names_are_exported_from_pipeline():
    assert pipeline.run_study is st.run_study and pipeline.Study is st.Study
    assert {"run_study", "load_study", "Lqr", "Place", "AlgorithmII"} <= set(pipeline.__all__)


def test_study_file_with_names_the_thesis_never_uses(study_file):
    study = st.load_study(study_file)
    assert list(study.points) == ["peak", "valley", "night"]
    assert study.sha256 == hashlib.sha256(study_file.read_bytes()).hexdigest()
    result = st.run_study(study)
    gains = result.gains()
    assert list(gains.columns[-4:]) == [f"k_{s}" for s in STATES]
    # An independent LQR: the Riccati equation solved directly, K = R⁻¹BᵀP.
    b = B_PEAK[:, [0]]
    P = solve_continuous_are(A_PEAK, b, np.eye(4), np.eye(1))
    ours = gains[gains.loop == "peak_u1"].iloc[0][[f"k_{s}" for s in STATES]].to_numpy(float)
    np.testing.assert_allclose(ours, (b.T @ P)[0], rtol=1e-8)
    # Place hits its poles.
    lam = np.sort_complex(np.linalg.eigvals(result.designs["night_u2"].A_cl))
    np.testing.assert_allclose(lam, np.sort_complex([-20, -6, -1 - 5j, -1 + 5j]), atol=1e-8)
    # S of Algorithm II by a Kronecker solve of the Lyapunov equation (not scipy's solver).
    A1, A2 = result.designs["peak_u1"].A_cl, result.designs["valley_u1"].A_cl
    C = np.eye(4)[[0]]
    T0 = np.linalg.solve(np.kron(np.eye(4), A1.T) + np.kron(A1.T, np.eye(4)),
                         -(C.T @ C).ravel()).reshape(4, 4)
    S = result.laws[("peak_u1/valley_u1", "kick")]
    np.testing.assert_allclose(S, -(A2.T @ T0 + T0 @ A2 + C.T @ C), rtol=1e-7, atol=1e-9)
    perf = result.performance()
    assert len(perf) == 3 * 2 + 2 * 2 and set(perf.kind) == {"single", "switched"}
    sw = perf[perf.kind == "switched"]
    assert (sw["J / best loop"] > 0).all() and sw.switches.ge(0).all()
    # The switched run is the simulator's own on the same data.
    run = simulate_switched(A1, A2, S, C, [0.1, 0, 0, 0], 8.0)
    assert sw[(sw.system == "peak_u1/valley_u1") & (sw.experiment == "kick")].J.iloc[0] == \
        pytest.approx(run.J, rel=1e-12)


def test_study_command_writes_a_report_without_thesis_columns(study_file, tmp_path,
                                                             cli_in_process):
    out = tmp_path / "out"
    proc = cli_in_process("study", study_file, "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert "[evening]" in proc.stderr                          # progress lines
    names = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert {"report.html", "report.md", "evening.rrd", "tables/gains.csv",
            "tables/performance.csv", "tables/switching_matrices.csv",
            "figures/response_peak_to_night.png", "figures/sigma_peak_u1_valley_u1.png"} <= names
    report = (out / "report.md").read_text()
    assert str(study_file) in report
    assert hashlib.sha256(study_file.read_bytes()).hexdigest() in report
    for table in (out / "tables").glob("*.csv"):
        columns = set(pd.read_csv(table).columns)
        assert not columns & {"thesis", "verdict", "printed"}, table.name
    assert "reproduced" not in report and "Scoreboard" not in report


def test_study_tables_are_byte_identical_on_a_rerun(study_file, tmp_path):
    for out in ("a", "b"):
        st.run_study(st.load_study(study_file)).write(tmp_path / out)
    for table in (tmp_path / "a" / "tables").glob("*.csv"):
        assert table.read_bytes() == (tmp_path / "b" / "tables" / table.name).read_bytes()


def two_point_study(**changes):
    points = {"peak": st.Model("peak", A_PEAK, B_PEAK, STATES, INPUTS),
              "night": st.Model("night", A_PEAK * [[1], [0.5], [1], [0.9]], B_PEAK,
                                STATES, INPUTS)}
    spec = dict(name="api", points=points,
                loops=[st.Loop("peak_u1", "peak", ("u1",)), st.Loop("night_u1", "night", ("u1",))],
                pairs=[st.Pair("peak_u1", "night_u1")],
                experiments=[st.Experiment("kick", x0={"angle": 0.1}, output="angle")],
                horizon=6.0)
    spec.update(changes)
    return st.Study(**spec)


def test_impulse_on_an_input_is_the_initial_state_it_sets():
    size = 0.02
    impulse = st.Experiment("impulse", output="speed",
                            disturbance=st.Disturbance("impulse", size, input="u1"))
    start = st.Experiment("start", x0=tuple(size * B_PEAK[:, 0]), output="speed")
    result = st.run_study(two_point_study(experiments=[impulse, start]))
    for system in ("peak_u1", "night_u1"):
        a = result.runs[st.RunKey(system, "impulse")]
        b = result.runs[st.RunKey(system, "start")]
        assert a.metrics["J"] == b.metrics["J"]
    a = result.runs[st.RunKey("peak_u1/night_u1", "impulse", switched=True)]
    b = result.runs[st.RunKey("peak_u1/night_u1", "start", switched=True)]
    assert a.metrics["J"] == pytest.approx(b.metrics["J"], rel=1e-12)


def test_step_disturbance_settles_where_the_loop_says_and_J_is_exact():
    size = 0.01
    step = st.Experiment("step", output="angle",
                         disturbance=st.Disturbance("step", size, input="u2"))
    result = st.run_study(two_point_study(experiments=[step], horizon=6.0))
    d = result.designs["peak_u1"]
    resp = result.runs[st.RunKey("peak_u1", "step")]
    b = size * B_PEAK[:, 1]
    x_inf = -np.linalg.solve(d.A_cl, b)
    # closed form from x(0) = 0: x(t) = (e^{A t} − I) A⁻¹ b, on the 1 ms grid of the run
    Ainv_b = np.linalg.solve(d.A_cl, b)
    y = np.array([(expm(d.A_cl * s) @ Ainv_b - Ainv_b)[0] for s in resp.t])
    np.testing.assert_allclose(resp.y, y, atol=1e-12)
    assert resp.y[-1] == pytest.approx(x_inf[0], rel=1e-3)
    assert resp.metrics["J"] == pytest.approx(np.trapezoid(y ** 2, resp.t), rel=1e-5)
    assert resp.states(np.array([0.0, 1.0])).shape == (2, 4)     # the extra state is hidden
    sw = result.runs[st.RunKey("peak_u1/night_u1", "step", switched=True)]
    assert np.isfinite(sw.metrics["J"]) and np.isfinite(sw.metrics["Ts2"])


def test_algorithm_one_needs_an_alternate_with_one_unstable_mode():
    study = two_point_study(law=st.AlgorithmI())
    with pytest.raises(SwitchingError, match=r"pairs\[0\] \(peak_u1/night_u1, Algorithm I"):
        st.run_study(study)


def test_design_error_names_the_loop_point_and_input():
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])                   # the unstable mode is uncontrollable
    points = {"p": st.Model("p", A, B, ("x1", "x2"), ("u",))}
    study = st.Study("s", points, [st.Loop("bad", "p", ("u",))], [],
                     experiments=[st.Experiment("e", x0=(1.0, 0.0), output="x1")],
                     source="my.toml")
    with pytest.raises(DesignError) as err:
        st.run_study(study)
    msg = str(err.value)
    assert msg.startswith("my.toml: loops.bad (point p, input u): ") and "stabilizable" in msg


BAD_EDITS = [
    (lambda s: s.replace('point = "valley"', 'point = "vally"'), "loops.valley_u1.point",
     "no operating point 'vally'"),
    (lambda s: s.replace("R = 0.5", "R = 0.5\nweight = 3"), "loops.valley_u1.weight",
     "unknown key"),
    (lambda s: s.replace('"-1+5j"', '"-1+5q"'), "loops.night_u2.poles[0]", "not a number"),
    (lambda s: s.replace("x0 = { angle = 0.1 }", "x0 = { rotor = 0.1 }"),
     "experiments[0].x0.rotor", "no state 'rotor'"),
    (lambda s: s.replace('kind = "impulse"', 'kind = "ramp"'),
     "experiments[1].disturbance.kind", "must be"),
    (lambda s: s.replace('alternate = "night_u2"', 'alternate = "night_u3"'),
     "pairs[1].alternate", "no loop 'night_u3'"),
    (lambda s: s.replace("horizon = 8.0", "horizon = -1.0"), "horizon", "must be positive"),
    (lambda s: s.replace('inputs = ["u1", "u2"]', 'inputs = ["u1", "u1"]'),
     "points.peak.inputs", "names must be unique"),
    (lambda s: s.replace("[-0.15, 0.0, -0.2, 0.0]", "[-0.15, 0.0, -0.2, 1e999]"),
     "points.peak.A[1][3]", "not finite"),
    (lambda s: s.replace("[-0.15, 0.0, -0.2, 0.0]", "[-0.15, 0.0, -0.2, 1e300]"),
     "loops.peak_u1 (point peak, input u1): A[1][3] = 1e+300: entries beyond 1e+12", ""),
]


@pytest.mark.parametrize("edit, key, problem", BAD_EDITS)
def test_bad_study_file_gives_one_line_exit_2_and_no_outputs(tmp_path, edit, key, problem,
                                                            cli_in_process):
    bad = tmp_path / "bad.toml"
    bad.write_text(edit(study_text()))
    out = tmp_path / "out"
    proc = cli_in_process("study", bad, "--out", out)
    assert proc.returncode == 2
    errors = [line for line in proc.stderr.splitlines() if not line.startswith("[")]
    assert len(errors) == 1 and errors[0].startswith(f"error: {bad}: "), proc.stderr
    assert key in errors[0] and problem in errors[0]
    assert "Warning" not in proc.stderr and "Traceback" not in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_bad_study_file_errors_from_the_api(study_file):
    text = study_file.read_text().replace("[[experiments]]", "[[experiment]]", 1)
    study_file.write_text(text)
    with pytest.raises(DataError, match="experiment: unknown key"):
        st.load_study(study_file)


def test_chapter_on_a_user_model_writes_its_own_folder_and_names_the_model(tmp_path,
                                                                          cli_in_process):
    import os
    import shutil
    model = tmp_path / f"my_loads_{os.getpid()}.toml"
    model.write_text((ROOT / "data/models/chapter7.toml").read_text())
    own = ROOT / "reports" / "chapter7"
    before = own.stat().st_mtime_ns if own.exists() else None
    target = ROOT / "reports" / f"chapter7-{model.stem}"
    try:
        proc = cli_in_process("chapter7", "--model", model)
        assert proc.returncode == 0, proc.stderr
        assert str(target) in proc.stdout
        assert f"**Models:** `{model}`" in (target / "report.md").read_text()
        assert (own.stat().st_mtime_ns if own.exists() else None) == before
    finally:
        shutil.rmtree(target, ignore_errors=True)


def test_example_script_and_example_study_file_give_the_same_tables(tmp_path, cli_in_process):
    # the script in its own interpreter, the command meanwhile in this one
    script = subprocess.Popen([sys.executable, str(ROOT / "examples/two_points.py"),
                               str(tmp_path / "api")], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, cwd=ROOT)
    cli = cli_in_process("study", ROOT / "data/studies/two_points.toml", "--out",
                         tmp_path / "file")
    _, err = script.communicate()
    assert script.returncode == 0, err
    assert cli.returncode == 0, cli.stderr
    for name in ("performance.csv", "switching_matrices.csv", "eigenvalues.csv"):
        a = pd.read_csv(tmp_path / "api" / "tables" / name)
        b = pd.read_csv(tmp_path / "file" / "tables" / name)
        pd.testing.assert_frame_equal(a, b, rtol=1e-12)


def test_study_refuses_a_foreign_out_folder_before_computing(study_file, tmp_path,
                                                            cli_in_process):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "draft.txt").write_text("my notes")
    proc = cli_in_process("study", study_file, "--out", out)
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"error: {out}: not written by this pipeline")
    assert "[evening]" not in proc.stderr                  # refused before any design
    assert (out / "draft.txt").read_text() == "my notes" and len(list(out.iterdir())) == 1


def test_simulation_errors_name_the_pair_and_experiment(monkeypatch):
    from pipeline.control import simulate
    real = simulate.simulate_switched
    monkeypatch.setattr(study_run, "simulate_switched",
                        lambda *a, **k: real(*a, **{**k, "max_events": 1}))
    study = two_point_study(source="my.toml")
    with pytest.raises(SimulationError) as err:
        st.run_study(study)
    msg = str(err.value)
    assert msg.startswith("my.toml: pairs[0] (peak_u1/night_u1), experiments[0] (kick): more "
                          "than 1 ")
    assert "raise max_events (a study file's top-level key" in msg


def test_a_pair_compares_its_loops_from_the_masters_start():
    """An impulse on an input enters through the master point's B: both loops alone and the
    switched loop start from the same x(0+), whatever the alternate point's B."""
    night = st.Model("night", A_PEAK * [[1], [0.5], [1], [0.9]], 2.0 * B_PEAK, STATES, INPUTS)
    exp = st.Experiment("bump", output="speed", disturbance=st.Disturbance("impulse", 0.02,
                                                                          input="u1"))
    study = two_point_study(experiments=[exp])
    study.points["night"] = night
    result = st.run_study(study)
    start = 0.02 * B_PEAK[:, 0]
    for loop in ("peak_u1", "night_u1"):
        run = result.runs[st.RunKey(loop, "bump", pair="peak_u1/night_u1")].run
        np.testing.assert_allclose(run.pieces[0].x0, start)
    sw = result.runs[st.RunKey("peak_u1/night_u1", "bump", switched=True)].run
    np.testing.assert_allclose(sw.pieces[0].x0, start)
    perf = result.performance()
    assert len(perf) == 3                      # two loops alone, one switched
    best = min(result.runs[st.RunKey(l, "bump", pair="peak_u1/night_u1")].metrics["J"]
               for l in ("peak_u1", "night_u1"))
    assert perf[perf.kind == "switched"]["J / best loop"].iloc[0] == \
        pytest.approx(sw.J / best, rel=1e-12)


def test_a_pair_of_points_with_different_states_is_refused():
    other = st.Model("night", np.eye(3) * -1.0, np.ones((3, 2)), ("a", "b", "c"), INPUTS)
    study = two_point_study()
    study.points["night"] = other
    with pytest.raises(DataError, match=r"pairs\[0\]: the two loops' points have different"):
        st.run_study(study)


def test_a_rules_weights_stay_where_only_R_is_given():
    points = two_point_study().points
    only_r = st.design_loop(points["peak"], "u1", st.Lqr("boudarel", R=[[2.0]], output="angle"))
    b = B_PEAK[:, [0]]
    P = solve_continuous_are(A_PEAK, b, np.diag([1.0, 0, 0, 0]), np.array([[2.0]]))
    np.testing.assert_allclose(only_r.K, (b.T @ P) / 2.0, rtol=1e-8)


@pytest.mark.parametrize("name", ["../chapter6", "", ".hidden", "a/b"])
def test_a_study_name_cannot_point_at_another_folder(study_file, name):
    study_file.write_text(study_file.read_text().replace('name = "evening"', f'name = "{name}"'))
    with pytest.raises(DataError, match="name: .* use letters, digits"):
        st.load_study(study_file)


def test_a_typo_in_a_point_is_an_unknown_key(study_file):
    study_file.write_text(study_file.read_text().replace("[points.valley]\n",
                                                         "[points.valley]\nstate = [\"a\"]\n"))
    with pytest.raises(DataError, match=r"points\.valley\.state: unknown key"):
        st.load_study(study_file)


@pytest.mark.parametrize("inp", ["u1", "u2"])
def test_a_step_experiment_is_homogeneous_in_its_size_and_matches_the_chattering_limit(inp):
    # issue 24: the constant state was 1 whatever the size, so the tolerances (scaled by the
    # augmented |x|²) and the start at x = 0 depended on the size: before the fix
    # J(0.01)/J(100)·1e4 − 1 was 1.1e-4 (u1) and −2.9e-6 (u2), with σ = 1 where xᵀSx > 0.
    from pipeline.control.simulate import simulate_fixed_step
    J, runs = {}, {}
    for size in (0.01, 100.0):
        e = st.Experiment("step", output="angle",
                          disturbance=st.Disturbance("step", size, input=inp))
        result = st.run_study(two_point_study(experiments=[e], horizon=6.0))
        resp = result.runs[st.RunKey("peak_u1/night_u1", "step", switched=True)]
        J[size], runs[size] = resp.metrics["J"] / size ** 2, (result, e, resp)
    assert J[0.01] == pytest.approx(J[100.0], rel=1e-9)
    result, e, resp = runs[100.0]
    S = result.laws[("peak_u1/night_u1", "step")]
    t = resp.t[1:]                           # t = 0 is the vertex x = 0, where g = 0
    X, sig = resp.states(t), resp.run.sigma(t)
    g = np.einsum("ij,jk,ik->i", X, S, X)
    outside = np.ones(t.size, bool)
    for a, b in resp.run.sliding_intervals:
        outside &= ~((t >= a - 1e-9) & (t <= b + 1e-9))
    assert np.all(np.where(sig[outside] == 1, g[outside] <= 0, g[outside] > 0))
    # chattering limit: frozen-mode runs at h = 1e-4, 1e-5, extrapolated (first order); the
    # extrapolation moves J by 1.4e-8 (relative) from h = 1e-5, so 1e-7 is a safe bound
    d1, d2 = result.designs["peak_u1"], result.designs["night_u1"]
    A1, C, x0, _ = study_run._plant_run(result.study, e, d1, d1)
    A2 = study_run._plant_run(result.study, e, d2, d1)[0]
    Jh = [simulate_fixed_step(A1, A2, study_run._pad(S), C, x0, 6.0, h).J for h in (1e-4, 1e-5)]
    assert resp.metrics["J"] == pytest.approx((10 * Jh[1] - Jh[0]) / 9, rel=1e-7)


# -- issue 25: the whole file is checked, in one line, before anything is computed ---------

FIRST_PAIR = 'master = "peak_u1"\nalternate = "valley_u1"'
EARLY_EDITS = [
    (lambda s: s.replace("R = 0.5", "R = -0.5"), "loops.valley_u1 (point valley, input u1)",
     "Q must be positive semidefinite and R positive definite"),
    (lambda s: s.replace("R = 0.5", "R = 0.5\nQ = [[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 1, 0], "
                                    "[0, 0, 0, 1]]"),
     "loops.valley_u1 (point valley, input u1)", "Q must be positive semidefinite"),
    (lambda s: s.replace('input = "u2", size', 'input = "u3", size'),
     "experiments[1].disturbance.input", "no input 'u3'"),
    (lambda s: s.replace('output = "speed"', 'output = "sped"'), "experiments[1].output",
     "no state 'sped'"),
    (lambda s: s.replace("x0 = {{ angle = 0.1 }}".format(), "x0 = [0.1, 0.0]"),
     "experiments[0].x0", "has 2 entries"),
    (lambda s: s.replace('name = "evening"', f'name = "{"e" * 300}"'), "name",
     "300 characters: at most 100"),
    (lambda s: s.replace('alternate = "valley_u1"', 'alternate = "peak_u1"'),
     "pairs[0].alternate", "the same loop as the master"),
    (lambda s: s.replace('name = "peak to night"', 'name = "peak_u1 valley_u1"'), "pairs[1]",
     "both write files named 'peak_u1_valley_u1'"),
    (lambda s: s.replace('name = "kick"', 'name = "kick 1"').replace('name = "bump"',
                                                                      'name = "kick_1"'),
     "experiments[1]", "both write files named 'kick_1'"),
    (lambda s: s.replace("horizon = 8.0", "horizon = 1e9"), "horizon",
     "needs 1e+12 samples on the 0.001 s grid (7.28 TiB per sampled signal)"),
    (lambda s: s.replace("horizon = 8.0", "horizon = 1e5"), "horizon", "at most 1000 s"),
    (lambda s: s.replace("horizon = 8.0", "horizon = 1e-6"), "horizon",
     "shorter than 10 steps"),
    (lambda s: s.replace("horizon = 8.0", "horizon = 8.0\nmax_events = 0"), "max_events",
     "must be an integer"),
    (lambda s: s.replace("[-0.15, 0.0, -0.2, 0.0]", "[-0.15, 0.0, -0.2, " + "1" + "0" * 30 + "]"),
     "loops.peak_u1 (point peak, input u1)", "A[1][3] = 1e+30: entries beyond 1e+12"),
]


@pytest.mark.parametrize("edit, key, problem", EARLY_EDITS)
def test_bad_study_is_one_line_before_any_design(tmp_path, edit, key, problem, cli_in_process):
    bad = tmp_path / "bad.toml"
    bad.write_text(edit(study_text()))
    proc = cli_in_process("study", bad, "--out", tmp_path / "out")
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1, proc.stderr               # no progress line first
    assert proc.stderr.startswith(f"error: {bad}: {key}: ") and problem in proc.stderr, \
        proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_a_study_file_that_is_not_text_is_one_line(tmp_path, cli_in_process):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(bytes(range(256)) * 64)
    proc = cli_in_process("study", bad)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert proc.stderr.startswith(f"error: {bad}: not a text file (not UTF-8")


def test_max_events_is_a_study_option(tmp_path, cli_in_process):
    study = tmp_path / "few.toml"
    study.write_text(study_text().replace("horizon = 8.0", "horizon = 8.0\nmax_events = 1"))
    assert st.load_study(study).max_events == 1
    proc = cli_in_process("study", study, "--out", tmp_path / "out")
    assert proc.returncode == 2
    assert "more than 1 switching events" in proc.stderr and "raise max_events" in proc.stderr


def test_the_api_refuses_a_pair_of_one_loop_before_designing():
    study = two_point_study(pairs=[st.Pair("peak_u1", "peak_u1")])
    with pytest.raises(DataError, match=r"pairs\[0\]\.alternate: the same loop"):
        st.run_study(study)


def test_findings_when_no_switched_run_has_a_finite_ratio():
    from pipeline.study.report import _findings
    perf = pd.DataFrame({"kind": ["switched"] * 2, "system": ["a", "b"],
                         "experiment": ["e", "e"], "J": [np.nan, np.inf],
                         "J / best loop": [np.nan, np.nan], "sliding_time_s": [0.0, 0.0],
                         "switches": [0, 0]})
    text = _findings(perf)
    assert "2 of 2 switched runs have no finite J / best loop" in text


def test_a_study_of_huge_states_is_one_line_or_a_report(tmp_path, cli_in_process):
    study = tmp_path / "huge.toml"
    study.write_text(study_text().replace("x0 = {{ angle = 0.1 }}".format(),
                                          "x0 = { angle = 1e300 }")
                     .replace("size = 0.02", "size = 0.0"))
    proc = cli_in_process("study", study, "--out", tmp_path / "out")
    assert "Traceback" not in proc.stderr
    if proc.returncode:
        assert proc.returncode == 2
        assert len([x for x in proc.stderr.splitlines() if not x.startswith("[")]) == 1
    else:
        assert "no finite J / best loop" in (tmp_path / "out" / "report.md").read_text()


def test_a_bad_study_file_is_refused_before_the_numeric_stack_is_imported(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(study_text().replace("R = 0.5", "R = 0.5\nweight = 3"))
    code = ("import sys, time; t = time.perf_counter(); from pipeline import cli; "
            f"rc = cli.main(['study', {str(bad)!r}]); "
            "print(rc, time.perf_counter() - t, *sorted(m for m in ('control', 'scipy', "
            "'matplotlib', 'pandas', 'numba') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT)
    words = proc.stdout.split()
    assert words[0] == "2" and words[2:] == [], proc.stdout + proc.stderr
    assert "loops.valley_u1.weight: unknown key" in proc.stderr
