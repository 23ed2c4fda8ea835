"""Open rerun recordings in the rerun web viewer (headless Chromium) and check what a user
would see, and check each recording's default blueprint as stored in the file.

For each ``.rrd``:

* **blueprints, from the file** (``rerun.chunk.RrdReader``): there is a default
  blueprint (one per application: a file holds one recording per run, each kind of run
  with its blueprint); every text-document view's origin holds exactly one text document
  in every recording (the viewer refuses more: "Can only show one text document at a
  time"); every view title is short and not an entity path; every view's origin holds
  data.
* **viewer**: ``rerun --serve-web`` serves the file on loopback ports, Chromium loads the
  web viewer, and screenshots are taken over the DevTools protocol every few seconds
  until the recording is on screen (the wasm viewer needs 10–60 s here, more under load).
  The last screenshot must show the recording — not blank, not rerun's welcome page, not
  still loading — with plotted curves (coloured pixels) and no error banner (rerun draws
  view errors on a pink band with a red icon). It is kept in ``reports/screenshots``.
* **time to appear**: from the viewer's "App started." on its console (its wasm bundle's
  own 5–20 s are not the recording's) to the first screenshot that shows the recording:
  above ``--limit`` (default 5 s) fails. Screenshots are about a second apart (each is
  rendered in software); the load average is printed with the times, as it slows both.

Exit code 1 on any failure (one line per problem). Loopback only; stops what it started.

Usage: python tests/rerun_check.py [--timeout S] [--limit S] [--shots DIR] FILE.rrd [...]
"""
from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.request
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MAX_TITLE = 80                   # characters a view title may have (a wide view's)
WINDOW = (1600, 900)
POLL = 0.25                      # s between screenshots (one takes about 1 s itself)
APPEAR_LIMIT = 5.0               # s from the viewer's start to the recording on screen
APP_STARTED = "App started."     # what the web viewer logs once its wasm bundle runs
WELCOME_BLUE = (24, 106, 221)    # the selected "Welcome to rerun" entry of the welcome page
ERROR_BAND = (253, 230, 238)     # the pink band under a view's error message
ERROR_ICON = (236, 0, 79)        # its red icon
CHROME_FLAGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader", "--hide-scrollbars", "--no-first-run",
                "--disable-background-networking", "--disable-component-update",
                "--disable-sync"]


# -- the blueprint stored in the file ------------------------------------------------------
def check_blueprint(path):
    """The views of the default blueprints of ``path`` (one per application, i.e. kind of
    run) and their problems (a list of lines)."""
    from rerun.chunk import RrdReader
    reader = RrdReader(str(path))
    if not reader.blueprints():
        return [], [f"{path}: no default blueprint"]
    problems, views = [], []
    for blueprint in reader.blueprints():
        recordings = [recording_contents(reader, store) for store in reader.recordings()
                      if store.application_id == blueprint.application_id]
        if not recordings:
            problems.append(f"{path}: blueprint of {blueprint.application_id} has no "
                            "recording")
        for view in blueprint_views(reader, blueprint):
            views.append(view)
            problems += view_problems(path, view, recordings)
    return views, problems


def recording_contents(reader, store):
    """``(entities, text documents)`` of one recording."""
    entities, documents = set(), set()
    for chunk in reader.stream(store=store).to_chunks():
        entities.add(chunk.entity_path)
        if any(name.startswith("TextDocument:") for name in chunk.to_record_batch().schema.names):
            documents.add(chunk.entity_path)
    return entities, documents


def view_problems(path, view, recordings):
    """A view's problems: a text view's origin must hold exactly one document in every
    recording (the viewer shows one), another view's origin data in some recording, and
    the title must be short and not an entity path."""
    title, origin, kind = view["name"], view["origin"], view["kind"]
    problems = []
    for entities, documents in recordings:
        under = {e for e in entities if e == origin or e.startswith(origin.rstrip("/") + "/")}
        docs = documents & under
        if kind == "TextDocument" and len(docs) != 1:
            problems.append(f"{path}: text view {title!r} at {origin} holds {len(docs)} "
                            "documents (the viewer shows exactly one)")
            break
    if kind != "TextDocument" and not any(
            e == origin or e.startswith(origin.rstrip("/") + "/")
            for entities, _ in recordings for e in entities):
        problems.append(f"{path}: view {title!r} shows {origin}, which holds no data")
    if not title or title.startswith("/") or len(title) > MAX_TITLE:
        problems.append(f"{path}: view title {title!r} is empty, an entity path or longer "
                        f"than {MAX_TITLE} characters")
    return problems


def blueprint_views(reader, store=None):
    """``[{"name", "origin", "kind"}]`` of every view of a default blueprint (the first
    when ``store`` is not given)."""
    views = []
    for chunk in reader.stream(store=store or reader.blueprints()[0]).to_chunks():
        row = chunk.to_record_batch().to_pydict()
        if "ViewBlueprint:class_identifier" not in row:
            continue
        views.append({"name": _first(row, "ViewBlueprint:display_name") or "",
                      "origin": _first(row, "ViewBlueprint:space_origin") or "/",
                      "kind": _first(row, "ViewBlueprint:class_identifier")})
    return views


