"""Command line.

::

    python -m pipeline study FILE.toml [--out DIR]       # a study on your own system
    python -m pipeline grids [FILE.toml] [--out DIR]     # a grid study with its fault runs
    python -m pipeline sweep FILE.toml [--out DIR] [--scheduler ADDRESS] [--workers N]
    python -m pipeline chapter6 [--model FILE] [--out DIR]
    python -m pipeline index                             # reports/index.html
    python -m pipeline all [--force]                     # every out-of-date stage (make all)

Everything process-wide lives here: argument parsing, the one-line error hook, warnings
kept off the terminal, and the SIGINT/SIGTERM handlers. A bad input gives one line naming
the file and key (and model and input), exit code 2, and leaves earlier outputs untouched.
"""
from __future__ import annotations

import argparse
import os
import runpy
import sys
import textwrap
import warnings
from pathlib import Path

from pipeline.errors import USER_ERRORS, PipelineWarning
from pipeline.runtime.parallel import install_termination_handlers

ROOT = Path(__file__).resolve().parents[1]
CHAPTERS = sorted(p.stem for p in (ROOT / "chapters").glob("chapter*.py"))


def one_line_errors(exc_type, exc, tb, _default=sys.excepthook):
    """``sys.excepthook`` that prints a user error as one line (tracebacks are for bugs)."""
    if issubclass(exc_type, USER_ERRORS):
        print(f"error: {exc}", file=sys.stderr)
    else:
        _default(exc_type, exc, tb)


def _one_line_warning(message, category, filename, lineno, file=None, line=None,
                      _default=warnings.showwarning):
    """A :class:`PipelineWarning` as one line (``warning: file: key: …``)."""
    if issubclass(category, PipelineWarning):
        print(f"warning: {message}", file=sys.stderr, flush=True)
    else:
        _default(message, category, filename, lineno, file, line)


