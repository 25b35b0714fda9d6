"""The one rollout loop: K envs in lockstep give each env's episode exactly as it runs alone."""

import numpy as np

from envs import EnvConfig, ScriptedIKPolicy, UR5SuctionEnv
from envs.rollout import ROW_KEYS, run_episode, run_episodes


def test_lockstep_episodes_equal_episodes_run_alone_and_the_hook_sees_every_step(env):
    policy = ScriptedIKPolicy(env.config)
    resets = [{"seed": 3}, {"seed": 4, "options": {"target_xy": (0.45, 0.3)}}, {"seed": 5}]
    alone, lengths = [], []
    for reset in resets:
        steps = []
        alone.append(run_episode(env, policy.act, reset, lambda k, *step: steps.append(step[2])))
        lengths.append(len(steps))
        assert alone[-1]["return"] == sum(steps)  # the row's return is the sum the hook saw
    envs = [UR5SuctionEnv(EnvConfig()) for _ in resets]
    seen = {k: 0 for k in range(len(resets))}

    def act(running, observations):
        assert running == sorted(running) and len(running) == len(observations)
        return [policy.act(o) for o in observations]

    together = run_episodes(envs, act, resets, lambda k, *step: seen.__setitem__(k, seen[k] + 1))
    for e in envs:
        e.close()
    assert together == alone and list(seen.values()) == lengths
    assert all(list(row) == list(ROW_KEYS) for row in together) and any(row["success"] for row in together)
    from harness.store import EPISODE_VALUES

    assert list(ROW_KEYS) == EPISODE_VALUES  # the store names an episode's values as the rollout does


def test_a_random_policy_that_crashes_ends_its_episode_at_the_collision(env):
    rng = np.random.default_rng(1)
    rows = [run_episode(env, lambda obs: rng.uniform(-1, 1, 6).astype(np.float32), {"seed": s}) for s in range(20)]
    for row in rows:
        assert row["length"] <= env.config.max_episode_steps
        assert row["collision"] or row["success"] or row["length"] == env.config.max_episode_steps
