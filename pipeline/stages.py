"""The whole replication in one process: every out-of-date stage, two at a time.

``python -m pipeline all`` imports the library once, then runs each stage whose report is
older than one of its inputs (the same inputs the Makefile lists for that stage) in a
forked child — two at a time on this machine's cores, the longest first — and the index
last, once the others are done. A stage that fails does not stop the others; the run
then exits non-zero. SIGINT/SIGTERM end every child (each removes its own staging folder)
and the run.
"""
from __future__ import annotations

import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pipeline.runtime import outputs
from pipeline.runtime import parallel
from pipeline.errors import USER_ERRORS

ROOT = Path(__file__).resolve().parents[1]
LIB = tuple(sorted((ROOT / "pipeline").rglob("*.py")))

__all__ = ["Stage", "STAGES", "out_of_date", "run_stages"]


@dataclass(frozen=True)
class Stage:
    """One stage: the command-line words that run it, its report and its inputs."""

    name: str
    argv: tuple
    report: Path
    inputs: tuple

    def stale(self):
        """Whether the report is missing or older than an input (or the library)."""
        if not self.report.exists():
            return True
        made = self.report.stat().st_mtime
        return any(p.stat().st_mtime > made for p in (*self.inputs, *LIB) if p.exists())


def _chapter(name):
    return Stage(name, (name,), ROOT / "reports" / name / "report.html",
                 (ROOT / f"chapters/{name}.py", ROOT / f"data/models/{name}.toml",
                  ROOT / f"data/thesis/{name}.toml", ROOT / "data/thesis/claims.toml"))


CHAPTERS = ("chapter4", "chapter5", "chapter6", "chapter7")
# Longest first, so the two slots finish together (measured: physics ~20 s, chapter6 ~8 s).
STAGES = (
    Stage("physics", ("physics",), ROOT / "reports/physics/report.html",
          (ROOT / "chapters/physics.py", ROOT / "data/physics/plants.toml",
           ROOT / "data/physics/fit_search.toml",
           ROOT / "data/models/chapter4.toml", ROOT / "data/models/chapter6.toml")),
    *(_chapter(c) for c in ("chapter6", "chapter5", "chapter4", "chapter7")),
    Stage("study two_points", ("study", "data/studies/two_points.toml"),
          ROOT / "reports/studies/two_points/report.html",
          (ROOT / "data/studies/two_points.toml",)),
)
INDEX = Stage("index", ("index",), ROOT / "reports/index.html",
              (ROOT / "chapters/index.py",
               *(ROOT / "reports" / c / name for c in CHAPTERS
                 for name in ("report.html", "claims.csv"))))


def out_of_date(stages=STAGES, force=False):
    """The stages to run (all of them with ``force``)."""
    return [s for s in stages if force or s.stale()]


def run_stages(run_one, stages, slots=None):
    """Run ``run_one(stage.argv)`` for each stage in a forked child, ``slots`` at a time.

    Returns ``{stage name: exit code}``. Each child prints its own lines, prefixed by the
    stage name when it starts and ends.
    """
    slots = slots or max(1, min(2, os.cpu_count() or 1))
    pending, running, codes = list(stages), {}, {}
    total, started = len(pending), time.monotonic()

    def summary():                   # the one line SIGINT/SIGTERM prints (parallel._on_signal)
        ok = [n for n, c in codes.items() if c == 0]
        failed = [n for n, c in codes.items() if c]
        parts = [f"stages finished: {', '.join(ok) or 'none'} (their outputs replaced)"]
        if failed:
            parts.append(f"failed: {', '.join(failed)}")
        stopped = [s.name for s in running.values()] + [s.name for s in pending]
        if stopped:
            parts.append(f"stopped or not started: {', '.join(stopped)} (their earlier "
                         f"outputs untouched)")
        return "; ".join(parts)
    previous, parallel.summary = parallel.summary, summary
    try:
        return _run_stages(run_one, pending, running, codes, slots, total, started)
    finally:
        parallel.summary = previous


def _run_stages(run_one, pending, running, codes, slots, total, started):
    while pending or running:
        while pending and len(running) < slots:
            stage = pending.pop(0)
            print(f"[{total - len(pending)}/{total}] {stage.name} …", flush=True)
            running[_fork(run_one, stage)] = stage
        pid, status = os.wait()
        stage = running.pop(pid, None)
        if stage is None:
            continue
        codes[stage.name] = os.waitstatus_to_exitcode(status)
        state = "done" if codes[stage.name] == 0 else f"FAILED (exit {codes[stage.name]})"
        print(f"    {stage.name} {state} at {time.monotonic() - started:.1f} s", flush=True)
    return codes


def _fork(run_one, stage):
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid:
        return pid
    code = 1
    try:
        # The child is the main process of its own stage: its handlers end its workers and
        # remove its staging folders; it dies with the parent.
        parallel._die_with_parent()
        parallel._main_pid = None
        parallel.summary, parallel.quiet = None, True       # the parent says what was done
        outputs._LIVE.clear()
        signal.signal(signal.SIGINT, signal.SIG_IGN)    # the parent's SIGTERM ends it
        parallel.install_termination_handlers()
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        code = run_one(list(stage.argv))
    except USER_ERRORS as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:                                 # a bug: its traceback, then exit 1
        import traceback
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        outputs.remove_live_stages()
        os._exit(code or 0)


def warm_imports():
    """Import what every stage needs, once, before the children fork."""
    import control  # noqa: F401  (python-control: the designs)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401
    import scipy.integrate  # noqa: F401
    import scipy.linalg  # noqa: F401
    import pipeline.physics.nonlinear  # noqa: F401
    import pipeline.present.figures  # noqa: F401
    import pipeline.replication.chapter  # noqa: F401
    import pipeline.study.report  # noqa: F401
    compile_kernels()


def compile_kernels():
    """Run the compiled simulator once on a case that modes, slides and ends on a ray (the
    ch. 4 coordinated loops), so a fresh clone compiles its kernels here, once, not in
    every forked worker at the same time (afterwards numba's cache makes this a few ms)."""
    import numpy as np

    from pipeline.control.design import lqr_gain, place_gain
    from pipeline.io.model_file import load_models
    from pipeline.io.values import read_toml
    from pipeline.control.simulate import simulate_fixed_step, simulate_switched
    from pipeline.control.switching import santarelli_matrix, santarelli_vectors
    m = load_models(ROOT / "data/models/chapter4.toml")["coordinated_pss_deltaE"]
    poles = [float(v) for e in read_toml(ROOT / "data/thesis/chapter4.toml")["vectors"]
             if e["id"] == "4.6/place_poles" for v in e["printed"]]
    A1 = m.A - m.B @ lqr_gain(m.A, m.B, np.eye(4), np.eye(2))[0]
    A2 = m.A - m.B @ place_gain(m.A, m.B, poles)
    M = santarelli_matrix(*santarelli_vectors(A2))
    x0, C = np.array([0.0, 1.0, 0.0, 0.0]), m.output_row("d_omega")
    simulate_switched(A1, A2, M, C, x0, 10.0)
    simulate_fixed_step(A1, A2, M, C, x0, 0.1, 1e-3)
