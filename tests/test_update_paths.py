"""The learning comparison of the two update paths (harness/update_paths.py, harness/analysis/update_paths.py), on a
made-up store: pending until every arm holds its seeds, then four contrasts with Holm over them."""

import pandas as pd
from harness_helpers import fake_trial

from harness import update_paths as plan
from harness.analysis import update_paths, words


def _store(root, compiled_success: float, skip: tuple[str, int] | None = None) -> None:
    for algo, run in plan.RUNS.items():
        for name, success in ((run, 0.9), (run + plan.COMPILED_SUFFIX, compiled_success)):
            for seed in plan.SEEDS:
                if skip == (name, seed):
                    continue
                rate = success + 0.01 * (seed % 3)
                marks = [0, 1, 2, 3, 4]
                evals = pd.DataFrame({"episode": marks, "success_rate": [0.0, rate, rate, rate, rate]})
                evals = evals.assign(
                    min_horizontal_distance_m=0.02,
                    **{m: 0.0 for m in ("return", "final_horizontal_distance_m", "final_angle_deg", "final_height_m")},
                )
                episodes = pd.DataFrame(
                    {"episode": [1, 2, 3, 4], "success": 0.0, "min_horizontal_distance_m": 0.02 + 0.001 * (seed % 2)}
                )
                episodes = episodes.assign(
                    **{m: 0.0 for m in ("return", "final_horizontal_distance_m", "final_angle_deg", "final_height_m")}
                )
                fake_trial(root / name / algo / f"seed_{seed}", {"algo": algo, "seed": seed, "profile": name}, episodes, evals)


def test_the_reading_waits_for_every_seed_then_reads_four_contrasts_with_holm(tmp_path):
    root, tables = tmp_path / "runs", tmp_path / "tables"
    tables.mkdir()
    _store(root, 0.9, skip=("tune_test-maddpg-009-compiled", 2009))
    assert update_paths.write_reading(root, tables) == [] and update_paths.reading_section(tables, root).startswith(
        "Pending: the compiled runs are not all in (39 of 40 trials)"
    )
    _store(root, 0.9)
    assert [p.name for p in update_paths.write_reading(root, tables)] == ["update_paths.csv", "update_paths.md"]
    table = pd.read_csv(tables / "update_paths.csv").set_index("id")
    assert list(table.index) == [
        "maddpg:success",
        "maddpg:min_horizontal_distance_m",
        "cd_maddpg:success",
        "cd_maddpg:min_horizontal_distance_m",
    ]
    assert set(table["source"]) == {"eval_last_4", "train_last_10pct"} and set(table["family"]) == {"primary"}
    assert set(table["word"]) == {words.NO_DIFFERENCE} and (table["estimate"].abs() < 1e-12).all()  # the same learning
    section = update_paths.reading_section(tables, root)
    assert "| MADDPG | success, mean of the last 4 evaluations | 91.1% | 91.1% |" in section


def test_a_compiled_path_that_learns_worse_is_a_finding(tmp_path):
    root, tables = tmp_path / "runs", tmp_path / "tables"
    tables.mkdir()
    _store(root, 0.5)
    table = update_paths.reading_table(root).set_index("id")
    assert table.loc["maddpg:success", "word"] == "worse" and table.loc["maddpg:success", "direction"] == "worse"


UPDATE_PATHS_SHA256 = "7d5d0e79626e8fceee15721dd5b4ec3b201d0eb5aa701f8771e141c35301abad"


def test_the_preregistration_is_as_committed_and_precedes_the_first_compiled_trial():
    """harness/update_paths.py is pinned; the commit that added it comes before the commit that added the first
    compiled trial it reads (in a clone without history the order cannot be read, and only the pin is checked)."""
    import hashlib
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    assert hashlib.sha256((root / "harness" / "update_paths.py").read_bytes()).hexdigest() == UPDATE_PATHS_SHA256

    def first_commit(path: str) -> str:
        log = subprocess.run(
            ["git", "log", "--format=%H", "--diff-filter=A", "--", path], cwd=root, capture_output=True, text=True
        )
        return log.stdout.split()[-1] if log.returncode == 0 and log.stdout.split() else ""

    plan_commit = first_commit("harness/update_paths.py")
    trials = [first_commit(f"results/runs/{run}{plan.COMPILED_SUFFIX}") for run in plan.RUNS.values()]
    if not plan_commit or not all(trials):
        return
    for trial in trials:
        assert trial != plan_commit
        ancestor = subprocess.run(["git", "merge-base", "--is-ancestor", plan_commit, trial], cwd=root)
        assert ancestor.returncode == 0, f"{trial} does not come after the pre-registration {plan_commit}"
