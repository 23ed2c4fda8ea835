"""One rerun file per chapter or study (or, beyond :data:`MAX_RECORDINGS` runs, one per
group of runs: the web viewer's time to show a file grows with its recordings), written
without a viewer and as deterministically as rerun 0.41 allows (fixed recording ids, no
wall-clock properties, no log time, blueprint ids derived from the recording id and the
view's place).

A file holds **one recording per run**, listed by name under *Sources* in the viewer's
left panel, and one default blueprint per kind of run, so the viewer lays out a handful of
views whatever the number of runs: what the web viewer takes to open a file grows with its
views (chapter 6 with 151 views: 46 s after the viewer's start, with 9: 11–15 s, while a
one-curve file took 15–21 s; 2 cores at load 12–24). The viewer opens the file's last
recording: the switched run that fills the shared time window is written last.

* a **switched run** (:meth:`Recording.switched_run`): its output y with the two loops run
  alone on the same axes (the switched run a wide light grey band drawn first, each loop a
  thin line over it, so a loop that the switched run follows stays visible), the running
  ``J(t) = ∫₀ᵗ y² dt`` of all three, σ as a lane of its exact switching instants (mode 1,
  mode 2, sliding), σ as steps with the Filippov value 1 + γ inside each sliding
  interval, ``xᵀSx``, and the states, each divided by its largest |value|;
* single loops' outputs, one recording per view (:meth:`Recording.output`);
* beside the views of every recording, a Markdown document: what the run shows (switches,
  J of each curve, with units) and the design (gains and switching matrices as tables,
  :meth:`Recording.design`).

Units (the legend's names and the document) come from :data:`UNITS` and the model or
study file's ``units``. The curves are thinned in :mod:`pipeline.present.traces`.
"""
from __future__ import annotations

import contextlib
import os
import re
import subprocess
import sys
import tempfile
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.present.markdown import unique
# the trace API is re-exported: pipeline.present.artifacts and older callers import it here
from pipeline.present.traces import (RECORD_STEP, SLIDING, TOLERANCE, SwitchedTrace, decimate,
                                     exact_trace, record_grid, running_energy, sampled_trace)

__all__ = ["RECORD_STEP", "Recording", "SwitchedTrace", "exact_trace", "sampled_trace",
           "record_grid", "decimate", "running_energy", "pretty", "markdown_matrix", "UNITS"]

# loop of σ = 1, loop of σ = 2, sliding; then colours for further series
COLORS = [(20, 20, 20), (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40),
          (148, 103, 189), (140, 86, 75), (227, 119, 194), (127, 127, 127)]
SWITCHED = (175, 175, 175)       # the switched run: a wide light grey band, drawn first
SWITCHED_WIDTH, LOOP_WIDTH = 6.0, 1.5
PRETTY = {"d_delta": "Δδ", "d_omega": "Δω", "d_Eq": "ΔE′q", "d_Efd": "ΔEfd",
          "deltaB": "δB", "deltaE": "δE"}
_NAMES = re.compile(r"(?<![\w])(" + "|".join(PRETTY) + r")(?![\w])")
# the thesis's per-unit model (a model or study file's `units` adds to or overrides these)
UNITS = {"d_delta": "rad", "d_omega": "pu", "d_Eq": "pu", "d_Efd": "pu"}
OFF_SCALE = 5.0      # a loop alone this many times larger than the switched run is cut there
                     # (an unstable loop alone would frame the view on itself)
LANE = "σ"           # the lane's entity: the viewer prints its path above the lane
BUSY_SWITCHES = 10   # the run the viewer opens on switches at least this often, if one does
# Recordings per file: the web viewer's time to show a file grows with them (chapter 6's 30
# in one file: 3.1-4.6 s, 8 of them: 2.0-3.4 s, in software rendering here); a larger set
# is written as one file per group of runs.
MAX_RECORDINGS = 12
SWITCHED_APP, ALONE_APP = "", "-loops-alone"      # application id suffixes (ASCII)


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


# -- what is recorded ----------------------------------------------------------------------
@dataclass
class _Data:
    kind: str            # "series" or "lane"
    entity: str          # path inside the run's recording
    payload: tuple


@dataclass
class _Run:
    """One recording of the file: a switched run, or one view of single loops."""

    kind: str            # "switched" or "alone"
    name: str            # shown under Sources: "scenario 1 · mB · Δδ"
    summary: str         # Markdown heading its document
    group: str = ""      # the runs' group ("scenario 1"): a file of its own in a large set
    items: list = field(default_factory=list)
    window: float | None = None
    has_xsx: bool = False
    switches: int = 0


