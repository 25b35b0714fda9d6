"""Seed stacking: a seed trained in a group equals it trained alone, bit for bit; groups resume after a kill, train
only their unfinished seeds, and leave every trial folder as alone (config hash included). At the paper's network
sizes the same holds against the committed trials (tests/test_guard.py)."""

import pandas as pd
import pytest
import torch
from harness_helpers import tiny_config

from harness.run.checkpoint import load_checkpoint_file
from harness.run.group import run_group, run_trial
from harness.store import read_json, verify_trial

ALGOS = ["ddpg", "ddpg_single", "maddpg", "cd_maddpg", "random"]


def _rows(folder):
    return {
        name: pd.read_parquet(folder / f"{name}.parquet").drop(columns="wall_time_s", errors="ignore")
        for name in ("episodes", "evals", "eval_targets")
    }


def _same_trial(a, b):
    rows_a, rows_b = _rows(a), _rows(b)
    for name in rows_a:
        pd.testing.assert_frame_equal(rows_a[name], rows_b[name], check_exact=True, obj=f"{name} of {a} and {b}")
    policy_a, policy_b = torch.load(a / "policy.pt", weights_only=True), torch.load(b / "policy.pt", weights_only=True)
    for key in policy_a:
        for name, tensor in policy_a[key].items():
            assert torch.equal(tensor, policy_b[key][name]), f"{key}.{name}"


@pytest.mark.parametrize("algo", ALGOS)
def test_a_seed_trained_in_a_group_of_three_equals_it_trained_alone(algo, tmp_path):
    config = tiny_config("train.episodes=8", "env.max_episode_steps=20", "train.checkpoint_every=3")
    statuses = run_group(algo, [4, 7, 9], config, [tmp_path / "group" / f"seed_{s}" for s in (4, 7, 9)])
    assert statuses == {4: "complete", 7: "complete", 9: "complete"}
    assert run_trial(algo, 7, config, tmp_path / "alone") == "complete"
    _same_trial(tmp_path / "group" / "seed_7", tmp_path / "alone")
    group_meta, alone_meta = read_json(tmp_path / "group" / "seed_7" / "meta.json"), read_json(tmp_path / "alone" / "meta.json")
    assert (group_meta["stack"], alone_meta["stack"]) == (3, 1) and group_meta["stack_seeds"] == [4, 7, 9]
    # --stack is a way of running: the same config, the same hash, the same rows
    hashes = {verify_trial(folder)["manifest"]["config_hash"] for folder in (tmp_path / "group" / "seed_7", tmp_path / "alone")}
    assert len(hashes) == 1


class Killed(Exception):
    pass


def test_a_killed_group_resumes_mid_episode_to_the_uninterrupted_result(tmp_path):
    """The group checkpoints both seeds when its slower one completes every 2 episodes; the faster one is then
    mid-episode, and resuming replays that episode's actions."""
    config = tiny_config("train.episodes=8", "env.max_episode_steps=60", "train.checkpoint_every=2")  # lengths differ
    seeds = [0, 1]
    run_group("maddpg", seeds, config, [tmp_path / "whole" / f"seed_{s}" for s in seeds])

    def kill(seed: int, done: int) -> None:
        if seed == 1 and done == 5:
            raise Killed

    folders = [tmp_path / "resumed" / f"seed_{s}" for s in seeds]
    with pytest.raises(Killed):
        run_group("maddpg", seeds, config, folders, kill)
    saved = [f / "checkpoint.pt" for f in folders]
    assert all(path.exists() for path in saved)
    partial = [load_checkpoint_file(path)["partial_episode"] for path in saved]
    assert all(p is not None for p in partial) and any(len(p["actions"]) > 0 for p in partial), "a seed was mid-episode"
    assert run_group("maddpg", seeds, config, folders) == {0: "complete", 1: "complete"}
    for s in seeds:
        _same_trial(tmp_path / "whole" / f"seed_{s}", tmp_path / "resumed" / f"seed_{s}")


def test_a_group_whose_seeds_are_partly_complete_trains_only_the_others(tmp_path):
    config = tiny_config()
    folders = [tmp_path / f"seed_{s}" for s in (0, 1)]
    assert run_trial("ddpg", 0, config, folders[0]) == "complete"
    before = (folders[0] / "manifest.json").read_text()
    assert run_group("ddpg", [0, 1], config, folders) == {0: "skipped", 1: "complete"}
    assert (folders[0] / "manifest.json").read_text() == before
    assert run_trial("ddpg", 1, config, tmp_path / "alone") == "complete"
    _same_trial(folders[1], tmp_path / "alone")


