"""The products of one run — tables, figures, a recording and a report — collected while
the run computes and written together at the end into a staged output folder.

Chapters (``pipeline.chapter``) and studies (``pipeline.study_report``) both use it, so
every table and figure names the script and the function that made it in the same way.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from . import figures
from .outputs import OutputDir
from .parallel import in_parallel
from .progress import say
from .record import RECORD_STEP, Recording
from .report import Report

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
    """

    def __init__(self, title, script, recording_id):
        self.script = script
        self.report = Report(title)
        self.recording = Recording(f"thesis-replication-{recording_id}",
                                   recording_id=recording_id)
        self.tables = {}
        self.figures = []
        self.files = {}
        self.texts = {}

    def add_table(self, name, df, caption, made_by, verdict_column="verdict"):
        """Keep a table for ``tables/<name>.csv`` and show it in the report."""
        self.tables[name] = df
        if in_notebook():
            _show(df, f"{caption} ({name}.csv)")
        self.report.table(df, f"{caption} — `tables/{name}.csv`, made by {self.script} "
                              f"({made_by})", verdict_column=verdict_column)

    def add_csv(self, name, df):
        """A CSV file written beside the report (not shown as a table)."""
        self.files[name] = df

    def add_text_file(self, name, text):
        """A text file written beside the report (e.g. a model file)."""
        self.texts[name] = text

    def add_figure(self, name, builder, args, caption, made_by):
        """Queue a figure: ``builder(*args)`` (a function of ``pipeline.figures``) makes it.

        Figures are drawn at :meth:`write`, on every core.
        """
        self.figures.append((name, builder, args))
        if in_notebook():          # drawn here too, so the cell shows it
            import io

            from IPython.display import Image
            buf = io.BytesIO()
            figures.save(builder(*args), buf)
            _show(Image(data=buf.getvalue(), format="png"), caption)
        self.report.figure(Path("figures") / f"{name}.png",
                           f"{caption} (made by {self.script}, {made_by})")

    def record_response(self, entity, resp, group, state_names, sigma=False):
        """Log a response's states (and σ) to the recording."""
        t = np.arange(0.0, resp.run.t_end + RECORD_STEP / 2, RECORD_STEP)
        self.recording.trajectory(f"{entity}/states", t, resp.states(t), state_names, group)
        if sigma:
            self.recording.signal(f"{entity}/sigma", t, resp.run.sigma(t), "sigma", group)

    def write(self, out, recording_name):
        """Draw the figures, write tables, files, recording and report into ``out``.

        ``out`` is an :class:`~pipeline.outputs.OutputDir` or a folder path; the folder is
        replaced only when everything has been written.
        """
        out = out if isinstance(out, OutputDir) else OutputDir(out)
        say(f"writing {len(self.tables)} tables, {len(self.figures)} figures, the recording "
            f"and the report")
        with out:
            in_parallel(figures.draw, [(builder, args, out.path(f"figures/{name}.png"))
                                       for name, builder, args in self.figures],
                        what="figures")
            for name, df in self.files.items():
                df.to_csv(out.path(name), index=False, float_format=CSV_FLOAT)
            for name, text in self.texts.items():
                out.path(name).write_text(text, encoding="utf-8")
            for name, df in self.tables.items():
                df.to_csv(out.path(f"tables/{name}.csv"), index=False, float_format=CSV_FLOAT)
            if self.recording.items:      # a run with no trajectories writes no recording
                self.recording.write(out.path(f"{recording_name}.rrd"))
            out.path("report.md").write_text(self.report.markdown(out.stage), encoding="utf-8")
            out.path("report.html").write_text(self.report.html(out.stage), encoding="utf-8")
        return out.target
