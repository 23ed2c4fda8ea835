"""Running a sweep: :func:`run_sweep` sends the tasks of a :class:`~pipeline.sweep.spec.Sweep`
(each one :func:`pipeline.sweep.task.evaluate`) in batches to a Dask cluster (a
``LocalCluster`` on this machine's cores by default, or an existing scheduler), caches each
finished task by a hash of its inputs (an interrupted sweep resumes where it stopped), and
returns one table with every input parameter as a column, in task order: the same table
whatever the number of workers.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path

import pandas as pd

from pipeline.errors import PipelineError
from pipeline.sweep.spec import tasks
from pipeline.sweep.task import evaluate, evaluate_batch, task_key, task_spec

__all__ = ["run_sweep", "MAX_BATCH"]

MAX_BATCH = 8                      # tasks per Dask call, at most


def run_sweep(sweep, scheduler=None, workers=2, cache=None, progress=False, batch=None,
              client=None):
    """Run every task of ``sweep``; returns ``(table, stats)``.

    Parameters
    ----------
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``); default: a
        ``LocalCluster`` of ``workers`` processes (one thread each) on this machine.
    workers : int
        Worker processes of the local cluster; 0 runs a plain loop in this process.
    cache : str or Path, optional
        Folder of finished tasks (one JSON file per task, named by :func:`task_key`):
        tasks found there are not run again.
    progress : bool
        One progress line (tasks done, rate, time left) on stderr as batches finish.
    batch : int, optional
        Tasks per Dask call (default: about 4 batches per worker, at most
        :data:`MAX_BATCH`).
    client : distributed.Client, optional
        Use this client (and leave it open).

    Returns
    -------
    table : pandas.DataFrame
        One row per task in task order: the grid parameters, ``input``, ``pair``, then the
        results of :func:`evaluate`.
    stats : dict
        ``tasks``, ``computed``, ``cached``, ``seconds``, ``tasks_per_second``.
    """
    from pipeline.physics.plant import load_plant
    started = time.perf_counter()
    base = load_plant(sweep.plant_file, sweep.plant)
    todo_all = tasks(sweep)
    specs = [task_spec(sweep, base, point, inp, pair) for _, point, inp, pair in todo_all]
    keys = [task_key(s) for s in specs]
    cache = Path(cache) if cache else None
    results = {}
    if cache:
        cache.mkdir(parents=True, exist_ok=True)
        for k in keys:
            f = cache / f"{k}.json"
            if f.exists():
                results[k] = json.loads(f.read_text())
    todo = list({k: s for k, s in zip(keys, specs) if k not in results}.items())
    report = _Progress(len(todo), progress)
    if todo:
        if workers == 0 and scheduler is None and client is None:
            for k, s in todo:
                results[k] = _store(cache, k, evaluate(s, base))
                report.done(1)
        else:
            _on_dask(todo, base, results, cache, scheduler, workers, batch, client, report)
    table = _table(sweep, todo_all, keys, results)
    seconds = time.perf_counter() - started
    return table, {"tasks": len(keys), "computed": len(todo), "cached": len(keys) - len(todo),
                   "seconds": seconds,
                   "tasks_per_second": len(todo) / seconds if todo and seconds else math.nan}


def _on_dask(todo, base, results, cache, scheduler, workers, batch, client, report):
    from distributed import Client, LocalCluster
    from pipeline.runtime.outputs import scratch_dir
    # about 4 batches per worker, at most MAX_BATCH tasks each: few scheduler calls, and
    # an interrupted sweep loses little (the cache is written batch by batch)
    size = batch or max(1, min(MAX_BATCH, math.ceil(len(todo) / (4 * max(1, workers)))))
    batches = [todo[i:i + size] for i in range(0, len(todo), size)]
    import dask
    # Dask's scratch space (the scheduler's, the nannies' and the workers') is ours, and
    # goes with the run: nothing is left under the system's temp folder.
    with scratch_dir("sweep-dask-") as scratch, \
            dask.config.set({"temporary-directory": str(scratch)}):
        own = None
        if client is None:
            if scheduler:
                try:
                    own = client = Client(scheduler, timeout="10s")
                except (OSError, TimeoutError) as exc:
                    raise PipelineError(f"--scheduler {scheduler}: cannot connect "
                                        f"({type(exc).__name__}: {exc})") from None
            else:
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                       processes=True, dashboard_address=None,
                                       local_directory=str(scratch))
                own = client = Client(cluster)
        _gather(client, own, base, batches, results, cache, report)


def _gather(client, own, base, batches, results, cache, report):
    """Send the batches, store each result as it comes, close what we opened."""
    from distributed import as_completed
    try:
        base_future = client.scatter(base, broadcast=True)
        futures = {client.submit(evaluate_batch, [s for _, s in b], base_future, pure=False): b
                   for b in batches}
        for future in as_completed(futures):
            for (k, _), row in zip(futures[future], future.result()):
                results[k] = _store(cache, k, row)
            report.done(len(futures[future]))
    finally:
        if own is not None:
            cluster = getattr(own, "cluster", None)
            own.close()
            if cluster is not None:
                cluster.close()


def _store(cache, key, row):
    if cache:
        tmp = cache / f".{key}.{os.getpid()}.tmp"
        tmp.write_text(json.dumps(row))
        os.replace(tmp, cache / f"{key}.json")
    return row


def _table(sweep, todo_all, keys, results):
    rows = []
    for (index, point, inp, pair), k in zip(todo_all, keys):
        rows.append({"task": index, **dict(point), "input": inp, "pair": pair.name,
                     **results[k]})
    return pd.DataFrame(rows)


class _Progress:
    def __init__(self, total, on):
        self.total, self.on, self.count, self.t0 = total, on and total > 0, 0, time.perf_counter()
        self.next = 0

    def done(self, n):
        self.count += n
        if not self.on:
            return
        rate = self.count / max(time.perf_counter() - self.t0, 1e-9)
        left = (self.total - self.count) / rate if rate else math.inf
        line = f"[sweep] {self.count}/{self.total} tasks, {rate:.1f} tasks/s, {left:.0f} s left"
        if sys.stderr.isatty():            # one line, redrawn
            end = "\n" if self.count >= self.total else ""
            print("\r" + line, end=end, file=sys.stderr, flush=True)
        elif self.count >= self.total or self.count >= self.next:   # a log: every ~10 %
            self.next = self.count + max(1, self.total // 10)
            print(line, file=sys.stderr, flush=True)