def _first(row, column):
    """The first value of a one-row blueprint column (a list per row), or None."""
    cells = row.get(column) or [None]
    return cells[0][0] if cells[0] else None


# -- what the viewer shows -----------------------------------------------------------------
def pixels(png):
    from PIL import Image
    import io
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def classify(png):
    """``"blank"``, ``"welcome"``, ``"error"``, ``"loading"`` or ``"loaded"``."""
    rgb = pixels(png)
    if rgb.std() < 3:
        return "blank"
    near = lambda colour, tol: int((np.abs(rgb - colour).max(axis=2) <= tol).sum())
    if near(ERROR_BAND, 2) > 300 and near(ERROR_ICON, 12) > 30:
        return "error"
    mx, mn = rgb.max(axis=2), rgb.min(axis=2)
    coloured = ((mx - mn) > 60).mean()          # plotted curves, lanes: saturated pixels
    text = (mx < 80).mean()                     # a text document: dark glyphs
    white = (mn >= 254).mean()                  # the views' background
    if white > 0.3 and (coloured > 0.002 or text > 0.005):
        return "loaded"
    # the welcome page: its selected entry is blue, as a selected recording's is
    return "welcome" if near(WELCOME_BLUE, 2) > 1000 else "loading"


@dataclass
class Viewing:
    """What the viewer showed: the state of the last screenshot, and seconds from the web
    viewer's start (its console's "App started.") to the first screenshot showing the
    recording (``appeared``) and to the first of two identical ones (``settled``); None
    when it never did. ``step``: the longest wait between two screenshots (how finely
    ``appeared`` is known); ``busy``: the page's main-thread time (DevTools
    ``TaskDuration``) from the first screenshot after the start to the one that showed
    the recording, a figure that depends less on the machine's load."""

    state: str
    appeared: float | None = None
    settled: float | None = None
    step: float = 0.0
    busy: float | None = None      # s the page's main thread worked from start to appearing


