"""Write a chapter's outputs atomically: everything goes to a staging folder beside the
target, which replaces the target only when the whole run has succeeded. A failed or
interrupted run leaves the earlier outputs untouched, and no staging folder behind.

Only folders this pipeline wrote are ever replaced: each carries a marker file
(:data:`MARKER`). A folder without it that holds anything, or a file, is refused with an
:class:`~pipeline.errors.OutputError` before any computation starts, and again right before
the swap.

Every staging folder that exists is listed in a registry of this module, so that
:func:`remove_live_stages` can delete them however the run ends: the ``with`` block of
:class:`OutputDir` (success or exception), interpreter exit (``atexit``), and SIGINT/SIGTERM
(the handler of :func:`pipeline.runtime.parallel.install_termination_handlers`).
"""
from __future__ import annotations

import atexit
import os
import shutil
import signal
import tempfile
from contextlib import contextmanager
from pathlib import Path

from pipeline.errors import OutputError

__all__ = ["MARKER", "OutputDir", "write_atomically", "remove_live_stages", "written",
           "defer_signal"]

MARKER = ".pipeline-output"
MARKER_TEXT = ("Written by the thesis-replication pipeline (python -m pipeline).\n"
               "The next run with this folder as --out replaces everything in it.\n")

_LIVE = {}          # staging folder -> pid of the process that made it
_WRITTEN = []       # targets swapped in by this process
_critical = 0       # > 0 while a stage is being made or swapped in
_deferred = []      # signals that arrived meanwhile (see defer_signal)


def check_target(target):
    """Raise :class:`OutputError` unless ``target`` may be replaced by a run's outputs.

    It may be if it does not exist, is an empty folder, or is a folder holding
    :data:`MARKER` (written by this pipeline). Nothing is changed either way.

    Parameters
    ----------
    target : Path
        The output folder (absolute).

    Raises
    ------
    OutputError
        One line naming ``target``: it is a file, or a non-empty folder without the marker.
    """
    if not target.exists():
        return
    if not target.is_dir():
        raise OutputError(f"{target}: exists and is not a folder; refusing to replace it: "
                          f"choose another --out")
    if (target / MARKER).is_file():
        return
    try:
        nonempty = any(target.iterdir())
    except OSError as exc:
        raise OutputError(f"{target}: cannot be read ({exc.strerror}); refusing to replace "
                          f"it: choose another --out") from None
    if nonempty:
        raise OutputError(f"{target}: not written by this pipeline (no {MARKER} marker) and "
                          f"not empty; refusing to replace it: choose another --out or empty "
                          f"the folder")


@contextmanager
def _signals_deferred():
    """Hold SIGINT/SIGTERM cleanup off while the registry and the target's folder change.

    A signal between the two renames of a swap would leave the target moved aside and the
    stage deleted. Blocking the signal in this thread is not enough (another thread may
    take it and the main thread still runs the Python handler), so the handler asks
    :func:`defer_signal` first and the signal is raised again here, once it is safe.
    """
    global _critical
    _critical += 1
    try:
        yield
    finally:
        _critical -= 1
        if not _critical and _deferred:
            signal.raise_signal(_deferred.pop(0))


def defer_signal(signum):
    """Called by a signal handler: ``True`` if a stage is being made or swapped in right now;
    the signal is then raised again when that is done, and the handler should return."""
    if _critical:
        _deferred.append(signum)
        return True
    return False


def remove_live_stages():
    """Delete every staging folder this process made and has not swapped in yet.

    Returns
    -------
    list of Path
        The staging folders removed.
    """
    removed = []
    for stage, pid in list(_LIVE.items()):
        # forked workers inherit the registry; only the process that made a stage owns it
        if pid != os.getpid():
            continue
        shutil.rmtree(stage, ignore_errors=True)
        _LIVE.pop(stage, None)
        removed.append(stage)
    return removed


def written():
    """The output folders this process has replaced so far (in order)."""
    return list(_WRITTEN)


atexit.register(remove_live_stages)


@contextmanager
def scratch_dir(prefix):
    """A temporary folder for the duration of a ``with`` block (e.g. Dask's workers'),
    removed at its end, at exit, and by the SIGINT/SIGTERM handlers like a stage."""
    path = Path(tempfile.mkdtemp(prefix=prefix))
    _LIVE[path] = os.getpid()
    try:
        yield path
    finally:
        _LIVE.pop(path, None)
        shutil.rmtree(path, ignore_errors=True)


class OutputDir:
    """Staging folder for one run; use as a context manager.

    ``path(name)`` gives where to write a file; on a clean exit the staging folder replaces
    ``target`` (old contents removed), on an exception it is deleted.

    Parameters
    ----------
    target : str or Path
        The output folder. Its parent is created if missing.

    Raises
    ------
    OutputError
        ``target`` is a file or a non-empty folder this pipeline did not write (see
        :func:`check_target`); checked here, before any computation, and again at the swap.
    """

    def __init__(self, target):
        self.target = Path(target).resolve()
        check_target(self.target)
        try:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            with _signals_deferred():
                self.stage = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.",
                                                   dir=self.target.parent))
                _LIVE[self.stage] = os.getpid()
        except OSError as exc:
            raise OutputError(f"{self.target}: cannot make a staging folder beside it "
                              f"({exc.strerror}): choose another --out") from None
        (self.stage / MARKER).write_text(MARKER_TEXT, encoding="utf-8")

    def path(self, name):
        p = self.stage / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self._discard()
            return False
        try:
            check_target(self.target)       # it may have changed during the run
        except OutputError:
            self._discard()
            raise
        with _signals_deferred():
            old = None
            if self.target.exists():
                old = self.target.with_name(f".{self.target.name}.old-{os.getpid()}")
                os.replace(self.target, old)
            os.replace(self.stage, self.target)
            _LIVE.pop(self.stage, None)
            _WRITTEN.append(self.target)
            os.chmod(self.target, 0o755)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        return False

    def _discard(self):
        shutil.rmtree(self.stage, ignore_errors=True)
        _LIVE.pop(self.stage, None)


def write_atomically(path, text):
    """Write one text file so that readers see the old or the new file, never half."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)
