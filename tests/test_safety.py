"""Outputs never destroy a user's data, and a signal ends every process of the run.

* ``--out`` is refused (exit 2, one line) if it is a file or a non-empty folder without the
  ``.pipeline-output`` marker; a folder the pipeline wrote, or an empty one, is used.
* SIGTERM / SIGINT in the middle of a run: exit 128 + signal, no process of the run left,
  no staging folder left, the earlier outputs intact.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.replication.chapter import ROOT
from pipeline.errors import OutputError
from pipeline.runtime.outputs import (MARKER, OutputDir, remove_live_stages, scratch_dir,
                                      write_marker, writer)

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="reads /proc to find the run's processes")


def cli(*args):
    return [sys.executable, "-m", "pipeline", *map(str, args)]


def run_cli(*args):
    return subprocess.run(cli(*args), capture_output=True, text=True, cwd=ROOT)


def stages_beside(folder):
    """Staging (``.NAME.xxxx``) and moved-aside (``.NAME.old-PID``) folders next to it."""
    return sorted(p.name for p in folder.parent.iterdir()
                  if p.name.startswith(f".{folder.name}."))


def earlier_output(folder, by=("python", "")):
    """A folder as an earlier run (``by``: command and input) left it: the marker and one
    result file."""
    folder.mkdir()
    write_marker(folder, by, ["earlier.csv"])
    (folder / "earlier.csv").write_text("keep me\n")
    return folder


# -- refusing a folder the pipeline did not write --------------------------------------------

def test_cli_refuses_foreign_nonempty_folder(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "draft.txt").write_text("my notes")
    proc = run_cli("chapter7", "--out", out)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and str(out) in lines[0]
    assert MARKER in lines[0]
    assert [p.name for p in out.iterdir()] == ["draft.txt"]
    assert (out / "draft.txt").read_text() == "my notes"
    assert stages_beside(out) == []


def test_cli_replaces_its_own_output_and_accepts_empty_folder(chapter7_out, tmp_path,
                                                             cli_in_process):
    # chapter7_out was written into an empty folder (the fixture asserts the run's exit 0)
    out = copy_of(chapter7_out, tmp_path)
    assert (out / MARKER).is_file() and (out / "comparison.csv").is_file()
    (out / "comparison.csv").write_text("edited")            # a file the run wrote: ours
    second = cli_in_process("chapter7", "--out", out)         # same command: replaced
    assert second.returncode == 0, second.stderr
    assert (out / MARKER).is_file() and (out / "comparison.csv").read_text() != "edited"
    assert stages_beside(out) == []


def test_cli_bad_input_after_stage_made_leaves_no_stage(tmp_path):
    # the model file is read before any stage is made; whichever comes first, no stage
    # and no change to the earlier outputs may remain
    bad = tmp_path / "model.toml"
    out = earlier_output(tmp_path / "out", writer("chapter6", bad))
    bad.write_text((ROOT / "data/models/chapter6.toml").read_text().replace("-0.0575", "inf", 1))
    proc = run_cli("chapter6", "--model", bad, "--out", out)
    assert proc.returncode == 2 and str(bad) in proc.stderr, proc.stderr
    assert stages_beside(out) == []
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "earlier.csv"]


# -- OutputDir directly -----------------------------------------------------------------------

def test_outputdir_refuses_foreign_folder_at_construction(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "draft.txt").write_text("my notes")
    with pytest.raises(OutputError) as err:
        OutputDir(out)
    assert str(out) in str(err.value) and "\n" not in str(err.value)
    assert [p.name for p in out.iterdir()] == ["draft.txt"]
    assert stages_beside(out) == []


def test_outputdir_refuses_a_file(tmp_path):
    out = tmp_path / "results"
    out.write_text("not a folder")
    with pytest.raises(OutputError, match="not a folder"):
        OutputDir(out)
    assert out.read_text() == "not a folder" and stages_beside(out) == []


def test_outputdir_refuses_at_swap_if_folder_became_foreign(tmp_path):
    out = tmp_path / "out"
    od = OutputDir(out)
    out.mkdir()                                     # someone put a folder there meanwhile
    (out / "draft.txt").write_text("my notes")
    with pytest.raises(OutputError):
        with od as o:
            o.path("result.csv").write_text("new")
    assert [p.name for p in out.iterdir()] == ["draft.txt"]
    assert stages_beside(out) == []


def test_outputdir_exception_removes_stage_and_keeps_target(tmp_path):
    out = earlier_output(tmp_path / "out")
    od = OutputDir(out)
    assert od.stage.is_dir() and (od.stage / MARKER).is_file()
    with pytest.raises(RuntimeError):
        with od as o:
            o.path("tables/new.csv").write_text("new")
            raise RuntimeError("run failed")
    assert not od.stage.exists() and stages_beside(out) == []
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "earlier.csv"]
    assert (out / "earlier.csv").read_text() == "keep me\n"


def test_outputdir_success_replaces_marked_folder(tmp_path):
    out = earlier_output(tmp_path / "out")
    with OutputDir(out) as o:
        o.path("tables/new.csv").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "tables"]
    assert (out / "tables/new.csv").read_text() == "new" and stages_beside(out) == []


def test_signal_during_swap_waits_until_the_swap_is_done(tmp_path, monkeypatch):
    # a signal between "old out of the way" and "new in" must not run the cleanup then
    import pipeline.runtime.outputs as outputs
    out = earlier_output(tmp_path / "out")
    seen = []

    def handler(signum, frame):                 # as parallel's handler: defer, else act
        if outputs.defer_signal(signum):
            seen.append("deferred")
            return
        seen.append(sorted(p.name for p in out.iterdir()) if out.exists() else None)

    real_replace = os.replace

    def replace_then_signal(src, dst):
        real_replace(src, dst)
        if not seen:
            signal.raise_signal(signal.SIGUSR1)

    previous = signal.signal(signal.SIGUSR1, handler)
    monkeypatch.setattr(outputs.os, "replace", replace_then_signal)
    try:
        with OutputDir(out) as o:
            o.path("new.csv").write_text("new")
    finally:
        signal.signal(signal.SIGUSR1, previous)
    assert seen == ["deferred", [MARKER, "new.csv"]]
    assert stages_beside(out) == []


def test_live_stages_are_removed(tmp_path):
    od = OutputDir(tmp_path / "out")                # a run that never reaches its finish
    assert od.stage.is_dir()
    assert od.stage in remove_live_stages()
    assert not od.stage.exists() and not (tmp_path / "out").exists()


# -- signals ----------------------------------------------------------------------------------

def children(pid):
    """Pids of the children of ``pid`` (none once it has exited)."""
    kids = []
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return kids
    for task in tasks:
        try:
            with open(f"/proc/{pid}/task/{task}/children") as fh:
                kids += fh.read().split()
        except OSError:
            pass
    return kids


def session_processes(sid):
    """Pids of every process (zombies included) whose session id is ``sid``."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                stat = fh.read()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()    # after "(comm)": state ppid pgrp session
        if int(fields[3]) == sid:
            pids.append(int(entry))
    return pids


