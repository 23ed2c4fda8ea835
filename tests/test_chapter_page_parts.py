"""Parts of a chapter page computed at run time: the "changed since the committed goldens"
line (pipeline.replication.golden) and the pole map's far poles (ChapterRun.add_pole_map)."""
import pandas as pd

from pipeline.replication import golden


def write(folder, name, df):
    df.to_csv(folder / name, index=False, float_format="%.10g")


def test_an_unchanged_run_says_none(tmp_path):
    df = pd.DataFrame({"id": ["a", "b"], "J": [0.1, 0.2], "verdict": ["reproduced", "differs"]})
    write(tmp_path, "comparison.csv", df)
    found = golden.changes(tmp_path, {"comparison.csv": df.copy()}, "%.10g")
    assert found == {"new": [], "gone": [], "changed": {}}
    assert "none." in golden.sentence(found, "tests/golden/x")


def test_a_moved_number_and_a_new_row_are_named_by_id(tmp_path):
    old = pd.DataFrame({"id": ["a", "b"], "J": [0.1, 0.2]})
    write(tmp_path, "comparison.csv", old)
    new = pd.DataFrame({"id": ["a", "b", "c"], "J": [0.1, 0.2 * (1 + 1e-5), 0.3]})
    found = golden.changes(tmp_path, {"comparison.csv": new}, "%.10g")
    assert found["changed"] == {"comparison.csv": ["b", "c"]}
    assert "`comparison.csv` (2 rows: b, c)" in golden.sentence(found, "g")


def test_rounding_inside_the_regression_tolerance_is_no_change(tmp_path):
    old = pd.DataFrame({"case": ["x"], "J": [1.0]})
    write(tmp_path, "t.csv", old)
    found = golden.changes(tmp_path, {"t.csv": pd.DataFrame({"case": ["x"], "J": [1 + 1e-9]})},
                           "%.10g")
    assert found["changed"] == {}


def test_positional_tables_new_and_gone_files(tmp_path):
    write(tmp_path, "t.csv", pd.DataFrame({"case": ["x", "y"], "v": ["p", "q"]}))
    write(tmp_path, "old.csv", pd.DataFrame({"a": [1]}))
    found = golden.changes(tmp_path, {"t.csv": pd.DataFrame({"case": ["x"], "v": ["r"]}),
                                      "n.csv": pd.DataFrame({"a": [1]})}, "%.10g")
    assert found["changed"] == {"t.csv": ["x", "removed y"]}
    assert found["new"] == ["n.csv"] and found["gone"] == ["old.csv"]
    assert "(no longer written)" in golden.sentence(found, "g")


def test_a_pole_far_beyond_the_others_is_named_not_drawn():
    import numpy as np
    from pipeline.replication.chapter import split_far_poles
    poles = {"slow": np.array([-1.0 + 2j, -1.0 - 2j]), "fast": np.array([-0.5, -1000.0])}
    drawn, far = split_far_poles(poles, 10.0)
    assert far == ["fast -1000"]
    assert list(drawn["fast"]) == [-0.5] and len(drawn["slow"]) == 2
