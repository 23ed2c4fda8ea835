"""The physics fitted to the thesis's printed UPFC models: the ch. 4 ``upfc`` and the ch. 6
``light/normal/heavy`` prints, from H. F. Wang's example plant (:mod:`pipeline.physics.fit`
does the fitting; this module knows which prints to fit and how)."""
from __future__ import annotations

import math
import time

import pandas as pd

from pipeline.io.model_file import load_models
from pipeline.physics import plant as physics
from pipeline.physics.fit import (Assignment, FitError, eq_row_feasibility, fit_at,
                                  fit_joint, fit_joint_at, labelled_assignment, rank_test,
                                  search_assignments)
from pipeline.physics.plant import Plant
from pipeline.replication.chapter import ROOT
from pipeline.runtime.parallel import in_parallel

__all__ = ["WANG_UPFC", "ALL_FREE", "MACHINE_NETWORK", "SETTINGS", "SEARCH_FILE",
           "SEARCH_COMMAND", "wang_plant", "thesis_fits", "stored_fits", "search_toml",
           "summary"]

SEARCH_FILE = "data/physics/fit_search.toml"
SEARCH_COMMAND = "make physics-search  (python -m pipeline.replication.physics_fits)"

WANG_UPFC = (0.4013, math.radians(-85.3478), 0.0789, math.radians(-78.2174), 2.0)
ALL_FREE = ("P", "Vt", "mE", "deltaE", "mB", "deltaB", "Vdc", "Vb",
            "xtE", "xE", "xB", "xBV", "xd", "xd1", "xq", "KA")
MACHINE_NETWORK = ("Vdc", "Vb", "xtE", "xE", "xB", "xBV", "xd", "xd1", "xq", "KA")
SETTINGS = ("mE", "deltaE", "mB", "deltaB")


def wang_plant(KA):
    """H. F. Wang's example SMIB + UPFC data (T'do and TA are read from each print)."""
    return Plant(physics.Machine(xd=1.0, xd1=0.3, xq=0.6, Td0=5.044, M=8.0),
                 physics.Exciter(KA=KA, TA=0.01), physics.Network(0.1, 0.1, 0.1, 0.3, 1.0),
                 physics.Upfc(*WANG_UPFC), name="wang", source="H. F. Wang's example")


def _search_task(target, base, free, refine):
    return search_assignments(target, base, free, refine=refine)


def _inputs(root):
    root = ROOT if root is None else root
    models = {"upfc": load_models(root / "data/models/chapter4.toml")["upfc"]}
    ch6 = load_models(root / "data/models/chapter6.toml")
    models.update({k: ch6[k] for k in ("light", "normal", "heavy")})
    bases = {k: wang_plant(100.0 if k == "upfc" else 50.0) for k in models}
    return root, models, bases


JOINTS = {"joint": (MACHINE_NETWORK, ("P", "Vt") + SETTINGS),
          "joint_common_settings": (MACHINE_NETWORK + SETTINGS, ("P", "Vt"))}


def thesis_fits(root=None, workers=2, refine=2):
    """Fit the ch. 4 ``upfc`` and ch. 6 ``light/normal/heavy`` prints.

    For each print: :func:`rank_test`, :func:`eq_row_feasibility` (labelled columns,
    ``Vdc = 2``, ``Vb = 1``) and :func:`search_assignments` over :data:`ALL_FREE` from
    :func:`wang_plant` (``KA`` 100 for ch. 4, 50 for ch. 6). Then two joint fits of the
    three ch. 6 loads with the labelled columns: one machine and network
    (:data:`MACHINE_NETWORK` shared) with per-load operating point and converter settings,
    and the same with the converter settings shared too.

    Returns
    -------
    dict
        ``models`` (name -> Model), ``rank``, ``feasibility``, ``search`` (name -> the
        result of each), ``joint`` and ``joint_common_settings`` (:class:`JointFit`),
        ``seconds`` (wall time of each part).
    """
    root, models, bases = _inputs(root)
    out = {"models": models, "seconds": {}}
    out["rank"] = {k: rank_test(m) for k, m in models.items()}
    out["feasibility"] = {k: eq_row_feasibility(m, labelled_assignment(m))
                          for k, m in models.items()}
    t = time.perf_counter()
    names = list(models)
    tasks = [(models[k], bases[k], ALL_FREE, refine) for k in names]
    searches = in_parallel(_search_task, tasks) if workers > 1 else \
        [_search_task(*a) for a in tasks]
    out["search"] = dict(zip(names, searches))
    out["seconds"]["search"] = time.perf_counter() - t
    loads = [models[k] for k in ("light", "normal", "heavy")]
    t = time.perf_counter()
    jobs = [(loads, bases["light"]) + JOINTS[k] for k in ("joint", "joint_common_settings")]
    joints = in_parallel(fit_joint, jobs) if workers > 1 else [fit_joint(*j) for j in jobs]
    out["joint"], out["joint_common_settings"] = joints
    out["seconds"]["joint"] = time.perf_counter() - t
    return out


class StoredSearch:
    """What the report uses of a :class:`pipeline.physics.fit.Search`, rebuilt from
    :data:`SEARCH_FILE`: ``labelled`` and ``best`` (:class:`FitResult`), ``gain``."""

    def __init__(self, labelled, best, gain):
        self.labelled, self.best, self.gain = labelled, best, gain


