"""The stable-baselines3 peers behind the Agent protocol: they train in the harness's loop, resume after a kill to
the uninterrupted result, and do not depend on what else runs beside them. Skipped without the optional extra
(``pip install -e .[peers]``)."""

import pandas as pd
import pytest
import torch
from harness_helpers import tiny_config

pytest.importorskip("stable_baselines3")

from harness.__main__ import main  # noqa: E402
from harness.run.group import run_group, run_trial  # noqa: E402
from harness.run.replay import replay_frames  # noqa: E402
from harness.store import read_json  # noqa: E402

TD3, DDPG = "peers.sb3:sb3_td3", "peers.sb3:sb3_ddpg"
CONFIG = ("train.episodes=12", "env.max_episode_steps=20", "train.checkpoint_every=4", "learner.train_every=5")


def _rows(folder):
    return {
        name: pd.read_parquet(folder / f"{name}.parquet").drop(columns="wall_time_s", errors="ignore")
        for name in ("episodes", "evals")
    }


def _same(a, b):
    for name, rows in _rows(a).items():
        pd.testing.assert_frame_equal(rows, _rows(b)[name], check_exact=True, obj=name)
    policy_a, policy_b = torch.load(a / "policy.pt", weights_only=True), torch.load(b / "policy.pt", weights_only=True)
    assert policy_a.keys() == policy_b.keys() and all(torch.equal(policy_a[k], policy_b[k]) for k in policy_a)


class Killed(Exception):
    pass


@pytest.mark.parametrize("peer", [TD3, DDPG])
def test_a_peer_trains_learns_its_schedule_and_resumes_after_a_kill_to_the_uninterrupted_result(peer, tmp_path):
    config = tiny_config(*CONFIG)
    assert run_trial(peer, 0, config, tmp_path / "whole") == "complete"
    meta = read_json(tmp_path / "whole" / "meta.json")  # SB3's schedule: a gradient step per 5 env steps after 100
    assert meta["env_steps"] > 100 and meta["updates"] == meta["env_steps"] // 5 - 100 // 5

    def kill(done: int) -> None:
        if done == 7:
            raise Killed

    with pytest.raises(Killed):
        run_trial(peer, 0, config, tmp_path / "killed", progress=kill)
    assert (tmp_path / "killed" / "checkpoint.pt").exists()
    assert run_trial(peer, 0, config, tmp_path / "killed") == "complete"
    _same(tmp_path / "whole", tmp_path / "killed")


def test_a_peer_beside_another_equals_it_alone(tmp_path):
    config = tiny_config(*CONFIG)
    run_group(TD3, [0, 1], config, [tmp_path / "group" / f"seed_{s}" for s in (0, 1)])
    run_trial(TD3, 1, config, tmp_path / "alone")
    _same(tmp_path / "group" / "seed_1", tmp_path / "alone")


def test_the_peers_run_by_name_from_the_cli_and_replay_their_final_evaluation(tmp_path):
    overrides = [arg for item in CONFIG for arg in ("--set", item)]
    args = ["run", "--profile", "smoke", "--algos", "peers", "--seeds", "0", "--root", str(tmp_path), "--name", "smoke"]
    assert main([*args, *overrides, "--no-progress", "--jobs", "1"]) == 0
    for peer in ("sb3_ddpg", "sb3_td3"):
        folder = tmp_path / "smoke" / peer / "seed_0"
        assert read_json(folder / "meta.json")["entry_point"] == f"peers.sb3:{peer}"
        final = pd.read_parquet(folder / "eval_targets.parquet")
        final = final[final.episode == final.episode.max()].reset_index(drop=True)
        _, rows = replay_frames(folder, targets=len(final), width=64, height=48)
        assert [row["min_horizontal_distance_m"] for row in rows] == list(final["min_horizontal_distance_m"])
