"""The rerun recording, read back from the written ``.rrd``: one recording per run; σ
changes exactly where the simulator switches, sliding is visible, the running J ends at
the simulator's J; the thinned curves keep every switching instant and stay within their
tolerance; the switched run is drawn under the loops; names carry units and no entity
paths; the document (the run and the design) is in the default view; rewriting gives the
same data."""
import numpy as np
import pytest

from pipeline.present.artifacts import Artifacts
from pipeline.present.record import LANE, OFF_SCALE, Recording, pretty
from pipeline.present.traces import (FINE_STEP, TOLERANCE, decimate, record_grid,
                                     running_energy)
from pipeline.study import Lqr, design_loop, measure, single_response
from pipeline.control.simulate import simulate_switched
from pipeline.control.switching import switching_matrix

rr_chunk = pytest.importorskip("rerun.chunk")
import rerun_check  # noqa: E402  (tests/ is on the path: the viewer check's blueprint test)

T_END = 30.0
X0 = {"d_delta": [1.0, 0.0, 0.0, 0.0], "d_omega": [0.0, 1.0, 0.0, 0.0]}
# chapter 6, scenario 1 (light / normal): mB slides and switches 87 times for Δδ; δB a few
RUNS = [("mB", "d_delta"), ("deltaB", "d_omega")]
NAMES = {("mB", "d_delta"): "scenario 1 · mB · Δδ", ("deltaB", "d_omega"): "scenario 1 · δB · Δω"}


@pytest.fixture(scope="module")
def written(ch6_models, tmp_path_factory):
    """A chapter-like recording of two switched runs, one view of single loops and a
    design document, written out."""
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


def stores(path):
    """``recording name -> store`` of every recording in the file."""
    reader = rr_chunk.RrdReader(str(path))
    out = {}
    for store in reader.recordings():
        for chunk in reader.stream(store=store).to_chunks():
            batch = chunk.to_record_batch().to_pydict()
            if "RecordingInfo:name" in batch:
                out[batch["RecordingInfo:name"][0][0]] = store
    return reader, out


def read_back(path, name):
    """``entity -> {column: values}`` of the recording ``name`` (time in s; static
    chunks under ``"static"``)."""
    import pyarrow as pa
    reader, by_name = stores(path)
    out = {}
    for chunk in reader.stream(store=by_name[name]).to_chunks():
        batch = chunk.to_record_batch()
        key = "time" if "time" in batch.schema.names else "static"
        rows = out.setdefault(chunk.entity_path, {}).setdefault(key, {})
        for column_name, column in zip(batch.schema.names, batch.columns):
            values = (list(np.asarray(column.cast(pa.int64())) * 1e-9)
                      if column_name == "time" else column.to_pylist())
            rows.setdefault(column_name, []).extend(values)
    return out


def scalars(rows):
    return np.array([v for v in rows["Scalars:scalars"]], dtype=float)


def test_one_recording_per_run_named_after_it(written):
    path, runs, _ = written
    _, by_name = stores(path)
    assert set(by_name) == {*NAMES.values(), "loads alone · light load · Δδ",
                            "loads alone · light load · Δω"}


def test_sigma_lane_changes_once_per_switch_at_the_switching_instants(written):
    path, runs, _ = written
    for key, (sw, _, _) in runs.items():
        lane = read_back(path, NAMES[key])[f"/{LANE}"]["time"]
        order = np.argsort(lane["time"], kind="stable")
        times = np.asarray(lane["time"])[order]
        states = [lane["StateChange:state"][i][0] for i in order]
        changes = sum(a != b for a, b in zip(states, states[1:]))
        assert changes == len(states) - 1 == sw.run.n_switches, key
        np.testing.assert_allclose(times[1:], sw.run.switch_times, atol=1e-9)   # ns clock
        kinds = [k for k, *_ in sw.run.segments()]
        assert states == ["sliding" if k == 0 else str(k) for k in kinds]
    assert runs[("mB", "d_delta")][0].run.n_switches > 50     # the case a 10 ms grid lost


