"""harness.analysis.summary: the reproducibility summary's compute sentence adds up the store's trials by family."""

import pandas as pd

from harness.analysis.summary import compute_section
from harness.costs import trial_cost_s
from harness.store import load_meta


def test_the_compute_sentence_counts_every_trial_once_by_family_and_the_study_from_its_table(small_store, tmp_path):
    tables, calibration = tmp_path / "tables", tmp_path / "calibration"
    tables.mkdir()
    calibration.mkdir()
    pd.DataFrame({"algo": ["ddpg", "ddpg", "maddpg"], "core_hours": [1.25, 2.0, 0.5]}).to_csv(tables / "tuning_trials.csv")
    hours = trial_cost_s(load_meta(small_store, "smoke")).sum() / 3600
    text = compute_section(small_store, tables, calibration)
    assert f"the 2 committed trials took {hours:,.0f} core-hours (the smaller profiles {hours:,.1f})" in text
    assert "the tuning study's 3 trials 4 more" in text and "paper_tuned" not in text and "calibration" not in text