class Recording:
    """Collects runs and the design document, then writes one ``.rrd`` (:meth:`write`).

    Parameters
    ----------
    application_id, recording_id : str
    units : dict, optional
        ``{state or output: unit}`` added to :data:`UNITS` (a study file's ``units``).
    """

    def __init__(self, application_id, recording_id, units=None):
        self.application_id, self.recording_id = application_id, recording_id
        self.units = {**UNITS, **(units or {})}
        self.runs = []                   # _Run, written in this order
        self.outputs = {}                # view origin -> _Run of single loops
        self.sections = []               # the design document, Markdown sections

    @property
    def items(self):
        """Every recording to write (empty: the file is not written)."""
        return self.runs + list(self.outputs.values())

    def unit_of(self, name):
        """The unit of a state or output ``name`` ("" when unknown)."""
        return self.units.get(str(name), "")

    def _quantity(self, output, text=""):
        """``"Δδ (rad)"`` for the output; its name is looked for in ``text`` when unknown."""
        if output is None:
            output = next((n for n in self.units
                           if re.search(rf"(?<!\w){re.escape(n)}(?!\w)", text)), None)
        if output is None:
            return "y", ""
        unit = self.unit_of(output)
        return pretty(output) + (f" ({unit})" if unit else ""), unit

    # -- what chapters and studies log -----------------------------------------------------
    def switched_run(self, base, tab, title, trace, window=None):
        """A switched run's recording (see the module docstring), named after ``tab``
        (``(group, run)``, e.g. ``("scenario 1", "mB · Δδ")``); ``window``: seconds shown
        at first. ``base`` (the run's entity path) and ``title`` are searched for the
        output's name when the trace does not know it (its unit labels y and J)."""
        # "switched" as a group says nothing here: every recording of the kind is one
        name = " · ".join(pretty(part) for part in tab if part != "switched")
        quantity, unit = self._quantity(trace.output, f"{base} {title} {' '.join(tab)}")
        run = _Run("switched", name, "", group=str(tab[0]), window=window,
                   has_xsx=trace.g is not None, switches=trace.n_switches)
        labels = [pretty(label) for label in trace.labels]
        _log_outputs(run, trace, labels, quantity, unit)
        _log_sigma(run, trace, labels[:-1])
        _log_states(run, trace)
        run.summary = _run_summary(name, trace, labels, unit)
        self.runs.append(run)

    def output(self, origin, name, t, y, tab, title, window=None):
        """One single loop's output as series ``name`` of the view ``origin`` (one
        recording per view, named after ``tab`` and ``title``)."""
        if origin not in self.outputs:
            label = f"{pretty(tab)} · {pretty(title)}"
            self.outputs[origin] = _Run("alone", label, f"## {label}\n\nEach loop alone from "
                                        "the same start; the switched runs are recordings "
                                        "of their own (in this file, or in the files beside "
                                        "it when there are many).", group=str(tab),
                                        window=window)
        run = self.outputs[origin]
        quantity, _ = self._quantity(None, f"{origin} {title}")
        run.items.append((f"{pretty(name)} · {quantity}", np.asarray(t, float),
                          np.asarray(y, float)))

    def design(self, title, matrices, columns=None, note=""):
        """A section of the design document: ``matrices`` ``{name: array}``; consecutive
        one-row arrays (gains) share one table, other arrays get a table each."""
        self.sections.append(_design_section(title, matrices, columns, note))

    def document(self, run):
        """The Markdown shown beside ``run``'s views: the run, then the design."""
        guide = ("*Each run is a recording of its own: pick another under **Sources** "
                 "in the left panel.*")
        return "\n\n".join([run.summary, guide, *self.sections])

    # -- writing ---------------------------------------------------------------------------
    def blueprint(self, kind):
        """The default blueprint of the runs of ``kind`` ("switched" or "alone")."""
        import rerun.blueprint as rrb
        runs = [r for r in self.items if r.kind == kind]
        window = max((r.window for r in runs if r.window is not None), default=None)
        return _Blueprint(rrb, f"{self.recording_id}/{kind}").build(
            kind, window, any(r.has_xsx for r in runs))

    def write(self, path):
        """Write every run as a recording of its own (each written apart, then joined by
        :func:`_merge`): all into ``path``, or, beyond :data:`MAX_RECORDINGS`, one file
        per group of runs (:meth:`files`). Returns the paths written."""
        files, k = self.files(path), 0
        for file, runs in files.items():
            self._write_file(file, runs, k)
            k += len(runs)
        return list(files)

    def files(self, path):
        """``{file: runs}``: every run in ``path`` when there are at most
        :data:`MAX_RECORDINGS`; else ``path`` holds the group of the run the viewer opens
        first (:meth:`_ordered`) and each other group is ``<stem>-<group>.rrd`` beside it,
        in the order the groups were logged."""
        path, runs = Path(path), self.items
        if len(runs) <= MAX_RECORDINGS:
            return {path: runs}
        first = self._ordered(runs)[-1].group
        groups = [first] + list(dict.fromkeys(r.group for r in runs if r.group != first))
        taken, files = {path.stem}, {}
        for group in groups:
            stem = path.stem if group == first else unique(f"{path.stem}-{_slug(group)}",
                                                            taken)
            files[path.with_name(stem + path.suffix)] = [r for r in runs if r.group == group]
        return files

    def _write_file(self, path, runs, start):
        """``runs`` into the file ``path`` (recording ids numbered from ``start``)."""
        with tempfile.TemporaryDirectory() as tmp:
            parts, first = [], set()
            for k, run in enumerate(self._ordered(runs), start):
                app = self.application_id + (SWITCHED_APP if run.kind == "switched"
                                              else ALONE_APP)
                part = Path(tmp) / f"{k:03d}.rrd"
                blueprint = self.blueprint(run.kind) if run.kind not in first else None
                first.add(run.kind)
                _write_run(part, app, f"{self.recording_id}-{k:03d}", run,
                           self.document(run), blueprint)
                parts.append(part)
            _merge(parts, path)

    @staticmethod
    def _ordered(runs):
        """The order in a file: the viewer opens its last recording, so the default run
        comes last (the Sources list sorts them by name anyway): the first switched run
        of the longest window (the window every run's views open on, so that the run
        first seen fills it) that switches at least :data:`BUSY_SWITCHES` times (σ's
        views then show something), else the first of the longest window."""
        runs = [r for r in runs if r.kind != "switched"] + \
               [r for r in runs if r.kind == "switched"]
        switched = [k for k, r in enumerate(runs) if r.kind == "switched"]
        if not switched:
            return runs
        span = lambda k: np.inf if runs[k].window is None else runs[k].window
        longest = [k for k in switched if span(k) == max(span(j) for j in switched)]
        first = next((k for k in longest if runs[k].switches >= BUSY_SWITCHES), longest[0])
        return runs[:first] + runs[first + 1:] + [runs[first]]


