"""How a run behaves, whatever it computes: worker processes that end with the run
(:mod:`~pipeline.runtime.parallel`), progress lines (:mod:`~pipeline.runtime.progress`),
staged output folders that never replace a user's files (:mod:`~pipeline.runtime.outputs`).
"""
