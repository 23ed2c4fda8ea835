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
    # the same sweep again into its own folder: every file in it (the Parquet table too) is
    # one the marker lists, so the folder is replaced, not refused (the rows come cached)
    again = subprocess.run([sys.executable, "-m", "pipeline", "sweep", str(sweep_file), "--out",
                            str(out), "--workers", "0", "--cache", str(tmp_path / "c")],
                           capture_output=True, text=True, cwd=ROOT)
    assert again.returncode == 0, again.stderr
    assert pd.read_parquet(out / "sweep.parquet").equals(pq)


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
    said = proc.stderr.read().decode().strip().splitlines()
    assert said[-1].startswith("interrupted by SIGTERM: ")
    assert not [x for x in said if "ERROR" in x or "WARNING" in x or "Traceback" in x], said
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


# -- issue 25 --------------------------------------------------------------------------------

@pytest.mark.parametrize("edit, key, problem", [
    (lambda s: s.replace("P = [0.4, 0.8]", "P = [-0.4, 0.8]"), "grid.P", "must not be negative"),
    (lambda s: s.replace("[grid]\nP = [0.4, 0.8]\nxBV = [0.3]\nVt = [1.0]",
                         "[grid]\nVt = [1.0]\n[sample]\nn = 3\nseed = 7\n"
                         "ranges = { P = [-0.3, 1.0] }"), "sample.ranges.P",
     "must not be negative"),
    (lambda s: s.replace("xBV = [0.3]", "\n".join(f"{k} = [{', '.join(['0.3'] * 40)}]"
                                                  for k in ("xBV", "xE", "xtE", "xd", "xq"))),
     "grid", "2.05e+08 points × 2 inputs × 1 pairs = 4.1e+08 tasks: at most 1e+06"),
    (lambda s: s.replace("[grid]\nP = [0.4, 0.8]\nxBV = [0.3]\nVt = [1.0]",
                         "[grid]\nVt = [1.0]\n[sample]\nn = 100000000\nseed = 7\n"
                         "ranges = { P = [0.3, 1.0] }"), "sample.n", "at most 1e+06"),
    (lambda s: s.replace("horizon = 5.0", "horizon = 1e9"), "horizon", "TiB"),
    (lambda s: s.replace("horizon = 2.0", "horizon = 1e9"), "faults.horizon", "TiB"),
])
def test_sweeps_refuse_what_no_plant_has_and_what_no_memory_holds(sweep_file, tmp_path, edit,
                                                                  key, problem,
                                                                  cli_in_process):
    sweep_file.write_text(edit(sweep_file.read_text()))
    proc = cli_in_process("sweep", sweep_file, "--out", tmp_path / "out", "--workers", "0")
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith(f"error: {sweep_file}: {key}: ") and problem in proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr


def test_a_negative_reactance_warns_in_one_line(sweep_file):
    from pipeline.errors import PipelineWarning
    sweep_file.write_text(sweep_file.read_text().replace("xBV = [0.3]", "xBV = [-0.3, 0.3]"))
    with pytest.warns(PipelineWarning, match=r"grid\.xBV: a negative reactance \(-0\.3\)"):
        load_sweep(sweep_file)


def test_the_cache_key_carries_the_code_that_computes_a_row(tmp_path):
    import shutil
    from pipeline.sweep import task
    copy = tmp_path / "pipeline"
    for part in ("sweep", "control", "physics"):
        shutil.copytree(task.PACKAGE / part, copy / part)
    first = task.code_version(copy)
    assert first == task.code_version(copy) and len(first) == 16
    kernel = copy / "control" / "simulate.py"
    kernel.write_text(kernel.read_text() + "\n# a change to the simulator\n")
    assert task.code_version.__wrapped__(copy) != first
    spec = {"version": task.CACHE_VERSION, "x": 1}
    assert task.code_version() == task.code_version(task.PACKAGE)
    from pipeline.sweep.spec import tasks
    sweep = load_sweep(_tiny(tmp_path))
    from pipeline.physics.plant import load_plant
    _, point, inp, pair = tasks(sweep)[0]
    full = task.task_spec(sweep, load_plant(sweep.plant_file, sweep.plant), point, inp, pair)
    assert full["code"] == task.code_version() and spec


