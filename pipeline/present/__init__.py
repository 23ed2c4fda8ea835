"""Presentation: what a run leaves for a reader. Reads results, computes nothing.

- :mod:`~pipeline.present.artifacts` — a run's tables, figures, recording and report,
  written together
- :mod:`~pipeline.present.document` — the Markdown/HTML report: blocks, one page
- :mod:`~pipeline.present.markdown` — Markdown → HTML (markdown-it-py), heading anchors
- :mod:`~pipeline.present.text` — cell formatting
- :mod:`~pipeline.present.record` — the rerun recording
- :mod:`~pipeline.present.traces` — the arrays a switched run's tab shows
- :mod:`~pipeline.present.figures` — matplotlib figures
"""
