"""One rerun recording per chapter or study, written without a viewer and as
deterministically as rerun 0.41 allows (fixed recording id, no wall-clock properties, no
log time, blueprint ids derived from the recording id and the view's place).

What a recording holds:

* a **switched run** (:meth:`Recording.switched_run`) gets a tab of its own: its output y
  with the two loops run alone on the same axes, the running ``J(t) = ∫₀ᵗ y² dt`` of all
  three, σ as a lane logged at the exact switching instants (one state change per change of
  the motion: mode 1, mode 2, sliding), σ as a step plot with the Filippov value 1 + γ
  sampled inside each sliding interval, ``xᵀSx``, and the states, each divided by its
  largest |value| (named with that factor) so that ΔEfd (~100) and Δδ (~1) both read.
  Views open on the first seconds that matter; a loop alone that dwarfs the switched run
  (an unstable one) is left off the initial y range, and the title says so;
* single loops' outputs on shared views (:meth:`Recording.output`);
* one Markdown design document (gains and switching matrices as tables,
  :meth:`Recording.design`), shown in a ``design`` tab.

Tabs are nested: ``(group, run)`` puts a run's views in a sub-tab of ``group``. The
viewer opens on the first switched run, with the side panels collapsed. Sizes: one entity
per view where the curves share a grid (rerun stores a row id and a time per row); the
states every 20 ms and J where it grows; a view costs about four blueprint chunks, which
the web viewer loads slowly, so a run has six views.

The arrays a switched run shows are built in :mod:`pipeline.present.traces`.
"""
from __future__ import annotations

import contextlib
import sys

import re
import uuid
from dataclasses import dataclass, field

import numpy as np

# the trace API is re-exported: pipeline.present.artifacts and older callers import it here
from pipeline.present.traces import (RECORD_STEP, SLIDING, SwitchedTrace, energy_samples,
                                     exact_trace, record_grid, running_energy, sampled_trace)

__all__ = ["RECORD_STEP", "Recording", "SwitchedTrace", "exact_trace", "sampled_trace",
           "record_grid", "energy_samples", "running_energy", "pretty", "markdown_matrix"]

# switched run, loop of σ = 1, loop of σ = 2, sliding; then colours for further series
COLORS = [(20, 20, 20), (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40),
          (148, 103, 189), (140, 86, 75), (227, 119, 194), (127, 127, 127)]
PRETTY = {"d_delta": "Δδ", "d_omega": "Δω", "d_Eq": "ΔE′q", "d_Efd": "ΔEfd",
          "deltaB": "δB", "deltaE": "δE"}
_NAMES = re.compile(r"(?<![\w])(" + "|".join(PRETTY) + r")(?![\w])")
OFF_SCALE = 50.0     # a loop alone this many times larger than the switched run is off scale


def pretty(name):
    """State and input names as the thesis writes them (``d_delta`` → ``Δδ``), also inside
    a title (``"mB / deltaB · d_omega"`` → ``"mB / δB · Δω"``)."""
    return _NAMES.sub(lambda m: PRETTY[m.group(0)], str(name))


