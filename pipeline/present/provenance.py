"""Where a page came from: commit (and whether the tree was dirty), date, command, Python
and key package versions, machine, and how long the run had taken when the page was
written. Shown at the foot of every HTML page; never written into a CSV table (the tables
stay byte-identical from run to run)."""
from __future__ import annotations

import datetime
import functools
import os
import platform
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

__all__ = ["provenance", "START"]

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("numpy", "scipy", "pandas", "control", "matplotlib", "rerun-sdk", "andes")
START = time.time()          # the run's start (this module is imported early by the pipeline)


def _process_start():
    """Seconds since the epoch at which this process started (Linux), else :data:`START`."""
    try:
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        boot = next(float(line.split()[1]) for line in Path("/proc/stat").read_text()
                    .splitlines() if line.startswith("btime"))
        return min(START, boot + ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError, StopIteration):
        return START


@functools.lru_cache(maxsize=1)
def _git():
    def run(*args):
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    try:
        commit = run("rev-parse", "--short=12", "HEAD")
        dirty = bool(run("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return "unknown", False
    return commit or "unknown", dirty


def _version(name):
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def provenance():
    """``[(label, text)]`` of this run, for a page's foot."""
    commit, dirty = _git()
    argv = sys.argv[1:] if Path(sys.argv[0]).name in ("__main__.py", "-m") else sys.argv
    command = "python -m pipeline " + " ".join(argv) if Path(sys.argv[0]).name == \
        "__main__.py" else " ".join(["python", *sys.argv])
    packages = ", ".join(f"{n} {v}" for n in PACKAGES if (v := _version(n)))
    now = datetime.datetime.now(datetime.timezone.utc)
    return [("commit", commit + (" (working tree dirty: uncommitted changes)" if dirty
                                  else " (clean tree)")),
            ("date", now.strftime("%Y-%m-%d %H:%M UTC")),
            ("command", command),
            ("python", platform.python_version()),
            ("packages", packages),
            ("machine", f"{platform.system()} {platform.release()} {platform.machine()}, "
                        f"{os.cpu_count()} cores"),
            ("duration", f"{time.time() - _process_start():.1f} s of the run when this page "
                         "was written")]
