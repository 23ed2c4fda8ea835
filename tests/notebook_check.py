"""`make notebooks` check: every executed chapter notebook shows its tables and figures
inline (HTML tables and PNG images in its cell outputs). Exit 1 naming what is missing."""
import json
import sys


def outputs(path):
    nb = json.load(open(path, encoding="utf-8"))
    kinds = {"image/png": 0, "text/html": 0}
    for cell in nb["cells"]:
        for out in cell.get("outputs", []):
            for kind in kinds:
                kinds[kind] += kind in out.get("data", {})
    return kinds


def main(paths):
    bad = []
    for path in paths:
        kinds = outputs(path)
        print(f"{path}: {kinds['image/png']} figures, {kinds['text/html']} tables inline")
        bad += [f"{path}: no {k} output" for k, n in kinds.items() if n == 0]
    for line in bad:
        print(line, file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
