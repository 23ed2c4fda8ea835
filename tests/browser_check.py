"""Open report pages in headless Chromium and check what a reader would see.

For each page: Chromium renders it to a screenshot (must not be blank) and dumps the DOM it
built; every <img> must carry an embedded PNG that decodes, every <table> must have rows,
nothing may point at the network, every in-page link (the contents list) must reach an
element with that id, every relative link a file, and no Markdown mark (a backtick, ``**``)
may be left in the text a reader sees. At the window's width (1366 px) the page may not be
wider than the window (wide tables scroll inside themselves), no table cell may be cut
(an ellipsis, or text clipped by its overflow), and no link may download a file when a
reader clicks it (a CSV opens its HTML table page; a file meant for download, such as a
recording, says so with the ``download`` attribute). Exit code 1 on any failure (one line
per problem).

Usage: python tests/browser_check.py PAGE.html [PAGE.html ...]
"""
from __future__ import annotations

import base64
import html
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars"]


def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    sys.exit("browser-check: no chromium on PATH (Debian: apt-get install chromium)")


WIDTH = 1366               # px: the window a reader opens the page in
OPENS = (".html", ".htm", ".png", ".svg", ".jpg", ".jpeg", ".txt", ".pdf")
MEASURE = """<script>window.addEventListener('load', () => {
  const out = {width: document.documentElement.scrollWidth, window: window.innerWidth,
               cut: []};
  for (const td of document.querySelectorAll('td, th')) {
    const cs = getComputedStyle(td), text = td.textContent.trim();
    const clipped = td.scrollWidth > td.clientWidth + 1 && cs.overflowX !== 'visible';
    if (clipped || text.endsWith('\u2026') || cs.textOverflow === 'ellipsis')
      out.cut.push(text.slice(0, 60));
  }
  const pre = document.createElement('pre'); pre.id = '__measured';
  pre.textContent = JSON.stringify(out); document.body.appendChild(pre);
});</script>"""


def measure(page, exe):
    """``{width, window, cut}`` of the page laid out at :data:`WIDTH` px: a copy of it with
    a measuring script, beside it (so relative links resolve), removed afterwards."""
    page = Path(page).resolve()
    copy = page.with_name(f".measure-{page.name}")
    copy.write_text(page.read_text(encoding="utf-8").replace("</body>", MEASURE + "</body>"),
                    encoding="utf-8")
    try:
        with tempfile.TemporaryDirectory() as profile:
            dom = subprocess.run([exe, *FLAGS, f"--user-data-dir={profile}",
                                  f"--window-size={WIDTH},2400", "--virtual-time-budget=5000",
                                  "--dump-dom", copy.as_uri()],
                                 capture_output=True, text=True, timeout=120).stdout
    finally:
        copy.unlink(missing_ok=True)
    m = re.search(r'<pre id="__measured">(.*?)</pre>', dom, flags=re.S)
    return json.loads(html.unescape(m.group(1))) if m else None


def layout(page, exe):
    """Problems a reader sees at the window's width: a page wider than it, cut cells."""
    m = measure(page, exe)
    if m is None:
        return [f"{page}: could not measure the layout"]
    problems = []
    if m["width"] > m["window"]:
        problems.append(f"{page}: {m['width']} px wide, wider than the {m['window']} px "
                        "window (put wide tables in a scrolling wrapper)")
    problems += [f"{page}: a table cell is cut: {text!r}" for text in m["cut"][:5]]
    return problems


def downloads(page, dom):
    """Links that would download a file instead of showing it (no ``download`` mark)."""
    problems = []
    for tag in re.findall(r"<a\s[^>]*>", dom):
        href = re.search(r'href="([^"]+)"', tag)
        if not href or "download" in re.sub(r'href="[^"]*"', "", tag):
            continue
        path = html.unescape(href.group(1)).split("#", 1)[0]
        if not path or path.startswith(("http:", "https:", "mailto:", "data:")):
            continue
        if not path.lower().endswith(OPENS):
            problems.append(f"{page}: link {path} downloads instead of opening (link the "
                            "file's HTML view, or mark the link download)")
    return problems


