"""Presentation: what a run leaves for a reader. Reads results, computes nothing.

- :mod:`~pipeline.present.artifacts` — a run's tables, figures, recording and report,
  written together
- :mod:`~pipeline.present.report` — the Markdown/HTML report
- :mod:`~pipeline.present.record` — the rerun recording
- :mod:`~pipeline.present.traces` — the arrays a switched run's tab shows
- :mod:`~pipeline.present.figures` — matplotlib figures
"""
