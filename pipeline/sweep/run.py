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

__all__ = ["run_sweep", "MAX_BATCH", "CONNECT_SECONDS"]

MAX_BATCH = 8                      # tasks per Dask call, at most
CONNECT_SECONDS = 10.0             # wall-clock limit on reaching a --scheduler
SCHEMES = ("tcp", "tls", "ws", "wss", "inproc")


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
        Tasks per Dask call (default: about 4 batches per thread of the cluster, i.e.
        ``workers`` locally or the threads the scheduler reports, at most
        :data:`MAX_BATCH`).
    client : distributed.Client, optional
        Use this client (and leave it open).

    Returns
    -------
    table : pandas.DataFrame
        One row per task in task order: the grid parameters, ``input``, ``pair``, then the
        results of :func:`evaluate`.
    stats : dict
        ``tasks``, ``computed``, ``cached``, ``seconds``, ``tasks_per_second``, ``batch``
        (tasks per Dask call; 0 without Dask).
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
    size = 0
    if todo:
        if workers == 0 and scheduler is None and client is None:
            for k, s in todo:
                results[k] = _store(cache, k, evaluate(s, base))
                report.done(1)
        else:
            size = _on_dask(todo, base, results, cache, scheduler, workers, batch, client,
                            report)
    table = _table(sweep, todo_all, keys, results)
    seconds = time.perf_counter() - started
    return table, {"tasks": len(keys), "computed": len(todo), "cached": len(keys) - len(todo),
                   "seconds": seconds, "batch": size,
                   "tasks_per_second": len(todo) / seconds if todo and seconds else math.nan}


def _on_dask(todo, base, results, cache, scheduler, workers, batch, client, report):
    from pipeline.runtime.outputs import scratch_dir
    if scheduler and client is None:
        address = _check_scheduler(scheduler)          # before Dask is even imported
    with _dask_quiet():
        from distributed import Client, LocalCluster
        import dask
        # Dask's scratch space (the scheduler's, the nannies' and the workers') is ours,
        # and goes with the run: nothing is left under the system's temp folder.
        with scratch_dir("sweep-dask-") as scratch, \
                dask.config.set({"temporary-directory": str(scratch)}):
            own = None
            if client is None:
                if scheduler:
                    own = client = _connect(Client, scheduler, address)
                else:
                    # no dashboard, and the scheduler's HTTP server (health, metrics) on a
                    # free port of 127.0.0.1, not on 8787
                    cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                           processes=True, dashboard_address=None,
                                           scheduler_kwargs={"dashboard_address":
                                                             "127.0.0.1:0"},
                                           local_directory=str(scratch))
                    own = client = Client(cluster)
            threads = workers if own is not None and not scheduler else _threads(client)
            # about 4 batches per thread, at most MAX_BATCH tasks each: few scheduler
            # calls, and an interrupted sweep loses little (the cache is written batch by
            # batch)
            size = batch or max(1, min(MAX_BATCH,
                                       math.ceil(len(todo) / (4 * max(1, threads)))))
            batches = [todo[i:i + size] for i in range(0, len(todo), size)]
            _gather(client, own, base, batches, results, cache, report)
    return size


def _threads(client):
    """Threads of the cluster behind ``client`` (at least 1)."""
    try:
        return max(1, sum(client.nthreads().values()))
    except Exception:                                  # noqa: BLE001  (a client of another kind)
        return 1


class _dask_quiet:
    """Dask's own log lines off while it runs (its problems reach the run as exceptions):
    a signal that ends the run must print only the run's one line. The worker processes
    read ``DASK_LOGGING__DISTRIBUTED`` when they start."""

    def __enter__(self):
        import logging
        self.env = os.environ.get("DASK_LOGGING__DISTRIBUTED")
        os.environ["DASK_LOGGING__DISTRIBUTED"] = "critical"
        self.logger = logging.getLogger("distributed")
        self.level = self.logger.level
        self.logger.setLevel(logging.CRITICAL)
        return self

    def __exit__(self, *exc):
        if self.env is None:
            os.environ.pop("DASK_LOGGING__DISTRIBUTED", None)
        else:
            os.environ["DASK_LOGGING__DISTRIBUTED"] = self.env
        self.logger.setLevel(self.level)
        return False


def _check_scheduler(scheduler):
    """The address of a ``--scheduler`` (checked), and, for ``tcp``, proof that a
    Dask scheduler answers there: its handshake within :data:`CONNECT_SECONDS` (a plain
    HTTP server says nothing; another server's bytes are not Dask's frame header)."""
    import socket
    import struct
    scheme, sep, rest = scheduler.partition("://")
    if not sep:
        scheme, rest = "tcp", scheduler
    if scheme not in SCHEMES:
        raise PipelineError(f"--scheduler {scheduler}: unknown scheme {scheme!r} (give "
                            f"tcp://HOST:PORT; known: {', '.join(SCHEMES)})")
    if scheme == "inproc":                            # a cluster in this very process
        return scheduler
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise PipelineError(f"--scheduler {scheduler}: not an address (give "
                            f"{scheme}://HOST:PORT)")
    if scheme != "tcp":
        return f"{scheme}://{rest}"
    deadline = time.monotonic() + CONNECT_SECONDS
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_SECONDS) as sock:
            head = _recv(sock, 8, deadline)
            if head is None:
                raise PipelineError(f"--scheduler {scheduler}: no Dask scheduler there "
                                    f"(nothing was said within {CONNECT_SECONDS:g} s: a "
                                    "plain HTTP server?)")
            (size,) = struct.unpack("<Q", head)
            if not 0 < size <= 1 << 20 or _recv(sock, size, deadline) is None:
                raise PipelineError(f"--scheduler {scheduler}: no Dask scheduler there (it "
                                    f"answers {head!r}…, not a Dask handshake)")
    except OSError as exc:
        raise PipelineError(f"--scheduler {scheduler}: cannot connect "
                            f"({exc.strerror or type(exc).__name__})") from None
    return f"tcp://{rest}"


def _recv(sock, n, deadline):
    """``n`` bytes from ``sock`` before ``deadline``, or ``None``."""
    import socket
    data = b""
    while len(data) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        sock.settimeout(left)
        try:
            chunk = sock.recv(n - len(data))
        except (socket.timeout, TimeoutError):
            return None
        if not chunk:
            return None
        data += chunk
    return data


def _connect(Client, scheduler, address):
    try:
        return Client(address, timeout=f"{CONNECT_SECONDS:g}s")
    except Exception as exc:                           # noqa: BLE001  (Dask raises many kinds)
        text = str(exc).splitlines()[0] if str(exc) else ""
        raise PipelineError(f"--scheduler {scheduler}: cannot connect "
                            f"({type(exc).__name__}{': ' + text if text else ''})") from None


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
