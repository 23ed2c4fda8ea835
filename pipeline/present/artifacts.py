"""The products of one run — tables, figures, a recording and a report — collected while
the run computes and written together at the end into a staged output folder.

Chapters (``pipeline.replication.chapter``) and studies (``pipeline.study.report``) both use it, so
every table and figure names the script and the function that made it in the same way.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from pipeline.present import figures
from pipeline.runtime.outputs import OutputDir
from pipeline.runtime.parallel import in_parallel
from pipeline.runtime.progress import say
from pipeline.present.record import Recording, exact_trace, record_grid, sampled_trace
from pipeline.present.document import Report

CSV_FLOAT = "%.10g"


def in_notebook():
    """Whether this runs in a Jupyter kernel (tables and figures are then shown inline)."""
    return "ipykernel" in sys.modules


def _show(obj, caption):
    from IPython.display import Markdown, display
    display(Markdown(f"**{caption}**"), obj)


class Artifacts:
    """Collects what a run will write; :meth:`write` writes it all at once.

    Parameters
    ----------
    title : str
        Report title.
    script : str
        What produced the run (a chapter script's path, or the study command), named under
        every table and figure.
    recording_id : str
        Fixed id of the rerun recording (so reruns differ as little as rerun allows).
    report : pipeline.present.document.Report, optional
        The report to fill (default: a new ``Report(title)``); a caller passes its own
        subclass for blocks of its own (the chapters: ``ThesisReport``).
    """

    def __init__(self, title, script, recording_id, report=None):
        self.script = script
        self.report = report if report is not None else Report(title)
        self.recording = Recording(f"thesis-replication-{recording_id}",
                                   recording_id=recording_id)
        self.tables = {}
        self.figures = []
        self.files = {}
        self.texts = {}
        self.writers = {}
        self.drawn = {}        # figure name: PNG bytes already drawn (inline in a notebook)

    def add_table(self, name, df, caption, made_by, verdict_column="verdict", fold=False):
        """Keep a table for ``tables/<name>.csv`` and show it in the report (``fold``:
        folded under its caption, for material a reader does not need first)."""
        self.tables[name] = df
        if in_notebook():
            _show(df, f"{caption} ({name}.csv)")
        self.report.table(df, f"{caption} — [tables/{name}.csv](tables/{name}.csv), made "
                              f"by {self.script} ({made_by})", verdict_column=verdict_column,
                          fold=fold)

    def add_csv(self, name, df):
        """A CSV file written beside the report (not shown as a table)."""
        self.files[name] = df

    def add_text_file(self, name, text):
        """A text file written beside the report (e.g. a model file)."""
        self.texts[name] = text

    def add_written_file(self, name, write):
        """A file written beside the report by ``write(path)`` (e.g. a Parquet table), in the
        staging folder like every other file, so the folder's marker lists it."""
        self.writers[name] = write

    def add_figure(self, name, builder, args, caption, made_by):
        """Queue a figure: ``builder(*args)`` (a function of ``pipeline.present.figures``) makes it.

        Figures are drawn at :meth:`write`, on every core.
        """
        self.figures.append((name, builder, args))
        if in_notebook():          # drawn here too, so the cell shows it
            import io

            from IPython.display import Image
            buf = io.BytesIO()
            figures.save(builder(*args), buf)
            self.drawn[name] = buf.getvalue()      # the same bytes figures.draw would write
            _show(Image(data=self.drawn[name], format="png"), caption)
        self.report.figure(Path("figures") / f"{name}.png",
                           f"{caption} (made by {self.script}, {made_by})")

    def record_switched(self, entity, resp, loops, tab, state_names, S=None, window=None,
                        title=None):
        """A switched run's tab in the recording: y with its two loops run alone, running
        J, σ at its exact switching instants (lane and steps, 1 + γ while sliding), xᵀSx
        when the rule's ``S`` is given, one view per state.

        Parameters
        ----------
        entity : str
            Entity path of the run (``/switched/scenario1/mB/d_delta``).
        resp : pipeline.study.Response
            The switched run.
        loops : dict
            ``{label: Response}`` of the loop of σ = 1 and the loop of σ = 2 run alone.
        tab : tuple of str
            ``(group, run)``, e.g. ``("scenario 1", "mB · Δδ")``; ``run`` is also the
            short prefix of every view title unless ``title`` is given.
        state_names : sequence of str
        S : array, optional
            The switching matrix the run used (Algorithm II's S or Algorithm I's M).
        window : float, optional
            At most this many seconds shown at first (default: the horizon); less when the
            three runs settle (2 %) and stop switching earlier.
        """
        trace = exact_trace(resp, loops, S, state_names)
        self.recording.switched_run(entity, tuple(tab), title or tab[-1], trace,
                                    _shown(resp, loops, window))

    def record_sampled_switched(self, entity, t, outputs, sigma, states, tab, state_names,
                                S=None, energy_from=0.0, energy_title=None, window=None):
        """As :meth:`record_switched` for a sampled run (a nonlinear plant under a sampled
        controller): ``outputs`` ``{label: y}`` on the samples ``t`` (the loops alone first,
        the switched run last), its mode ``sigma`` and ``states`` on the same samples; the
        running J from ``energy_from`` on."""
        trace = sampled_trace(t, outputs, sigma, states, state_names, S, energy_from)
        if energy_title:
            trace.energy_title = energy_title
        self.recording.switched_run(entity, tuple(tab), tab[-1], trace, window)

    def record_output(self, view, name, resp, tab, title, window=None):
        """A single loop's output y as series ``name`` of the shared view ``view`` (an
        entity path) in ``tab``."""
        t = record_grid(resp.run.t_end)
        self.recording.output(view, name, t, resp.run.outputs(t)[:, 0], tab, title, window)

    def record_design(self, title, matrices, columns=None, note=""):
        """A section (gains, switching matrices as Markdown tables) of the recording's one
        design document; ``columns``: column labels (e.g. the state names)."""
        self.recording.design(title, matrices, columns, note)

    def write(self, out, recording_name):
        """Draw the figures, write tables, files, recording and report into ``out``.

        ``out`` is an :class:`~pipeline.runtime.outputs.OutputDir` or a folder path; the folder is
        replaced only when everything has been written.
        """
        out = out if isinstance(out, OutputDir) else OutputDir(out)
        say(f"writing {len(self.tables)} tables, {len(self.figures)} figures, the recording "
            f"and the report")
        with out:
            in_parallel(figures.draw, [(builder, args, out.path(f"figures/{name}.png"))
                                       for name, builder, args in self.figures
                                       if name not in self.drawn], what="figures")
            for name, png in self.drawn.items():
                out.path(f"figures/{name}.png").write_bytes(png)
            for name, df in self.files.items():
                df.to_csv(out.path(name), index=False, float_format=CSV_FLOAT)
            for name, text in self.texts.items():
                out.path(name).write_text(text, encoding="utf-8")
            for name, write in self.writers.items():
                write(out.path(name))
            for name, df in self.tables.items():
                df.to_csv(out.path(f"tables/{name}.csv"), index=False, float_format=CSV_FLOAT)
            if self.recording.items:      # a run with no trajectories writes no recording
                self.recording.write(out.path(f"{recording_name}.rrd"))
            out.path("report.md").write_text(self.report.markdown(out.stage), encoding="utf-8")
            out.path("report.html").write_text(self.report.html(out.stage), encoding="utf-8")
        return out.target


SHOW_PAST_SETTLING = 1.5    # a switched run's views show 1.5 × the longest settling time


def _shown(resp, loops, window):
    """Seconds a switched run's views show: ``window`` (or the horizon), cut to 1.5 × the
    longest 2 % settling time of the run and its loops, but never before its last switch
    nor below 1 s."""
    limit = window if window is not None else resp.run.t_end
    settle = [r.metrics.get("Ts2", np.nan) for r in (resp, *loops.values())
              if hasattr(r, "metrics")]
    settle = [t for t in settle if np.isfinite(t)]
    if not settle:
        return limit
    last_switch = max(resp.run.switch_times, default=0.0)
    return float(min(limit, max(1.0, SHOW_PAST_SETTLING * max(settle), 1.1 * last_switch)))
