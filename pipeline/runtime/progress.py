"""Progress of long runs on stderr: a bar that redraws in place on a terminal, plain
lines otherwise (a log, CI). Off unless the command line turns it on (``ENABLED``), so
library calls from a notebook or a test stay quiet.
"""
from __future__ import annotations

import sys
import time

__all__ = ["ENABLED", "Progress", "say", "set_context"]

ENABLED = False     # set by pipeline.cli
CONTEXT = ""        # the run it belongs to, e.g. "chapter6" (prefix of every line)
WIDTH = 24          # characters of the bar
QUIET_FOR = 2.0     # seconds: shorter work shows no progress


def set_context(name):
    """Name the run the following lines belong to."""
    global CONTEXT
    CONTEXT = name


def say(message):
    """One line (when progress is on)."""
    if ENABLED:
        print(f"[{CONTEXT}] {message}" if CONTEXT else message, file=sys.stderr, flush=True)


class Progress:
    """``k of n`` done for one stage of a run.

    On a terminal the line redraws in place; elsewhere it prints at each quarter, so a log
    shows how far a run got without one line per item. Work that is short (done within
    :data:`QUIET_FOR` seconds, or of one item) prints nothing: the stage's own line says it.
    """

    def __init__(self, what, total, stream=None):
        self.what, self.total, self.done = what, total, 0
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.started = time.monotonic()
        self._quarter = 0

    def advance(self, n=1):
        self.done += n
        if not ENABLED:
            return
        elapsed = time.monotonic() - self.started
        if self.total <= 1 or elapsed < QUIET_FOR:
            return
        if self.tty:
            filled = int(WIDTH * self.done / max(self.total, 1))
            prefix = f"[{CONTEXT}] " if CONTEXT else ""
            end = "\n" if self.done >= self.total else ""
            self.stream.write(f"\r{prefix}{self.what} [{'#' * filled}{'.' * (WIDTH - filled)}]"
                              f" {self.done}/{self.total} {elapsed:.1f} s{end}")
            self.stream.flush()
            return
        quarter = 4 * self.done // max(self.total, 1)
        if quarter > self._quarter:
            self._quarter = quarter
            say(f"{self.what}: {self.done}/{self.total} done ({elapsed:.1f} s)")
