"""The replication of the thesis: everything that knows what the thesis printed.

- :mod:`~pipeline.replication.compare` — the tolerance rule, verdicts, readings, the Ledger
- :mod:`~pipeline.replication.forensic` — the misprint search
- :mod:`~pipeline.replication.claims` — the thesis's qualitative claims tested
- :mod:`~pipeline.replication.implied` — gains implied by printed switching matrices
- :mod:`~pipeline.replication.chapter` — a chapter's inputs, run and finish
- :mod:`~pipeline.replication.summary` — the whole-thesis tables
- :mod:`~pipeline.replication.physics_fits` — the physics fitted to the printed UPFC models
- :mod:`~pipeline.replication.report` — ``ThesisReport``: a report with grids and claims
- :mod:`~pipeline.replication.grids` — printed items in their printed shape, beside ours
- :mod:`~pipeline.replication.scoreboard` — printed numbers by verdict, in a table and a sentence
- :mod:`~pipeline.replication.claims_table` — the claims tested, as a report table

The library below (control, study, physics, sweep) never imports this package.
"""
