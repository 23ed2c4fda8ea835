"""Table regression for every chapter (the CI check): a fresh run against the committed golden
tables, the recording read back with rerun's own reader, and byte-identical reruns."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.replication.chapter import ROOT

GOLDEN = Path(__file__).parent / "golden"
RTOL, ATOL = 1e-7, 1e-10

# What each chapter must write; tables are keyed by the columns that identify a row.
CHAPTERS = {
    "chapter4": {
        "tables": {"pss_weight_search.csv": ["weights"],
                   "upfc_S_output.csv": ["matrix", "output"],
                   "table4_5_candidates.csv": ["input"],
                   "table4_8_4_9_definitions.csv": ["cell", "definition"],
                   "coordinated_exact_vs_fixed_step.csv": ["output", "method"],
                   "switching_events.csv": ["experiment"],
                   "performance.csv": ["study", "run"],
                   "pss_switched_sensitivity.csv": ["law", "output", "sliding_rtol"],
                   "pss_kept_pole_readings.csv": ["kept poles from"],
                   "upfc_B_within_print.csv": ["input", "digits read as"],
                   "hard_cases.csv": ["item"],
                   "hard_cases_by_item.csv": ["item"],
                   "optimality.csv": ["study", "input", "output"]},
        "figures": 10, "poles": 2, "states": 10, "sigmas": 10, "min_reproduced": 150,
        "printed": {r"4\.[2356]/": 221, r"T4\.[589]/": 31},
    },
    "chapter5": {
        "tables": {"unlabelled_S_candidates.csv": ["matrix", "case", "master", "alternate"],
                   "table5_5_readings.csv": ["pair", "reading"],
                   "table5_6_lqr_vs_lqg.csv": ["input", "controller"],
                   "table5_7_switched_lqg.csv": ["input", "controller"],
                   "lqg_vs_lqr_readings.csv": ["reading", "input"],
                   "table5_5_readings_summary.csv": ["reading"],
                   "table5_5_coordinated_readings.csv": ["row", "gains"],
                   "S_from_printed_gains.csv": ["item"],
                   "kdeltaE_readings.csv": ["reading"],
                   "lqg_noise_scale.csv": ["input"],
                   "switching_events.csv": ["experiment"],
                   "optimality.csv": ["case", "master", "alternate"],
                   "optimality_four_inputs.csv": ["case"]},
        "figures": 6, "poles": 1, "states": 8, "sigmas": 8, "min_reproduced": 150,
        "printed": {r"(5\.2|L)/": 68, r"S/": 96, r"T5\.5/": 24},
    },
    "chapter6": {
        "tables": {"gains_6_4-6_7.csv": ["input", "load"],
                   "switching_matrices_S1-S6.csv": ["matrix", "input", "row"],
                   "mp_ts_j_6_8-6_13.csv": ["input", "output", "system"],
                   "switching_events.csv": ["experiment"],
                   "optimality.csv": ["scenario", "input", "output"],
                   "optimality_three_loops.csv": ["input", "output"]},
        "figures": 18, "poles": 2, "states": 24, "sigmas": 24, "min_reproduced": 400,
        "printed": {r"T6\.[4-7]/": 48, r"S\d/": 24 * 16},
    },
    "chapter7": {
        "tables": {"gains_7_2.csv": ["load", "design"],
                   "mp_ts_7_1-7_3.csv": ["load", "design", "output"],
                   "pair_7_4.csv": ["load"],
                   "switching_matrices_7_3.csv": ["case", "output", "row"],
                   "mp_ts_j_7_5-7_13.csv": ["case", "output", "system"],
                   "switching_events.csv": ["experiment"],
                   "switching_pair_evidence.csv": ["matrix", "pair", "gains"],
                   "S_from_printed_gains.csv": ["item"],
                   "implied_alternate_gain_7_3.csv": ["matrix", "load", "A1 (printed gain)",
                                                      "weights"],
                   "switching_search_7_3.csv": ["matrix", "plant", "A1 gain", "A2 gain",
                                                "output", "T0 convention"],
                   "optimality.csv": ["case", "output"]},
        "figures": 14, "poles": 1, "states": 8, "sigmas": 8, "min_reproduced": 60,
        "printed": {r"7\.2/": 36, r"S_d[dw]/": 6 * 16},
    },
}
for _spec in CHAPTERS.values():
    _spec["tables"]["forensic_search.csv"] = ["id", "kind", "description"]
OWN_FOLDER = ("comparison.csv", "claims.csv")     # beside the report, not in tables/
TABLES = [(ch, name, key) for ch, spec in CHAPTERS.items()
          for name, key in [("comparison.csv", ["id"]), ("claims.csv", ["id"]),
                            *spec["tables"].items()]]


from conftest import RERUN  # noqa: E402  (the shared chapter runs: tests/conftest.py)


@pytest.fixture(scope="module")
def all_runs(chapter_runs):
    return chapter_runs


@pytest.fixture(scope="module")
def fresh(all_runs):
    return {ch: all_runs[ch] for ch in CHAPTERS}


def changes(golden, new, key):
    """Rows whose numbers moved beyond the tolerance or whose verdict changed."""
    merged = golden.merge(new, on=key, how="outer", suffixes=("_golden", "_new"),
                          indicator=True)
    bad = []
    for col in [c for c in golden.columns if c not in key]:
        g, n = merged[f"{col}_golden"], merged[f"{col}_new"]
        if pd.api.types.is_numeric_dtype(g) and pd.api.types.is_numeric_dtype(n):
            same = np.isclose(g, n, rtol=RTOL, atol=ATOL, equal_nan=True)
        else:
            same = (g.fillna("") == n.fillna("")).to_numpy()
        for i in np.nonzero(~same)[0]:
            bad.append({"row": " ".join(str(merged.iloc[i][k]) for k in key), "column": col,
                        "golden": g.iloc[i], "new": n.iloc[i]})
    return pd.DataFrame(bad)


@pytest.mark.parametrize("chapter, name, key", TABLES)
def test_tables_match_golden(fresh, chapter, name, key):
    golden = pd.read_csv(GOLDEN / chapter / name)
    new = pd.read_csv(fresh[chapter] / (name if name in OWN_FOLDER else f"tables/{name}"))
    diff = changes(golden, new, key)
    assert diff.empty, f"{chapter}/{name} changed:\n{diff.to_string(index=False)}"


@pytest.mark.parametrize("chapter", CHAPTERS)
def test_every_golden_reproduced_row_stays_reproduced(fresh, chapter):
    golden = pd.read_csv(GOLDEN / chapter / "comparison.csv").set_index("id")
    new = pd.read_csv(fresh[chapter] / "comparison.csv").set_index("id")
    was = golden.index[golden.verdict == "reproduced"]
    lost = [i for i in was if new.verdict.get(i) != "reproduced"]
    assert len(was) >= CHAPTERS[chapter]["min_reproduced"] and not lost, \
        f"no longer reproduced: {lost}"


@pytest.mark.parametrize("chapter", CHAPTERS)
def test_comparison_covers_every_printed_number(fresh, chapter):
    cmp = pd.read_csv(fresh[chapter] / "comparison.csv")
    for pattern, count in CHAPTERS[chapter]["printed"].items():
        assert cmp.id.str.match(pattern).sum() == count, pattern
    assert set(cmp.verdict) <= {"reproduced", "differs", "erratum", "not-printed",
                                "not-reproducible"}


@pytest.mark.parametrize("chapter", CHAPTERS)
def test_outputs_exist_and_report_is_self_contained(fresh, chapter):
    out, spec = fresh[chapter], CHAPTERS[chapter]
    names = {p.name for p in out.iterdir()}
    assert {"comparison.csv", "report.md", "report.html", f"{chapter}.rrd", "tables",
            "figures"} <= names
    assert len(list((out / "figures").glob("fig*.png"))) == spec["figures"]
    html = (out / "report.html").read_text()
    # the thesis's figures, the pole maps, and the "how far from optimal" figure (J per law
    # against the bound)
    assert (out / "figures" / "optimality.png").exists()
    assert len(list((out / "figures").glob("poles*.png"))) == spec["poles"]
    assert html.count("data:image/png;base64,") == spec["figures"] + spec["poles"] + 1
    assert "http" not in html.split("<body>")[0]


@pytest.mark.parametrize("chapter", CHAPTERS)
def test_recording_reads_back(fresh, chapter):
    """One recording per run (in ``chapterN.rrd``, or one file per group of runs beyond
    ``MAX_RECORDINGS``): every switched run has its states and its σ lane, every
    recording its document; rerun's own verifier accepts each file."""
    from rerun.chunk import RrdReader
    from pipeline.present.record import MAX_RECORDINGS
    spec = CHAPTERS[chapter]
    files = sorted(fresh[chapter].glob(f"{chapter}*.rrd"))
    assert fresh[chapter] / f"{chapter}.rrd" in files
    entities = []
    for rrd in files:
        reader = RrdReader(rrd)
        recordings = reader.recordings()
        assert 0 < len(recordings) <= MAX_RECORDINGS or len(files) == 1
        assert all(rec.recording_id.startswith(f"{chapter}-") for rec in recordings)
        entities += [{str(c.entity_path) for c in reader.stream(store=rec).to_chunks()}
                     for rec in recordings]
        verify = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd",
                                 "verify", str(rrd)], capture_output=True, text=True)
        assert verify.returncode == 0, verify.stderr
    assert all("/document" in e for e in entities)
    assert sum("/states" in e for e in entities) == spec["states"]
    assert sum("/σ" in e for e in entities) == spec["sigmas"]


@pytest.mark.parametrize("chapter", RERUN)
def test_rerun_gives_byte_identical_tables(all_runs, chapter):
    again, first = all_runs[f"{chapter} again"], all_runs[chapter]
    for p in [Path(n) for n in OWN_FOLDER] + [Path("tables") / q.name
                                         for q in (first / "tables").glob("*.csv")]:
        assert (again / p).read_bytes() == (first / p).read_bytes(), p
