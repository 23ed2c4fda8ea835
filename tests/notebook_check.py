"""`make notebooks` check: every executed chapter notebook shows its tables and figures
inline (HTML tables and PNG images in its cell outputs), shows the printed | ours grids, and
ends on the chapter's findings (its last output holds the grids, then the findings heading
last). Exit 1 naming what is missing."""
import json
import sys

GRID = '<div class="grid"'        # a printed | ours grid (pipeline/replication/templates)
FINDINGS = '<h2 id="findings">'   # the findings section (pipeline.replication.chapter)


def outputs(path):
    """Counts of PNG and HTML outputs, and the HTML of the notebook's last output."""
    nb = json.load(open(path, encoding="utf-8"))
    kinds, last = {"image/png": 0, "text/html": 0}, ""
    for cell in nb["cells"]:
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            for kind in kinds:
                kinds[kind] += kind in data
            if data:
                html = data.get("text/html", "")
                last = "".join(html) if isinstance(html, list) else html
    return kinds, last


def problems(path):
    kinds, last = outputs(path)
    print(f"{path}: {kinds['image/png']} figures, {kinds['text/html']} tables inline")
    bad = [f"{path}: no {k} output" for k, n in kinds.items() if n == 0]
    if GRID not in last:
        bad.append(f"{path}: its last output shows no printed | ours grid")
    if FINDINGS not in last or last.rfind("<h2") != last.find(FINDINGS):
        bad.append(f"{path}: does not end on the chapter's findings")
    return bad


def main(paths):
    bad = [line for path in paths for line in problems(path)]
    for line in bad:
        print(line, file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
