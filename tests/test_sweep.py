"""Sweeps: the same table on a Dask cluster as in a plain loop, resuming from the cache,
failed points as rows, and one-line errors for bad sweep files."""
import subprocess
import sys

import pandas as pd
import pytest

from pipeline.replication.chapter import ROOT
from pipeline.errors import DataError
from pipeline.sweep.run import run_sweep
from pipeline.sweep.spec import load_sweep

SWEEP = """
schema = 1
name = "tiny"
plant = {{ file = "{plants}", name = "wang_ka50" }}
inputs = ["deltaE", "mB"]
horizon = 5.0
[grid]
P = [0.4, 0.8]
xBV = [0.3]
Vt = [1.0]
[[pairs]]
name = "R=1 / R=0.01"
master = {{ R = 1.0 }}
alternate = {{ R = 0.01 }}
[faults]
clearing = [0.05]
horizon = 2.0
[limits]
deltaE = [-0.6, 0.6]
"""


@pytest.fixture()
def sweep_file(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(SWEEP.format(plants=ROOT / "data/physics/plants.toml"))
    return p


def test_dask_cluster_gives_the_plain_loop_table(sweep_file):
    sweep = load_sweep(sweep_file)
    plain, stats = run_sweep(sweep, workers=0)
    assert stats["computed"] == 4 and (plain.error == "").all()
    on_dask, _ = run_sweep(sweep, workers=2, batch=1)
    pd.testing.assert_frame_equal(plain, on_dask)
    assert list(plain.columns[:6]) == ["task", "P", "xBV", "Vt", "input", "pair"]
    assert plain["J switched / best loop"].gt(0).all()
    assert {"J nl switched @0.05s", "stable master @0.05s"} <= set(plain.columns)


def test_a_resumed_sweep_recomputes_nothing(sweep_file, tmp_path):
    sweep = load_sweep(sweep_file)
    cache = tmp_path / "cache"
    sweep.grid["P"] = [0.4]                      # an "interrupted" sweep: half the points
    first, stats = run_sweep(sweep, workers=0, cache=cache)
    assert stats["computed"] == 2
    sweep.grid["P"] = [0.4, 0.8]
    full, stats = run_sweep(sweep, workers=0, cache=cache)
    assert (stats["computed"], stats["cached"]) == (2, 2)
    again, stats = run_sweep(sweep, workers=0, cache=cache)
    assert stats["computed"] == 0
    pd.testing.assert_frame_equal(full, again)
    pd.testing.assert_frame_equal(first, full[full.P == 0.4].reset_index(drop=True))


def test_a_point_without_an_operating_point_is_a_row_with_its_reason(sweep_file):
    sweep = load_sweep(sweep_file)
    sweep.grid["P"] = [0.4, 9.0]
    table, _ = run_sweep(sweep, workers=0)
    bad = table[table.P == 9.0]
    assert (bad.error.str.contains("no idle UPFC settings for P = 9")).all()
    assert (table[table.P == 0.4].error == "").all()


@pytest.mark.parametrize("edit, key, problem", [
    (lambda s: s.replace("xBV = [0.3]", "xline = [0.3]"), "grid.xline", "unknown parameter"),
    (lambda s: s.replace('name = "wang_ka50"', 'name = "nope"'), "plants.nope", "missing"),
    (lambda s: s.replace("Vt = [1.0]", "Vt = [1.0]\nQ = [0.1]"), "grid", "Vt or Q"),
    (lambda s: s.replace('alternate = { R = 0.01 }', ''), "pairs[0]", "needs master"),
    (lambda s: s.replace("clearing = [0.05]", 'clearing = [0.05]\nbus = "F"'), "faults.bus",
     "must be"),
    (lambda s: s.replace('inputs = ["deltaE", "mB"]', 'inputs = ["u9"]'), "inputs", "must be"),
])
def test_bad_sweep_file_gives_one_line_and_exit_2(sweep_file, tmp_path, edit, key, problem,
                                                 cli_in_process):
    sweep_file.write_text(edit(sweep_file.read_text()))
    proc = cli_in_process("sweep", sweep_file, "--out", tmp_path / "out", "--workers", "0")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and key in lines[0]
    assert problem in lines[0]
    assert not (tmp_path / "out").exists()


def test_sweep_command_writes_table_parquet_maps_and_report(sweep_file, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "pipeline", "sweep", str(sweep_file), "--out",
                           str(out), "--workers", "0", "--cache", str(tmp_path / "c")],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert "[sweep] 4/4 tasks" in proc.stderr
    csv = pd.read_csv(out / "sweep.csv", keep_default_na=False)
    pq = pd.read_parquet(out / "sweep.parquet")
    assert len(csv) == len(pq) == 4 and list(csv.columns) == list(pq.columns)
    assert {"map_deltaE_pair1.png", "map_mB_pair1.png"} <= \
        {p.name for p in (out / "figures").iterdir()}
    report = (out / "report.md").read_text()
    assert str(sweep_file) in report and "switching lowered J" in report


def test_sweep_file_errors_from_the_api(sweep_file):
    sweep_file.write_text(sweep_file.read_text().replace("horizon = 5.0", "horizon = -5.0"))
    with pytest.raises(DataError, match="horizon: must be positive"):
        load_sweep(sweep_file)


def test_random_points_are_seeded_and_the_same_on_every_run(sweep_file):
    text = sweep_file.read_text().replace("[grid]\nP = [0.4, 0.8]\nxBV = [0.3]\nVt = [1.0]",
                                          "[grid]\nVt = [1.0]\n[sample]\nn = 3\nseed = 7\n"
                                          "ranges = { P = [0.3, 1.0], xBV = [0.2, 0.5] }")
    sweep_file.write_text(text.replace("[faults]\nclearing = [0.05]\nhorizon = 2.0\n", ""))
    from pipeline.sweep.spec import points
    sweep = load_sweep(sweep_file)
    first, again = points(sweep), points(load_sweep(sweep_file))
    assert first == again and len(first) == 3
    assert all(0.3 <= dict(p)["P"] <= 1.0 and dict(p)["Vt"] == 1.0 for p in first)
    table, _ = run_sweep(sweep, workers=0)
    assert len(table) == 3 * 2 and set(table.columns) >= {"P", "xBV", "Vt"}


def test_an_existing_scheduler_is_used_as_it_is(sweep_file, tmp_path):
    from distributed import LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        proc = subprocess.run([sys.executable, "-m", "pipeline", "sweep", str(sweep_file),
                               "--out", str(tmp_path / "out"), "--cache", str(tmp_path / "c"),
                               "--scheduler", cluster.scheduler_address],
                              capture_output=True, text=True, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr
        assert len(cluster.scheduler.workers) == 1            # still up: not ours to close
    assert len(pd.read_csv(tmp_path / "out" / "sweep.csv")) == 4


def test_sigterm_ends_the_cluster_leaves_no_scratch_and_the_sweep_resumes(sweep_file, tmp_path):
    import glob
    import os
    import signal
    import tempfile
    import time
    text = sweep_file.read_text().replace("P = [0.4, 0.8]", "P = [0.3, 0.4, 0.5, 0.6, 0.7, "
                                          "0.8, 0.9, 1.0]").replace("xBV = [0.3]", "xBV = [0.2, 0.3, 0.4]")
    sweep_file.write_text(text.replace("[faults]\nclearing = [0.05]\nhorizon = 2.0",
                                       "[faults]\nclearing = [0.05]\ncct = true\nhorizon = 2.5"))
    cache, before = tmp_path / "cache", set(glob.glob(os.path.join(tempfile.gettempdir(),
                                                                     "sweep-dask-*")))
    args = [sys.executable, "-m", "pipeline", "sweep", str(sweep_file), "--out",
            str(tmp_path / "out"), "--cache", str(cache), "--workers", "2"]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(cache.glob("*.json"))) < 1:
        time.sleep(0.2)
    assert list(cache.glob("*.json")), "no task finished within 60 s"
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 143
    time.sleep(1.0)
    alive = [p for p in os.listdir("/proc") if p.isdigit() and _session(p) == proc.pid]
    assert alive == []
    assert set(glob.glob(os.path.join(tempfile.gettempdir(), "sweep-dask-*"))) == before
    assert not (tmp_path / "out").exists()
    done = len(list(cache.glob("*.json")))
    sweep = load_sweep(sweep_file)
    sweep.grid["P"] = sweep.grid["P"][:1]       # resume a part of it: no cluster needed
    _, stats = run_sweep(sweep, workers=0, cache=cache)
    assert done >= 1 and stats["computed"] + stats["cached"] == 6


def _session(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return int(fh.read().rsplit(")", 1)[1].split()[4])
    except (OSError, IndexError, ValueError):
        return None


@pytest.mark.parametrize("edit, key, problem", [
    (lambda s: s.replace("deltaE = [-0.6, 0.6]", "deltaE = [0.6, -0.6]"), "limits.deltaE",
     "must hold 0"),
    (lambda s: s.replace("horizon = 2.0", "horizon = 1.0"), "faults.horizon", "at least 1 s"),
    (lambda s: s.replace('name = "tiny"', 'name = "../chapter6"'), "name", "use letters"),
    (lambda s: s.replace('name = "wang_ka50"', 'name = "textbook_smib"'), "plant", "no UPFC"),
    (lambda s: s + '[[pairs]]\nname = "R=1 / R=0.01"\nmaster = { R = 1.0 }\n'
                   'alternate = { R = 0.1 }\n', "pairs", "unique"),
])
def test_more_bad_sweep_files(sweep_file, edit, key, problem):
    sweep_file.write_text(edit(sweep_file.read_text()))
    with pytest.raises(DataError) as err:
        load_sweep(sweep_file)
    assert f": {key}: " in str(err.value) and problem in str(err.value)


def test_a_sweep_where_every_point_fails_still_writes_its_table(sweep_file, tmp_path):
    sweep_file.write_text(sweep_file.read_text().replace("P = [0.4, 0.8]", "P = [9.0]"))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "pipeline", "sweep", str(sweep_file), "--out",
                           str(out), "--workers", "0", "--cache", str(tmp_path / "c")],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    table = pd.read_csv(out / "sweep.csv")
    assert len(table) == 2 and table.error.str.contains("no idle UPFC").all()
    assert "0 of 2 tasks ran" in (out / "report.md").read_text()


def test_a_point_where_the_arithmetic_fails_is_a_row_too(sweep_file):
    sweep = load_sweep(sweep_file)
    sweep.grid["M"] = [0.0]                     # no inertia: the model divides by M
    table, _ = run_sweep(sweep, workers=0)
    assert table.error.str.contains("machine.M = 0 must be positive").all() and len(table) == 4


def test_the_sweep_cct_is_the_physics_cct_with_horizon_criterion_and_check(sweep_file):
    """Issue 24: the sweep's CCT columns come from nonlinear.critical_clearing_time, with the
    horizon, the criterion, the status and the check at twice the horizon beside them."""
    from pipeline.physics import nonlinear
    from pipeline.physics.plant import load_plant
    from pipeline.sweep.spec import tasks
    from pipeline.sweep.task import _gain, _plant_at, evaluate, task_spec
    text = sweep_file.read_text().replace("[faults]\nclearing = [0.05]\nhorizon = 2.0",
                                          "[faults]\nclearing = [0.05]\ncct = true\nhorizon = 2.5")
    sweep_file.write_text(text)
    sweep = load_sweep(sweep_file)
    base = load_plant(ROOT / "data/physics/plants.toml", "wang_ka50")
    _, point, inp, pair = next(t for t in tasks(sweep) if t[2] == "deltaE")
    spec = task_spec(sweep, base, point, inp, pair)
    row = evaluate(spec, base)
    assert row["error"] == "" and row["cct_horizon_s"] == 2.5
    assert row["cct_criterion"] == nonlinear.CRITERION
    for name in ("master", "alternate", "switched"):
        assert row[f"CCT {name} status"] in ("bracketed", "stable at upper",
                                             "unstable at shortest", "no stable equilibrium")
        assert f"CCT {name} holds at 2x horizon" in row
    plant, op = _plant_at(base, point)
    k1 = _gain(base, spec["pair"]["master"], point, inp)
    law = nonlinear.FeedbackLaw((k1,), (inp,), None, {inp: tuple(spec["limits"][inp])})
    direct = nonlinear.critical_clearing_time(plant, op, law, t_end=2.5, resolution=2e-3)
    assert (row["CCT master"], row["CCT master status"]) == (direct.cct, direct.status)
