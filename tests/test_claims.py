"""Verdicts: one stated rule for every claim, checked on hand-made intervals and on a synthetic store."""

import dataclasses

import numpy as np
import pandas as pd
from harness_helpers import fake_trial

from harness.analysis import paper, words
from harness.analysis.claims import MIN_SEEDS, claims_markdown, claims_table
from harness.analysis.results import Results, initial_descent
from harness.store import load_tables, write_table


def _store(root, seeds, profile="unit", env=dataclasses.asdict(paper.TASK)):
    """The four algorithms + random; CD-MADDPG's distance falls fastest and it succeeds on every evaluation."""
    drop = {"cd_maddpg": 0.15, "ddpg_single": 0.10, "maddpg": 0.05, "ddpg": 0.0, "random": 0.0}
    for algo, fall in drop.items():
        for seed in range(seeds):
            folder = root / profile / algo / f"seed_{seed}"
            distance = 0.2 - fall * np.minimum(np.arange(400) / 100, 1.0) + 0.001 * seed
            write_table(
                folder / "episodes.parquet",
                pd.DataFrame(
                    {
                        "episode": np.arange(1, 401),
                        "success": 0.0,
                        "return": -1.0,
                        "min_horizontal_distance_m": distance,
                        "final_horizontal_distance_m": distance,
                        "final_angle_deg": 5.0,
                        "final_height_m": 0.01,
                    }
                ),
            )
            rate = 1.0 if algo == "cd_maddpg" else 0.5
            write_table(
                folder / "evals.parquet",
                pd.DataFrame(
                    {
                        "episode": [0, 400],
                        "success_rate": [0.0, rate],
                        "return": 0.0,
                        "min_horizontal_distance_m": 0.02,
                        "final_horizontal_distance_m": 0.03,
                        "final_angle_deg": 4.0,
                        "final_height_m": 0.01,
                    }
                ),
            )
            fake_trial(folder, {"algo": algo, "seed": seed, "profile": profile, "config": {"env": env}})
    return root


def test_claims_on_a_synthetic_store(tmp_path):
    root = _store(tmp_path, seeds=4)
    episodes = load_tables(root, "unit", "episodes")
    drops = [initial_descent(episodes, algo).mean() for algo in ("cd_maddpg", "ddpg_single", "maddpg", "ddpg")]
    assert drops == sorted(drops, reverse=True) and abs(drops[-1]) < 1e-12
    table = claims_table(Results.open(root, "unit")).set_index("claim")
    assert table.loc["CD-MADDPG final success rate", "verdict"] == words.HIGHER  # 100% on every seed, above 96%
    assert table.loc["CD-MADDPG converged minimum distance", "verdict"] == words.FARTHER  # 5 cm > 1.45 cm
    assert table.loc["success rate: CD-MADDPG over DDPG-Single (absolute points)", "verdict"] == words.LARGER  # +50 > +19
    assert table.filter(like="initial descent", axis=0)["verdict"].item() == words.ORDER_AS
    assert table.loc["CD-MADDPG has the best success rate of the four (figure 5)", "verdict"] == words.ORDER_AS
    assert table.filter(like="DDPG fails", axis=0)["verdict"].item() == words.NULL_HOLDS  # DDPG as far as random
    assert table.filter(like="peaks near 13,000", axis=0)["verdict"].item() == "not testable"  # 400 episodes
    assert table.loc["CD-MADDPG converged minimum distance", "detectable"].endswith(" cm")  # every judged row says it
    assert "| detectable |" in claims_markdown(table.reset_index(), "unit")
    tests = table["tests"]  # beside every bootstrap interval: a permutation p and Welch, a t interval, or P(X > Y)
    assert tests["success rate: CD-MADDPG over DDPG-Single (absolute points)"].startswith("p = ")
    assert "Welch [" in tests["success rate: CD-MADDPG over DDPG-Single (absolute points)"]
    assert "Welch" not in tests["success rate: CD-MADDPG over DDPG-Single (relative)"]
    assert tests["CD-MADDPG converged minimum distance"].startswith("t [")
    assert tests.filter(like="initial descent").item().startswith("P(X > Y): CD-MADDPG > DDPG-Single 1.00 [")


def test_too_few_seeds_are_not_judged(tmp_path):
    table = claims_table(Results.open(_store(tmp_path, seeds=MIN_SEEDS - 1), "unit"))
    assert set(table["verdict"]) == {"not testable"}


def test_every_claim_has_a_row_while_algorithms_are_missing(tmp_path):
    full = claims_table(Results.open(_store(tmp_path / "full", seeds=MIN_SEEDS), "unit"))
    partial_root = _store(tmp_path / "partial", seeds=MIN_SEEDS)
    for algo in ("maddpg", "random"):
        for manifest in (partial_root / "unit" / algo).glob("seed_*/manifest.json"):
            manifest.unlink()  # no longer a complete trial
    partial = claims_table(Results.open(partial_root, "unit")).set_index("claim")
    assert list(partial.index) == list(full["claim"])
    waiting = partial[partial["note"].str.startswith("no complete trial of")]
    assert set(waiting["verdict"]) == {"not testable"}
    assert len(waiting) == 3 and waiting.filter(like="DDPG fails", axis=0)["note"].item().startswith(
        "no complete trial of random"
    )
    assert "MADDPG" in waiting.filter(like="initial descent", axis=0)["note"].item()
    assert partial.loc["CD-MADDPG final success rate", "verdict"] == words.HIGHER  # judged: CD-MADDPG is there


def test_a_claim_on_another_task_gets_no_verdict_and_every_table_states_its_task(tmp_path):
    same = claims_table(Results.open(_store(tmp_path / "paper", seeds=4), "unit"))
    eased_env = {**dataclasses.asdict(paper.TASK), "success_horizontal_m": 0.1}
    eased = claims_table(Results.open(_store(tmp_path / "eased", seeds=4, env=eased_env), "unit"))
    judged = same["verdict"] != "not testable"
    assert judged.sum() >= 5 and set(same["verdict"]) != {"not the paper's task"}
    assert (eased.loc[judged, "verdict"] == "not the paper's task").all()
    assert (eased.loc[~judged, "verdict"] == "not testable").all() and (eased["ours"] == same["ours"]).all()
    assert "horizontal distance <= 2.5 cm, height 0-2 cm" in claims_markdown(same, "unit")
    text = claims_markdown(eased, "unit")
    assert "horizontal distance <= 10 cm" in text and "**Not the paper's task**" in text and "success_horizontal_m = 0.1" in text
