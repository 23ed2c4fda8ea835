"""The rerun recording, read back from the written ``.rrd``: σ changes exactly where the
simulator switches, sliding is visible, the running J ends at the simulator's J, every
text view holds one document, view titles are short, and rewriting gives the same data."""
import numpy as np
import pytest

from pipeline.present.artifacts import Artifacts
from pipeline.present.record import Recording, pretty
from pipeline.study import Lqr, design_loop, measure, single_response
from pipeline.control.simulate import simulate_switched
from pipeline.control.switching import switching_matrix

rr_chunk = pytest.importorskip("rerun.chunk")
import rerun_check  # noqa: E402  (tests/ is on the path: the viewer check's blueprint test)

T_END = 30.0
X0 = {"d_delta": [1.0, 0.0, 0.0, 0.0], "d_omega": [0.0, 1.0, 0.0, 0.0]}
# chapter 6, scenario 1 (light / normal): mB slides and switches 87 times for Δδ; δB a few
RUNS = [("mB", "d_delta"), ("deltaB", "d_omega")]


@pytest.fixture(scope="module")
def written(ch6_models, tmp_path_factory):
    """A chapter-like recording of two switched runs and a design document, written out."""
    art = Artifacts("test", "tests/test_record.py", "test-record")
    runs = {}
    for inp, out in RUNS:
        d1 = design_loop(ch6_models["light"], inp, Lqr("bryson"))
        d2 = design_loop(ch6_models["normal"], inp, Lqr("bryson"))
        C = ch6_models["light"].output_row(out)
        S = switching_matrix(d1.A_cl, d2.A_cl, C)[0]
        sw = measure((inp, out), simulate_switched(d1.A_cl, d2.A_cl, S, C,
                                                   np.array(X0[out]), T_END))
        loops = {"light (A1)": single_response("l", d1.A_cl, C, X0[out], T_END),
                 "normal (A2)": single_response("n", d2.A_cl, C, X0[out], T_END)}
        art.record_switched(f"/switched/{inp}/{out}", sw, loops,
                            ("scenario 1", f"{inp} · {out}"), ch6_models["light"].states,
                            S=S, window=10.0)
        art.record_output(f"/alone/{out}", inp, loops["light (A1)"], "loads alone",
                          f"light load · {out}", 10.0)
        art.record_design("gains", {"light": d1.K, "normal": d2.K},
                          ch6_models["light"].states)
        art.record_design("S", {f"{inp} · {out}": S}, ch6_models["light"].states)
        runs[(inp, out)] = (sw, loops, S)
    path = tmp_path_factory.mktemp("rec") / "test.rrd"
    art.recording.write(path)
    return path, runs, art


def read_back(path):
    """``entity -> {column: values}`` of the recording's time-indexed chunks (time in s)."""
    import pyarrow as pa
    out = {}
    for chunk in rr_chunk.RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        if "time" not in batch.schema.names:
            continue
        rows = out.setdefault(chunk.entity_path, {})
        for name, column in zip(batch.schema.names, batch.columns):
            values = (list(np.asarray(column.cast(pa.int64())) * 1e-9) if name == "time"
                      else column.to_pylist())
            rows.setdefault(name, []).extend(values)
    return out


def test_sigma_lane_changes_once_per_switch_at_the_switching_instants(written):
    path, runs, _ = written
    data = read_back(path)
    for (inp, out), (sw, _, _) in runs.items():
        lane = data[f"/switched/{inp}/{out}/sigma_lane"]
        order = np.argsort(lane["time"], kind="stable")
        times = np.asarray(lane["time"])[order]
        states = [lane["StateChange:state"][i][0] for i in order]
        changes = sum(a != b for a, b in zip(states, states[1:]))
        assert changes == len(states) - 1 == sw.run.n_switches, (inp, out)
        np.testing.assert_allclose(times[1:], sw.run.switch_times, atol=1e-9)   # ns clock
        kinds = [k for k, *_ in sw.run.segments()]
        assert states == ["sliding" if k == 0 else str(k) for k in kinds]
    assert runs[("mB", "d_delta")][0].run.n_switches > 50     # the case a 10 ms grid lost


def test_sigma_steps_at_the_switches_and_sliding_shows_one_plus_gamma(written):
    path, runs, _ = written
    data = read_back(path)
    sw = runs[("mB", "d_delta")][0].run
    steps = data["/switched/mB/d_delta/sigma/mode"]
    values = np.array([v[0] for v in steps["Scalars:scalars"]])
    seg = sw.segments()
    # one value per stretch of the motion (and one at the horizon): σ is 1, 2 or NaN (sliding)
    expected = [np.nan if k == 0 else float(k) for k, *_ in seg]
    np.testing.assert_array_equal(values[:-1], expected)
    slides = sw.sliding_intervals
    assert slides, "this run slides"
    inside = data["/switched/mB/d_delta/sigma/sliding"]
    t = np.asarray(inside["time"])
    v = np.array([x[0] for x in inside["Scalars:scalars"]])
    drawn = np.isfinite(v)
    assert all(any(a - 1e-9 <= s <= b for a, b in slides) for s in t[drawn])
    assert np.all((v[drawn] >= 1.0) & (v[drawn] <= 2.0))         # 1 + γ, γ in [0, 1]
    assert len(t[~drawn]) == len(slides) - 1                     # gaps between intervals