def test_sigma_steps_at_the_switches_and_sliding_shows_one_plus_gamma(written):
    path, runs, _ = written
    data = read_back(path, NAMES[("mB", "d_delta")])
    sw = runs[("mB", "d_delta")][0].run
    values = scalars(data["/sigma/mode"]["time"])[:, 0]
    # one value per stretch of the motion (and one at the horizon): σ is 1, 2 or NaN (sliding)
    expected = [np.nan if k == 0 else float(k) for k, *_ in sw.segments()]
    np.testing.assert_array_equal(values[:-1], expected)
    slides = sw.sliding_intervals
    assert slides, "this run slides"
    inside = data["/sigma/sliding"]["time"]
    t, v = np.asarray(inside["time"]), scalars(inside)[:, 0]
    drawn = np.isfinite(v)
    assert all(any(a - 1e-9 <= s <= b for a, b in slides) for s in t[drawn])
    assert np.all((v[drawn] >= 1.0) & (v[drawn] <= 2.0))         # 1 + γ, γ in [0, 1]
    assert len(t[~drawn]) == len(slides) - 1                     # gaps between intervals


def test_running_J_ends_at_the_simulators_J_and_xSx_vanishes_at_switches(written):
    path, runs, _ = written
    for key, (sw, loops, S) in runs.items():
        data = read_back(path, NAMES[key])
        J = data["/J"]["time"]
        last = scalars(J)[int(np.argmax(J["time"]))]
        exact = [r.run.J for r in (sw, *loops.values())]          # switched first, loops
        np.testing.assert_allclose(last, exact, rtol=1e-3)
        g = data["/xSx"]["time"]
        t, v = np.asarray(g["time"]), scalars(g)[:, 0]
        nearest = np.abs(t[:, None] - np.asarray(sw.run.switch_times)[None, :]).argmin(axis=0)
        assert np.abs(t[nearest] - sw.run.switch_times).max() < 2e-9        # each one logged
        assert np.abs(v[nearest]).max() < 1e-6 * np.abs(v).max()


def test_thinned_y_keeps_every_switch_and_stays_within_its_tolerance(written):
    """Between the kept samples the viewer draws straight lines: at every point of a fine
    grid those lines are within TOLERANCE of each curve's range of the exact output."""
    path, runs, _ = written
    for key, (sw, loops, _) in runs.items():
        y = read_back(path, NAMES[key])["/y"]["time"]
        t, Y = np.asarray(y["time"]), scalars(y)
        assert t.size < sw.run.t_end / FINE_STEP / 10                # thinned 10× at least
        on = np.abs(t[:, None] - np.asarray(sw.run.switch_times)[None, :]).min(axis=0)
        assert on.max() < 2e-9                                       # every switch kept
        fine = record_grid(sw.run.t_end, sw.run.switch_times, FINE_STEP / 2)
        for k, r in enumerate((sw, *loops.values())):
            exact = r.run.outputs(fine)[:, 0]
            drawn = np.interp(fine, t, Y[:, k])
            span = np.ptp(exact)
            # the thinning is checked on its own 1 ms grid; half-way between, the curve
            # bends by at most (1 ms)²/8 · |y''|: allow twice the tolerance there
            assert np.abs(drawn - exact).max() <= 2 * TOLERANCE * span, (key, k)


def test_decimate_keeps_required_samples_and_nan_edges():
    t = np.linspace(0.0, 10.0, 10001)
    y = np.sin(3 * t)
    y[6000:7000] = np.nan                       # a curve past its horizon in the middle
    keep = decimate(t, y, 1e-3, keep=[1234, 5678])
    assert {0, 1234, 5678, 5999, 6000, 6999, 7000, 10000} <= set(keep)
    ok = np.isfinite(y)
    drawn = np.interp(t[ok], t[keep][ok[keep]], y[keep][ok[keep]])
    assert np.abs(drawn - y[ok]).max() <= 1e-3 * 2.0 + 1e-12
    assert keep.size < 500
    assert decimate(t, np.zeros_like(t)).tolist() == [0, t.size - 1]


