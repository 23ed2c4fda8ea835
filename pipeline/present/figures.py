"""Thesis-like figures: responses of Δδ/Δω with legends, switching signals as steps."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
import numpy as np  # noqa: E402

LABELS = {"d_delta": "Δδ (rad)", "d_omega": "Δω (pu)", "d_Eq": "ΔE'q", "d_Efd": "ΔEfd"}
STYLE = {"dpi": 90}
# Sizes in points at STYLE's dpi: 9 pt is 11 px on screen at the embedded size, 8 pt 10 px.
plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3,
                     "svg.hashsalt": "thesis", "path.simplify": True})


PLOT_POINTS = 2000
UNITS = {}          # {state: unit} of the model or study file being drawn (label_of)


def label_of(state, units=None):
    """An axis label with its unit: the model or study file's ``units`` first, then
    :data:`LABELS`."""
    units = {**UNITS, **(units or {})}
    if state in units:
        return f"{LABELS.get(state, state).split(' (')[0]} ({units[state]})"
    return LABELS.get(state, state)


# Switched runs: dashed, on top, each its own colour and dash.
SWITCHED_STYLES = (dict(lw=1.7, ls=(0, (4, 2)), zorder=3, color="k"),
                   dict(lw=1.7, ls=(0, (1.5, 1.5)), zorder=4, color="C3"),
                   dict(lw=1.7, ls=(0, (6, 2, 1.5, 2)), zorder=5, color="C4"))


def is_switched(legend):
    """Whether a curve's legend names a switched run (``Switch …``, ``Sw1``, ``switched``)."""
    return str(legend).lower().startswith(("sw", "switch"))


def fixed_margins(fig, nrows, ncols, left=0.75, right=0.15, bottom=0.42, top=0.5,
                  hgap=0.62, wgap=0.7):
    """Margins and gaps in inches (room for tick labels, axis labels, titles).

    Used instead of ``tight_layout()``, which measures every text and leaves a layout
    engine that lays the figure out again at each ``savefig``: fixed margins cost nothing.
    """
    w, h = fig.get_size_inches()
    ax_h = (h - bottom - top - hgap * (nrows - 1)) / nrows
    ax_w = (w - left - right - wgap * (ncols - 1)) / ncols
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        hspace=hgap / ax_h if nrows > 1 else 0.2,
                        wspace=wgap / ax_w if ncols > 1 else 0.2)


