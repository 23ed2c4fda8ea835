"""`python -m pipeline all`: which stages are out of date, and the forked runner."""
import os
import time

from pipeline import stages


def test_a_stage_is_stale_when_an_input_is_newer_or_the_report_missing(tmp_path):
    report, data = tmp_path / "report.html", tmp_path / "data.toml"
    data.write_text("x")
    stage = stages.Stage("s", ("s",), report, (data,))
    assert stage.stale()
    report.write_text("r")
    newest = max(p.stat().st_mtime for p in (*stages.LIB, data))
    os.utime(report, (newest + 10, newest + 10))
    assert not stage.stale()
    os.utime(data, (newest + 20, newest + 20))
    assert stage.stale()


def test_every_stage_of_make_all_is_listed_with_inputs_that_exist():
    names = [s.name for s in stages.STAGES]
    assert {"chapter4", "chapter5", "chapter6", "chapter7", "physics"} <= set(names)
    for s in stages.STAGES:
        assert all(p.exists() for p in s.inputs), s.name


def test_a_failing_stage_does_not_stop_the_others(tmp_path, capsys):
    def run_one(argv):
        (tmp_path / argv[0]).write_text("ran")
        time.sleep(0.05)
        return 2 if argv[0] == "bad" else 0
    todo = [stages.Stage(n, (n,), tmp_path / f"{n}.html", ()) for n in ("a", "bad", "c")]
    codes = stages.run_stages(run_one, todo, slots=2)
    assert codes == {"a": 0, "bad": 2, "c": 0}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "bad", "c"]
    assert "bad FAILED (exit 2)" in capsys.readouterr().out


def test_an_interrupted_all_says_which_stages_finished(tmp_path):
    """One line, from the parent, naming the stages done and those stopped (issue 25)."""
    import signal
    import subprocess
    import sys
    script = f"""
import os, signal, sys, threading, time
from pathlib import Path
from pipeline import stages
from pipeline.runtime import parallel
parallel.install_termination_handlers()
def run_one(argv):
    if argv[0] == "quick":
        return 0
    time.sleep(60)
    return 0
tmp = Path({str(tmp_path)!r})
todo = [stages.Stage(n, (n,), tmp / n, ()) for n in ("quick", "slow", "later")]
def interrupt():
    while not (tmp / "go").exists():
        time.sleep(0.02)
    os.kill(os.getpid(), signal.SIGINT)
threading.Thread(target=interrupt, daemon=True).start()
real_wait = os.wait
def wait():
    pid, status = real_wait()
    (tmp / "go").write_text("")
    return pid, status
os.wait = wait
stages.run_stages(run_one, todo, slots=2)
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60, cwd=stages.ROOT)
    assert proc.returncode == 128 + signal.SIGINT
    lines = [x for x in proc.stderr.splitlines() if x.startswith("interrupted")]
    assert lines == ["interrupted by SIGINT: stages finished: quick (their outputs replaced); "
                     "stopped or not started: slow, later (their earlier outputs untouched)"], \
        proc.stderr