def test_a_sweep_with_stack_2_equals_one_with_stack_1_and_groups_only_unfinished_trials(tmp_path):
    import subprocess

    from harness_helpers import tiny_run_command

    from harness.run.sweep import TrialSpec, stack_trials

    roots = {}
    for stack in (1, 2):
        roots[stack] = tmp_path / f"stack{stack}"
        command = [*tiny_run_command("ddpg,random", 2), "--seeds", "0,1,2", "--stack", str(stack), "--root", str(roots[stack])]
        result = subprocess.run(command, capture_output=True, text=True)
        assert result.returncode == 0 and "6 trial(s): 6 run" in result.stdout, result.stderr
    for algo in ("ddpg", "random"):
        for seed in (0, 1, 2):
            _same_trial(roots[1] / "smoke" / algo / f"seed_{seed}", roots[2] / "smoke" / algo / f"seed_{seed}")
    assert read_json(roots[2] / "smoke" / "ddpg" / "seed_2" / "meta.json")["stack"] == 1  # seeds 0-1, then 2 alone
    trials = [TrialSpec("ddpg", s, roots[1] / "smoke" / "ddpg" / f"seed_{s}") for s in range(3)]
    trials.append(TrialSpec("ddpg", 3, tmp_path / "new" / "seed_3"))
    trials.append(TrialSpec("ddpg", 4, tmp_path / "new" / "seed_4"))
    assert [[t.seed for t in group] for group in stack_trials(trials, 3)] == [[0], [1], [2], [3, 4]]


@pytest.mark.parametrize("algo", ["ddpg_single", "maddpg"])
def test_the_tuning_knobs_keep_a_stacked_seed_equal_to_it_alone(algo, tmp_path):
    config = tiny_config(
        "train.episodes=5", "learner.action_l2=0.5", "learner.actor_output_init=0.003", "learner.grad_clip_norm=0.0"
    )
    run_group(algo, [4, 7], config, [tmp_path / "group" / f"seed_{s}" for s in (4, 7)])
    run_trial(algo, 7, config, tmp_path / "alone")
    _same_trial(tmp_path / "group" / "seed_7", tmp_path / "alone")


def test_a_seed_that_diverges_is_written_as_it_stood_and_its_group_mates_go_on_to_their_results(tmp_path, monkeypatch):
    """The divergence rule of a sweep (``drop_diverged``): seed 7 diverges at its 5th gradient step; it is written as a
    diverged trial (finite rows only, no policy) and seeds 4 and 9 resume without it to what they give alone. Without
    the rule (a tuning trial) the divergence stops the group."""
    from algorithms import DivergenceError, OffPolicyLearner
    from harness.run import group

    config = tiny_config("train.episodes=8", "env.max_episode_steps=20", "train.checkpoint_every=3")
    build, finish = group._member, OffPolicyLearner._finish_step

    def member(env, algo, seed, config, run_dir):
        built = build(env, algo, seed, config, run_dir)
        built.agent.breaks = seed == 7
        return built

    def finish_step(self, losses, beta):
        if getattr(self, "breaks", False) and self.updates == 4:
            losses = {**losses, "critic_loss": torch.tensor(float("nan"))}
        return finish(self, losses, beta)

    monkeypatch.setattr(group, "_member", member)
    monkeypatch.setattr(OffPolicyLearner, "_finish_step", finish_step)
    seeds = [4, 7, 9]
    with pytest.raises(DivergenceError, match="critic_loss = nan"):
        run_group("maddpg", seeds, config, [tmp_path / "strict" / f"seed_{s}" for s in seeds])
    folders = [tmp_path / "group" / f"seed_{s}" for s in seeds]
    assert run_group("maddpg", seeds, config, folders, drop_diverged=True) == {4: "complete", 7: "diverged", 9: "complete"}
    for seed in (4, 9):
        assert run_trial("maddpg", seed, config, tmp_path / f"alone_{seed}") == "complete"
        _same_trial(tmp_path / "group" / f"seed_{seed}", tmp_path / f"alone_{seed}")
    stopped = verify_trial(folders[1])
    assert stopped["status"] == "diverged" and "critic_loss = nan" in stopped["diverged"]
    assert not (folders[1] / "policy.pt").exists() and not (folders[1] / "checkpoint.pt").exists()
    episodes, evals = pd.read_parquet(folders[1] / "episodes.parquet"), pd.read_parquet(folders[1] / "evals.parquet")
    assert 0 < len(episodes) < config.train.episodes and stopped["updates"] == 5
    assert len(evals) >= 1 and evals["success_rate"].notna().all()
    # rerun: the diverged trial is finished (skipped), nothing trains again
    assert run_group("maddpg", seeds, config, folders, drop_diverged=True) == {4: "skipped", 7: "skipped", 9: "skipped"}
