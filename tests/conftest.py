import pipeline  # noqa: F401  (first: it sets one BLAS thread before numpy is imported)

import contextlib
import io
import signal
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.chapter import ROOT
from pipeline.design import closed_loop, lqr_gain, weights
from pipeline.model import load_models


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
    from pipeline import chapter, cli, parallel, progress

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
