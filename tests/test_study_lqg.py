"""LQG (output-feedback) loops in studies: the separation principle on the 2n-state loop,
a switched pair of two LQG loops, x̂(0) = 0, the report's tables, one-line errors."""
import copy
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.values import read_toml
from pipeline.replication.chapter import ROOT
from pipeline.study import Lqg, Lqr, RunKey, design_loop, load_study, parse_study, run_study

TWO_POINTS = ROOT / "data/studies/two_points.toml"
LQG_FILE = ROOT / "data/studies/two_points_lqg.toml"


def _sorted(z):
    return np.array(sorted(np.round(z, 9), key=lambda w: (w.real, w.imag)))


def test_separation_principle_on_two_points_model():
    point = load_study(TWO_POINTS).points["peak"]
    d = design_loop(point, "u1", Lqg(("angle", "speed")))
    B = point.input_columns(("u1",))
    C = np.vstack([point.output_row("angle"), point.output_row("speed")])
    assert d.A_cl.shape == (8, 8) and d.L.shape == (4, 2)
    lam = np.linalg.eigvals(d.A_cl)
    assert lam.real.max() < 0                                   # stable 8-state loop
    union = np.concatenate([np.linalg.eigvals(point.A - B @ d.K),
                            np.linalg.eigvals(point.A - d.L @ C)])
    assert np.allclose(_sorted(lam), _sorted(union), rtol=1e-6, atol=1e-6)
    # K is the LQR gain of the same rule; L solves the filter Riccati equation
    assert np.allclose(d.K, design_loop(point, "u1", Lqr()).K, rtol=1e-12, atol=0)
    assert np.linalg.eigvals(point.A - d.L @ C).real.max() < 0


@pytest.fixture(scope="module")
def lqg_result():
    return run_study(load_study(LQG_FILE))


def test_two_lqg_loops_switch(lqg_result, tmp_path):
    perf = lqg_result.performance()
    sw = perf[perf.kind == "switched"]
    assert len(sw) == 2
    for r in sw.itertuples():                     # computed: switching helps on this study
        best = min(lqg_result.runs[RunKey(loop, r.experiment, pair=r.system)].metrics["J"]
                   for loop in ("peak_lqg", "night_lqg"))
        assert r.J <= best * (1 + 1e-9)
    # x̂(0) = 0: the runs start from [x(0+); 0]
    run = lqg_result.runs[RunKey("peak_lqg", "angle kick")]
    z0 = run.states(np.zeros(1))[0]
    assert z0.shape == (8,) and z0[0] == 0.1 and not np.any(z0[4:])
    assert lqg_result.kalman_gains().shape == (3, 7)
    assert list(lqg_result.switching_matrices().columns)[-1] == "field_hat"
    lqg_result.write(tmp_path / "out")
    report = (tmp_path / "out/report.md").read_text()
    assert "kalman_gains.csv" in report and "How far from optimal" in report
    assert "in **2 of 2** switched runs" in report


def _doc():
    return read_toml(LQG_FILE)


def _one_line_error(doc, key):
    with pytest.raises(DataError) as err:
        parse_study(doc, Path(LQG_FILE))
    text = str(err.value)
    assert "\n" not in text and str(LQG_FILE) in text and f": {key}:" in text, text
    return text


def test_mixed_pair_refused():
    doc = _doc()
    doc["loops"]["peak_lqr"] = {"point": "peak", "input": "u1", "method": "lqr"}
    doc["pairs"].append({"master": "peak_lqg", "alternate": "peak_lqr"})
    assert "state spaces differ" in _one_line_error(doc, "pairs[1]")


@pytest.mark.parametrize("change, key, words", [
    (lambda l: l.pop("measure"), "loops.peak_lqg.measure", "missing"),
    (lambda l: l.update(measure=["rotor"]), "loops.peak_lqg.measure", "no state 'rotor'"),
    (lambda l: l.update(measure=["speed", "speed"]), "loops.peak_lqg.measure", "different"),
    (lambda l: l.update(W=-1.0), "loops.peak_lqg.W", "positive"),
    (lambda l: l.update(V=0), "loops.peak_lqg.V", "positive"),
    (lambda l: l.update(method="lqr"), "loops.peak_lqg.measure", "only for method"),
    (lambda l: l.update(rule="kalman"), "loops.peak_lqg.rule", "unknown rule"),
])
def test_bad_lqg_keys(change, key, words):
    doc = copy.deepcopy(_doc())
    change(doc["loops"]["peak_lqg"])
    assert words in _one_line_error(doc, key)


def test_fault_runs_refuse_lqg():
    doc = _doc()
    doc["faults"] = [{"name": "f1"}]
    assert "state-feedback loops only" in _one_line_error(doc, "loops.peak_lqg.method")
