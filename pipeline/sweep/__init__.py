"""Sweeps over operating points and plant parameters, on Dask: each grid point × input ×
pair is one task (:mod:`~pipeline.sweep.run`); the report maps where switching helps
(:mod:`~pipeline.sweep.report`)."""
