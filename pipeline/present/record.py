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
"""
from __future__ import annotations

import re
import uuid
from dataclasses import dataclass, field

import numpy as np

__all__ = ["RECORD_STEP", "Recording", "SwitchedTrace", "exact_trace", "sampled_trace",
           "record_grid", "energy_samples", "running_energy", "pretty", "markdown_matrix"]

RECORD_STEP = 0.01   # s, sampling of the recorded trajectories
STATE_STEP = 0.02    # s, sampling of the recorded states and xᵀSx (switching instants added)
ENERGY_STEP = 0.25   # s, longest gap between two recorded samples of the running J
ENERGY_LEVELS = 200  # J is recorded each time it has grown by 1/200 of its final value
SLIDING = 0          # segment kind of a sliding motion (pipeline.control.simulate.SLIDING)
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


# -- what a switched run shows -------------------------------------------------------------
@dataclass
class SwitchedTrace:
    """The arrays a switched run's tab shows (no simulator objects: a sampled nonlinear run
    fills it as well as an exact one).

    Attributes
    ----------
    t : array
        Recording grid (the switching instants included).
    y : array, len(t) × k
        Output of the loop of σ = 1 alone, of the loop of σ = 2 alone (NaN after a loop's
        own horizon) and, last (drawn on top), of the switched run.
    labels : list of str
        Names of the k columns of ``y``: loop of σ = 1, loop of σ = 2, ``"switched"``.
    t_energy, energy : array, array (len(t_energy) × k)
        The running ``J(t) = ∫₀ᵗ y² dt`` of the same runs, sampled where it grows.
    changes : tuple of arrays
        ``(times, kinds)``: the start of every stretch of the motion, kind 1, 2 or 0
        (sliding). Consecutive kinds differ: one entry per switch after the first.
    sliding : tuple of arrays
        ``(t, 1 + γ)`` sampled inside the sliding intervals, NaN between two intervals.
    t_states : array
        Grid of the states and ``xᵀSx`` (coarser, the switching instants included).
    X : array, len(t_states) × n
        States of the switched run.
    state_names : list of str
    g : array or None
        ``xᵀSx`` of the switched run on ``t_states``.
    t_end : float
        Horizon.
    energy_title : str
        What the running J integrates (the title of its view).
    """

    t: np.ndarray
    y: np.ndarray
    labels: list
    t_energy: np.ndarray
    energy: np.ndarray
    changes: tuple
    sliding: tuple
    t_states: np.ndarray
    X: np.ndarray
    state_names: list
    g: np.ndarray | None
    t_end: float
    energy_title: str = "running J = ∫₀ᵗ y² dt"

    @property
    def n_switches(self):
        return len(self.changes[0]) - 1

    @property
    def sliding_time(self):
        t, kinds = self.changes
        ends = np.append(t[1:], self.t_end)
        return float(np.sum((ends - t)[kinds == SLIDING]))


def record_grid(t_end, extra=(), step=RECORD_STEP):
    """The recording grid of ``[0, t_end]`` with the times ``extra`` merged in."""
    t = np.linspace(0.0, t_end, int(round(t_end / step)) + 1)
    return np.union1d(t, np.asarray(extra, float)) if len(extra) else t


def running_energy(t, y):
    """``∫₀ᵗ y² dt`` on the samples ``t`` (trapezoid)."""
    y2 = np.asarray(y, float) ** 2
    return np.concatenate([[0.0], np.cumsum(np.diff(t) * (y2[1:] + y2[:-1]) / 2)])


def exact_trace(resp, loops, S=None, state_names=(), step=RECORD_STEP,
                state_step=STATE_STEP, energy_step=ENERGY_STEP, fine_step=RECORD_STEP / 10):
    """The :class:`SwitchedTrace` of an exact switched run (``pipeline.control.simulate.Run``).

    Parameters
    ----------
    resp : object with ``.run`` (and optionally ``.states(t)``)
        The switched response (``pipeline.study.Response``).
    loops : dict
        ``label -> response`` of the loop of σ = 1 and the loop of σ = 2 run alone.
    S : array, optional
        The switching matrix of the rule; ``xᵀSx`` is recorded when given.
    state_names : sequence of str
    step, state_step : float
        Recording steps of the outputs and of the states and ``xᵀSx``; every switching
        instant is added to both grids.
    energy_step, fine_step : float
        The running J is integrated (trapezoid) on a ``fine_step`` grid with the
        switching instants, and recorded where it has grown by 1/:data:`ENERGY_LEVELS` of
        its final value, and at least every ``energy_step`` (:func:`energy_samples`).

    Uses only the run's public API: ``segments()``, ``switch_times``, ``sigma``,
    ``states``, ``outputs``, ``t_end``.
    """
    run = resp.run
    segments = run.segments()
    starts = np.array([s[1] for s in segments], float)
    kinds = np.array([s[0] for s in segments], int)
    t = record_grid(run.t_end, run.switch_times, step)
    fine = record_grid(run.t_end, run.switch_times, fine_step)
    runs = {**loops, "switched": resp}
    Y = np.full((t.size, len(runs)), np.nan)
    J = np.full((fine.size, len(runs)), np.nan)
    for k, r in enumerate(runs.values()):
        # a loop alone may run over a shorter horizon than the switched run (an unstable one)
        end = r.run.t_end
        Y[t <= end, k] = r.run.outputs(t[t <= end])[:, 0]
        J[fine <= end, k] = running_energy(fine[fine <= end],
                                           r.run.outputs(fine[fine <= end])[:, 0])
    keep = energy_samples(fine, J, energy_step)
    t_x = record_grid(run.t_end, run.switch_times, state_step)
    X = resp.states(t_x) if hasattr(resp, "states") else run.states(t_x)
    g = None
    if S is not None:
        S = np.asarray(S, float)
        Xs = run.states(t_x)[:, :S.shape[0]]    # a step disturbance's extra state: S is 0 there
        g = np.einsum("ij,jk,ik->i", Xs, S, Xs)
    names = list(state_names) or [f"x{j + 1}" for j in range(X.shape[1])]
    return SwitchedTrace(t, Y, list(runs), fine[keep], J[keep], (starts, kinds),
                         _sliding_samples(run, segments, step), t_x, X, names, g,
                         float(run.t_end))


def sampled_trace(t, outputs, sigma, X, state_names, S=None, energy_from=0.0,
                  step=RECORD_STEP):
    """The :class:`SwitchedTrace` of a sampled run (a nonlinear plant under a controller
    that picks its mode at each sample): σ changes only at samples, so its changes are
    exact for that controller. Curves are thinned to ``step``, keeping every sample where σ
    changes; J is integrated on every sample from ``energy_from`` on (NaN before).

    ``outputs``: ``label -> y`` on ``t``, the loops alone first, the switched run last.
    """
    t, sigma, X = np.asarray(t, float), np.asarray(sigma), np.asarray(X, float)
    change = np.concatenate([[0], np.nonzero(np.diff(sigma))[0] + 1])
    every = max(1, int(round(step / np.median(np.diff(t)))))
    keep = np.union1d(np.arange(0, t.size, every), np.append(change, t.size - 1))
    Y = np.column_stack([np.asarray(y, float) for y in outputs.values()])
    J = np.full(Y.shape, np.nan)
    k0 = int(np.searchsorted(t, energy_from))
    for k in range(Y.shape[1]):
        J[k0:, k] = running_energy(t[k0:], Y[k0:, k])
    g = None
    if S is not None:
        g = np.einsum("ij,jk,ik->i", X[keep], np.asarray(S, float), X[keep])
    return SwitchedTrace(t[keep], Y[keep], list(outputs), t[keep], J[keep],
                         (t[change], sigma[change].astype(int)), (np.empty(0), np.empty(0)),
                         t[keep], X[keep], list(state_names), g, float(t[-1]))


def energy_samples(t, J, longest=ENERGY_STEP, levels=ENERGY_LEVELS):
    """Indices of the samples of the running J (columns of ``J`` on ``t``, NaN past a
    run's end) worth recording: J is monotone, so a sample each time a column has grown by
    ``1/levels`` of its final value, at least one every ``longest`` s, and each column's
    last sample draw it to within ``1/levels``."""
    keep = [np.array([0, t.size - 1]),
            np.searchsorted(t, np.arange(0.0, t[-1], longest))]
    for col in J.T:
        finite = np.nonzero(np.isfinite(col))[0]
        if finite.size == 0:
            continue
        last = finite[-1]
        keep.append([last])
        if col[last] > 0:
            level = np.floor(col[:last + 1] * levels / col[last])
            keep.append(np.nonzero(np.diff(level))[0] + 1)
    return np.unique(np.concatenate(keep).astype(int))


def _sliding_samples(run, segments, step):
    """``1 + γ`` on the grid inside each sliding interval and at its two ends, NaN between
    intervals (so the viewer does not join them)."""
    ts, vs = [], []
    for (kind, a, b) in segments:
        if kind != SLIDING:
            continue
        inside = np.arange(np.ceil(a / step) * step, b, step)
        tt = np.unique(np.concatenate([[a], inside[inside > a], [np.nextafter(b, a)]]))
        if ts:
            ts.append([tt[0]])
            vs.append([np.nan])
        ts.append(tt)
        vs.append(run.sigma(tt))
    if not ts:
        return np.empty(0), np.empty(0)
    return np.concatenate(ts), np.concatenate(vs)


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
        loops = labels[:-1]
        colors = COLORS[1:len(labels)] + [COLORS[0]]        # the switched run black, on top
        widths = [1.0] * len(loops) + [2.0]
        self.series(f"{base}/y", trace.t, trace.y, labels, colors, widths=widths)
        self.series(f"{base}/J", trace.t_energy, trace.energy, labels, colors, widths=widths)
        times, kinds = trace.changes
        names = {1: f"σ = 1 · {loops[0]}" if len(loops) > 0 else "σ = 1",
                 2: f"σ = 2 · {loops[1]}" if len(loops) > 1 else "σ = 2",
                 SLIDING: "sliding"}
        lane_colors = {1: COLORS[1], 2: COLORS[2], SLIDING: COLORS[3]}
        self.lane(f"{base}/sigma_lane", times, [_state(k) for k in kinds],
                  {_state(k): (names[k], lane_colors[k]) for k in (1, 2, SLIDING)})
        # σ at its switching instants only (NaN while sliding, where 1 + γ is drawn)
        sigma = np.where(kinds == SLIDING, np.nan, kinds.astype(float))
        self.series(f"{base}/sigma/mode", np.append(times, trace.t_end),
                    np.append(sigma, sigma[-1]), ["σ"], [COLORS[0]], step=True)
        if trace.sliding[0].size:
            self.series(f"{base}/sigma/sliding", *trace.sliding, ["1 + γ (sliding)"],
                        [COLORS[3]])
        # each state divided by its largest |value|: one view, every state readable
        scale = np.nanmax(np.abs(trace.X), axis=0)
        scale[~(scale > 0)] = 1.0
        self.series(f"{base}/states", trace.t_states, trace.X / scale,
                    [f"{pretty(n)} ÷ {s:.3g}" for n, s in zip(trace.state_names, scale)],
                    COLORS[4:4 + len(scale)] if len(scale) <= len(COLORS) - 4 else None)
        if trace.g is not None:
            self.series(f"{base}/xSx", trace.t_states, trace.g, ["xᵀSx"], [COLORS[0]])
        title = pretty(title)
        slide = f", sliding {trace.sliding_time:.3g} s" if trace.sliding_time > 0 else ""

        y_axis, y_off = _on_scale(trace.t, trace.y, window)
        j_axis, j_off = _on_scale(trace.t_energy, trace.energy, window)

        def view(kind, path, what, y_range=None):
            return _View(kind, f"{base}/{path}", f"{title} · {what}", window, y_range)

        def off(columns):
            return f" ({', '.join(labels[k] for k in columns)} off scale)" if columns else ""
        bottom = [view("plot", "sigma", "σ, and 1 + γ while sliding")]
        if trace.g is not None:
            bottom.append(view("plot", "xSx", "xᵀSx"))
        bottom.append(view("plot", "states", "states, each ÷ its max |x|"))
        stack = _Stack((
            _Stack((view("plot", "y", "y: switched and each loop alone" + off(y_off), y_axis),
                    view("plot", "J", trace.energy_title + (" (zoomed)" if j_off else ""),
                         j_axis)), (2.0, 1.0), horizontal=True),
            view("lane", "sigma_lane", f"σ: {trace.n_switches} switches{slide}"),
            _Stack(tuple(bottom), horizontal=True)), (3.0, 1.0, 2.0))
        self._tab(tab).parts.append(stack)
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
        lines = [f"## {pretty(title)}"] + ([note] if note else [])
        matrices = {pretty(name): M for name, M in matrices.items()}
        rows = []

        def flush():
            if rows:
                lines.append(markdown_matrix(np.vstack([r for _, r in rows]),
                                             [n for n, _ in rows], _columns(columns, rows[0][1])))
                rows.clear()
        for name, M in matrices.items():
            M = np.atleast_2d(np.asarray(M, float))
            if M.shape[0] == 1:
                rows.append((name, M))
                continue
            flush()
            lines.append(f"**{name}**\n\n" + markdown_matrix(M, None, _columns(columns, M)))
        flush()
        self.text(entity, "\n\n".join(lines))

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
        ids = _Ids(self.recording_id)
        nodes = sorted(self.root.children.values(), key=lambda n: n.name == "design")
        tabs = [self._container(rrb, node, ids, node.name) for node in nodes]
        first = next((i for i, node in enumerate(nodes) if node.has_switched), 0)
        root = ids.give(rrb.Tabs(*tabs, active_tab=first if tabs else None), "/root")
        return rrb.Blueprint(root, rrb.BlueprintPanel(state="collapsed"),
                             rrb.SelectionPanel(state="collapsed"),
                             rrb.TimePanel(state="collapsed"))

    def _container(self, rrb, node, ids, path):
        parts = [self._part(rrb, p, ids, f"{path}/{i}") for i, p in enumerate(node.parts)]
        subs = [self._container(rrb, child, ids, f"{path}/{name}")
                for name, child in node.children.items()]
        if subs:
            if parts:
                subs.insert(0, ids.give(rrb.Grid(*parts, name="runs"), f"{path}/grid"))
            return ids.give(rrb.Tabs(*subs, name=node.name), path)
        if len(parts) == 1 and not isinstance(node.parts[0], _View):
            parts[0].name = node.name
            return parts[0]
        return ids.give(rrb.Grid(*parts, name=node.name), path)

    def _part(self, rrb, part, ids, path):
        if isinstance(part, _Stack):
            kids = [self._part(rrb, p, ids, f"{path}/{i}") for i, p in enumerate(part.parts)]
            if part.horizontal:
                c = rrb.Horizontal(*kids, column_shares=part.shares, name=part.name)
            else:
                c = rrb.Vertical(*kids, row_shares=part.shares, name=part.name)
            return ids.give(c, path)
        if part.kind == "text":
            return ids.give(rrb.TextDocumentView(origin=part.origin, name=part.title), path)
        axis = None
        if part.window is not None:
            axis = rrb.TimeAxis(view_range=rrb.TimeRange(
                start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
                end=rrb.TimeRangeBoundary.absolute(seconds=float(part.window))))
        if part.kind == "lane":
            return ids.give(rrb.StateTimelineView(origin=part.origin, name=part.title,
                                                  time_view=axis), path)
        y_axis = None if part.y_range is None else rrb.ScalarAxis(range=part.y_range)
        return ids.give(rrb.TimeSeriesView(origin=part.origin, name=part.title, axis_x=axis,
                                           axis_y=y_axis, plot_legend=rrb.PlotLegend("RightTop")),
                        path)

    def write(self, path):
        """Write every item to ``path`` and close the file (with its footer)."""
        import rerun as rr
        stream = rr.RecordingStream(self.application_id, recording_id=self.recording_id,
                                    send_properties=False)
        stream.set_log_time_enabled(False)
        stream.set_log_tick_enabled(False)
        stream.save(str(path), default_blueprint=self.blueprint())
        for entity, sections in self.documents.items():
            stream.log(entity, rr.TextDocument("\n\n".join(sections),
                                               media_type=rr.MediaType.MARKDOWN), static=True)
        for item in self._items_with_outputs():
            index = None
            if item.kind == "series":
                t, X, names, colors, step, widths = item.payload
                stream.log(item.entity, rr.SeriesLines(
                    names=names, colors=colors, widths=widths,
                    interpolation_mode="StepAfter" if step else None), static=True)
                index = t
                columns = rr.Scalars.columns(scalars=X)
            else:                                        # a lane
                t, states, labels = item.payload
                stream.log(item.entity, rr.StateConfiguration(
                    values=list(labels), labels=[v[0] for v in labels.values()],
                    colors=np.array([_rgba(v[1]) for v in labels.values()], np.uint32)),
                    static=True)
                index = t
                columns = rr.StateChange.columns(state=states)
            stream.send_columns(item.entity, indexes=[rr.TimeColumn("time", duration=index)],
                                columns=columns)
        stream.flush()
        stream.disconnect()

    def _items_with_outputs(self):
        """The logged items, then the single loops' outputs: one entity per view when its
        curves share their grid (smaller file), else one entity per curve."""
        yield from self.items
        for origin, curves in self.outputs.items():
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


def _rgba(rgb):
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | 0xFF


def _columns(columns, M):
    n = np.atleast_2d(M).shape[1]
    if columns is not None and len(columns) == n:
        return [pretty(c) for c in columns]
    return [f"c{j + 1}" for j in range(n)]


class _Ids:
    """Blueprint ids from the recording id and each part's place (rerun draws random ones),
    so that two writes of the same recording give the same blueprint."""

    def __init__(self, recording_id):
        self.namespace = uuid.uuid5(uuid.NAMESPACE_URL, f"thesis-replication/{recording_id}")

    def give(self, part, path):
        part.id = uuid.uuid5(self.namespace, path)
        return part
