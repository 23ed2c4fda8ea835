"""The replication of the thesis: everything that knows what the thesis printed.

- :mod:`~pipeline.replication.compare` — the tolerance rule, verdicts, readings, the Ledger
- :mod:`~pipeline.replication.forensic` — the misprint search
- :mod:`~pipeline.replication.claims` — the thesis's qualitative claims tested
- :mod:`~pipeline.replication.implied` — gains implied by printed switching matrices
- :mod:`~pipeline.replication.chapter` — a chapter's inputs, run and finish
- :mod:`~pipeline.replication.summary` — the whole-thesis tables

The library below (control, study, physics, sweep) never imports this package.
"""