def test_switched_run_drawn_first_wide_and_grey_loops_over_it(written):
    """A loop the switched run follows (normal (A2) in scenario 1) stays visible: the
    switched run is the first series (drawn under the others), wider, and light grey
    where every loop has a saturated colour."""
    path, _, _ = written
    y = read_back(path, NAMES[("mB", "d_delta")])["/y"]["static"]
    names, widths = y["SeriesLines:names"][0], y["SeriesLines:widths"][0]
    colors = y["SeriesLines:colors"][0]
    assert names[0].startswith("switched") and names[1:] == ["light (A1)", "normal (A2)"]
    assert widths[0] > 2 * max(widths[1:])
    rgb = [((c >> 24) & 0xFF, (c >> 16) & 0xFF, (c >> 8) & 0xFF) for c in colors]
    assert max(rgb[0]) - min(rgb[0]) < 10 and min(rgb[0]) > 150          # light grey
    assert all(max(c) - min(c) > 100 for c in rgb[1:])                    # colours
    assert names[0] not in names[1:] and len(set(colors)) == len(colors)


def test_units_in_names_and_document_no_entity_paths_in_titles(written):
    path, _, art = written
    y = read_back(path, NAMES[("mB", "d_delta")])
    assert y["/y"]["static"]["SeriesLines:names"][0][0] == "switched · Δδ (rad)"
    assert y["/J"]["static"]["SeriesLines:names"][0][0] == "switched · J (rad²·s)"
    w = read_back(path, NAMES[("deltaB", "d_omega")])
    assert w["/y"]["static"]["SeriesLines:names"][0][0] == "switched · Δω (pu)"
    doc = w["/document"]["static"]["TextDocument:text"][0][0]
    assert doc.startswith("## scenario 1 · δB · Δω") and "pu²·s" in doc
    for view in rerun_check.check_blueprint(path)[0]:
        assert not view["name"].startswith("/") and "/" not in view["origin"][1:]
    assert LANE.isalpha()                      # the lane's label is its entity: a word


def test_unit_from_a_study_file_and_from_the_title():
    rec = Recording("t", "t", units={"speed": "rad/s"})
    assert rec._quantity(None, "pair · e1 · speed") == ("speed (rad/s)", "rad/s")
    assert rec._quantity("d_delta") == ("Δδ (rad)", "rad")
    assert rec._quantity(None, "no state named") == ("y", "")


def test_blueprint_default_view_holds_the_document_and_few_views(written):
    """The document is in the default view of every kind of run, one document per text
    view, and a blueprint has a handful of views (the viewer opens it in seconds)."""
    path, _, art = written
    views, problems = rerun_check.check_blueprint(path)
    assert problems == []
    assert len(views) <= 7 + 2
    texts = [v for v in views if v["kind"] == "TextDocument"]
    assert len(texts) == 2 and {v["origin"] for v in texts} == {"/document"}
    lanes = [v for v in views if v["kind"] == "StateTimeline"]
    assert len(lanes) == 1
    reader = rr_chunk.RrdReader(str(path))
    assert len(reader.blueprints()) == 2          # switched runs, single loops
    doc = read_back(path, NAMES[("mB", "d_delta")])["/document"]["static"]
    text = doc["TextDocument:text"][0][0]
    assert "## gains" in text and "| light |" in text and "| | Δδ | Δω | ΔE′q | ΔEfd |" in text


