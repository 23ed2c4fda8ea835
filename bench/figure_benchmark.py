"""Figure CPU, a new figure each time against one reused figure per layout
(`python bench/figure_benchmark.py [--repeats N]`; a script, never a timed test).

Draws a chapter-6-like set (12 response grids of 2 × 2 panels with four 20-s curves,
6 σ figures of two panels) into PNGs in memory, once with the layout cache emptied before
every figure (a new figure each time, as before the cache) and once reusing it; the two
ways alternate over ``--repeats`` rounds. Prints the median [min–max] CPU seconds of each
and whether the PNG bytes agree.
"""
import argparse
import io
import statistics
import sys
import time

import numpy as np

import pipeline  # noqa: F401  (one BLAS thread)
from pipeline.present import figures


def figure_set():
    """``[(builder, args)]``: 12 response grids and 6 σ figures on a 1-ms grid."""
    t = np.linspace(0.0, 20.0, 20001)
    out = []
    for k in range(12):
        curves = {name: np.exp(-(0.2 + 0.05 * j + 0.01 * k) * t) * np.cos((2 + j) * t)
                  for j, name in enumerate(("LQR light", "LQR heavy", "Sw1", "Switched"))}
        panels = [(f"panel {p}", "d_delta", curves) for p in range(4)]
        out.append((figures.response_grid, (panels, t, 10.0, f"response {k}")))
    for k in range(6):
        sigma = 1.0 + (np.sin((3 + k) * t) > 0)
        out.append((figures.sigma_grid, ([("a", sigma), ("b", sigma[::-1])], t, 10.0,
                                         f"sigma {k}")))
    return out


def draw_all(figs, reuse):
    """``(CPU seconds, [PNG bytes])`` of drawing every figure."""
    pngs, c0 = [], time.process_time()
    for builder, args in figs:
        if not reuse:
            figures._BLANKS.clear()
        buf = io.BytesIO()
        figures.save(builder(*args), buf)
        pngs.append(buf.getvalue())
    return time.process_time() - c0, pngs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    figs = figure_set()
    draw_all(figs, True)                     # fonts and caches loaded
    cpu = {False: [], True: []}
    for _ in range(args.repeats):
        for reuse in (False, True):
            seconds, pngs = draw_all(figs, reuse)
            cpu[reuse].append(seconds)
            cpu.setdefault(("png", reuse), pngs)
    same = cpu[("png", False)] == cpu[("png", True)]
    for reuse, label in ((False, "a new figure each time"), (True, "one figure per layout")):
        v = cpu[reuse]
        print(f"{label}: {statistics.median(v):.2f} [{min(v):.2f}–{max(v):.2f}] s CPU for "
              f"{len(figs)} figures")
    print(f"PNG bytes the same both ways: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
