import pipeline  # noqa: F401  (first: it sets one BLAS thread before numpy is imported)

import contextlib
import io
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.replication.chapter import ROOT
from pipeline.control.design import closed_loop, lqr_gain, weights
from pipeline.io.model_file import load_models


@pytest.fixture(scope="session")
def ch6_models():
    return load_models(ROOT / "data/models/chapter6.toml")


@pytest.fixture(scope="session")
def ch6_loop(ch6_models):
    """Bryson LQR closed loop of one load and input."""
    def make(load, inp):
        m = ch6_models[load]
        B = m.input_column(inp)
        K, _, _ = lqr_gain(m.A, B, *weights("bryson", m.A, B))
        return closed_loop(m.A, B, K)
    return make


E1 = np.array([1.0, 0.0, 0.0, 0.0])
E2 = np.array([0.0, 1.0, 0.0, 0.0])


@pytest.fixture
def cli_in_process(monkeypatch):
    """``python -m pipeline ARGS`` run inside the test process (same code path as the
    command: argument parsing, one-line errors, exit code), without a new interpreter's
    imports. Returns ``(returncode, stdout, stderr)``; the process-wide state the command
    sets (signal handlers, excepthook, options) is restored afterwards."""
    from pipeline.replication import chapter
    from pipeline import cli
    from pipeline.runtime import parallel
    from pipeline.runtime import progress

    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    monkeypatch.setattr(sys, "excepthook", sys.excepthook)
    monkeypatch.setattr(parallel, "_main_pid", parallel._main_pid)
    monkeypatch.setattr(progress, "ENABLED", progress.ENABLED)
    monkeypatch.setattr(chapter, "OPTIONS", chapter.OPTIONS)

    def run(*args):
        out, err = io.StringIO(), io.StringIO()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = cli.main([str(a) for a in args])
        finally:
            for s, h in handlers.items():
                signal.signal(s, h)
        return SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())
    return run


CHAPTERS = ("chapter4", "chapter5", "chapter6", "chapter7")
RERUN = ("chapter5", "chapter6")       # noisy and switched: run twice for determinism
EMPTY_OUT = "chapter7"                 # its --out folder exists, empty, before the run


@pytest.fixture(scope="session")
def chapter_runs(tmp_path_factory):
    """Every chapter, fresh, into ``<tmp>/reports/chapterN`` (and the chapters of
    :data:`RERUN` again, into ``<tmp>/again/``), all at once: the one run of the chapters
    every test of their outputs shares. Returns ``{name: folder}`` with names
    ``chapterN`` and ``chapterN again``.

    The first runs share one interpreter's imports (``tests/run_chapters.py``: a forked
    child per chapter, as ``python -m pipeline all``); each run of :data:`RERUN` again is
    ``python -m pipeline CHAPTER --out`` in a fresh interpreter of its own (another hash
    seed, nothing shared), so the determinism tests compare independent processes.
    """
    base = tmp_path_factory.mktemp("chapters")
    first = {ch: base / "reports" / ch for ch in CHAPTERS}
    again = {f"{ch} again": (ch, base / "again" / ch) for ch in RERUN}
    # chapter7 into an empty folder that exists (which the command must accept:
    # tests/test_safety.py uses this run); the others into folders it creates
    (base / "reports" / EMPTY_OUT).mkdir(parents=True)
    pairs = [f"{ch}={out}" for ch, out in first.items()]
    procs = {"chapters": subprocess.Popen([sys.executable, str(Path(__file__).parent /
                                                               "run_chapters.py"), *pairs],
                                          stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                          text=True, cwd=pipeline_root())}
    procs.update({name: subprocess.Popen([sys.executable, "-m", "pipeline", chapter, "--out",
                                          str(out)], stdout=subprocess.PIPE,
                                         stderr=subprocess.PIPE, text=True,
                                         cwd=pipeline_root())
                  for name, (chapter, out) in again.items()})
    for name, proc in procs.items():
        _, err = proc.communicate()
        assert proc.returncode == 0, f"{name}: {err}"
    return {**first, **{name: out for name, (_, out) in again.items()}}


def pipeline_root():
    from pipeline.replication.chapter import ROOT
    return ROOT
