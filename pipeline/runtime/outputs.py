"""Write a chapter's outputs atomically: everything goes to a staging folder beside the
target, which replaces the target only when the whole run has succeeded. A failed or
interrupted run leaves the earlier outputs untouched, and no staging folder behind.

Only folders this pipeline wrote are ever replaced, and only by the same kind of run: each
carries a marker file (:data:`MARKER`) naming the command and the input that wrote it (e.g.
``study /home/me/peak.toml``) and every file it wrote. A target is replaced only if it does
not exist, is empty, or carries a marker of the same command and input and holds nothing
but the files that marker lists; anything else (a file, a folder of the user's, of another
command or input, one with a file added since, one holding the run's own input) is refused
with a one-line :class:`~pipeline.errors.OutputError` before any computation starts, and
again right before the swap.

Staging folders are named ``.NAME.stage-PID-xxxx`` beside the target; a run removes the
ones of its target whose process is gone (left by SIGKILL), and :func:`scratch_dir` does the
same for its own prefix in the system's temp folder.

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
           "defer_signal", "writer", "write_marker", "read_marker", "check_target"]

MARKER = ".pipeline-output"
MARKER_TEXT = ("Written by the thesis-replication pipeline (python -m pipeline).\n"
               "The next run of the same command on the same input replaces this folder,\n"
               "if it holds nothing but the files listed here; any other run refuses it.\n")
REPO = Path(__file__).resolve().parents[2]       # older markers are honoured only in here
_writer = ("python", "")        # the writer of an OutputDir made without one


def writer(command, source=""):
    """The ``(command, input)`` that names a run in a marker: its command (``study``,
    ``chapter6``, ``sweep``, …; ``python`` for the API) and input (the study, sweep or
    model file, resolved; ``""`` for none)."""
    return (str(command), str(Path(source).resolve()) if source else "")


def write_marker(folder, writer, files):
    """Write ``folder``'s marker: who wrote it and the files it wrote (relative paths)."""
    command, source = writer
    lines = [MARKER_TEXT, f"command: {command}", f"input: {source or '-'}", "files:",
             *sorted(files)]
    (Path(folder) / MARKER).write_text("\n".join(lines) + "\n", encoding="utf-8")


def read_marker(folder):
    """``(command, input, files)`` of a folder's marker; ``None`` for a marker of an earlier
    version of the pipeline (no command and no list of files)."""
    text = (Path(folder) / MARKER).read_text(encoding="utf-8", errors="replace")
    head, sep, listed = text.partition("\nfiles:\n")
    fields = dict(line.split(": ", 1) for line in head.splitlines() if ": " in line)
    if not sep or "command" not in fields:
        return None
    source = fields.get("input", "-")
    return fields["command"], "" if source == "-" else source, set(listed.split("\n")) - {""}


def _contents(folder):
    """Every file under ``folder`` (relative, ``/``-separated), the marker excepted."""
    out = set()
    for dirpath, dirnames, filenames in os.walk(folder):
        rel = Path(dirpath).relative_to(folder)
        for name in filenames:
            out.add((rel / name).as_posix())
        for name in dirnames:              # an empty folder, or a link to one, counts too
            if os.path.islink(Path(dirpath) / name):
                out.add((rel / name).as_posix())
            elif not os.listdir(Path(dirpath) / name):
                out.add((rel / name).as_posix() + "/")
    out.discard(MARKER)
    return out


def _describe(writer):
    command, source = writer
    return f"`{command} {source}`" if source else f"`{command}`"

_LIVE = {}          # staging folder -> pid of the process that made it
_WRITTEN = []       # targets swapped in by this process
_critical = 0       # > 0 while a stage is being made or swapped in
_deferred = []      # signals that arrived meanwhile (see defer_signal)


