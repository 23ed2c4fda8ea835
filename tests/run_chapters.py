"""Run chapters into folders from one interpreter: ``python tests/run_chapters.py
CHAPTER=FOLDER ...``.

The library and the numeric stack are imported once (as ``python -m pipeline all`` does,
``pipeline.stages``), then each chapter runs ``python -m pipeline CHAPTER --out FOLDER`` in a
forked child, two at a time; each child's exit code is checked as the command's would be.
Used by the shared run of the chapters in ``tests/conftest.py``: one interpreter's imports
instead of one per chapter. Exits 1 naming the chapters that failed.
"""
import sys

import pipeline  # noqa: F401  (first: it sets one BLAS thread before numpy is imported)
from pipeline import cli, stages


def main(pairs):
    todo = []
    for pair in pairs:
        chapter, _, folder = pair.partition("=")
        todo.append(stages.Stage(chapter, (chapter, "--out", folder), None, ()))
    from pipeline.runtime import parallel, progress
    parallel.install_termination_handlers()         # as `python -m pipeline` sets up
    progress.ENABLED = True
    stages.warm_imports()
    codes = stages.run_stages(lambda argv: cli._run(cli._parser().parse_args(argv)), todo)
    failed = [name for name, code in codes.items() if code]
    if failed:
        print(f"chapters failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
