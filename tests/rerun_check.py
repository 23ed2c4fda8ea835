"""Open rerun recordings in the rerun web viewer (headless Chromium) and check what a user
would see, and check each recording's default blueprint as stored in the file.

For each ``.rrd``:

* **blueprints, from the file** (``rerun.chunk.RrdReader``): there is a default
  blueprint (one per application: a file holds one recording per run, each kind of run
  with its blueprint); every text-document view's origin holds exactly one text document
  in every recording (the viewer refuses more: "Can only show one text document at a
  time"); every view title is short and not an entity path; every view's origin holds
  data.
* **viewer**: ``rerun --serve-web`` serves the web viewer on loopback ports and Chromium
  opens it. Once it has started (``window._handle``), it is handed a small **warm-up**
  recording (one view of each kind ours use) over the viewer's JavaScript channel API,
  and drawn: its wasm bundle, shader compilation and first views take 5–10 s in software
  rendering here whatever the file, and are the viewer's cost, not the recording's
  (reported as "the viewer's own start"). Then the recording's bytes are handed over the
  same way, and the frames the page draws are watched (a DevTools screencast, so the
  clock is not the screenshots'). The last screenshot must show the recording — not the
  warm-up one, not blank, not still loading — with plotted curves (coloured pixels) and
  no error banner (rerun draws view errors on a pink band with a red icon). It is kept
  in ``reports/screenshots``.
* **time to appear**: from handing the recording over to the first frame from which on
  the screen stays as it ends (a file of several recordings flicks through them as they
  arrive; the one the viewer opens is on screen, drawn in full, from then on). Above
  ``--limit`` (default 5 s) fails. The console is not listened to: with DevTools'
  Runtime domain on, each of the viewer's thousands of debug lines is serialised, which
  cost the page about 3 s. The times are CPU-bound (two busy background processes about
  double them); the load average is printed with them.

Exit code 1 on any failure (one line per problem). Loopback only; stops what it started.

Usage: python tests/rerun_check.py [--timeout S] [--limit S] [--shots DIR] FILE.rrd [...]
"""
from __future__ import annotations

import base64
import json
import os
import shutil
import select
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
POLL = 0.25                      # s between polls while the viewer starts
APPEAR_LIMIT = 5.0               # s from handing the recording over to its being on screen
QUIET = 2.0                      # s without a new frame: the views have stopped changing
SAME = 1.0                       # mean |Δ| of the pixels (0–255) of frames that look alike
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
    """What the viewer showed: the state of the last screenshot; ``startup``, seconds from
    the page's navigation to the viewer drawing its first recording (the warm-up one: wasm,
    shaders, first views — the viewer's own cost, the same for any file); ``appeared``,
    seconds from handing the viewer our recording to the first frame from which on the
    screen stays as it ends, and ``settled``, to the last frame (None when it never
    showed); ``step``: the longest wait between two frames (how finely ``appeared`` is
    known); ``busy``: the page's main-thread time (DevTools ``TaskDuration``) from handing
    the recording over to its appearing."""

    state: str
    startup: float | None = None
    appeared: float | None = None
    settled: float | None = None
    step: float = 0.0
    busy: float | None = None


