"""The figure of a "how far from optimal" section: J over [0, ∞) of each law against the
certified lower bound, one column per case."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from pipeline.present.figures import fixed_margins  # noqa: E402

__all__ = ["laws_against_bound"]

MARKERS = {"Algorithm II": ("o", "C0"), "Algorithm I": ("s", "C5"),
           "min-switching": ("^", "C1"), "Lyapunov–Metzler": ("v", "C2"),
           "DP law": ("*", "C3"), "best timed schedule": ("x", "C4"),
           "better loop alone": ("_", "0.3")}


def laws_against_bound(cases, series, title):
    """One marker per law and case at ``J∞ / bound`` (the bound is the line at 1: J* lies
    between it and the lowest marker).

    Parameters
    ----------
    cases : list of str
        Short case labels (the x axis).
    series : dict of str to list of float
        Law name → J∞ / certified bound per case (NaN where the law does not apply).
    title : str
    """
    width = max(6.0, 0.34 * len(cases) + 2.5)
    fig, ax = plt.subplots(figsize=(width, 4.0))
    xs = range(len(cases))
    ax.axhline(1.0, color="k", lw=1.2, label="certified lower bound")
    for name, values in series.items():
        marker, colour = MARKERS.get(name, (".", "0.5"))
        ax.plot(xs, values, marker, color=colour, ms=7 if marker == "*" else 5, label=name,
                linestyle="none", alpha=0.85)
    ax.set_xticks(list(xs))
    ax.set_xticklabels(cases, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("J∞ / certified bound")
    ax.set_xlim(-0.6, len(cases) - 0.4)
    ax.legend(fontsize=7, ncol=4, loc="lower center", bbox_to_anchor=(0.5, 1.0),
              frameon=False)
    fig.suptitle(title, fontsize=9, y=0.99)
    fixed_margins(fig, 1, 1, left=0.7, bottom=1.3, top=0.85)
    return fig
