"""The calibration on panda-gym (harness/calibration.py, harness/run/calibrate.py, harness/analysis/calibration.py),
on a shrunken budget: both sides train in the store's format, deterministically, and the table regenerates."""

import pandas as pd
import pytest
from harness_helpers import tables_equal_but_wall_time

pytest.importorskip("panda_gym")

from harness import calibration as plan  # noqa: E402
from harness.analysis.calibration import calibration_tables, write_calibration  # noqa: E402
from harness.run import calibrate  # noqa: E402
from harness.store import read_json, verify_trial  # noqa: E402


@pytest.fixture
def small(monkeypatch):
    monkeypatch.setattr(plan, "EPISODES", 12)
    monkeypatch.setattr(plan, "EVAL_EVERY", 6)
    monkeypatch.setattr(plan, "EVAL_EPISODES", 3)
    monkeypatch.setattr(plan, "COMMON", plan.CommonSetting(warmup_steps=100, batch_size=32))


def test_both_sides_train_into_the_stores_format_deterministically_and_the_table_regenerates(small, tmp_path):
    root = tmp_path / "calibration"
    for side in plan.SIDES:
        for seed in (0, 1):
            assert calibrate.run_trial(side, seed, root) == "complete"
    assert calibrate.run_trial("ddpg_single", 0, root) == "skipped"
    for side in plan.SIDES:
        folder = root / plan.NAME / side / "seed_0"
        meta = verify_trial(folder)  # manifest, hashes and row counts against the recorded budget
        assert meta["task"] == plan.ENV_ID and meta["updates"] > 0 and meta["env_steps"] > plan.COMMON.warmup_steps
        again = tmp_path / "again"
        assert calibrate.run_trial(side, 0, again) == "complete"
        for name in ("episodes", "evals"):
            a, b = (pd.read_parquet(r / plan.NAME / side / "seed_0" / f"{name}.parquet") for r in (root, again))
            assert tables_equal_but_wall_time(a, b), f"{side}: {name} differ between two runs of one seed"
    ours = read_json(root / plan.NAME / "ddpg_single" / "seed_0" / "meta.json")["config"]["learner"]
    assert ours["actor_lr"] == ours["critic_lr"] and ours["grad_clip_norm"] == 0.0
    assert ours["noise_sigma_start"] == ours["noise_sigma_end"] == plan.COMMON.noise_sigma
    table, differences = calibration_tables(root)
    assert set(table["side"]) == set(plan.SIDES) and set(table["n"]) == {2} and (table["env_steps_per_s"] > 0).all()
    assert list(differences["measure"]) == ["final success", "final distance to the goal"]
    paths = write_calibration(root, tmp_path / "tables", tmp_path / "figures")
    first = {p.name: p.read_bytes() for p in paths if p.suffix in (".csv", ".md")}
    write_calibration(root, tmp_path / "tables", tmp_path / "figures")
    assert {p.name: p.read_bytes() for p in paths if p.suffix in (".csv", ".md")} == first
    assert (tmp_path / "figures" / "calibration_curves.png").exists()
    from harness.analysis.calibration import calibration_section

    said = calibration_section(tmp_path / "tables")
    assert said.startswith(f"On panda-gym's {plan.ENV_ID} (2 seeds per side") and "permutation p = " in said
    assert calibration_section(tmp_path / "no tables").startswith("The calibration on panda-gym's")


def test_the_committed_calibration_tables_are_those_of_the_committed_trials(tmp_path):
    from harness.store import RESULTS_DIR, TABLES_DIR

    paths = write_calibration(RESULTS_DIR / plan.ROOT, tmp_path, tmp_path / "figures")
    for path in (p for p in paths if p.suffix in (".csv", ".md")):
        assert path.read_bytes() == (TABLES_DIR / path.name).read_bytes(), f"{path.name}: run python -m harness calibrate"


def test_learning_speed_reads_steps_to_90_percent_with_censoring_and_the_area_under_each_curve():
    import pandas as pd
    import pytest

    from harness.analysis.calibration import learning_speed

    evals = pd.DataFrame(
        {
            "algo": "a",
            "seed": [0] * 3 + [1] * 3,
            "episode": [0, 50, 100] * 2,
            "env_steps": [0, 500, 900, 0, 600, 1000],
            "success_rate": [0.0, 0.95, 1.0, 0.0, 0.5, 0.8],  # seed 1 never reaches 90%
            "final_distance_m": [0.3, 0.1, 0.05, 0.3, 0.2, 0.1],
        }
    )
    speed = learning_speed(evals, "a").set_index("seed")
    assert speed.loc[0, "steps_to_90"] == 500 and not speed.loc[0, "censored"]
    assert speed.loc[1, "steps_to_90"] == 1000 and speed.loc[1, "censored"]  # censored at its last evaluation
    assert speed.loc[0, "success_auc"] == pytest.approx((0.95 / 2 + (0.95 + 1.0) / 2) / 2)
    assert speed.loc[1, "distance_auc"] == pytest.approx(((0.3 + 0.2) / 2 + (0.2 + 0.1) / 2) / 2)
