"""Sweep scale on this machine (`make sweep-bench`; a script, never a timed test).

Runs the default sweep (data/sweeps/default.toml) as a plain loop in one process and on
Dask LocalClusters of 1 and of 2 worker processes (one thread each), each time without a
cache. Both clusters are started and warmed (one task per worker: imports and the compiled
kernels loaded) before the clock starts, so the rates are steady-state; the start-up is
reported apart. The configurations are interleaved: each of ``--repeats`` rounds runs all
three, in a rotated order, so load drift on a shared machine falls on each of them alike.
Reported: the median and the range of the rounds, wall and CPU (the plain loop's thread,
or the workers' own, read from each worker), and the load average at the start and the end.
Writes reports/sweep_bench.md.

Usage: python bench/sweep_benchmark.py [--repeats N]
"""
import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"                 # before numpy is imported anywhere

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import pipeline  # noqa: F401  (sets the thread variables too)
from pipeline.runtime.outputs import write_atomically
from pipeline.sweep.run import run_sweep
from pipeline.sweep.spec import load_sweep, tasks
from pipeline.sweep.task import evaluate_batch, task_spec

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ("plain loop (1 process)", "Dask LocalCluster, 1 worker",
           "Dask LocalCluster, 2 workers")


def _cpu_seconds():
    """CPU (user + system) seconds of the calling process."""
    return time.process_time()


def warm(client, sweep):
    from pipeline.physics.plant import load_plant
    base = load_plant(sweep.plant_file, sweep.plant)
    _, point, inp, pair = tasks(sweep)[0]
    spec = task_spec(sweep, base, point, inp, pair)
    futures = [client.submit(evaluate_batch, [spec], base, pure=False, workers=[w])
               for w in client.scheduler_info()["workers"]]
    client.gather(futures)


def start_cluster(sweep, n):
    """A warmed LocalCluster of ``n`` one-thread workers: ``(cluster, client, start-up s)``."""
    from distributed import Client, LocalCluster
    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    client = Client(cluster)
    warm(client, sweep)
    return cluster, client, time.perf_counter() - t0


def timed(sweep, client, workers):
    """One sweep: ``(table, wall s, CPU s)``; the CPU is the workers' own with a client."""
    def cpu():
        if client is None:
            return time.thread_time()       # the loop runs in this thread; the idle
                                            # clusters' scheduler threads do not count
        return sum(client.run(_cpu_seconds).values())
    c0 = cpu()
    table, stats = run_sweep(sweep, client=client, workers=workers)
    return table, stats["seconds"], cpu() - c0


def run_rounds(sweep, clients, repeats):
    """``{config: [(wall, cpu), ...]}``, the configurations rotated round by round."""
    plain = run_sweep(sweep, workers=0)[0]          # warms this process too
    times = {c: [] for c in CONFIGS}
    for r in range(repeats):
        order = CONFIGS[r % 3:] + CONFIGS[:r % 3]
        for config in order:
            client, workers = clients[config]
            table, wall, cpu = timed(sweep, client, workers)
            assert table.equals(plain), f"{config}: the table differs from the plain loop's"
            times[config].append((wall, cpu))
    return times


def report(times, startups, n, repeats, loads):
    def med(config, k):
        return statistics.median(t[k] for t in times[config])
    one = med(CONFIGS[1], 0)
    lines = [f"Sweep benchmark on {time.strftime('%Y-%m-%d')} — {platform.machine()}, Python "
             f"{platform.python_version()}, {os.cpu_count()} cores, load average "
             f"{loads[0]:.2f} at the start, {loads[1]:.2f} at the end (`make sweep-bench`, "
             "bench/sweep_benchmark.py)", "",
             f"Default sweep: {n} tasks (6 loads × 4 line reactances × 4 inputs × 1 pair; "
             "linear runs, 2 fault clearing times and 3 critical clearing times each). "
             f"{repeats} rounds, the three configurations interleaved (rotated order); "
             "median [min–max] of the rounds. CPU: user + system seconds of what ran the tasks "
             "(the loop's thread; the workers' processes on a cluster).", "",
             "| configuration | wall time (s) | tasks/s | CPU per task (ms) | "
             "speed-up vs 1 worker | cluster start-up (s) |", "|---|---|---|---|---|---|"]
    for config in CONFIGS:
        walls = [t[0] for t in times[config]]
        wall, cpu = med(config, 0), med(config, 1)
        lines.append(f"| {config} | {wall:.2f} [{min(walls):.2f}–{max(walls):.2f}] | "
                     f"{n / wall:.1f} [{n / max(walls):.1f}–{n / min(walls):.1f}] | "
                     f"{1e3 * cpu / n:.1f} | {one / wall:.2f} | {startups[config]:.1f} |")
    base, rate2 = med(CONFIGS[0], 0), n / med(CONFIGS[2], 0)
    lines += ["", f"Overhead of Dask per task (1 worker against the plain loop, medians): "
              f"{(one - base) / n * 1e3:.1f} ms of {1e3 * base / n:.1f} ms.",
              f"Estimates from the measured rates: 10,000 tasks take "
              f"{10000 / rate2 / 60:.1f} min on this machine (2 workers) and about "
              f"{10000 / (rate2 / 2 * 64) / 60:.2f} min on 64 cores at the same rate per "
              "worker (plus the cluster's start-up)."]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="interleaved rounds (median)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    sweep = load_sweep(ROOT / "data/sweeps/default.toml")
    load_start = os.getloadavg()[0]
    started = {w: start_cluster(sweep, w) for w in (1, 2)}
    clients = {CONFIGS[0]: (None, 0), CONFIGS[1]: (started[1][1], 1),
               CONFIGS[2]: (started[2][1], 2)}
    startups = {CONFIGS[0]: 0.0, CONFIGS[1]: started[1][2], CONFIGS[2]: started[2][2]}
    try:
        times = run_rounds(sweep, clients, args.repeats)
    finally:
        for cluster, client, _ in started.values():
            client.close()
            cluster.close()
    text = report(times, startups, len(tasks(sweep)), args.repeats,
                  (load_start, os.getloadavg()[0]))
    write_atomically(ROOT / "reports" / "sweep_bench.md", text)
    print(text)


if __name__ == "__main__":
    sys.exit(main())
