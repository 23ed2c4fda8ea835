"""What a user waits for, measured (`make timings`; a script, never a timed test).

Each command runs in its own interpreter; its wall time and its CPU time (user + system of
the command and every process it started, from ``wait4``) are taken, ``--repeats`` times,
the commands interleaved round by round so that load drift on a shared machine falls on
each alike. Reported: median [min–max] per command, and the load average at the start and
the end. Writes reports/timings.md.

Usage: python bench/timings.py [--repeats N] [--all] [--tests]
  --all    also ``python -m pipeline all --force`` (rewrites reports/)
  --tests  also ``python -m pytest -q`` (the whole suite)
"""
import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commands(scratch, with_all, with_tests):
    """``{label: argv}`` of what is timed."""
    py = sys.executable
    cmds = {"`from pipeline import run_study`": [py, "-c", "from pipeline import run_study"],
            "`python -m pipeline chapter6 --out D`": [py, "-m", "pipeline", "chapter6", "--out",
                                                      str(Path(scratch) / "chapter6")],
            "`python -m pipeline study two_points --out D`":
                [py, "-m", "pipeline", "study", "data/studies/two_points.toml", "--out",
                 str(Path(scratch) / "two_points")]}
    if with_all:
        cmds["`python -m pipeline all --force`"] = [py, "-m", "pipeline", "all", "--force"]
    if with_tests:
        cmds["`python -m pytest -q` (the suite)"] = [py, "-m", "pytest", "-q", "-p",
                                                    "no:cacheprovider"]
    return cmds


def run_once(argv):
    """``(wall s, CPU s)`` of one command and its children; raises if it fails."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    if proc.returncode:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}): "
                         f"{err.decode(errors='replace')[-2000:]}")
    return wall, usage.ru_utime + usage.ru_stime


def measure(cmds, repeats):
    """``{label: [(wall, cpu), ...]}``, the commands interleaved round by round."""
    times = {k: [] for k in cmds}
    for _ in range(repeats):
        for label, argv in cmds.items():
            times[label].append(run_once(argv))
    return times


def report(times, repeats, loads):
    def cell(values):
        return f"{statistics.median(values):.2f} [{min(values):.2f}–{max(values):.2f}]"
    lines = [f"Timings on {time.strftime('%Y-%m-%d %H:%M')} — {platform.machine()}, Python "
             f"{platform.python_version()}, {os.cpu_count()} cores, load average "
             f"{loads[0]:.2f} at the start, {loads[1]:.2f} at the end (`make timings`, "
             f"bench/timings.py). {repeats} runs each, interleaved; median [min–max]. CPU: "
             "user + system seconds of the command and its children.", "",
             "| command | wall (s) | CPU (s) |", "|---|---|---|"]
    for label, runs in times.items():
        lines.append(f"| {label} | {cell([w for w, _ in runs])} | {cell([c for _, c in runs])} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="runs per command (median)")
    ap.add_argument("--all", action="store_true", help="also `pipeline all --force`")
    ap.add_argument("--tests", action="store_true", help="also the whole test suite")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="timings-") as scratch:
        cmds = commands(scratch, args.all, args.tests)
        run_once(cmds["`from pipeline import run_study`"])        # warm the disk cache
        times = measure(cmds, args.repeats)
    text = report(times, args.repeats, (load_start, os.getloadavg()[0]))
    out = ROOT / "reports" / "timings.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    sys.exit(main())
