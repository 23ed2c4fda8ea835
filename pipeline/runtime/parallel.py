"""Run independent pieces of work on this machine's cores, and end them with the run.

``in_parallel`` fans work out to forked worker processes. ``install_termination_handlers``
(called once by the command line) makes SIGINT and SIGTERM end every process of the run:
the workers are terminated, the staging folders of :mod:`pipeline.runtime.outputs` removed, one
line goes to stderr, and the process exits with 128 + the signal number.
"""
from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor

from pipeline.runtime import outputs
from pipeline.runtime.progress import Progress

__all__ = ["in_parallel", "install_termination_handlers"]

PR_SET_PDEATHSIG = 1            # from <linux/prctl.h>
_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_main_pid = None                # the process whose handlers are installed
summary = None                  # () -> what the run has done, for the signal's line
quiet = False                   # a stage of `all`: its parent says what was done


def in_parallel(fn, arg_tuples, what=None):
    """``[fn(*a) for a in arg_tuples]`` on up to 4 forked processes, in order.

    ``what`` names the work for the progress line (:mod:`pipeline.runtime.progress`), if any.
    """
    workers = min(len(arg_tuples), os.cpu_count() or 1, 4)
    bar = Progress(what, len(arg_tuples)) if what and arg_tuples else None
    if workers < 2:
        return [_counted(bar, fn(*a)) for a in arg_tuples]
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                             initializer=_worker_init,
                             initargs=(os.getpid(), _main_pid == os.getpid())) as pool:
        return [_counted(bar, r) for r in pool.map(fn, *zip(*arg_tuples))]


def _counted(bar, result):
    if bar is not None:
        bar.advance()
    return result


def _worker_init(parent_pid, parent_handles_sigint):
    """Start of every worker: undo the parent's handlers and die with the parent.

    Parameters
    ----------
    parent_pid : int
        The process that forked this worker.
    parent_handles_sigint : bool
        The parent has the termination handlers: Ctrl-C reaches the whole process group,
        and the parent ends the workers itself, so a worker ignores SIGINT (else it would
        print a KeyboardInterrupt traceback of its own).
    """
    # forked workers inherit the parent's Python handlers, which must not run here
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if parent_handles_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    if os.getppid() != parent_pid:       # the parent died before prctl took effect
        os._exit(128 + signal.SIGTERM)


def _die_with_parent():
    """Ask Linux to send SIGTERM to this process when its parent dies (even by SIGKILL).

    Elsewhere, or if libc cannot be loaded, this does nothing.
    """
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        pass


def install_termination_handlers():
    """Make SIGINT and SIGTERM end every process of the run and leave no staging folder.

    The handler, in this (main) process: terminates every child process (the workers of
    :func:`in_parallel`, and any other direct child), removes every live staging folder of
    :mod:`pipeline.runtime.outputs`, prints one line to stderr, e.g.
    ``interrupted by SIGTERM: no outputs written; earlier outputs untouched``, and exits
    with 128 + the signal number (130 for SIGINT, 143 for SIGTERM) without a traceback.

    Calling it again, or from a thread other than the main thread, does nothing.
    """
    global _main_pid
    if _main_pid == os.getpid() or threading.current_thread() is not threading.main_thread():
        return
    for signum in _SIGNALS:
        signal.signal(signum, _on_signal)
    _main_pid = os.getpid()


def _on_signal(signum, frame):
    if os.getpid() != _main_pid:
        # a worker forked but not yet through _worker_init: just go
        os._exit(128 + signum)
    if outputs.defer_signal(signum):
        return                          # a swap is under way; raised again once it is done
    for s in _SIGNALS:                  # a second Ctrl-C must not cut the cleanup short
        signal.signal(s, signal.SIG_IGN)
    import logging
    logging.disable(logging.CRITICAL)   # e.g. Dask's: the run's one line is all that is said
    _end_children()
    outputs.remove_live_stages()
    name = signal.Signals(signum).name
    done = outputs.written()
    if summary is not None:
        what = summary()
    elif done:
        what = f"outputs already written in {', '.join(map(str, done))}; nothing else changed"
    else:
        what = "no outputs written; earlier outputs untouched"
    if quiet:
        os._exit(128 + signum)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, RuntimeError):     # closed, or the handler cut a write
            pass
    try:
        os.write(2, f"interrupted by {name}: {what}\n".encode())
    except OSError:
        pass
    # os._exit, not SystemExit: unwinding would join the pool's manager thread and run
    # atexit hooks that wait on the (now dead) workers
    os._exit(128 + signum)


def _end_children(grace=3.0):
    """SIGTERM every child process, wait up to ``grace`` seconds, then SIGKILL the rest.

    A worker may be writing into a staging folder, so it must be gone before the folder is
    removed.
    """
    procs = multiprocessing.active_children()
    pids = {p.pid for p in procs} | _proc_children()
    for pid in pids:
        _kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + grace
    alive = set(pids)
    while alive and time.monotonic() < deadline:
        alive = {pid for pid in alive if not _reaped(pid)}
        if alive:
            time.sleep(0.02)
    for pid in alive:
        _kill(pid, signal.SIGKILL)
        _reaped(pid, block=True)


def _proc_children():
    """Pids of this process's children from ``/proc`` (Linux), e.g. a ``subprocess``."""
    pids = set()
    try:
        tasks = os.listdir(f"/proc/{os.getpid()}/task")
    except OSError:
        return pids
    for tid in tasks:
        try:
            with open(f"/proc/{os.getpid()}/task/{tid}/children") as fh:
                pids.update(int(p) for p in fh.read().split())
        except OSError:
            pass
    return pids


def _kill(pid, signum):
    try:
        os.kill(pid, signum)
    except OSError:
        pass


def _reaped(pid, block=False):
    """Reap ``pid`` if it has exited; ``True`` if it is gone (or was not our child)."""
    try:
        done, _ = os.waitpid(pid, 0 if block else os.WNOHANG)
    except ChildProcessError:
        return True
    return done == pid