def test_check_blueprint_catches_several_documents_and_path_titles(tmp_path):
    import rerun as rr
    import rerun.blueprint as rrb
    bp = rrb.Blueprint(rrb.Horizontal(rrb.TextDocumentView(origin="/design", name="design"),
                                      rrb.TimeSeriesView(origin="/x", name="/x"),
                                      rrb.TimeSeriesView(origin="/empty", name="empty")))
    stream = rr.RecordingStream("test-bad", recording_id="bad", send_properties=False)
    stream.save(str(tmp_path / "bad.rrd"), default_blueprint=bp)
    for part in ("a", "b"):
        stream.log(f"/design/{part}", rr.TextDocument(part), static=True)
    stream.log("/x", rr.Scalars([1.0]))
    stream.flush()
    stream.disconnect()
    _, problems = rerun_check.check_blueprint(tmp_path / "bad.rrd")
    assert any("holds 2 documents" in p for p in problems)
    assert any("'/x'" in p for p in problems)
    assert any("/empty, which holds no data" in p for p in problems)


def test_rewriting_gives_the_same_recording(written, tmp_path):
    """Same data (NaN where a curve has no value: ``rerun rrd compare`` counts NaN ≠ NaN,
    so the check reads both files) and the same blueprints, view ids included."""
    path, _, art = written
    again = tmp_path / "again.rrd"
    art.recording.write(again)
    for name in NAMES.values():
        first, second = read_back(path, name), read_back(again, name)
        assert first.keys() == second.keys()
        for entity, kinds in first.items():
            for kind, columns in kinds.items():
                for column, values in columns.items():
                    if column.startswith("rerun.controls"):      # row ids: time-based
                        continue
                    np.testing.assert_array_equal(
                        np.array(values, dtype=object).astype(str),
                        np.array(second[entity][kind][column], dtype=object).astype(str))

    def blueprint(p):
        reader = rr_chunk.RrdReader(str(p))
        return sorted(str(c.entity_path) for store in reader.blueprints()
                      for c in reader.stream(store=store).to_chunks())
    assert blueprint(path) == blueprint(again)


def test_pretty_names_inside_titles():
    assert pretty("mB / deltaB · d_omega") == "mB / δB · Δω"
    assert pretty("deltaBx") == "deltaBx"


def test_a_loop_alone_that_dwarfs_the_switched_run_is_cut_and_named_so():
    from pipeline.present.record import _cut_off_scale
    t = np.linspace(0, 1, 11)
    Y = np.column_stack([np.exp(20 * t), np.sin(t), 0.5 * np.cos(t)])
    cut, which = _cut_off_scale(Y)
    assert which == [True, False, False]
    assert np.nanmax(np.abs(cut[:, 0])) <= OFF_SCALE * 0.5 and np.isnan(cut[-1, 0])
    np.testing.assert_array_equal(cut[:, 1:], Y[:, 1:])


def test_running_energy_is_the_trapezoid_integral():
    t = np.linspace(0, 2, 2001)
    np.testing.assert_allclose(running_energy(t, np.ones_like(t)), t, rtol=1e-12)


def test_viewer_check_fails_a_recording_that_appears_after_the_limit(monkeypatch, tmp_path):
    """The time itself is measured by rerun_check against a real viewer; here only what
    it does with it: above the limit, or never seen, is a problem; within it is not."""
    shown = {"late": rerun_check.Viewing("loaded", appeared=7.5, settled=9.0, step=1.0),
             "quick": rerun_check.Viewing("loaded", appeared=3.0, settled=4.0, step=1.0),
             "never": rerun_check.Viewing("loading", step=1.0)}
    monkeypatch.setattr(rerun_check, "render", lambda path, shot, timeout: shown[path.stem])
    problems = {name: rerun_check.check_viewer(tmp_path / f"{name}.rrd", tmp_path / "s.png",
                                               60.0, 5.0)[1] for name in shown}
    assert problems["quick"] == []
    assert len(problems["late"]) == 1 and "appeared 7.5 s" in problems["late"][0]
    assert len(problems["never"]) == 1 and "'loading'" in problems["never"][0]