def _shown(t, t_show):
    """Indices of the samples drawn: those up to t_show, thinned to about PLOT_POINTS."""
    idx = np.nonzero(t <= t_show)[0]
    return idx[::max(1, idx.size // PLOT_POINTS)]


def response_grid(panels, t, t_show, title, ncols=2, units=None):
    """A grid of panels; each panel is ``(subtitle, output_state, {legend: y})``;
    ``units`` ``{state: unit}`` names the y axes' units (see :func:`label_of`)."""
    n = len(panels)
    nrows = (n + ncols - 1) // ncols
    fig, axes = _blank("response", nrows, ncols, (4.2 * ncols, 2.3 * nrows),
                       dict(top=0.62))
    mask = _shown(t, t_show)
    for ax, (subtitle, state, curves) in zip(axes.flat, panels):
        # The switched run dashed on top, so the solid loops under it stay visible.
        switched = 0
        for legend, y in sorted(curves.items(), key=lambda kv: is_switched(kv[0])):
            style = dict(lw=1.2)
            if is_switched(legend):
                style = SWITCHED_STYLES[switched % len(SWITCHED_STYLES)]
                switched += 1
            ax.plot(t[mask], y[mask], label=legend, **style)
        ax.set_title(subtitle)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(label_of(state, units))
        ax.legend(loc="upper right", fontsize=8)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(title)
    return fig


def sigma_grid(panels, t, t_show, title):
    """Switching signals; each panel is ``(subtitle, sigma)``; sliding shows as 1 + γ."""
    fig, axes = _blank("sigma", len(panels), 1, (6.0, 1.6 * len(panels)),
                       dict(left=0.5, hgap=0.5, top=0.5))
    mask = t <= t_show          # all samples: short dwell times must stay visible
    for ax, (subtitle, sigma) in zip(axes.flat, panels):
        ax.step(t[mask], sigma[mask], where="post", lw=0.9)
        ax.set_ylim(0.8, 2.2)
        ax.set_yticks([1, 2])
        ax.set_ylabel("σ(t)")
        ax.set_title(subtitle)
    axes.flat[-1].set_xlabel("time (s)")
    fig.suptitle(title)
    return fig


# One figure per layout and process, drawn on again and again: a new figure's axes, ticks
# and grid lines cost about a third of a response figure's CPU (the PNGs are byte-identical
# to a fresh figure's: tests/test_figures.py).
_BLANKS = {}


def _blank(kind, nrows, ncols, size, margins):
    """The figure of this layout with its axes emptied: no curves, no legend, the colour
    cycle and the autoscaled limits as on a new figure, every panel visible."""
    key = (kind, nrows, ncols, size)
    if key not in _BLANKS:
        fig = Figure(figsize=size)
        axes = fig.subplots(nrows, ncols, squeeze=False)
        fixed_margins(fig, nrows, ncols, **margins)
        fig.reused = True
        _BLANKS[key] = fig, axes
    fig, axes = _BLANKS[key]
    for ax in axes.flat:
        for line in list(ax.lines):
            line.remove()
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        ax.set_prop_cycle(None)
        ax.relim()
        ax.set_autoscale_on(True)
        ax.set_visible(True)
    return fig, axes


def draw(builder, args, path):
    """Make one figure with ``builder(*args)`` and save it (runs in a worker process)."""
    save(builder(*args), path)


def save(fig, path):
    """Save a PNG (no timestamps in the metadata, so the bytes repeat) and close it."""
    fig.savefig(path, dpi=STYLE["dpi"], metadata={"Software": None})
    if not getattr(fig, "reused", False):      # a layout's figure stays for the next one
        plt.close(fig)


def _luminance(rgba):
    """Relative luminance of a colour (0 black, 1 white): labels on dark cells go white."""
    r, g, b = rgba[:3]
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def sweep_maps(panels, x_name, x_values, y_name, y_values, title):
    """Maps over a two-parameter grid; each panel is ``(subtitle, Z, colormap, center)``
    (or ``(…, center, floor)``: the colour scale spans at least ``center ± floor``) with
    ``Z[i, j]`` at ``(x_values[j], y_values[i])``; ``center`` (or None) is the value drawn
    white on a diverging map (e.g. 1 for a ratio, 0 for a gain)."""
    from matplotlib.colors import Normalize
    cols = max(len(x_values), 1)
    width = max(3.6, 0.48 * cols + 1.2)       # room for a 5-character label per cell
    fig, axes = plt.subplots(1, len(panels), figsize=(width * len(panels), 3.3), squeeze=False)
    cell_font = 8 if cols <= 8 else 7
    for ax, (subtitle, Z, cmap, center, *floor) in zip(axes.flat, panels):
        Z = np.asarray(Z, float)
        finite = Z[np.isfinite(Z)]
        norm = None
        constant = finite.size == 0 or np.ptp(finite) <= 1e-9 * max(1.0, np.abs(finite).max())
        if center is not None and finite.size:
            # One scale on both sides of the center (white): a ratio of 1.0001 stays
            # nearly white beside one of 0.88, never as saturated as it.
            # at least 2 % of the center: differences smaller than that stay pale
            # (or the panel's own floor, e.g. a few steps of the computation's resolution)
            spread = max(np.abs(finite - center).max(), 0.02 * abs(center), *floor, 1e-12)
            norm = Normalize(vmin=center - spread, vmax=center + spread)
        im = ax.imshow(Z, origin="lower", aspect="auto", cmap=cmap, norm=norm,
                       extent=(-0.5, len(x_values) - 0.5, -0.5, len(y_values) - 0.5))
        for i in range(Z.shape[0]):
            for j in range(Z.shape[1]):
                z = Z[i, j]
                dark = np.isfinite(z) and _luminance(im.cmap(im.norm(z))) < 0.45
                ax.text(j, i, "–" if not np.isfinite(z) else f"{z:.3g}", ha="center",
                        va="center", fontsize=cell_font, color="w" if dark else "k")
        ax.set_xticks(range(len(x_values)), [f"{v:g}" for v in x_values],
                      rotation=45 if cols > 8 else 0)
        ax.set_yticks(range(len(y_values)), [f"{v:g}" for v in y_values])
        ax.set_xlabel(x_name)
        ax.set_ylabel(y_name)
        ax.set_title(subtitle)
        ax.grid(False)
        if constant:            # one colour: a bar would only show a range of rounding
            ax.set_title(f"{subtitle}\n(the same everywhere)")
        else:
            fig.colorbar(im, ax=ax, shrink=0.85, pad=0.02)
    fig.suptitle(title)
    fixed_margins(fig, 1, len(panels), left=0.7, wgap=1.15, right=0.45, top=0.75)
    return fig


def pole_map(loops, title):
    """Closed-loop poles in the complex plane, one marker per loop; ``loops`` is
    ``{loop name: [complex eigenvalues]}``. The imaginary axis is drawn: left of it, stable."""
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    markers = "oxs^vD+*"
    for k, (name, lam) in enumerate(loops.items()):
        lam = np.asarray(lam, complex)
        ax.plot(lam.real, lam.imag, ls="none", marker=markers[k % len(markers)], ms=6,
                mfc="none", mec=f"C{k}", mew=1.3, label=name, zorder=3)
    ax.axvline(0.0, color="k", lw=0.9)
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_xlabel("real part (1/s)")
    ax.set_ylabel("imaginary part (rad/s)")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    fixed_margins(fig, 1, 1, left=0.8, top=0.4)
    return fig
