"""The scripted IK controller reaches what the task draws: the proof that the episode length and step suffice."""

import numpy as np
import pytest

from envs import EnvConfig, ScriptedIKPolicy
from harness.run.env_report import scripted_summary


def test_scripted_controller_succeeds_on_99_percent_of_drawn_targets():
    summary = scripted_summary(EnvConfig(), episodes=300)
    assert summary["success_rate"] >= 0.99
    assert summary["collision_rate"] <= 0.01
    assert summary["steps_to_success_max"] <= EnvConfig().max_episode_steps // 2  # a margin, not just barely


def test_scripted_controller_in_dynamic_mode():
    summary = scripted_summary(EnvConfig(control_mode="dynamic"), episodes=40)
    assert summary["success_rate"] >= 0.95


def test_scripted_policy_is_deterministic_and_bounded(env):
    policy = ScriptedIKPolicy(env.config)
    obs, _ = env.reset(seed=1)
    a, b = policy.act(obs), policy.act(obs, explore=True)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (6,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)


@pytest.mark.slow
def test_scripted_controller_on_1000_targets():
    assert scripted_summary(EnvConfig(), episodes=1000)["success_rate"] >= 0.99