def render(path, shot, timeout):
    """Serve the web viewer, open it in Chromium, warm it up, then hand it the bytes of
    ``path`` and watch its frames; returns the :class:`Viewing` (the last screenshot is
    written to ``shot``)."""
    rerun, chrome = rerun_executable(), chromium()
    web, grpc, debug = free_port(), free_port(), free_port()
    started = []
    with tempfile.TemporaryDirectory() as tmp:
        try:
            started.append(subprocess.Popen(
                [rerun, "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web),
                 "--port", str(grpc)], stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL, start_new_session=True))
            wait_for_port(web)
            started.append(subprocess.Popen(
                [chrome, *CHROME_FLAGS, f"--user-data-dir={tmp}/chrome",
                 f"--window-size={WINDOW[0]},{WINDOW[1]}", f"--remote-debugging-port={debug}",
                 "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                start_new_session=True))
            wait_for_port(debug)
            warm = warm_up_recording(Path(tmp) / "warm-up.rrd")
            return watch(debug, f"http://127.0.0.1:{web}/", warm, Path(path).read_bytes(),
                         shot, timeout)
        finally:
            for proc in reversed(started):      # each tool runs in its own process group
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
                proc.wait(timeout=30)


def warm_up_recording(path):
    """The bytes of a small recording with one view of each kind ours use (time series,
    state lane, text document): drawing it first makes the viewer build what any file's
    first views need, so that the clock of ours measures ours."""
    import rerun as rr
    import rerun.blueprint as rrb
    rec = rr.RecordingStream("rerun-check-warm-up", recording_id="warm-up")
    rec.save(str(path), default_blueprint=rrb.Blueprint(rrb.Horizontal(
        rrb.TimeSeriesView(origin="/y", name="y"), rrb.StateTimelineView(origin="/lane"),
        rrb.TextDocumentView(origin="/document", name="text"))))
    rec.log("/document", rr.TextDocument("# warm-up\n\n| a | b |\n|---|---|\n| 1 | 2 |",
                                         media_type="text/markdown"), static=True)
    for i in range(50):
        rec.set_time("time", duration=0.02 * i)
        rec.log("/y", rr.Scalars([np.sin(0.2 * i)]))
        if i % 10 == 0:
            rec.log("/lane", rr.StateChange(state="ab"[i // 10 % 2]))
    rec.flush()
    return path.read_bytes()


def watch(port, viewer_url, warm, recording, shot, timeout):
    """Open the viewer at ``viewer_url``, draw the warm-up recording ``warm`` (bytes),
    then hand it ``recording`` (bytes) and time its frames until it is on screen."""
    deadline = time.monotonic() + timeout
    page = DevTools(WebSocket(devtools_page(port, deadline)))
    try:
        page.call("Performance.enable")
        t_nav = time.monotonic()
        page.call("Page.navigate", url=viewer_url)
        seen = Viewing("loading")
        first = wait_for_warm_up(page, warm, shot, deadline)
        if first is None:
            seen.state = classify(shot.read_bytes()) if shot.exists() else "no page"
            return seen
        seen.startup = time.monotonic() - t_nav
        busy0, t0 = page.busy(), time.monotonic()
        send_recording(page, "recording", recording)
        return time_frames(seen, page, first, t0, busy0, shot, deadline)
    finally:
        page.close()


def devtools_page(port, deadline):
    """The DevTools WebSocket URL of the browser's page."""
    while time.monotonic() < deadline:
        try:
            pages = [p for p in json.load(urllib.request.urlopen(
                f"http://127.0.0.1:{port}/json", timeout=10)) if p["type"] == "page"]
            if pages:
                return pages[0]["webSocketDebuggerUrl"]
        except OSError:
            pass
        time.sleep(0.5)
    raise RuntimeError("Chromium opened no page")


def wait_for_warm_up(page, warm, shot, deadline):
    """Wait for the viewer's handle, push ``warm`` to it over a channel and wait for two
    identical screenshots showing it; returns its pixels (None on a timeout)."""
    while not page.evaluate("window._handle !== undefined"):
        if time.monotonic() > deadline:
            return None
        time.sleep(POLL)
    send_recording(page, "warm-up", warm)
    previous = None
    while time.monotonic() < deadline:
        time.sleep(POLL)
        png = page.screenshot()
        if png is None:
            continue
        shot.write_bytes(png)
        now = pixels(png)
        if classify(png) == "loaded" and previous is not None and \
                np.abs(now - previous).mean() < 0.5:
            return now
        previous = now
    return None


def send_recording(page, channel, data):
    """Hand the viewer the bytes of a recording over a channel of its own (the web viewer's
    JavaScript API, as a page embedding it does)."""
    page.evaluate(f"(() => {{ const h = window._handle; h.open_channel('{channel}', "
                  f"'{channel}'); h.send_rrd_to_channel('{channel}', Uint8Array.from(atob("
                  f"'{base64.b64encode(data).decode()}'), c => c.charCodeAt(0))); }})()")


def time_frames(seen, page, first, t0, busy0, shot, deadline):
    """Fill ``seen`` from the frames the viewer draws after being handed the recording at
    ``t0`` (:func:`collect_frames`, :func:`appearance`); the last screenshot, full size,
    is kept in ``shot`` and must not be the warm-up recording's (``first``)."""
    frames = collect_frames(page, deadline)
    png = page.screenshot()
    if png is None:
        return seen
    shot.write_bytes(png)
    seen.state = classify(png)
    if seen.state == "loaded" and np.abs(pixels(png) - first).mean() <= SAME:
        seen.state = "still the warm-up recording"
        return seen
    seen.step = max(np.diff([t0] + [when for when, _, _ in frames]), default=0.0)
    found = appearance(frames)
    if found is not None:
        seen.appeared, seen.settled = found[0] - t0, frames[-1][0] - t0
        seen.busy = found[1] - busy0
    return seen


def collect_frames(page, deadline):
    """``[(seconds, pixels, page busy)]`` of the frames drawn until none came for
    :data:`QUIET` s (at half size: the browser encodes each one)."""
    frames = []
    for when, png in page.frames(deadline):
        if png is not None:
            frames.append((when, pixels(png), page.busy()))
        elif frames and when - frames[-1][0] > QUIET:
            break
    return frames


def appearance(frames):
    """``(seconds, busy)`` of the first frame from which on every frame looks like the last
    (within :data:`SAME`): a file of several recordings flicks through them as they
    arrive, and the one the viewer opens is drawn in full from then on. None without
    frames."""
    if not frames:
        return None
    final, found = frames[-1][1], None
    for when, image, busy in reversed(frames):
        if np.abs(image - final).mean() > SAME:
            break
        found = (when, busy)
    return found


class DevTools:
    """Calls over the DevTools protocol. The console is not listened to: with the Runtime
    domain enabled, every one of the viewer's thousands of debug lines is serialised for
    DevTools, which cost the page about 3 s of main-thread time here."""

    def __init__(self, ws):
        self.ws, self.n, self.events = ws, 0, []

    def call(self, method, **params):
        """Send ``method`` and return its result (events read meanwhile are kept)."""
        self.n += 1
        self.ws.send(json.dumps({"id": self.n, "method": method, "params": params}))
        while True:
            reply = json.loads(self.ws.recv())
            if reply.get("id") == self.n:
                return reply.get("result", {})
            if "method" in reply:
                self.events.append(reply)

    def evaluate(self, expression):
        """The value of a JavaScript expression in the page."""
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression[:80]}: {result['exceptionDetails']}")
        return result.get("result", {}).get("value")

    def screenshot(self):
        data = self.call("Page.captureScreenshot", format="png").get("data")
        return None if data is None else base64.b64decode(data)

    def frames(self, deadline):
        """``(seconds, png)`` for each frame the compositor draws (a screencast), and
        ``(seconds, None)`` after each quarter second without one, until ``deadline``."""
        self.call("Page.startScreencast", format="png", everyNthFrame=1,
                  maxWidth=WINDOW[0] // 2, maxHeight=WINDOW[1] // 2)
        try:
            while time.monotonic() < deadline:
                event = self._next_event(0.25)
                if event is None or event.get("method") != "Page.screencastFrame":
                    yield time.monotonic(), None
                    continue
                self._send("Page.screencastFrameAck", sessionId=event["params"]["sessionId"])
                yield time.monotonic(), base64.b64decode(event["params"]["data"])
        finally:
            self.call("Page.stopScreencast")

    def _next_event(self, wait):
        """The next message kept or received within ``wait`` s (None if none came)."""
        if self.events:
            return self.events.pop(0)
        return json.loads(self.ws.recv()) if self.ws.ready(wait) else None

    def _send(self, method, **params):
        self.n += 1
        self.ws.send(json.dumps({"id": self.n, "method": method, "params": params}))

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

    def ready(self, wait):
        """Whether a message has begun to arrive within ``wait`` s."""
        return bool(select.select([self.sock], [], [], wait)[0])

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
        found.append(f"{path}: the recording appeared {when} after it was handed to the "
                     f"viewer (limit {limit:g} s; screenshot {shot})")
    fmt = lambda v: "-" if v is None else f"{v:.1f} s"
    return (f"{path}: viewer {seen.state}; the recording appeared {fmt(seen.appeared)} "
            f"(page busy {fmt(seen.busy)}) and settled {fmt(seen.settled)} after it was "
            f"handed over (frames at most {seen.step:.1f} s apart; the viewer's own start "
            f"{fmt(seen.startup)}; load {os.getloadavg()[0]:.1f}), screenshot {shot}"), found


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