def _fit_record(r):
    return {"columns": list(r.assignment.columns), "signs": list(r.assignment.signs),
            "start": r.start, "success": r.success, "max_rel": r.max_rel,
            "median_rel": r.median_rel, "rms_rel": r.rms_rel, "x": list(r.x)}


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v) if math.isfinite(v) else ("nan" if v != v else
                                                  ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return "[" + ", ".join(_toml_value(e) for e in v) + "]"


def _toml_table(name, d):
    return [f"[{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in d.items()] + [""]


def search_toml(fits, refine=2):
    """:data:`SEARCH_FILE`'s text from :func:`thesis_fits`: for each print, the labelled
    and the best assignment's fit (its assignment, start, errors and the solution vector
    ``x`` of :func:`pipeline.physics.fit.fit_at`), and the two joint fits
    (:func:`pipeline.physics.fit.fit_joint_at`); floats as ``repr`` (exact)."""
    lines = ["# The outcome of the column-assignment search of the physics report",
             "# (pipeline.replication.physics_fits.thesis_fits: 384 assignments per print,",
             f"# refine = {refine}; all of ALL_FREE fitted from wang_plant).",
             f"# Made by: {SEARCH_COMMAND}; "
             f"{fits['seconds']['search'] + fits['seconds']['joint']:.0f} s wall.",
             "# chapters/physics.py rebuilds the fits from x and checks their errors equal",
             "# the ones below (pipeline.replication.physics_fits.stored_fits).", ""]
    for name, srch in fits["search"].items():
        lines += _toml_table(f"search.{name}", {"gain": srch.gain})
        lines += _toml_table(f"search.{name}.labelled", _fit_record(srch.labelled))
        lines += _toml_table(f"search.{name}.best", _fit_record(srch.best))
    for key in JOINTS:
        j = fits[key]
        lines += _toml_table(key, {"shared": list(j.shared), "local": list(j.local),
                                   "cost": j.cost, "max_rel": j.max_rel,
                                   "median_rel": j.median_rel, "start": j.results[0].start,
                                   "success": j.results[0].success, "x": list(j.x)})
    return "\n".join(lines)


def _same(a, b, what):
    if not (a == b or abs(a - b) <= 1e-9 * max(abs(a), abs(b))):
        raise FitError(f"{SEARCH_FILE}: {what} is {a!r} rebuilt against {b!r} stored: the "
                       f"stored search no longer fits this code or data (rerun {SEARCH_COMMAND})")


def stored_fits(root=None, path=None):
    """:func:`thesis_fits` from :data:`SEARCH_FILE` (no search): each stored fit rebuilt from
    its solution vector, with its errors checked against the stored ones (relative 1e-9;
    :class:`FitError` if they differ). Same keys, with ``search`` holding
    :class:`StoredSearch` (no ranking) and ``seconds`` the rebuild's."""
    import tomllib
    root, models, bases = _inputs(root)
    path = root / SEARCH_FILE if path is None else path
    data = tomllib.loads(path.read_text())
    out = {"models": models, "seconds": {}}
    out["rank"] = {k: rank_test(m) for k, m in models.items()}
    out["feasibility"] = {k: eq_row_feasibility(m, labelled_assignment(m))
                          for k, m in models.items()}
    t = time.perf_counter()

    def rebuilt(name, rec, what):
        r = fit_at(models[name], bases[name], ALL_FREE, rec["x"],
                   assignment=Assignment(tuple(rec["columns"]), tuple(rec["signs"])),
                   start=rec["start"], success=rec["success"])
        for k in ("max_rel", "median_rel", "rms_rel"):
            _same(getattr(r, k), rec[k], f"{name}/{what} {k}")
        return r
    out["search"] = {}
    for name in models:
        rec = data["search"][name]
        labelled = rebuilt(name, rec["labelled"], "labelled")
        best = labelled if rec["best"]["columns"] == rec["labelled"]["columns"] and \
            rec["best"]["signs"] == rec["labelled"]["signs"] else rebuilt(name, rec["best"], "best")
        out["search"][name] = StoredSearch(labelled, best, rec["gain"])
    loads = [models[k] for k in ("light", "normal", "heavy")]
    for key, (shared, local) in JOINTS.items():
        rec = data[key]
        j = fit_joint_at(loads, bases["light"], shared, local, rec["x"], start=rec["start"],
                         success=rec["success"])
        for k in ("max_rel", "median_rel"):
            _same(getattr(j, k), rec[k], f"{key} {k}")
        _same(j.cost, rec["cost"], f"{key} cost")
        out[key] = j
    out["seconds"]["rebuild"] = time.perf_counter() - t
    return out


def summary(fits):
    """One row per fit of :func:`thesis_fits`: model, assignment, max/median relative
    error of the fitted entries, and the main parameters."""
    rows = []
    keys = ("P", "Q", "Vt", "delta_deg", "mE", "deltaE_deg", "mB", "deltaB_deg", "Vdc", "Vb",
            "w", "Xth", "xd", "xd1", "xq", "KA")

    def row(kind, r):
        rows.append({"fit": kind, "model": r.name, "assignment": r.label(),
                     "max_rel": r.max_rel, "median_rel": r.median_rel,
                     **{k: r.params[k] for k in keys}})
    for name, s in fits["search"].items():
        row("labelled", s.labelled)
        if s.best.assignment != s.labelled.assignment:
            row("best assignment", s.best)
    for r in fits["joint"].results:
        row("joint: one machine+network", r)
    for r in fits["joint_common_settings"].results:
        row("joint: + common UPFC settings", r)
    return pd.DataFrame(rows)


if __name__ == "__main__":          # make physics-search: the full search, written as data
    import sys
    fits = thesis_fits(workers=2)
    target = ROOT / SEARCH_FILE
    target.write_text(search_toml(fits))
    print(f"{target}: written ({fits['seconds']['search']:.0f} s search, "
          f"{fits['seconds']['joint']:.0f} s joint fits)", file=sys.stderr)