def _slug(group):
    """A group's name in a file name: ASCII letters and digits, ``-`` between words."""
    return re.sub(r"[^0-9a-z]+", "-", group.lower()).strip("-") or "runs"


# -- what a switched run logs --------------------------------------------------------------
def _log_outputs(run, trace, labels, quantity, unit):
    """y and the running J: the switched run first (a wide grey band under the loops),
    a loop alone that dwarfs it cut at :data:`OFF_SCALE` times its size (named so)."""
    order = [len(labels) - 1] + list(range(len(labels) - 1))
    colors = [SWITCHED] + COLORS[1:len(labels)]
    widths = [SWITCHED_WIDTH] + [LOOP_WIDTH] * (len(labels) - 1)
    j_unit = f" ({unit}²·s)" if unit else ""
    for entity, t, Y, what in (("/y", trace.t, trace.y, quantity),
                               ("/J", trace.t_energy, trace.energy, "J" + j_unit)):
        Y, cut = _cut_off_scale(Y)
        names = [f"{labels[k]} · {what}" if k == len(labels) - 1 else
                 labels[k] + (f" (cut at {OFF_SCALE:g}× the switched run)" if cut[k] else "")
                 for k in order]
        run.items.append(_Data("series", entity, (t, Y[:, order], names, colors, False,
                                                  widths)))


def _cut_off_scale(Y):
    """``Y`` (the switched run last) with each other column NaN where it exceeds
    :data:`OFF_SCALE` times the switched run's largest |value|, and which columns were."""
    ref = np.nanmax(np.abs(Y[:, -1])) if np.isfinite(Y[:, -1]).any() else 0.0
    if not ref > 0:
        return Y, [False] * Y.shape[1]
    over = np.abs(Y) > OFF_SCALE * ref
    over[:, -1] = False
    return np.where(over, np.nan, Y), list(over.any(axis=0))


