"""Sweep scale on this machine (`make sweep-bench`; a script, never a timed test).

Runs the default sweep (data/sweeps/default.toml) as a plain loop in one process, then on
a Dask LocalCluster of 1 and of 2 worker processes (one thread each), each time without a
cache. The clusters are started and warmed (one task per worker: imports and the compiled
kernels loaded) before the clock starts, so the rates are steady-state; the start-up is
reported apart. Writes reports/sweep_bench.md.
"""
import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"                 # before numpy is imported anywhere

import platform
import sys
import time
from pathlib import Path

import pipeline  # noqa: F401  (sets the thread variables too)
from pipeline.runtime.outputs import write_atomically
from pipeline.sweep.run import run_sweep
from pipeline.sweep.spec import load_sweep, tasks
from pipeline.sweep.task import evaluate_batch, task_spec

ROOT = Path(__file__).resolve().parents[1]


def warm(client, sweep):
    from pipeline.physics.plant import load_plant
    base = load_plant(sweep.plant_file, sweep.plant)
    _, point, inp, pair = tasks(sweep)[0]
    spec = task_spec(sweep, base, point, inp, pair)
    futures = [client.submit(evaluate_batch, [spec], base, pure=False, workers=[w])
               for w in client.scheduler_info()["workers"]]
    client.gather(futures)


def on_cluster(sweep, n):
    from distributed import Client, LocalCluster
    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    client = Client(cluster)
    warm(client, sweep)
    startup = time.perf_counter() - t0
    try:
        table, stats = run_sweep(sweep, client=client, workers=n)
    finally:
        client.close()
        cluster.close()
    return table, stats, startup


def main():
    sweep = load_sweep(ROOT / "data/sweeps/default.toml")
    n = len(tasks(sweep))
    run_sweep(sweep, workers=0)                    # warm this process too
    plain, plain_stats = run_sweep(sweep, workers=0)
    rows = [("plain loop (1 process)", plain_stats["seconds"], 0.0)]
    for w in (1, 2):
        table, stats, startup = on_cluster(sweep, w)
        assert table.equals(plain), "the cluster's table differs from the plain loop's"
        rows.append((f"Dask LocalCluster, {w} worker{'s' * (w > 1)}", stats["seconds"], startup))
    base = rows[0][1]
    one = rows[1][1]
    lines = [f"Sweep benchmark on {time.strftime('%Y-%m-%d')} — {platform.machine()}, Python "
             f"{platform.python_version()}, {os.cpu_count()} cores, load average "
             f"{os.getloadavg()[0]:.2f} at the start (`make sweep-bench`, bench/sweep_benchmark.py)",
             "", f"Default sweep: {n} tasks (6 loads × 4 line reactances × 4 inputs × 1 pair; "
             "linear runs, 2 fault clearing times and 3 critical clearing times each).", "",
             "| configuration | wall time (s) | tasks/s | per task (ms) | speed-up vs 1 worker | "
             "cluster start-up (s) |", "|---|---|---|---|---|---|"]
    for name, seconds, startup in rows:
        lines.append(f"| {name} | {seconds:.2f} | {n / seconds:.1f} | {1e3 * seconds / n:.1f} | "
                     f"{one / seconds:.2f} | {startup:.1f} |")
    rate2 = n / rows[2][1]
    overhead = (rows[1][1] - base) / n * 1e3
    lines += ["", f"Overhead of Dask per task (1 worker against the plain loop): "
              f"{overhead:.1f} ms of {1e3 * base / n:.1f} ms.",
              f"Estimates from the measured rates: 10,000 tasks take "
              f"{10000 / rate2 / 60:.1f} min on this machine (2 workers) and about "
              f"{10000 / (rate2 / 2 * 64) / 60:.2f} min on 64 cores at the same rate per "
              "worker (plus the cluster's start-up; the scheduler sends "
              "batches of up to 8 tasks, so its load stays small)."]
    text = "\n".join(lines) + "\n"
    write_atomically(ROOT / "reports" / "sweep_bench.md", text)
    print(text)


if __name__ == "__main__":
    sys.exit(main())
