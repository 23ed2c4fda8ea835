"""Input files: TOML read and checked value by value, each failure one line naming the file
and the key (:mod:`~pipeline.io.values`), and model files (:mod:`~pipeline.io.model_file`).
"""
