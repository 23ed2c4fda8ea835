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