def _parser():
    parser = argparse.ArgumentParser(prog="python -m pipeline",
                                     description="Switched FACTS control studies and the "
                                                 "replication of the thesis's chapters.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name, help, description, *examples):
        """A subcommand whose --help has a description and examples."""
        return sub.add_parser(name, help=help, description=textwrap.fill(description, 88),
                              epilog="examples:\n" + "\n".join(f"  {e}" for e in examples),
                              formatter_class=argparse.RawDescriptionHelpFormatter)

    study = add("study", "run a study file on your own system",
                "Design the study file's loops, switch between them (Algorithm I or II), "
                "simulate every experiment and write tables, figures, a rerun recording and "
                "an HTML report.",
                "python -m pipeline study data/studies/two_points.toml",
                "python -m pipeline study my_system.toml --out /tmp/my_study")
    study.add_argument("file", help="study file (TOML; see data/studies/two_points.toml)")
    study.add_argument("--out", help="output folder (default reports/studies/<study name>)")
    sweep = add("sweep", "a sweep over operating points, inputs and faults (on Dask)",
                "Run a study over a grid of loads, lines, inputs and faults, on a local Dask "
                "cluster or an existing scheduler; finished tasks are cached, so an "
                "interrupted sweep resumes. Writes maps of where switching helps.",
                "python -m pipeline sweep data/sweeps/default.toml",
                "python -m pipeline sweep data/sweeps/default.toml --workers 0   # a plain loop")
    sweep.add_argument("file", help="sweep file (TOML; see data/sweeps/default.toml)")
    sweep.add_argument("--out", help="output folder (default reports/sweeps/<sweep name>)")
    sweep.add_argument("--scheduler", help="address of an existing Dask scheduler "
                                           "(default: a local cluster)")
    sweep.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                       help="local worker processes (default: one per core; 0: a plain loop)")
    sweep.add_argument("--cache", help="folder of finished tasks, so an interrupted sweep "
                                       "resumes (default reports/sweeps/.cache/<name>)")
    for name in CHAPTERS:
        ch = add(name, f"run the replication of {name}",
                 f"Recompute every number {name} of the thesis prints from its models, "
                 f"compare each with the print, test the chapter's claims, and write "
                 f"reports/{name}/ (report.html, comparison.csv, claims.csv, tables, "
                 f"figures, the recordings {name}*.rrd).",
                 f"python -m pipeline {name}",
                 f"python -m pipeline {name} --model my_models.toml --out /tmp/{name}")
        ch.add_argument("--model", help=f"run {name}'s study on this model file (same "
                                        f"schema as data/models/{name}.toml)")
        ch.add_argument("--out", help=f"output folder (default reports/{name}, or "
                                      f"reports/{name}-<model file name> with --model)")
    grids = add("grids", "the grid study (Kundur's two-area system, a UPFC on a tie line): "
                         "designs, switched runs and fault runs on ANDES (reports/grids)",
                "Run a grid study file (default data/studies/kundur_two_area.toml) with its "
                "fault runs on the nonlinear grid; a few minutes.",
                "python -m pipeline grids", "python -m pipeline grids --out /tmp/grids")
    grids.add_argument("file", nargs="?", help="study file with [grid] and [[faults]]")
    grids.add_argument("--out", help="output folder (default reports/grids)")
    physics = add("physics", "machine data to the thesis's models, and its designs through "
                             "a fault (reports/physics)",
                  "Build the thesis's linear models from machine and network data, compare "
                  "them with the model files, check them against ANDES, and run the designs "
                  "through a fault on the nonlinear plant.",
                  "python -m pipeline physics", "python -m pipeline physics --out /tmp/physics")
    physics.add_argument("--out", help="output folder (default reports/physics)")
    add("conclusions", "the claims of the thesis's conclusions, tested on every chapter's "
                       "tables (after the chapters)",
        "Test the claims of the thesis's conclusions (§8.1, the abstract) on the tables the "
        "chapters wrote; writes reports/conclusions/claims.csv.",
        "python -m pipeline conclusions")
    add("index", "the whole-replication index (after the chapters)",
        "Read what the chapters wrote and write reports/index.html: the bottom line, the "
        "claims that fail and why, the scoreboard and the errata.",
        "python -m pipeline index")
    everything = add("all", "every out-of-date chapter, the example study and the physics "
                            "study, two at a time, then the index (what `make all` runs)",
                     "Run every stage whose inputs changed since its outputs were written "
                     "(two at a time), then the conclusions and the index.",
                     "python -m pipeline all", "python -m pipeline all --force")
    everything.add_argument("--force", action="store_true",
                            help="run every stage, up to date or not")
    return parser


def main(argv=None):
    args = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    sys.excepthook = one_line_errors
    install_termination_handlers()
    from pipeline.runtime import progress
    progress.ENABLED = True
    try:
        # Numerical warnings on bad data would reach the terminal as noise: each design and
        # simulation step turns them into a one-line error naming what it was working on.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            warnings.simplefilter("always", PipelineWarning)
            warnings.showwarning = _one_line_warning
            return _run(args)
    except USER_ERRORS as exc:
        from pipeline.runtime.outputs import remove_live_stages
        remove_live_stages()        # a stage made before the error goes now, not at exit
        print(f"error: {exc}", file=sys.stderr)
        return 2


def _run(args):
    if args.command in ("study", "grids"):
        from pipeline.runtime.outputs import OutputDir, writer
        from pipeline.study.file import load_study        # light: no numeric stack yet
        if args.command == "grids":
            args.file = args.file or str(ROOT / "data/studies/kundur_two_area.toml")
        study = load_study(args.file)                       # the whole file is checked here
        # The output folder is checked (and staged) before any computation.
        default = ROOT / "reports" / ("grids" if args.command == "grids" else
                                      Path("studies") / study.name)
        out = OutputDir(Path(args.out) if args.out else default,
                        writer(args.command, args.file))
        from pipeline.study.run import run_study
        result = run_study(study, progress=True)
        if getattr(study, "grid_faults", None) is not None:     # [[faults]] on a grid
            from pipeline.study.grid_faults import run_grid_faults
            result.faults = run_grid_faults(study, result, progress=True)
        result.write(out)
        print(f"study {study.name}: {len(result.runs)} runs; outputs in {out.target}")
        return 0
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "all":
        return _all(args)
    if args.command == "index":           # light: it reads what the chapters wrote
        runpy.run_path(str(ROOT / "chapters" / "index.py"), run_name="__main__")
        return 0
    if args.command == "conclusions":
        return _conclusions()
    if args.command in CHAPTERS:
        _check_chapter_inputs(args)
    from pipeline.replication import chapter
    chapter.OPTIONS = chapter.RunOptions(
        model=Path(args.model) if getattr(args, "model", None) else None,
        out=Path(args.out) if args.out else None)
    runpy.run_path(str(ROOT / "chapters" / f"{args.command}.py"), run_name="__main__")
    return 0