def start_and_wait_for_workers(out, output=subprocess.PIPE):
    """``chapter6 --out out`` in a new session, returned once it has worker processes."""
    proc = subprocess.Popen(cli("chapter6", "--out", out), cwd=ROOT, start_new_session=True,
                            stdout=output, stderr=output, text=True)
    deadline = time.monotonic() + 30
    while not children(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    return proc


def wait_until_session_ends(sid, seconds=10):
    """Pids of the session still there after up to ``seconds`` (orphans are reaped by init)."""
    deadline = time.monotonic() + seconds
    left = session_processes(sid)
    while left and time.monotonic() < deadline:
        time.sleep(0.05)
        left = session_processes(sid)
    return left


def end_session(proc):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    for pid in session_processes(proc.pid):     # only if a test failed: leave nothing behind
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


@pytest.mark.parametrize("signum, to_group", [(signal.SIGTERM, False),
                                              (signal.SIGINT, True)])   # Ctrl-C: the group
def test_signal_mid_run_ends_every_process_and_leaves_outputs(tmp_path, signum, to_group):
    out = earlier_output(tmp_path / "out", ("chapter6", ""))
    proc = start_and_wait_for_workers(out)
    try:
        assert children(proc.pid), "the run never had worker processes"
        assert stages_beside(out), "the run has no staging folder yet"
        if to_group:
            os.killpg(proc.pid, signum)
        else:
            os.kill(proc.pid, signum)
        _, err = proc.communicate(timeout=30)
        left = wait_until_session_ends(proc.pid)
    finally:
        end_session(proc)
    assert proc.returncode == 128 + signum
    name = signal.Signals(signum).name
    said = [line for line in err.strip().splitlines() if not line.startswith("[chapter6] ")]
    assert said == [f"interrupted by {name}: no outputs written; earlier outputs untouched"]
    assert left == [], f"processes of the run still alive: {left}"
    assert stages_beside(out) == []
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "earlier.csv"]
    assert (out / "earlier.csv").read_text() == "keep me\n"