def markdown_matrix(M, rows=None, columns=None, fmt="{:.6g}"):
    """A matrix as a Markdown table (``rows``/``columns``: labels, default 1…n)."""
    M = np.atleast_2d(np.asarray(M))
    rows = list(rows) if rows is not None else [str(i + 1) for i in range(M.shape[0])]
    columns = list(columns) if columns is not None else [f"c{j + 1}" for j in range(M.shape[1])]
    lines = ["| | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    for label, row in zip(rows, M):
        lines.append(f"| {label} | " + " | ".join(fmt.format(v) for v in row) + " |")
    return "\n".join(lines)


# -- views ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class _View:
    kind: str            # "plot", "lane" or "text"
    origin: str
    title: str
    window: float | None = None
    y_range: tuple | None = None     # initial y axis (None: fit to the data)


@dataclass(frozen=True)
class _Stack:
    parts: tuple
    shares: tuple | None = None
    horizontal: bool = False
    name: str | None = None


@dataclass
class _Data:
    kind: str            # "series", "lane", "text"
    entity: str
    payload: tuple


@dataclass
class _Tab:
    name: str
    parts: list = field(default_factory=list)        # views / stacks shown in a grid
    children: dict = field(default_factory=dict)     # sub-tab name -> _Tab
    has_switched: bool = False


class Recording:
    """Collects series, documents and their views, then writes one ``.rrd`` (:meth:`write`).

    Parameters
    ----------
    application_id, recording_id : str
    """

    def __init__(self, application_id, recording_id):
        self.application_id, self.recording_id = application_id, recording_id
        self.items = []                  # _Data, logged in this order
        self.root = _Tab("")
        self.documents = {}              # entity -> list of Markdown sections
        self.outputs = {}                # view origin -> [(name, t, y)] of single loops

    # -- data ------------------------------------------------------------------------------
    def series(self, entity, t, X, names, colors=None, step=False, widths=None):
        """``X`` (len(t) × k, or len(t)) on ``entity`` as k named series."""
        X = np.asarray(X, float)
        X = X[:, None] if X.ndim == 1 else X
        self.items.append(_Data("series", entity, (np.asarray(t, float), X, list(names),
                                                   colors, step, widths)))

    def lane(self, entity, t, states, labels):
        """A state lane: ``states[i]`` (text) from ``t[i]`` on; ``labels``: ``{state:
        (label, rgb)}``."""
        self.items.append(_Data("lane", entity, (np.asarray(t, float), list(states),
                                                 dict(labels))))

    def show(self, tab, part):
        """Show a view (or a stack of views) in ``tab`` (a name, or ``(group, sub-tab)``)."""
        self._tab(tab).parts.append(part)

    def _tab(self, tab):
        node = self.root
        for name in (tab,) if isinstance(tab, str) else tuple(tab):
            node = node.children.setdefault(name, _Tab(pretty(name)))
        return node

    # -- what chapters and studies log -----------------------------------------------------
    def switched_run(self, base, tab, title, trace, window=None):
        """A switched run's tab (see the module docstring). ``tab``: ``(group, run)``;
        ``title`` prefixes every view title (short: ``"mB · Δδ"``); ``window``: seconds
        shown at first (default: the horizon)."""
        labels = [pretty(label) for label in trace.labels]
        _log_outputs(self, base, trace, labels)
        _log_sigma(self, base, trace, labels[:-1])
        _log_states(self, base, trace)
        self.show(tab, _switched_views(_RunViews(base, pretty(title), window), trace, labels))
        self._tab(tab[0]).has_switched = True

    def output(self, origin, name, t, y, tab, title, window=None):
        """One single loop's output as series ``name`` of the view ``origin`` (the view is
        made by the first call; the curves of one view are written as one entity when they
        share their grid)."""
        if origin not in self.outputs:
            self.outputs[origin] = []
            self.show(tab, _View("plot", origin, pretty(title), window))
        self.outputs[origin].append((str(name), np.asarray(t, float), np.asarray(y, float)))

    def design(self, title, matrices, columns=None, note="", entity="/design"):
        """A section of the design document: ``matrices`` ``{name: array}``; consecutive
        one-row arrays (gains) share one table, other arrays get a table each."""
        self.text(entity, _design_section(title, matrices, columns, note))

    # -- earlier, simpler entry points -----------------------------------------------------
    def trajectory(self, entity, t, X, names, group, title=None):
        """States ``X`` (len(t) × k) on ``entity`` as k series, one view in tab ``group``."""
        self.series(entity, t, X, names)
        self.show(group, _View("plot", entity, title or entity))

    def signal(self, entity, t, sigma, name, group, title=None):
        """A switching signal drawn as steps (log it at its switching instants)."""
        self.series(entity, t, sigma, [name], step=True)
        self.show(group, _View("plot", entity, title or entity))

    def text(self, entity, markdown):
        """Markdown appended to the document ``entity`` (one document, one view each)."""
        if entity not in self.documents:
            self.documents[entity] = []
            title = "design" if entity == "/design" else entity.rsplit("/", 1)[-1]
            self.show("design", _View("text", entity, title))
        self.documents[entity].append(markdown)

    # -- writing ---------------------------------------------------------------------------
    def blueprint(self):
        """The default blueprint: one tab per group (sub-tabs per switched run), the
        panels collapsed so the views get the window, opened on the first switched run."""
        import rerun.blueprint as rrb
        return _Blueprint(rrb, self.recording_id).build(self.root)

    def write(self, path):
        """Write every item to ``path`` and close the file (with its footer)."""
        writer = _Writer(self.application_id, self.recording_id)
        writer.save(path, self.blueprint())
        for entity, sections in self.documents.items():
            writer.document(entity, sections)
        for item in self._items_with_outputs():
            writer.item(item)
        writer.close()

    def _items_with_outputs(self):
        """The logged items, then the single loops' outputs (:func:`_output_items`)."""
        yield from self.items
        yield from _output_items(self.outputs)


# -- what a switched run logs --------------------------------------------------------------
def _log_outputs(rec, base, trace, labels):
    """y and the running J of the loops alone and of the switched run (black, on top)."""
    colors = COLORS[1:len(labels)] + [COLORS[0]]
    widths = [1.0] * (len(labels) - 1) + [2.0]
    rec.series(f"{base}/y", trace.t, trace.y, labels, colors, widths=widths)
    rec.series(f"{base}/J", trace.t_energy, trace.energy, labels, colors, widths=widths)


def _log_sigma(rec, base, trace, loops):
    """σ as a lane at the exact switching instants, as a step plot, and 1 + γ inside the
    sliding intervals."""
    times, kinds = trace.changes
    names = {1: f"σ = 1 · {loops[0]}" if len(loops) > 0 else "σ = 1",
             2: f"σ = 2 · {loops[1]}" if len(loops) > 1 else "σ = 2",
             SLIDING: "sliding"}
    lane_colors = {1: COLORS[1], 2: COLORS[2], SLIDING: COLORS[3]}
    rec.lane(f"{base}/sigma_lane", times, [_state(k) for k in kinds],
             {_state(k): (names[k], lane_colors[k]) for k in (1, 2, SLIDING)})
    # σ at its switching instants only (NaN while sliding, where 1 + γ is drawn)
    sigma = np.where(kinds == SLIDING, np.nan, kinds.astype(float))
    rec.series(f"{base}/sigma/mode", np.append(times, trace.t_end),
               np.append(sigma, sigma[-1]), ["σ"], [COLORS[0]], step=True)
    if trace.sliding[0].size:
        rec.series(f"{base}/sigma/sliding", *trace.sliding, ["1 + γ (sliding)"], [COLORS[3]])


def _log_states(rec, base, trace):
    """The states, and xᵀSx when the trace has it."""
    # each state divided by its largest |value|: one view, every state readable
    scale = np.nanmax(np.abs(trace.X), axis=0)
    scale[~(scale > 0)] = 1.0
    rec.series(f"{base}/states", trace.t_states, trace.X / scale,
               [f"{pretty(n)} ÷ {s:.3g}" for n, s in zip(trace.state_names, scale)],
               COLORS[4:4 + len(scale)] if len(scale) <= len(COLORS) - 4 else None)
    if trace.g is not None:
        rec.series(f"{base}/xSx", trace.t_states, trace.g, ["xᵀSx"], [COLORS[0]])


@dataclass(frozen=True)
class _RunViews:
    """Makes the views of one switched run: origins under ``base``, titles after
    ``title``, all opened on ``window``."""

    base: str
    title: str
    window: float | None

    def view(self, kind, path, what, y_range=None):
        return _View(kind, f"{self.base}/{path}", f"{self.title} · {what}", self.window,
                     y_range)


def _switched_views(views, trace, labels):
    """A switched run's six views: y and J side by side, the σ lane, then σ, xᵀSx and the
    states side by side."""
    slide = f", sliding {trace.sliding_time:.3g} s" if trace.sliding_time > 0 else ""
    return _Stack((_output_views(views, trace, labels),
                   views.view("lane", "sigma_lane", f"σ: {trace.n_switches} switches{slide}"),
                   _Stack(_bottom_views(views, trace), horizontal=True)), (3.0, 1.0, 2.0))


def _output_views(views, trace, labels):
    """y and J, each on the y range of the curves on scale (:func:`_on_scale`)."""
    y_axis, y_off = _on_scale(trace.t, trace.y, views.window)
    j_axis, j_off = _on_scale(trace.t_energy, trace.energy, views.window)
    off = f" ({', '.join(labels[k] for k in y_off)} off scale)" if y_off else ""
    return _Stack((views.view("plot", "y", "y: switched and each loop alone" + off, y_axis),
                   views.view("plot", "J", trace.energy_title + (" (zoomed)" if j_off else ""),
                              j_axis)), (2.0, 1.0), horizontal=True)


def _bottom_views(views, trace):
    bottom = [views.view("plot", "sigma", "σ, and 1 + γ while sliding")]
    if trace.g is not None:
        bottom.append(views.view("plot", "xSx", "xᵀSx"))
    bottom.append(views.view("plot", "states", "states, each ÷ its max |x|"))
    return tuple(bottom)


def _on_scale(t, Y, window):
    """The initial y range of a view of the columns ``Y`` (the switched run last): None
    when every curve is within :data:`OFF_SCALE` times the switched run's size over the
    shown window, else the range of those that are, and the columns left off scale (an
    unstable loop alone would flatten the others; its curve is still there)."""
    shown = t <= (window if window is not None else np.inf)
    Y = Y[shown]
    size = np.nanmax(np.abs(Y), axis=0)
    ref = size[-1] if np.isfinite(size[-1]) and size[-1] > 0 else np.nanmax(size)
    off = [k for k in range(Y.shape[1] - 1) if size[k] > OFF_SCALE * ref]
    if not off:
        return None, []
    kept = np.delete(Y, off, axis=1)
    lo, hi = float(np.nanmin(kept)), float(np.nanmax(kept))
    pad = 0.05 * (hi - lo) or 1.0
    return (lo - pad, hi + pad), off


def _state(kind):
    return "sliding" if kind == SLIDING else str(int(kind))


# -- the design document -------------------------------------------------------------------
def _design_section(title, matrices, columns, note):
    """One section of the design document as Markdown (see :meth:`Recording.design`)."""
    lines = [f"## {pretty(title)}"] + ([note] if note else [])
    rows = []                            # consecutive one-row arrays, waiting for their table
    for name, M in {pretty(name): M for name, M in matrices.items()}.items():
        M = np.atleast_2d(np.asarray(M, float))
        if M.shape[0] == 1:
            rows.append((name, M))
            continue
        lines += _gains_table(rows, columns)
        rows = []
        lines.append(f"**{name}**\n\n" + markdown_matrix(M, None, _columns(columns, M)))
    lines += _gains_table(rows, columns)
    return "\n\n".join(lines)


def _gains_table(rows, columns):
    """``[(name, one-row array)]`` as one table, in a list (empty when there are none)."""
    if not rows:
        return []
    return [markdown_matrix(np.vstack([r for _, r in rows]), [n for n, _ in rows],
                            _columns(columns, rows[0][1]))]


def _columns(columns, M):
    n = np.atleast_2d(M).shape[1]
    if columns is not None and len(columns) == n:
        return [pretty(c) for c in columns]
    return [f"c{j + 1}" for j in range(n)]


# -- the blueprint -------------------------------------------------------------------------
class _Blueprint:
    """The rerun blueprint of a recording's tabs. Ids come from the recording id and each
    part's place (rerun draws random ones), so that two writes of the same recording give
    the same blueprint."""

    def __init__(self, rrb, recording_id):
        self.rrb = rrb
        self.namespace = uuid.uuid5(uuid.NAMESPACE_URL, f"thesis-replication/{recording_id}")

    def give(self, part, path):
        part.id = uuid.uuid5(self.namespace, path)
        return part

    def build(self, root):
        """Tabs of the top-level groups (``design`` last), opened on the first switched
        run, the panels collapsed."""
        rrb = self.rrb
        nodes = sorted(root.children.values(), key=lambda n: n.name == "design")
        tabs = [self.container(node, node.name) for node in nodes]
        first = next((i for i, node in enumerate(nodes) if node.has_switched), 0)
        top = self.give(rrb.Tabs(*tabs, active_tab=first if tabs else None), "/root")
        return rrb.Blueprint(top, rrb.BlueprintPanel(state="collapsed"),
                             rrb.SelectionPanel(state="collapsed"),
                             rrb.TimePanel(state="collapsed"))

    def container(self, node, path):
        """A tab: its sub-tabs (its own parts in a first ``runs`` grid), else its parts in
        a grid, or its one stack named after it."""
        rrb = self.rrb
        parts = [self.part(p, f"{path}/{i}") for i, p in enumerate(node.parts)]
        subs = [self.container(child, f"{path}/{name}")
                for name, child in node.children.items()]
        if subs:
            if parts:
                subs.insert(0, self.give(rrb.Grid(*parts, name="runs"), f"{path}/grid"))
            return self.give(rrb.Tabs(*subs, name=node.name), path)
        if len(parts) == 1 and not isinstance(node.parts[0], _View):
            parts[0].name = node.name
            return parts[0]
        return self.give(rrb.Grid(*parts, name=node.name), path)

    def part(self, part, path):
        """A stack, or one view of its kind."""
        rrb = self.rrb
        if isinstance(part, _Stack):
            return self.stack(part, path)
        if part.kind == "text":
            return self.give(rrb.TextDocumentView(origin=part.origin, name=part.title), path)
        axis = self.time_axis(part.window)
        if part.kind == "lane":
            return self.give(rrb.StateTimelineView(origin=part.origin, name=part.title,
                                                   time_view=axis), path)
        y_axis = None if part.y_range is None else rrb.ScalarAxis(range=part.y_range)
        return self.give(rrb.TimeSeriesView(origin=part.origin, name=part.title, axis_x=axis,
                                            axis_y=y_axis,
                                            plot_legend=rrb.PlotLegend("RightTop")), path)

    def stack(self, part, path):
        kids = [self.part(p, f"{path}/{i}") for i, p in enumerate(part.parts)]
        if part.horizontal:
            c = self.rrb.Horizontal(*kids, column_shares=part.shares, name=part.name)
        else:
            c = self.rrb.Vertical(*kids, row_shares=part.shares, name=part.name)
        return self.give(c, path)

    def time_axis(self, window):
        """The time axis opened on ``[0, window]`` (None: the whole run)."""
        if window is None:
            return None
        rrb = self.rrb
        return rrb.TimeAxis(view_range=rrb.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
            end=rrb.TimeRangeBoundary.absolute(seconds=float(window))))