def check(page, exe, shots):
    problems = []
    url = Path(page).resolve().as_uri()
    with tempfile.TemporaryDirectory() as profile:
        dom = subprocess.run([exe, *FLAGS, f"--user-data-dir={profile}", "--dump-dom", url],
                             capture_output=True, text=True, timeout=120).stdout
    with tempfile.TemporaryDirectory() as profile:
        shot = shots / (Path(page).parent.name + "-" + Path(page).stem + ".png")
        subprocess.run([exe, *FLAGS, f"--user-data-dir={profile}", f"--screenshot={shot}",
                        f"--window-size={WIDTH},2400", url], capture_output=True, timeout=120)
    if not dom.strip():
        return [f"{page}: Chromium rendered no DOM"]
    # A script's text is code, not what a reader sees or clicks (pdoc's search templates).
    dom = re.sub(r"<script\b.*?</script>", "<script></script>", dom, flags=re.S)
    images = re.findall(r"<img[^>]*src=\"([^\"]*)\"", dom)
    for i, src in enumerate(images):
        if not src.startswith("data:image/png;base64,"):
            problems.append(f"{page}: image {i + 1} is not embedded ({src[:40]})")
            continue
        data = base64.b64decode(src.split(",", 1)[1])
        if not data.startswith(b"\x89PNG") or len(data) < 1000:
            problems.append(f"{page}: image {i + 1} is not a drawable PNG")
    for i, table in enumerate(re.findall(r"<table.*?</table>", dom, flags=re.S)):
        if "<td" not in table:
            problems.append(f"{page}: table {i + 1} is empty")
    if re.search(r"(src|href)=\"https?://", dom):
        problems.append(f"{page}: points at the network")
    problems += links(page, dom)
    problems += downloads(page, dom)
    problems += layout(page, exe)
    text = html.unescape(re.sub(r"<[^>]+>", " ", re.sub(
        r"<(code|pre|style|title)\b.*?</\1>", " ", dom, flags=re.S)))
    if m := re.search(r"\b[Ii]ssue \d+", text):
        problems.append(f"{page}: names an issue of the project: "
                        f"{text[max(0, m.start() - 30):m.end() + 10]!r}")
    for mark in ("`", "**"):
        if mark in text:
            at = text.index(mark)
            problems.append(f"{page}: Markdown left in the text: {text[at - 30:at + 30]!r}")
    if not shot.exists():
        problems.append(f"{page}: no screenshot")
    else:
        import matplotlib.image as mpimg
        pixels = mpimg.imread(shot)
        if pixels.std() < 0.01:
            problems.append(f"{page}: the screenshot is blank")
    print(f"{page}: {len(images)} images, "
          f"{len(re.findall(r'<table', dom))} tables, screenshot {shot}")
    return problems


def links(page, dom):
    """Problems with the page's links: anchors without a target, files that are not there."""
    problems, ids = [], set(re.findall(r'\sid="([^"]+)"', dom))
    for href in re.findall(r'<a [^>]*href="([^"]+)"', dom):
        href = html.unescape(href)
        if href.startswith(("http:", "https:", "mailto:", "data:")):
            continue
        path, _, anchor = href.partition("#")
        if not path:
            if anchor not in ids:
                problems.append(f"{page}: link #{anchor} has no target on the page")
        elif not (Path(page).parent / path).is_file():
            problems.append(f"{page}: link {href} names no file")
    return problems


def main(pages):
    exe = chromium()
    shots = Path("reports") / "screenshots"
    shots.mkdir(parents=True, exist_ok=True)
    problems = [p for page in pages for p in check(page, exe, shots)]
    for p in problems:
        print(p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