def test_workers_die_when_the_parent_is_killed(tmp_path):
    # SIGKILL runs no handler: only the workers' parent-death signal can end them
    # no pipes: a surviving worker would hold them open and hide the verdict in a timeout
    proc = start_and_wait_for_workers(tmp_path / "out", output=subprocess.DEVNULL)
    try:
        assert children(proc.pid), "the run never had worker processes"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        left = wait_until_session_ends(proc.pid)
    finally:
        end_session(proc)
    assert proc.returncode == -signal.SIGKILL
    assert left == [], f"workers outlived their parent: {left}"


# -- issue 25: a marked folder is replaced only by the same run, holding only its files ---------

def one_error_line(proc):
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), \
        proc.stderr
    return lines[0]


@pytest.fixture(scope="module")
def chapter7_out(chapter_runs):
    """A folder ``chapter7 --out`` wrote into an empty folder that existed (which it must
    accept: the shared run of the chapters, ``tests/conftest.py``, asserts its exit 0),
    copied by each test that changes it."""
    from conftest import EMPTY_OUT
    assert EMPTY_OUT == "chapter7"
    return chapter_runs["chapter7"]


def copy_of(folder, tmp_path):
    import shutil
    dest = tmp_path / "out"
    shutil.copytree(folder, dest)
    return dest


def test_a_pipeline_folder_holding_a_users_file_is_refused(chapter7_out, tmp_path,
                                                           cli_in_process):
    out = copy_of(chapter7_out, tmp_path)
    (out / "notes.txt").write_text("mine")
    before = sorted(p.name for p in out.iterdir())
    line = one_error_line(cli_in_process("chapter7", "--out", out))
    assert str(out) in line and "notes.txt" in line and "the pipeline did not write" in line
    assert sorted(p.name for p in out.iterdir()) == before and stages_beside(out) == []
    assert (out / "notes.txt").read_text() == "mine"


def test_a_study_file_inside_its_own_out_folder_is_refused(chapter7_out, tmp_path,
                                                           cli_in_process):
    out = copy_of(chapter7_out, tmp_path)
    study = out / "my_study.toml"
    study.write_text((ROOT / "data/studies/two_points.toml").read_text())
    line = one_error_line(cli_in_process("study", study, "--out", out))
    assert "holds this run's input" in line
    assert study.read_text() == (ROOT / "data/studies/two_points.toml").read_text()


def test_another_command_does_not_replace_a_chapters_folder(chapter7_out, tmp_path,
                                                           cli_in_process):
    out = copy_of(chapter7_out, tmp_path)
    study = tmp_path / "s.toml"
    study.write_text((ROOT / "data/studies/two_points.toml").read_text())
    line = one_error_line(cli_in_process("study", study, "--out", out))
    assert f"{out}: written by `chapter7`, not by this run (`study {study}`)" in line
    assert (out / "comparison.csv").is_file()


