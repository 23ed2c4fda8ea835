"""Where numba caches the compiled kernels, when the default places are not writable.

numba's ``cache=True`` writes beside the module (``__pycache__``) or, failing that, into the
user's cache folder (``$XDG_CACHE_HOME/numba`` or ``~/.cache/numba``); when neither is
writable (a read-only install run by another user, a cluster worker without a home) every
decorated function fails at import with "no locator available". :func:`ensure_cache`
checks first and, if needed, points numba at a per-user folder under the system's temp
folder (``NUMBA_CACHE_DIR``), or, if even that is not writable, tells the kernels to
compile without a cache; either way one line on stderr says so, once per process.
"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

__all__ = ["ensure_cache"]

_said = set()


def _writable(folder):
    try:
        os.makedirs(folder, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
        return True
    except OSError:
        return False


def _user_cache():
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "numba"


def ensure_cache(module_file):
    """``True`` if numba can cache the kernels of ``module_file`` (perhaps in a fallback
    folder, named in one line on stderr); ``False``: compile them without a cache."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        if _writable(given):
            return True
    elif _writable(Path(module_file).parent / "__pycache__") or _writable(_user_cache()):
        return True
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    fallback = Path(tempfile.gettempdir()) / f"numba-cache-{uid}"
    if _writable(fallback):
        os.environ["NUMBA_CACHE_DIR"] = str(fallback)
        if "numba" in sys.modules:                 # numba read its config at import
            from numba.core import config
            config.CACHE_DIR = str(fallback)
        _say(f"note: numba's cache goes to {fallback} (its usual folders are not writable)")
        return True
    _say("note: the compiled kernels are not cached (no writable folder for numba's cache): "
         "each run compiles them again")
    return False


def _say(line):
    if line not in _said:
        _said.add(line)
        print(line, file=sys.stderr, flush=True)
