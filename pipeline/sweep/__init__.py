"""Sweeps over operating points and plant parameters, on Dask: a sweep file and its grid
(:mod:`~pipeline.sweep.spec`); each grid point × input × pair is one task
(:mod:`~pipeline.sweep.task`); the tasks run on Dask with a cache
(:mod:`~pipeline.sweep.run`); the report maps where switching helps
(:mod:`~pipeline.sweep.report`)."""