def test_a_recording_appears_when_the_screen_stops_flicking_through_the_file():
    """A file of several recordings is drawn one recording after another as they arrive:
    the file has appeared at the first frame from which on the screen stays as it ends,
    not at the first frame that shows any recording, nor at the last frame."""
    other, almost, final = (np.full((4, 4, 3), v, int) for v in (40, 199, 200))
    frames = [(1.0, other, 0.1), (2.0, final, 0.2), (3.0, other, 0.3),
              (4.0, almost, 0.4), (5.0, final, 0.5), (6.0, final, 0.6)]
    assert rerun_check.appearance(frames) == (4.0, 0.4)
    assert rerun_check.appearance(frames[:3]) == (3.0, 0.3)
    assert rerun_check.appearance([]) is None


def test_a_large_set_of_runs_is_written_as_one_file_per_group(tmp_path):
    """Beyond MAX_RECORDINGS runs, ``rec.rrd`` holds the group of the run the viewer opens
    first (a switched run of the longest window that switches often) and each other
    group a file beside it, named after the group (ASCII, made unique); at most
    MAX_RECORDINGS runs stay in one file."""
    from pipeline.present.record import MAX_RECORDINGS, _Run
    rec = Recording("t", "t")
    for k in range(MAX_RECORDINGS - 2):
        rec.runs.append(_Run("switched", f"a {k}", "", group="case a", window=5.0))
    rec.runs.append(_Run("switched", "b", "", group="case b", window=10.0, switches=20))
    rec.runs.append(_Run("switched", "A!", "", group="Case A!", window=1.0))
    assert list(rec.files(tmp_path / "rec.rrd")) == [tmp_path / "rec.rrd"]
    rec.outputs["/alone"] = _Run("alone", "alone", "", group="loads alone")
    files = rec.files(tmp_path / "rec.rrd")
    assert [p.name for p in files] == ["rec.rrd", "rec-case-a.rrd", "rec-case-a-1.rrd",
                                      "rec-loads-alone.rrd"]
    assert [r.name for r in files[tmp_path / "rec.rrd"]] == ["b"]
    assert [r.name for r in files[tmp_path / "rec-case-a-1.rrd"]] == ["A!"]
    assert sum(len(runs) for runs in files.values()) == MAX_RECORDINGS + 1


def test_classify_tells_a_recording_from_the_welcome_page():
    import io
    from PIL import Image

    def png(draw):
        img = np.full((200, 300, 3), 255, np.uint8)
        draw(img)
        buf = io.BytesIO()
        Image.fromarray(img).save(buf, format="PNG")
        return buf.getvalue()

    def welcome(img):
        img[:] = 250                                   # the welcome page's light grey
        img[10:50, 0:60] = rerun_check.WELCOME_BLUE    # its selected entry

    def recording(img):
        img[10:50, 0:60] = rerun_check.WELCOME_BLUE    # a selected recording, also blue
        img[100:103, 50:250] = (31, 119, 180)          # a plotted curve on white views
    assert rerun_check.classify(png(welcome)) == "welcome"
    assert rerun_check.classify(png(recording)) == "loaded"


def test_the_run_filling_the_window_is_the_last_recording_the_viewer_opens(written):
    """The web viewer opens the last recording of a file: the first switched run of the
    longest window (mB · Δδ switches for seconds, δB · Δω settles within one)."""
    path, _, _ = written
    reader, by_name = stores(path)
    import subprocess
    from pipeline.present.record import _rerun_cli
    printed = subprocess.run([_rerun_cli(), "rrd", "print", str(path)], capture_output=True,
                             text=True).stdout
    ids = [store.recording_id for store in by_name.values()]
    last = max(ids, key=lambda i: printed.rfind(i))
    assert by_name[NAMES[("mB", "d_delta")]].recording_id == last