def _tiny(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(SWEEP.format(plants=ROOT / "data/physics/plants.toml"))
    return p


def _server(reply=None, http=False):
    """A server on 127.0.0.1 (port 0) in a thread: says ``reply`` to every connection, or
    is a plain HTTP server (which says nothing until asked)."""
    import socket
    import threading
    if http:
        from http.server import HTTPServer, SimpleHTTPRequestHandler
        srv = HTTPServer(("127.0.0.1", 0), SimpleHTTPRequestHandler)
        threading.Thread(target=srv.serve_forever, daemon=True).start()
        return srv, srv.server_address[1], srv.shutdown
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen()
    sock.settimeout(0.2)
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            try:
                conn, _ = sock.accept()
            except OSError:
                continue
            conn.sendall(reply)
            conn.close()
    threading.Thread(target=serve, daemon=True).start()
    return sock, sock.getsockname()[1], lambda: (stop.set(), sock.close())


@pytest.mark.parametrize("kind", ["scheme", "garbage", "http", "refused"])
def test_a_bad_scheduler_is_one_line_exit_2_within_a_time_limit(sweep_file, tmp_path, kind,
                                                                 cli_in_process, monkeypatch):
    import time
    from pipeline.sweep import run as sweep_run
    monkeypatch.setattr(sweep_run, "CONNECT_SECONDS", 2.0)
    stop = None
    if kind == "scheme":
        address, expect = "foo://127.0.0.1:8786", "unknown scheme 'foo'"
    elif kind == "refused":
        _, port, stop = _server(b"")
        stop()
        address, expect = f"tcp://127.0.0.1:{port}", "cannot connect"
    else:
        _, port, stop = _server(b"SSH-2.0-OpenSSH_9.6\r\n" * 4, http=kind == "http")
        address = f"tcp://127.0.0.1:{port}"
        expect = ("nothing was said within 2 s" if kind == "http" else
                  "not a Dask handshake")
    try:
        started = time.monotonic()
        proc = cli_in_process("sweep", sweep_file, "--out", tmp_path / "out", "--cache",
                              tmp_path / "c", "--scheduler", address)
        seconds = time.monotonic() - started
    finally:
        if stop and kind != "refused":
            stop()
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith(
        f"error: --scheduler {address}: "), proc.stderr
    assert expect in proc.stderr and seconds < 15
    assert not (tmp_path / "out").exists()


def test_batches_are_sized_from_the_clusters_threads_and_no_dashboard(sweep_file, tmp_path):
    from distributed import LocalCluster
    text = sweep_file.read_text().replace("P = [0.4, 0.8]", "P = [0.4, 0.6, 0.8, 1.0]")
    sweep_file.write_text(text.replace("[faults]\nclearing = [0.05]\nhorizon = 2.0\n", ""))
    sweep = load_sweep(sweep_file)                                  # 8 tasks
    with LocalCluster(n_workers=2, threads_per_worker=3, processes=False,
                      dashboard_address=None) as cluster:
        _, stats = run_sweep(sweep, scheduler=cluster.scheduler_address, workers=1)
    assert stats["computed"] == 8 and stats["batch"] == 1           # 8 / (4 × 6 threads)
    from pipeline.sweep import run as sweep_run
    seen = {}
    real = sweep_run._gather

    def gather(client, own, *args):
        seen["http"] = own.cluster.scheduler.http_server.port
        return real(client, own, *args)
    import unittest.mock
    with unittest.mock.patch.object(sweep_run, "_gather", gather):
        _, stats = run_sweep(sweep, workers=1, batch=8)
    assert seen["http"] != 8787, seen           # its HTTP server: a free port, not 8787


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