def _log_sigma(run, trace, loops):
    """σ as a lane at the exact switching instants, as a step plot, and 1 + γ inside the
    sliding intervals."""
    times, kinds = trace.changes
    names = {1: f"σ = 1 · {loops[0]}" if len(loops) > 0 else "σ = 1",
             2: f"σ = 2 · {loops[1]}" if len(loops) > 1 else "σ = 2",
             SLIDING: "sliding"}
    lane_colors = {1: COLORS[1], 2: COLORS[2], SLIDING: COLORS[3]}
    run.items.append(_Data("lane", f"/{LANE}", (times, [_state(k) for k in kinds],
                                                {_state(k): (names[k], lane_colors[k])
                                                 for k in (1, 2, SLIDING)})))
    # σ at its switching instants only (NaN while sliding, where 1 + γ is drawn)
    sigma = np.where(kinds == SLIDING, np.nan, kinds.astype(float))
    run.items.append(_Data("series", "/sigma/mode", (np.append(times, trace.t_end),
                                                     np.append(sigma, sigma[-1])[:, None],
                                                     ["σ (1 or 2)"], [COLORS[0]], True, None)))
    if trace.sliding[0].size:
        run.items.append(_Data("series", "/sigma/sliding",
                               (trace.sliding[0], trace.sliding[1][:, None],
                                ["1 + γ (sliding)"], [COLORS[3]], False, None)))


def _log_states(run, trace):
    """The states, each divided by its largest |value|, and xᵀSx when the trace has it."""
    scale = np.nanmax(np.abs(trace.X), axis=0)
    scale[~(scale > 0)] = 1.0
    names = [f"{pretty(n)} ÷ {s:.3g}" for n, s in zip(trace.state_names, scale)]
    colors = COLORS[4:4 + len(scale)] if len(scale) <= len(COLORS) - 4 else None
    run.items.append(_Data("series", "/states", (trace.t_states, trace.X / scale, names,
                                                 colors, False, None)))
    if trace.g is not None:
        run.items.append(_Data("series", "/xSx", (trace.t_states, trace.g[:, None],
                                                  ["xᵀSx (σ = 2 where > 0)"], [COLORS[0]],
                                                  False, None)))


def _run_summary(name, trace, labels, unit):
    """The run's heading: switches, sliding time and each curve's J over the horizon."""
    slide = f", sliding {trace.sliding_time:.3g} s" if trace.sliding_time > 0 else ""
    finals = []
    for label, col in zip(labels, trace.energy.T):
        last = col[np.isfinite(col)]
        finals.append(f"{label} {last[-1]:.4g}" if last.size else f"{label} –")
    j_unit = f" {unit}²·s" if unit else ""
    return (f"## {name}\n\nσ: {trace.n_switches} switches{slide}. "
            f"{trace.energy_title} at {trace.t_end:g} s ({j_unit.strip() or 'no unit'}): "
            + ", ".join(finals) + ".\n\nCurves thinned to within "
            f"{TOLERANCE:.1%} of their range; σ's switching instants are exact.")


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