def test_running_J_ends_at_the_simulators_J_and_xSx_vanishes_at_switches(written):
    path, runs, _ = written
    data = read_back(path)
    for (inp, out), (sw, loops, S) in runs.items():
        J = data[f"/switched/{inp}/{out}/J"]
        last = np.asarray(J["Scalars:scalars"][int(np.argmax(J["time"]))])
        exact = [r.run.J for r in (*loops.values(), sw)]          # loops first, switched last
        np.testing.assert_allclose(last, exact, rtol=1e-3)
        g = data[f"/switched/{inp}/{out}/xSx"]
        t, v = np.asarray(g["time"]), np.array([x[0] for x in g["Scalars:scalars"]])
        nearest = np.abs(t[:, None] - np.asarray(sw.run.switch_times)[None, :]).argmin(axis=0)
        assert np.abs(t[nearest] - sw.run.switch_times).max() < 2e-9        # each one logged
        assert np.abs(v[nearest]).max() < 1e-6 * np.abs(v).max()


def test_y_holds_both_loops_and_the_switched_run(written):
    path, runs, _ = written
    data = read_back(path)
    sw, loops, _ = runs[("mB", "d_delta")]
    y = data["/switched/mB/d_delta/y"]
    t = np.asarray(y["time"])
    Y = np.array(y["Scalars:scalars"])
    assert Y.shape[1] == 3
    k = int(np.argmin(np.abs(t - 1.0)))
    expected = [r.run.outputs([t[k]])[0, 0] for r in (*loops.values(), sw)]
    np.testing.assert_allclose(Y[k], expected, rtol=1e-9, atol=1e-12)


def test_blueprint_one_document_per_text_view_and_short_titles(written):
    path, _, art = written
    views, problems = rerun_check.check_blueprint(path)
    assert problems == []
    texts = [v for v in views if v["kind"] == "TextDocument"]
    assert len(texts) == 1 == len(art.recording.documents)
    titles = [v["name"] for v in views]
    assert "mB · Δδ · y: switched and each loop alone" in titles
    assert all(len(t) <= rerun_check.MAX_TITLE and not t.startswith("/") for t in titles)
    lanes = [v for v in views if v["kind"] == "StateTimeline"]
    assert len(lanes) == len(RUNS)


def test_check_blueprint_catches_several_documents_and_path_titles(tmp_path):
    rec = Recording("test", "test-bad")
    rec.text("/design/a", "a")
    rec.text("/design/b", "b")
    rec.series("/x", [0.0, 1.0], [0.0, 1.0], ["x"])
    from pipeline.present.record import _View
    rec.show("design", _View("text", "/design", "design"))      # two documents under /design
    rec.show("runs", _View("plot", "/x", "/x"))                  # an entity path as title
    rec.write(tmp_path / "bad.rrd")
    _, problems = rerun_check.check_blueprint(tmp_path / "bad.rrd")
    assert any("holds 2 documents" in p for p in problems)
    assert any("'/x'" in p for p in problems)


def test_design_document_has_markdown_tables(written):
    _, _, art = written
    doc = "\n\n".join(art.recording.documents["/design"])
    assert doc.count("## gains") == 2 and "| light |" in doc
    assert "| | Δδ | Δω | ΔE′q | ΔEfd |" in doc


def test_rewriting_gives_the_same_recording(written, tmp_path):
    """Same data (NaN where a curve has no value: ``rerun rrd compare`` counts NaN ≠ NaN,
    so the check reads both files) and the same blueprint, view ids included."""
    path, _, art = written
    again = tmp_path / "again.rrd"
    art.recording.write(again)
    first, second = read_back(path), read_back(again)
    assert first.keys() == second.keys()
    for entity, columns in first.items():
        for name, values in columns.items():
            if name.startswith("rerun.controls"):      # row ids: time-based, by design
                continue
            a, b = (np.array(v, dtype=float) if name == "time" else v
                    for v in (values, second[entity][name]))
            if name == "time":
                np.testing.assert_array_equal(a, b)
            else:
                np.testing.assert_array_equal(np.array(a, dtype=object).astype(str),
                                              np.array(b, dtype=object).astype(str))

    def blueprint(p):
        reader = rr_chunk.RrdReader(str(p))
        return sorted(str(c.entity_path) for c in
                      reader.stream(store=reader.blueprints()[0]).to_chunks())
    assert blueprint(path) == blueprint(again)


def test_pretty_names_inside_titles():
    assert pretty("mB / deltaB · d_omega") == "mB / δB · Δω"
    assert pretty("deltaBx") == "deltaBx"


def test_running_J_samples_draw_J_to_one_level(written):
    from pipeline.present.traces import ENERGY_LEVELS, running_energy, energy_samples, record_grid
    _, runs, _ = written
    sw = runs[("deltaB", "d_omega")][0]       # settles within a second: J rises steeply
    fine = record_grid(sw.run.t_end, sw.run.switch_times, 1e-3)
    J = running_energy(fine, sw.run.outputs(fine)[:, 0])[:, None]
    keep = energy_samples(fine, J)
    assert keep.size < fine.size / 20
    drawn = np.interp(fine, fine[keep], J[keep, 0])
    assert np.abs(drawn - J[:, 0]).max() <= J[-1, 0] / ENERGY_LEVELS
