"""TD3-Single (examples/td3_single/), the outside entrant written against the public learner contract only: its
knobs come from ``[entrant]``, it learns on its schedule with delayed actor updates, resumes after a kill to the
uninterrupted result, and equals itself beside another seed."""

import pandas as pd
import pytest
import torch
from harness_helpers import tiny_config

import examples.td3_single as td3
from harness.run.group import run_group, run_trial
from harness.store import read_json

TD3 = "examples.td3_single:td3_single"
CONFIG = ("train.episodes=12", "env.max_episode_steps=20", "train.checkpoint_every=4", 'learner.update="reference"')


@pytest.fixture(autouse=True)
def short_warm_up(monkeypatch):
    monkeypatch.setattr(td3, "WARMUP", 40)
    monkeypatch.setattr(td3, "BATCH", 16)


def _same(a, b):
    for name in ("episodes", "evals", "diagnostics"):
        left, right = (pd.read_parquet(f / f"{name}.parquet").drop(columns="wall_time_s", errors="ignore") for f in (a, b))
        pd.testing.assert_frame_equal(left, right, check_exact=True, obj=name)
    pa, pb = (torch.load(f / "policy.pt", weights_only=True) for f in (a, b))
    assert all(torch.equal(x, y) for x, y in zip(pa["actor"].values(), pb["actor"].values()))


class Killed(Exception):
    pass


def test_td3_single_reads_its_knobs_learns_on_its_schedule_and_resumes_after_a_kill(tmp_path):
    config = tiny_config(*CONFIG, "entrant.train_every=5", "entrant.policy_delay=3")
    assert run_trial(TD3, 0, config, tmp_path / "whole") == "complete"
    meta = read_json(tmp_path / "whole" / "meta.json")
    assert meta["label"] == "TD3-Single" and meta["config"]["entrant"] == {"policy_delay": 3, "train_every": 5}
    assert meta["updates"] == meta["env_steps"] // 5 - 40 // 5 + 1  # one critic update per 5 steps from step 40 on
    diagnostics = pd.read_parquet(tmp_path / "whole" / "diagnostics.parquet")
    assert {"critic_loss", "actor_loss"} <= set(diagnostics.columns)

    def kill(done: int) -> None:
        if done == 7:
            raise Killed

    with pytest.raises(Killed):
        run_trial(TD3, 0, config, tmp_path / "killed", progress=kill)
    assert run_trial(TD3, 0, config, tmp_path / "killed") == "complete"
    _same(tmp_path / "whole", tmp_path / "killed")


def test_td3_single_beside_another_seed_equals_it_alone_and_refuses_unknown_knobs(tmp_path):
    config = tiny_config(*CONFIG)
    run_group(TD3, [0, 1], config, [tmp_path / "group" / f"seed_{s}" for s in (0, 1)])
    run_trial(TD3, 1, config, tmp_path / "alone")
    _same(tmp_path / "group" / "seed_1", tmp_path / "alone")
    with pytest.raises(ValueError, match="unknown \\[entrant\\] knob"):
        run_trial(TD3, 0, tiny_config(*CONFIG, "entrant.polcy_delay=2"), tmp_path / "typo")