# -- the blueprints ------------------------------------------------------------------------
class _Blueprint:
    """The default blueprint of one kind of run. Ids come from the recording id and each
    part's place (rerun draws random ones), so that two writes give the same blueprint."""

    def __init__(self, rrb, namespace):
        self.rrb = rrb
        self.namespace = uuid.uuid5(uuid.NAMESPACE_URL, f"thesis-replication/{namespace}")

    def give(self, part, path):
        part.id = uuid.uuid5(self.namespace, path)
        return part

    def build(self, kind, window, xsx):
        """The views, the run's document beside them; the left panel open (its Sources
        list the runs), the others collapsed."""
        rrb = self.rrb
        views = self.switched(window, xsx) if kind == "switched" else self.alone(window)
        doc = self.give(rrb.TextDocumentView(origin="/document", name="this run and the "
                                             "design"), "/document")
        top = self.give(rrb.Horizontal(views, doc, column_shares=(3.0, 1.1)), "/top")
        return rrb.Blueprint(top, rrb.BlueprintPanel(state="expanded"),
                             rrb.SelectionPanel(state="collapsed"),
                             rrb.TimePanel(state="collapsed"))

    def switched(self, window, xsx):
        """y tall (its axis then gets ticks every 0.1 or so) over the σ lane; J, σ, xᵀSx
        and the states in a column beside them."""
        rrb = self.rrb
        lane = self.give(rrb.StateTimelineView(origin=f"/{LANE}", name="σ: mode 1, mode 2 "
                                               "or sliding, at its exact switching instants",
                                               time_view=self.time_axis(window)), "/lane")
        main = self.give(rrb.Vertical(
            self.plot("/y", "y: switched run (grey band) and each loop alone", window), lane,
            row_shares=(3.2, 0.5)), "/main")
        side = [self.plot("/J", "running J = ∫₀ᵗ y² dt", window),
                self.plot("/sigma", "σ, and 1 + γ while sliding", window)]
        if xsx:
            side.append(self.plot("/xSx", "xᵀSx (σ = 2 where > 0)", window))
        side.append(self.plot("/states", "states, each ÷ its max |x|", window))
        column = self.give(rrb.Vertical(*side, row_shares=[1.4] + [1.0] * (len(side) - 1)),
                           "/side")
        return self.give(rrb.Horizontal(main, column, column_shares=(2.0, 1.0)), "/views")

    def alone(self, window):
        return self.give(self.rrb.Vertical(self.plot("/y", "y of each loop alone", window)),
                         "/views")

    def plot(self, origin, title, window):
        rrb = self.rrb
        return self.give(rrb.TimeSeriesView(origin=origin, name=title,
                                            axis_x=self.time_axis(window),
                                            plot_legend=rrb.PlotLegend("RightTop")), origin)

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
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _write_run(path, application_id, recording_id, run, document, blueprint):
    """One run as one recording file (its name, its document, its items)."""
    writer = _Writer(application_id, recording_id)
    writer.save(path, blueprint)
    writer.stream.send_recording_name(run.name)
    writer.document("/document", document)
    items = run.items if run.kind == "switched" else _alone_items(run.items)
    for item in items:
        writer.item(item)
    writer.close()


def _alone_items(curves):
    """The curves ``[(name, t, y)]`` of one view of single loops, thinned: one entity when
    they share their grid (smaller file), else one entity per curve."""
    colors = [COLORS[1 + k % (len(COLORS) - 1)] for k in range(len(curves))]
    t0 = curves[0][1]
    if all(np.array_equal(t, t0) for _, t, _ in curves):
        Y = np.column_stack([y for *_, y in curves])
        keep = decimate(t0, Y)
        return [_Data("series", "/y", (t0[keep], Y[keep], [n for n, *_ in curves], colors,
                                       False, None))]
    items = []
    for k, ((name, t, y), c) in enumerate(zip(curves, colors)):
        keep = decimate(t, y)
        items.append(_Data("series", f"/y/{k}", (t[keep], y[keep, None], [name], [c], False,
                                                 None)))
    return items


def _rerun_cli():
    """The rerun binary shipped with the Python package (no Python wrapper around it)."""
    import importlib.util
    spec = importlib.util.find_spec("rerun_cli")
    return str(Path(list(spec.submodule_search_locations)[0]) / "rerun")


def _merge(parts, path):
    """The recordings ``parts`` into one file ``path``, in their order, with a footer:
    ``rerun rrd filter`` with nothing to filter (``rrd merge`` would order the
    recordings at random, and the viewer opens the last one)."""
    done = subprocess.run([_rerun_cli(), "rrd", "filter", *map(str, parts), "-o", str(path)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise RuntimeError(f"{path}: rerun rrd filter failed: {tail}")


class _Writer:
    """One rerun recording being written: no wall-clock properties, no log time or tick,
    every item static or on the ``time`` index; one method per kind of item."""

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

    def document(self, entity, markdown):
        self.stream.log(entity, self.rr.TextDocument(markdown,
                                                     media_type=self.rr.MediaType.MARKDOWN),
                        static=True)

    def item(self, item):
        (self.series if item.kind == "series" else self.lane)(item)

    def series(self, item):
        rr = self.rr
        t, X, names, colors, step, widths = item.payload
        self.stream.log(item.entity, rr.SeriesLines(
            names=names,
            colors=np.array([_rgba(c) for c in colors], np.uint32) if colors else None,
            widths=widths, interpolation_mode="StepAfter" if step else None), static=True)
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


def _rgba(color):
    r, g, b, *a = color
    return (r << 24) | (g << 16) | (b << 8) | (a[0] if a else 0xFF)
