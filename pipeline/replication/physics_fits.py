"""The physics fitted to the thesis's printed UPFC models: the ch. 4 ``upfc`` and the ch. 6
``light/normal/heavy`` prints, from H. F. Wang's example plant (:mod:`pipeline.physics.fit`
does the fitting; this module knows which prints to fit and how)."""
from __future__ import annotations

import math
import time

import pandas as pd

from pipeline.io.model_file import load_models
from pipeline.physics import plant as physics
from pipeline.physics.fit import (eq_row_feasibility, fit_joint, labelled_assignment,
                                  rank_test, search_assignments)
from pipeline.physics.plant import Plant
from pipeline.replication.chapter import ROOT
from pipeline.runtime.parallel import in_parallel

__all__ = ["WANG_UPFC", "ALL_FREE", "MACHINE_NETWORK", "SETTINGS", "wang_plant",
           "thesis_fits", "summary"]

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
    root = ROOT if root is None else root
    models = {"upfc": load_models(root / "data/models/chapter4.toml")["upfc"]}
    ch6 = load_models(root / "data/models/chapter6.toml")
    models.update({k: ch6[k] for k in ("light", "normal", "heavy")})
    bases = {k: wang_plant(100.0 if k == "upfc" else 50.0) for k in models}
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
    jobs = [(loads, bases["light"], MACHINE_NETWORK, ("P", "Vt") + SETTINGS),
            (loads, bases["light"], MACHINE_NETWORK + SETTINGS, ("P", "Vt"))]
    joints = in_parallel(fit_joint, jobs) if workers > 1 else [fit_joint(*j) for j in jobs]
    out["joint"], out["joint_common_settings"] = joints
    out["seconds"]["joint"] = time.perf_counter() - t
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
