"""Bad input: a one-line error naming file and key, exit code 2, earlier outputs untouched."""
import subprocess
import sys

import pytest

from pipeline.replication.chapter import ROOT
from pipeline.replication.compare import parse_printed, row
from pipeline.control.metrics import peak_overshoot, settling_time
from pipeline.errors import DataError
from pipeline.io.model_file import load_models
from pipeline.runtime.outputs import MARKER

GOOD = (ROOT / "data/models/chapter6.toml").read_text()


def write(tmp_path, text):
    p = tmp_path / "model.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("edit, key, problem", [
    (lambda s: s.replace("[0.0, 377.0, 0.0, 0.0],\n  [-0.0232", "[0.0, 377.0, 0.0],\n  [-0.0232", 1),
     "models.light.A", "rows have different lengths"),
    (lambda s: s.replace("-0.0575", "nan", 1), "models.light.A[1][2]", "not finite"),
    (lambda s: s.replace("-0.0575", '"x"', 1), "models.light.A[1][2]", "not a number"),
    (lambda s: s.replace('inputs = ["mB", "deltaB", "mE", "deltaE"]',
                         'inputs = ["mB", "deltaB", "mE", "mB"]', 1),
     "models.light.inputs", "names must be unique"),
    (lambda s: s.replace("location = \"Ch. 6, §6.2, item 1", "location = 5 #", 1),
     "models.light.location", "must be a string"),
    (lambda s: s.replace("schema = 1", "schema = 7", 1), "schema", "unsupported"),
    (lambda s: s + "\n[oops", "", "not valid TOML"),
])
def test_bad_model_file_names_file_and_key(tmp_path, edit, key, problem):
    p = write(tmp_path, edit(GOOD))
    with pytest.raises(DataError) as err:
        load_models(p)
    msg = str(err.value)
    assert str(p) in msg and problem in msg and "\n" not in msg
    if key:
        assert f": {key}: " in msg


def test_cli_bad_model_exits_2_and_keeps_earlier_outputs(tmp_path, cli_in_process):
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text("an earlier run of the pipeline wrote this folder")
    (out / "earlier.txt").write_text("keep me")
    bad = write(tmp_path, GOOD.replace("-0.0575", "inf", 1))
    proc = cli_in_process("chapter6", "--model", bad, "--out", out)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "models.light.A[1][2]" in lines[0]
    assert (out / "earlier.txt").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.toml", "out"]  # no stage left


def test_cli_model_missing_a_load(tmp_path, cli_in_process):
    text = GOOD[:GOOD.index("[models.heavy]")]
    proc = cli_in_process("chapter6", "--model", write(tmp_path, text), "--out", tmp_path / "o")
    assert proc.returncode == 2 and "models.heavy: missing" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_tolerance_is_half_a_unit_of_the_last_printed_digit():
    assert parse_printed("-0.0000") == (0.0, 0.5e-4)
    assert parse_printed("24")[1] == 0.5
    assert row("a", "", "", "0.20", 0.2049)["verdict"] == "reproduced"
    assert row("a", "", "", "0.20", 0.2051)["verdict"] == "differs"
    assert row("a", "", "", "0.20", 0.2051, erratum="evidence")["verdict"] == "erratum"
    assert row("a", "", "", "1.9486", 194863.6, factor=1e5)["verdict"] == "reproduced"
    assert row("a", "", "", None, 1.0)["verdict"] == "not-printed"


def test_metrics_on_known_signals():
    import numpy as np
    t = np.linspace(0, 20, 200001)
    y = np.exp(-t)                             # monotone from 1: no overshoot
    assert peak_overshoot(t, y) == 0.0
    assert settling_time(t, y, 0.02) == pytest.approx(np.log(50), abs=1e-6)
    y = np.exp(-0.5 * t) * np.cos(2 * t)       # first undershoot near t = pi/2
    assert peak_overshoot(t, y) == pytest.approx(y[(t > 1) & (t < 2)].min(), abs=1e-9)
    assert peak_overshoot(t, y) < 0
    assert settling_time(t, np.ones_like(t), 0.02) == float("inf")


def test_cli_chapter_model_without_a_needed_input_names_it(tmp_path, cli_in_process):
    """Input names are free in a model file; a chapter that needs deltaE says so."""
    bad = write(tmp_path, GOOD.replace('inputs = ["mB", "deltaB", "mE", "deltaE"]',
                                       'inputs = ["mB", "deltaB", "mE", "dE"]', 1))
    proc = cli_in_process("chapter6", "--model", bad, "--out", tmp_path / "o")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0]
    assert "models.light.inputs" in lines[0] and "'deltaE'" in lines[0]
    assert not (tmp_path / "o").exists()


# -- issue 25: numba's cache when its usual folders are not writable --------------------------

def test_the_kernels_cache_falls_back_when_numbas_folders_are_not_writable(tmp_path,
                                                                           monkeypatch, capsys):
    import os
    from numba.core import config
    from pipeline.runtime import jit_cache
    blocker = tmp_path / "a file"                   # nothing can be made under a file
    blocker.write_text("")
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker / "cache"))
    monkeypatch.setattr(config, "CACHE_DIR", config.CACHE_DIR)
    monkeypatch.setattr(jit_cache, "_said", set())
    monkeypatch.setattr(jit_cache.tempfile, "gettempdir", lambda: str(tmp_path))
    assert jit_cache.ensure_cache(blocker / "kernel.py")         # read-only install, no home
    fallback = tmp_path / f"numba-cache-{os.getuid()}"
    assert os.environ["NUMBA_CACHE_DIR"] == str(fallback) == config.CACHE_DIR
    assert capsys.readouterr().err == (f"note: numba's cache goes to {fallback} (its usual "
                                       "folders are not writable)\n")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(blocker / "given"))   # and no temp folder either
    monkeypatch.setattr(jit_cache.tempfile, "gettempdir", lambda: str(blocker))
    assert not jit_cache.ensure_cache(blocker / "kernel.py")
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not cached" in err


def test_a_module_whose_folder_is_writable_keeps_numbas_own_cache(tmp_path, monkeypatch):
    from pipeline.runtime import jit_cache
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert jit_cache.ensure_cache(tmp_path / "kernel.py")
    assert "NUMBA_CACHE_DIR" not in __import__("os").environ
