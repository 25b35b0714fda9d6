"""`harness compare`: fresh trials beside the committed ones, trial by trial (harness/analysis/compare.py)."""

import shutil
import subprocess
import sys

import pandas as pd

from harness.analysis.compare import compare_stores, first_difference
from harness.store import RUNS_DIR, read_json, write_json, write_manifest, write_table

TRIAL = RUNS_DIR / "smoke" / "ddpg_single" / "seed_1"


def _fresh(tmp_path):
    """A copy of one committed smoke trial as if just trained into a store of one's own."""
    folder = tmp_path / "mine" / "smoke" / "ddpg_single" / "seed_1"
    shutil.copytree(TRIAL, folder)
    return tmp_path / "mine", folder


def test_a_trial_equal_to_the_committed_one_on_its_cpu_kind_says_equal(tmp_path):
    root, _ = _fresh(tmp_path)
    (row,) = compare_stores(root).to_dict("records")
    assert (row["profile"], row["algo"], row["seed"], row["verdict"]) == ("smoke", "ddpg_single", 1, "equal")
    assert row["fresh_kind"] == row["committed_kind"]


def test_a_trial_that_differs_says_at_which_episode_and_column(tmp_path):
    root, folder = _fresh(tmp_path)
    episodes = pd.read_parquet(folder / "episodes.parquet")
    episodes.loc[41, "min_horizontal_distance_m"] = float(episodes.loc[41, "min_horizontal_distance_m"]) * (1 + 1e-15)
    write_table(folder / "episodes.parquet", episodes)
    write_manifest(folder)
    (row,) = compare_stores(root).to_dict("records")
    assert row["verdict"] == "differs" and row["detail"] == "episodes: first at episode 42, column min_horizontal_distance_m"
    done = subprocess.run([sys.executable, "-m", "harness", "compare", str(root)], capture_output=True, text=True)
    assert done.returncode == 1 and "1 differs" in done.stdout


def test_a_trial_from_another_cpu_kind_is_set_against_the_committed_seeds_spread(tmp_path):
    root, folder = _fresh(tmp_path)
    meta = read_json(folder / "meta.json")
    write_json(folder / "meta.json", meta | {"cpu": "Other CPU", "cpu_kind": "Other CPU (AVX2)"})
    write_manifest(folder)
    (row,) = compare_stores(root).to_dict("records")
    assert row["verdict"] == "other CPU kind" and row["fresh_kind"] == "Other CPU (AVX2)"
    assert "within the committed seeds' range" in row["detail"] and "(n=3)" in row["detail"]  # it is one of them


def test_a_trial_of_another_configuration_or_without_a_committed_twin_says_so(tmp_path):
    root, folder = _fresh(tmp_path)
    assert compare_stores(root, tmp_path / "empty store")["verdict"].tolist() == ["no committed trial"]
    meta = read_json(folder / "meta.json")
    meta["config"]["learner"]["batch_size"] += 1
    write_json(folder / "meta.json", meta)
    write_manifest(folder)
    assert compare_stores(root)["verdict"].tolist() == ["other configuration"]


def test_first_difference_counts_a_missing_row_or_column():
    a = pd.DataFrame({"episode": [1, 2, 3], "x": [0.0, 1.0, 2.0]})
    assert first_difference(a, a.copy()) is None
    assert first_difference(a.head(2), a) == (3, "rows")
    assert first_difference(a.drop(columns="x"), a) == (1, "x")


def test_an_unfinished_trial_is_listed_as_skipped_with_why_and_a_learners_label_is_shown(tmp_path):
    root, folder = _fresh(tmp_path)
    unfinished = root / "smoke" / "maddpg" / "seed_4"
    unfinished.mkdir(parents=True)
    (unfinished / "checkpoint.pt").write_bytes(b"")
    done = subprocess.run([sys.executable, "-m", "harness", "compare", str(root)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (
        "skipped 1 unfinished trial(s): smoke/maddpg/seed_4 (still training or stopped: a checkpoint, no manifest)" in done.stdout
    )
    assert compare_stores(root)["learner"].tolist() == ["DDPG-Single"]