def render(path, shot, timeout):
    """Serve ``path``, open it in Chromium, poll screenshots until the recording shows;
    returns the :class:`Viewing` (the last screenshot is written to ``shot``)."""
    rerun, chrome = rerun_executable(), chromium()
    web, grpc, debug = free_port(), free_port(), free_port()
    started = []
    with tempfile.TemporaryDirectory() as tmp:
        try:
            started.append(subprocess.Popen(
                [rerun, "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web),
                 "--port", str(grpc), str(path)], stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL, start_new_session=True))
            wait_for_port(web)
            url = (f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}"
                   "%2Fproxy")
            # a blank page first: the viewer is opened once the console is listened to
            started.append(subprocess.Popen(
                [chrome, *CHROME_FLAGS, f"--user-data-dir={tmp}/chrome",
                 f"--window-size={WINDOW[0]},{WINDOW[1]}", f"--remote-debugging-port={debug}",
                 "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                start_new_session=True))
            wait_for_port(debug)
            return poll(debug, url, shot, timeout)
        finally:
            for proc in reversed(started):      # each tool runs in its own process group
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
                proc.wait(timeout=30)


def poll(port, url, shot, timeout):
    """Open ``url`` in the page, then screenshots every :data:`POLL` s; done at an error,
    when two screenshots in a row are "loaded" and the same (the data has arrived and the
    views have settled), or after ``timeout`` s. The clock of :class:`Viewing` starts
    at the viewer's "App started." (its wasm bundle's 5–20 s are not the recording's)."""
    deadline = time.monotonic() + timeout
    pages = []
    while not pages and time.monotonic() < deadline:
        try:
            pages = [p for p in json.load(urllib.request.urlopen(
                f"http://127.0.0.1:{port}/json", timeout=10)) if p["type"] == "page"]
        except OSError:
            time.sleep(1)
    if not pages:
        return Viewing("no page")
    page = DevTools(WebSocket(pages[0]["webSocketDebuggerUrl"]))
    page.call("Runtime.enable")
    page.call("Performance.enable")
    page.call("Page.navigate", url=url)
    seen, previous, last, busy0 = Viewing("loading"), None, time.monotonic(), None
    while time.monotonic() < deadline:
        time.sleep(POLL)
        shot_data = page.call("Page.captureScreenshot", format="png").get("data")
        if shot_data is None:           # the page was busy or navigating: try again
            continue
        png = base64.b64decode(shot_data)
        now = time.monotonic()
        seen.step, last = max(seen.step, now - last), now
        shot.write_bytes(png)
        seen.state = classify(png)
        since = now - (page.app_started or now)
        busy = page.busy() if page.app_started else None
        busy0 = busy if busy0 is None else busy0
        if seen.state == "loaded" and seen.appeared is None and page.app_started:
            seen.appeared, seen.busy = since, busy - busy0
        if seen.state == "error":
            break
        if seen.state == "loaded" and previous is not None and \
                np.abs(pixels(png) - previous).mean() < 0.5:
            seen.settled = since
            break
        previous = pixels(png) if seen.state == "loaded" else None
    page.close()
    return seen


class DevTools:
    """Calls over the DevTools protocol; notes when the viewer logs "App started."."""

    def __init__(self, ws):
        self.ws, self.n, self.app_started = ws, 0, None

    def call(self, method, **params):
        """Send ``method`` and return its result (console messages read meanwhile)."""
        self.n += 1
        self.ws.send(json.dumps({"id": self.n, "method": method, "params": params}))
        while True:
            reply = json.loads(self.ws.recv())
            if reply.get("id") == self.n:
                return reply.get("result", {})
            if reply.get("method") == "Runtime.consoleAPICalled" and self.app_started is None \
                    and any(a.get("value") == APP_STARTED for a in reply["params"]["args"]):
                self.app_started = time.monotonic()

    def busy(self):
        """Seconds the page's main thread has run tasks so far."""
        metrics = self.call("Performance.getMetrics").get("metrics", [])
        return next((m["value"] for m in metrics if m["name"] == "TaskDuration"), 0.0)

    def close(self):
        self.ws.close()


class WebSocket:
    """Just enough of RFC 6455 for the DevTools protocol: text frames, client masking."""

    def __init__(self, url):
        host_port, path = url.split("//", 1)[1].split("/", 1)
        host, port = host_port.split(":")
        self.sock = socket.create_connection((host, int(port)), timeout=120)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET /{path} HTTP/1.1\r\nHost: {host_port}\r\nUpgrade: websocket"
                           f"\r\nConnection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                           "Sec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            head += self.sock.recv(1)
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise RuntimeError(head.decode(errors="replace"))

    def _read(self, n):
        buf = b""
        while len(buf) < n:
            chunk = self.sock.recv(n - len(buf))
            if not chunk:
                raise ConnectionError("DevTools connection closed")
            buf += chunk
        return buf

    def send(self, text):
        data, mask = text.encode(), os.urandom(4)
        n = len(data)
        size = bytes([0x80 | n]) if n < 126 else (
            bytes([0x80 | 126]) + struct.pack(">H", n) if n < 65536 else
            bytes([0x80 | 127]) + struct.pack(">Q", n))
        self.sock.sendall(bytes([0x81]) + size + mask +
                          bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def recv(self):
        message = b""
        while True:
            b0, b1 = self._read(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._read(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._read(8))[0]
            message += self._read(n)
            if b0 & 0x80:
                return message.decode()

    def close(self):
        self.sock.close()


def rerun_executable():
    exe = os.environ.get("RERUN") or str(Path(sys.executable).with_name("rerun"))
    if Path(exe).exists():
        return exe
    exe = shutil.which("rerun")
    if not exe:
        sys.exit("rerun-check: no rerun viewer (pip install rerun-sdk, or set RERUN=)")
    return exe


def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    sys.exit("rerun-check: no chromium on PATH (Debian: apt-get install chromium)")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for_port(port, seconds=60):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            time.sleep(0.2)
    raise RuntimeError(f"nothing listens on 127.0.0.1:{port} after {seconds} s")


def _options(argv):
    """``(timeout, limit, shots folder, files)`` from the command line."""
    options = {"--timeout": 240.0, "--limit": APPEAR_LIMIT, "--shots": "reports/screenshots"}
    while argv[:1] and argv[0] in options:
        options[argv[0]] = type(options[argv[0]])(argv[1])
        argv = argv[2:]
    if not argv:
        sys.exit(__doc__.rsplit("Usage: ", 1)[1])
    return options["--timeout"], options["--limit"], Path(options["--shots"]), argv


def check_viewer(path, shot, timeout, limit):
    """Open ``path`` in the web viewer: the line to print and the problems found."""
    t0 = time.monotonic()
    seen = render(path, shot, timeout)
    found = []
    if seen.state != "loaded":
        found.append(f"{path}: the viewer shows {seen.state!r} after "
                     f"{time.monotonic() - t0:.0f} s (screenshot {shot})")
    elif seen.appeared is None or seen.appeared > limit:
        when = "never seen" if seen.appeared is None else f"{seen.appeared:.1f} s"
        found.append(f"{path}: the recording appeared {when} after the viewer started "
                     f"(limit {limit:g} s; screenshot {shot})")
    fmt = lambda v: "-" if v is None else f"{v:.1f} s"
    return (f"{path}: viewer {seen.state}, appeared {fmt(seen.appeared)} (page busy "
            f"{fmt(seen.busy)}) and settled {fmt(seen.settled)} after the viewer started "
            f"(screenshots at most {seen.step:.1f} s apart; load {os.getloadavg()[0]:.1f}), "
            f"screenshot {shot}"), found


def main(argv):
    timeout, limit, shots, files = _options(argv)
    shots.mkdir(parents=True, exist_ok=True)
    problems = []
    for path in map(Path, files):
        if not path.is_file():
            problems.append(f"{path}: no such recording")
            continue
        views, found = check_blueprint(path)
        line, seen = check_viewer(path, shots / f"{path.stem}-rerun.png", timeout, limit)
        print(f"{line} ({len(views)} views)", flush=True)
        problems += found + seen
    for p in problems:
        print(p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
