"""Switched FACTS control studies, and the open replication of 'Optimal Switching Strategy
for Power System with FACTS Based Controllers'.

The public API is the study layer (:mod:`pipeline.study`)::

    from pipeline import Model, Loop, Lqr, Pair, AlgorithmII, Experiment, Study, run_study

The package is in folders by what they know (top to bottom; a layer imports only those
below it, checked by ``tests/test_layout.py``): ``cli``/``stages`` (the commands),
:mod:`~pipeline.replication` (everything that knows the thesis), :mod:`~pipeline.sweep`,
:mod:`~pipeline.study` and :mod:`~pipeline.physics`, :mod:`~pipeline.present` (pages,
figures, recordings), :mod:`~pipeline.io` (input files), :mod:`~pipeline.control` (designs,
switching laws, the exact simulator), :mod:`~pipeline.runtime` (workers, progress, staged
writes), :mod:`~pipeline.errors`.
"""
import os

# The matrices here are 4 x 4 to 8 x 8: BLAS threads only cost (and with one worker
# process per core they fight each other). Set before numpy is first imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

__all__ = ["Model", "Lqr", "Lqg", "Place", "Multistage", "Gain", "Loop", "Pair", "AlgorithmI",
           "AlgorithmII", "MinSwitching", "LyapunovMetzler", "ValueIteration", "Disturbance", "Experiment", "Study", "StudyResult", "RunKey",
           "design_loop", "run_study", "load_study"]


def __getattr__(name):
    # Lazy: `import pipeline` stays cheap (the study layer imports python-control).
    if name in __all__:
        from pipeline import study
        return getattr(study, name)
    raise AttributeError(f"module 'pipeline' has no attribute {name!r}")