def _check_chapter_inputs(args):
    """Bad input fails here, in a fraction of a second, before the chapter's imports."""
    from pipeline.io.model_file import load_models
    from pipeline.runtime.outputs import check_target, writer
    if getattr(args, "model", None):
        load_models(Path(args.model))
    if args.out:
        check_target(Path(args.out).resolve(),
                     writer(args.command, getattr(args, "model", None) or ""))


def _all(args):
    from pipeline import stages
    stages.warm_imports()
    todo = stages.out_of_date(force=args.force)
    if not todo and not stages.INDEX.stale():
        print("all stages up to date (python -m pipeline all --force runs them again)")
        return 0
    codes = stages.run_stages(lambda argv: _run(_parser().parse_args(argv)), todo)
    if any(codes.values()):
        failed = ", ".join(name for name, code in codes.items() if code)
        print(f"error: stages failed: {failed} (their messages are above); index not made",
              file=sys.stderr)
        return 1
    print("[conclusions] reports/conclusions/claims.csv", flush=True)
    _conclusions()
    print("[index] reports/index.html", flush=True)
    return _run(_parser().parse_args(["index"]))


def _conclusions(reports=ROOT / "reports"):
    """Write ``reports/conclusions/``: ``claims.csv`` and its HTML view, which the index
    links (written here, so that no later stage adds a file to this folder)."""
    from pipeline.present.artifacts import CSV_FLOAT
    from pipeline.present.document import TEMPLATES
    from pipeline.present.provenance import provenance
    from pipeline.present.viewer import VIEWER_SUFFIX, csv_page
    from pipeline.replication.claims import collect_conclusions
    from pipeline.runtime.outputs import OutputDir
    out = OutputDir(Path(reports) / "conclusions", ("conclusions", ""))
    found = collect_conclusions(reports)
    foot = TEMPLATES.get_template("provenance.html.j2").render(rows=provenance())
    with out:
        found.to_csv(out.path("claims.csv"), index=False, float_format=CSV_FLOAT)
        out.path("claims.csv" + VIEWER_SUFFIX).write_text(
            csv_page(out.path("claims.csv"), "../index.html", foot), encoding="utf-8")
    counts = found["verdict"].value_counts()
    print(f"conclusions: {len(found)} claims ({', '.join(f'{v} {n}' for v, n in counts.items())})"
          f"; {Path(reports) / 'conclusions' / 'claims.csv'}")
    return 0


def _sweep(args):
    from pipeline.runtime.outputs import OutputDir, writer
    from pipeline.sweep.spec import load_sweep
    sweep = load_sweep(args.file)
    out = OutputDir(Path(args.out) if args.out else ROOT / "reports" / "sweeps" / sweep.name,
                    writer("sweep", args.file))
    from pipeline.sweep.run import run_sweep
    from pipeline.sweep.report import write_sweep
    cache = Path(args.cache) if args.cache else ROOT / "reports" / "sweeps" / ".cache" / sweep.name
    table, stats = run_sweep(sweep, scheduler=args.scheduler, workers=args.workers,
                             cache=cache, progress=True)
    write_sweep(sweep, table, stats, out)
    print(f"sweep {sweep.name}: {stats['tasks']} tasks ({stats['computed']} computed, "
          f"{stats['cached']} cached) in {stats['seconds']:.1f} s; outputs in {out.target}")
    return 0
