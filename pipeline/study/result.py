"""The result of a study: designs, switching matrices and runs, with tables as pandas
frames."""
from __future__ import annotations

import numpy as np

from pipeline.study.spec import RunKey

__all__ = ["StudyResult", "switching_events"]


class StudyResult:
    """Designs, switching matrices and runs of a study, with tables as pandas frames.

    Attributes
    ----------
    study : Study
    designs : dict of str to Design
    laws : dict of (pair label, experiment name) to ndarray
        The switching matrix used (Algorithm I: ``−sym(F1ᵀF2)``).
    runs : dict of RunKey to Response
    """

    def __init__(self, study, designs, laws, runs):
        self.study, self.designs, self.laws, self.runs = study, designs, laws, runs

    def gains(self):
        """One row per loop and input: the gain entries, named by state."""
        rows = []
        for d in self.designs.values():
            for i, inp in enumerate(d.inputs):
                rows.append({"loop": d.name, "point": d.point.name, "input": inp,
                             "method": d.method.describe(),
                             **{f"k_{s}": d.K[i, j] for j, s in enumerate(d.point.states)}})
        return _frame(rows)

    def kalman_gains(self):
        """One row per LQG loop and measured state: the Kalman gain L's column, named by
        state (empty without LQG loops)."""
        rows = []
        for d in self.designs.values():
            if d.L is None:
                continue
            for i, m in enumerate(d.method.measure):
                rows.append({"loop": d.name, "point": d.point.name, "measured": m,
                             **{f"l_{s}": d.L[j, i] for j, s in enumerate(d.point.states)}})
        return _frame(rows)

    def eigenvalues(self):
        """Closed-loop eigenvalues of every loop (sorted by real part)."""
        rows = []
        for d in self.designs.values():
            lam = np.linalg.eigvals(d.A_cl)
            for k, z in enumerate(sorted(lam, key=lambda z: (z.real, z.imag))):
                rows.append({"loop": d.name, "k": k + 1, "real": z.real, "imag": z.imag})
        return _frame(rows)

    def switching_matrices(self):
        """Each pair's switching matrix per experiment, one row per matrix row."""
        rows = []
        for (pair, exp), S in self.laws.items():
            states = self.designs[self._pair(pair).master].states
            for i, s in enumerate(states):
                rows.append({"pair": pair, "experiment": exp, "row": s,
                             **{c: S[i, j] for j, c in enumerate(states)}})
        return _frame(rows)

    def performance(self):
        """J, Mp, Ts of every run, J's estimated relative error and the simulator's route
        (:mod:`pipeline.control.accuracy`); for switched runs also switches and sliding
        time, and J relative to the better of its two loops run alone from the same start
        (the master point's x(0+)): below 1, switching helped."""
        rows = []
        for key, r in self.runs.items():
            if key.pair:                 # the comparison runs of a pair: in the ratio below
                continue
            row = {"system": key.system, "experiment": key.experiment,
                   "kind": "switched" if key.switched else "single", **r.metrics}
            acc = r.run.accuracy         # how accurate J is, and which route computed it
            row["J_rel_error_estimate"], row["route"] = acc.rel_error_estimate, acc.route
            if key.switched:
                pair = self._pair(key.system)
                best = min(self.runs[RunKey(loop, key.experiment, pair=pair.label)]
                           .metrics["J"] for loop in (pair.master, pair.alternate))
                row.update(switching_events(r))
                row["J / best loop"] = r.metrics["J"] / best if best > 0 else np.nan
            rows.append(row)
        return _frame(rows)

    def to_pandas(self):
        """The performance table (:meth:`performance`)."""
        return self.performance()

    def _pair(self, label):
        return next(p for p in self.study.pairs if p.label == label)

    def write(self, out, script="python -m pipeline study"):
        """Write tables, figures, a recording and a report into ``out`` (a folder path or
        an ``outputs.OutputDir``), replacing it only when it is the pipeline's own."""
        from pipeline.study.report import write_study
        write_study(self, out, script)


def switching_events(resp):
    """Switches and sliding of one switched run.

    ``switches_above_1e-6`` counts only the switches while |x| > 10⁻⁶ |x(0)|: once the state
    has decayed that far, long sliding motions leave and re-enter the surface at instants
    set by rounding (J does not change in 12 digits).
    """
    run = resp.run
    slides = run.sliding_intervals
    times = np.array(run.switch_times)
    size = np.linalg.norm(resp.states(times), axis=1) if times.size else times
    x0 = np.linalg.norm(resp.states(np.zeros(1))[0])
    return {"switches": run.n_switches,
            "switches_above_1e-6": int(np.count_nonzero(size > 1e-6 * x0)),
            "sliding_intervals": len(slides),
            "sliding_time_s": float(sum(b - a for a, b in slides))}


def _frame(rows):
    import pandas as pd     # at first use: `from pipeline import run_study` stays cheap
    return pd.DataFrame(rows)