# -- writing -------------------------------------------------------------------------------
@contextlib.contextmanager
def _quiet_stderr():
    """File descriptor 2 to /dev/null for the block (the Rust side of rerun writes to it
    directly, past ``sys.stderr``)."""
    import os
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


class _Writer:
    """One rerun file being written: no wall-clock properties, no log time or tick, every
    item static or on the ``time`` index; one method per kind of item."""

    def __init__(self, application_id, recording_id):
        with _quiet_stderr():      # rerun's first-run analytics banner (20 lines) is not ours
            import rerun as rr
            self.rr = rr
            self.stream = rr.RecordingStream(application_id, recording_id=recording_id,
                                             send_properties=False)
        self.stream.set_log_time_enabled(False)
        self.stream.set_log_tick_enabled(False)

    def save(self, path, blueprint):
        with _quiet_stderr():
            self.stream.save(str(path), default_blueprint=blueprint)

    def document(self, entity, sections):
        self.stream.log(entity, self.rr.TextDocument("\n\n".join(sections),
                                                     media_type=self.rr.MediaType.MARKDOWN),
                        static=True)

    def item(self, item):
        (self.series if item.kind == "series" else self.lane)(item)

    def series(self, item):
        rr = self.rr
        t, X, names, colors, step, widths = item.payload
        self.stream.log(item.entity, rr.SeriesLines(
            names=names, colors=colors, widths=widths,
            interpolation_mode="StepAfter" if step else None), static=True)
        self._columns(item.entity, t, rr.Scalars.columns(scalars=X))

    def lane(self, item):
        rr = self.rr
        t, states, labels = item.payload
        self.stream.log(item.entity, rr.StateConfiguration(
            values=list(labels), labels=[v[0] for v in labels.values()],
            colors=np.array([_rgba(v[1]) for v in labels.values()], np.uint32)), static=True)
        self._columns(item.entity, t, rr.StateChange.columns(state=states))

    def _columns(self, entity, t, columns):
        self.stream.send_columns(entity, indexes=[self.rr.TimeColumn("time", duration=t)],
                                 columns=columns)

    def close(self):
        """Flush and close the file (with its footer)."""
        self.stream.flush()
        self.stream.disconnect()


def _output_items(outputs):
    """The single loops' outputs ``{origin: [(name, t, y)]}``: one entity per view when its
    curves share their grid (smaller file), else one entity per curve."""
    for origin, curves in outputs.items():
        colors = [COLORS[1 + k % (len(COLORS) - 1)] for k in range(len(curves))]
        t0 = curves[0][1]
        if all(np.array_equal(t, t0) for _, t, _ in curves):
            yield _Data("series", origin, (t0, np.column_stack([y for *_, y in curves]),
                                           [pretty(n) for n, *_ in curves], colors, False,
                                           None))
            continue
        for (name, t, y), c in zip(curves, colors):
            yield _Data("series", f"{origin}/{name}", (t, y[:, None], [pretty(name)], [c],
                                                       False, None))


def _rgba(rgb):
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | 0xFF
