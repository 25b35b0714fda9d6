"""The one rollout loop: an episode's row, its hook after every step, and its replay from the reset and actions."""

import numpy as np

from envs import EnvConfig, ScriptedIKPolicy, UR5SuctionEnv
from envs.rollout import ROW_KEYS, Episode, run_episode


def test_the_hook_sees_every_step_and_a_replayed_episode_is_the_episode_itself(env):
    """The row's return is the sum of the rewards the hook saw; an episode rebuilt from its reset and first actions
    (how a group resumes mid-episode) stands where the original stood, and runs on to the same row."""
    policy = ScriptedIKPolicy(env.config)
    reset = {"seed": 4, "options": {"target_xy": (0.45, 0.3)}}
    rewards = []
    row = run_episode(env, policy.act, reset, lambda k, *step: rewards.append(step[2]))
    assert row["return"] == sum(rewards) and row["length"] == len(rewards) and list(row) == list(ROW_KEYS)
    first = Episode(env, reset)
    for _ in range(3):
        first.step(policy.act(first.obs))
    again = Episode.replay(UR5SuctionEnv(EnvConfig()), reset, first.actions)
    np.testing.assert_array_equal(again.obs, first.obs)
    while not again.done:
        again.step(policy.act(again.obs))
    assert {key: again.result()[key] for key in ROW_KEYS} == row and row["success"]
    from harness.store import EPISODE_VALUES

    assert list(ROW_KEYS) == EPISODE_VALUES  # the store names an episode's values as the rollout does


def test_a_random_policy_that_crashes_ends_its_episode_at_the_collision(env):
    rng = np.random.default_rng(1)
    rows = [run_episode(env, lambda obs: rng.uniform(-1, 1, 6).astype(np.float32), {"seed": s}) for s in range(20)]
    for row in rows:
        assert row["length"] <= env.config.max_episode_steps
        assert row["collision"] or row["success"] or row["length"] == env.config.max_episode_steps