def check_target(target, writer=None):
    """Raise :class:`OutputError` unless ``target`` may be replaced by a run's outputs.

    It may be if it does not exist, is an empty folder, or is a folder whose :data:`MARKER`
    names the same command and input as ``writer`` (default: the Python
    API's, ``("python", "")``) and that holds nothing but the files the marker lists. A marker of
    an earlier version of the pipeline (no list) is honoured only inside the repository
    (``reports/``, ``notebooks/reports/``).
    Nothing is changed either way.

    Parameters
    ----------
    target : Path
        The output folder (absolute).
    writer : (str, str), optional
        ``(command, input)`` of the run that would replace it (:func:`writer`).

    Raises
    ------
    OutputError
        One line naming ``target`` and why it is refused.
    """
    target = Path(target)
    writer = tuple(writer or _writer)
    if not target.exists():
        return
    if not target.is_dir():
        raise OutputError(f"{target}: exists and is not a folder; refusing to replace it: "
                          f"choose another --out")
    if writer[1] and Path(writer[1]).is_relative_to(target.resolve()):
        raise OutputError(f"{target}: holds this run's input {writer[1]}; refusing to "
                          f"replace it: choose another --out")
    if (target / MARKER).is_file():
        _check_marked(target, writer)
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


def _check_marked(target, writer):
    try:
        marked = read_marker(target)
        present = _contents(target)
    except OSError as exc:
        raise OutputError(f"{target}: cannot be read ({exc.strerror}); refusing to replace "
                          f"it: choose another --out") from None
    if marked is None:
        if target.resolve().is_relative_to(REPO):
            return                      # reports/, notebooks/reports/, marked by an older version
        raise OutputError(f"{target}: written by an earlier version of the pipeline (its "
                          f"{MARKER} lists no files) outside {REPO}; refusing to replace it: "
                          f"choose another --out or delete the folder")
    command, source, files = marked
    if (command, source) != tuple(writer):
        raise OutputError(f"{target}: written by {_describe((command, source))}, not by this "
                          f"run ({_describe(writer)}); refusing to replace it: choose another "
                          f"--out")
    extra = sorted(present - files)
    if extra:
        raise OutputError(f"{target}: holds {len(extra)} file(s) the pipeline did not write "
                          f"there (e.g. {extra[0]}); refusing to replace it: move them or "
                          f"choose another --out")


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


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:                 # another user's process: alive
        return True
    return True


def remove_stale(folder, prefix, need_marker=False):
    """Remove the folders ``folder/PREFIX<pid>-…`` (or ``PREFIX<pid>``) of processes that no
    longer exist (a run killed by SIGKILL leaves them); returns the paths removed."""
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    uid = os.getuid() if hasattr(os, "getuid") else None
    for name in names:
        if not name.startswith(prefix):
            continue
        pid = name[len(prefix):].split("-", 1)[0]
        path = Path(folder) / name
        try:
            st = path.lstat()
        except OSError:
            continue
        if not pid.isdigit() or int(pid) == os.getpid() or _alive(int(pid)) or \
                not path.is_dir() or path.is_symlink() or \
                (uid is not None and st.st_uid != uid) or \
                (need_marker and not (path / MARKER).is_file()):
            continue
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path)
    return removed


@contextmanager
def scratch_dir(prefix):
    """A temporary folder for the duration of a ``with`` block (e.g. Dask's workers'),
    removed at its end, at exit, and by the SIGINT/SIGTERM handlers like a stage; the
    folders of the same prefix left by killed runs go first."""
    remove_stale(tempfile.gettempdir(), prefix)
    path = Path(tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}-"))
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

    def __init__(self, target, writer=None):
        self.target = Path(target).resolve()
        self.writer = tuple(writer or _writer)      # (command, input) named in the marker
        check_target(self.target, self.writer)
        try:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            name = self.target.name
            remove_stale(self.target.parent, f".{name}.stage-", need_marker=True)
            remove_stale(self.target.parent, f".{name}.old-")
            with _signals_deferred():
                self.stage = Path(tempfile.mkdtemp(prefix=f".{name}.stage-{os.getpid()}-",
                                                   dir=self.target.parent))
                _LIVE[self.stage] = os.getpid()
        except OSError as exc:
            raise OutputError(f"{self.target}: cannot make a staging folder beside it "
                              f"({exc.strerror}): choose another --out") from None
        write_marker(self.stage, self.writer, ())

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
            check_target(self.target, self.writer)      # it may have changed during the run
            write_marker(self.stage, self.writer, _contents(self.stage))
        except (OutputError, OSError):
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