def test_two_study_files_with_one_name_do_not_share_a_folder(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    out = tmp_path / "out"
    with OutputDir(out, writer("study", a)) as o:
        o.path("report.html").write_text("a")
    with OutputDir(out, writer("study", a)) as o:                    # the same file: replaced
        o.path("report.html").write_text("a again")
    with pytest.raises(OutputError, match=r"written by `study .*a\.toml`, not by this run "
                                          r"\(`study .*b\.toml`\)"):
        OutputDir(out, writer("study", b))
    assert (out / "report.html").read_text() == "a again" and stages_beside(out) == []


def test_two_study_files_with_one_name_default_folder(tmp_path, cli_in_process):
    import shutil
    name = f"edge_same_name_{os.getpid()}"
    files = []
    for d in ("one", "two"):
        (tmp_path / d).mkdir()
        f = tmp_path / d / "s.toml"
        f.write_text((ROOT / "data/studies/two_points.toml").read_text()
                     .replace('name = "two_points"', f'name = "{name}"'))
        files.append(f)
    target = ROOT / "reports" / "studies" / name
    try:
        first = cli_in_process("study", files[0])
        assert first.returncode == 0, first.stderr
        line = one_error_line(cli_in_process("study", files[1]))
        assert str(target) in line and f"written by `study {files[0]}`" in line
    finally:
        shutil.rmtree(target, ignore_errors=True)


def test_a_marker_of_an_older_version_outside_reports_is_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text("Written by the thesis-replication pipeline.\n")
    (out / "mine.txt").write_text("keep")
    with pytest.raises(OutputError, match="earlier version of the pipeline"):
        OutputDir(out)
    assert (out / "mine.txt").read_text() == "keep"


def dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_staging_of_a_killed_run_is_removed_by_the_next(tmp_path):
    out = earlier_output(tmp_path / "out")
    pid = dead_pid()
    stale = tmp_path / f".out.stage-{pid}-abcd"
    stale.mkdir()
    (stale / MARKER).write_text("x")
    moved = tmp_path / f".out.old-{pid}"
    moved.mkdir()
    alive = tmp_path / f".out.stage-{os.getppid()}-efgh"      # a live run's: kept
    alive.mkdir()
    (alive / MARKER).write_text("x")
    with OutputDir(out) as o:
        o.path("new.csv").write_text("new")
    assert stages_beside(out) == [alive.name]


def test_stale_dask_scratch_of_a_killed_run_is_removed_by_the_next():
    import tempfile
    stale = Path(tempfile.gettempdir()) / f"sweep-dask-{dead_pid()}-zzzz"
    stale.mkdir()
    with scratch_dir("sweep-dask-") as scratch:
        assert scratch.name.startswith(f"sweep-dask-{os.getpid()}-")
        assert not stale.exists()
    assert not scratch.exists()


def test_the_conclusions_stage_runs_again_after_the_index_linked_its_table(chapter_runs,
                                                                           tmp_path):
    """The index links ``conclusions/claims.csv`` to its HTML view. The conclusions stage
    writes that view itself (listed in its marker), so the index adds no file to the
    folder, and the next run of the stage (after any change to the library) replaces it
    instead of refusing it as holding a file it did not write."""
    import shutil
    from pipeline import cli as pipeline_cli
    from pipeline.present.viewer import link_viewers
    from pipeline.runtime.outputs import read_marker
    reports = tmp_path / "reports"
    for chapter in ("chapter4", "chapter5", "chapter6", "chapter7"):
        shutil.copytree(chapter_runs[chapter], reports / chapter)
    pipeline_cli._conclusions(reports)
    folder = reports / "conclusions"
    before = sorted(p.name for p in folder.iterdir())
    linked = link_viewers('<a href="conclusions/claims.csv">claims</a>', reports, "index.html")
    assert 'href="conclusions/claims.csv.html"' in linked
    assert sorted(p.name for p in folder.iterdir()) == before
    assert {"claims.csv", "claims.csv.html"} <= read_marker(folder)[2]
    pipeline_cli._conclusions(reports)           # refused before: a file it did not write
    first_id = (folder / "claims.csv").read_text().splitlines()[1].split(",")[0]
    assert f">{first_id}<" in (folder / "claims.csv.html").read_text()
