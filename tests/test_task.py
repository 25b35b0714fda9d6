"""Metrics, success edge cases and the reward's ordering: crashing < holding still < succeeding."""

import numpy as np
import pytest

from envs import EnvConfig, ScriptedIKPolicy
from envs.task import Metrics, compute_metrics, is_success, shaping_reward, step_reward

CFG = EnvConfig()


def test_metrics_of_hand_checked_poses():
    target = np.array([0.5, 0.4, 0.0])
    m = compute_metrics(np.array([0.53, 0.44, 0.04]), np.array([0.0, 0.0, -1.0]), target, 0.03)
    assert m.horizontal_distance_m == pytest.approx(0.05)
    assert m.height_m == pytest.approx(0.01)
    assert m.angle_deg == pytest.approx(0.0)
    tilted = np.array([np.sin(np.radians(30)), 0.0, -np.cos(np.radians(30))])
    assert compute_metrics(np.zeros(3), tilted, target, 0.03).angle_deg == pytest.approx(30.0)
    assert compute_metrics(np.zeros(3), np.array([0.0, 0.0, 1.0]), target, 0.03).angle_deg == pytest.approx(180.0)


def test_metrics_below_the_top_face_are_negative():
    m = compute_metrics(np.array([0.5, 0.4, 0.02]), np.array([0.0, 0.0, -1.0]), np.array([0.5, 0.4, 0.0]), 0.03)
    assert m.height_m == pytest.approx(-0.01)


def test_metrics_work_on_batches(rng):
    tips, axes, targets = rng.normal(size=(7, 3)), rng.normal(size=(7, 3)), rng.normal(size=(7, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    batch = compute_metrics(tips, axes, targets, 0.03)
    for i in range(7):
        single = compute_metrics(tips[i], axes[i], targets[i], 0.03)
        assert all(np.isclose(b[i], s) for b, s in zip(batch, single))


def _metrics(h=0.0, z=0.01, a=0.0):
    return Metrics(np.float64(h), np.float64(z), np.float64(a))


@pytest.mark.parametrize(
    "metrics, expected",
    [
        (_metrics(h=CFG.success_horizontal_m), True),  # exactly at each threshold: inclusive
        (_metrics(z=CFG.success_height_min_m), True),
        (_metrics(z=CFG.success_height_max_m), True),
        (_metrics(a=CFG.success_angle_deg), True),
        (_metrics(h=np.nextafter(CFG.success_horizontal_m, 1)), False),
        (_metrics(z=-1e-9), False),  # below the top face: contact or penetration
        (_metrics(z=np.nextafter(CFG.success_height_max_m, 1)), False),
        (_metrics(a=10.01), False),  # tilted cup
        (_metrics(h=0.01, z=0.005, a=3.0), True),
    ],
)
def test_success_edge_cases(metrics, expected):
    assert bool(is_success(metrics, CFG)) is expected


def test_shaping_reward_is_bounded_and_zero_only_at_a_perfect_pose(rng):
    m = Metrics(rng.uniform(0, 2, 1000), rng.uniform(-0.5, 1.5, 1000), rng.uniform(0, 180, 1000))
    r = shaping_reward(m, CFG)
    assert np.all(r <= 0) and np.all(r >= -CFG.max_step_penalty)
    assert shaping_reward(_metrics(h=0.0, z=0.01, a=0.0), CFG) == 0.0
    assert shaping_reward(_metrics(h=0.1), CFG) < shaping_reward(_metrics(h=0.05), CFG)


def test_terminal_rewards():
    m = _metrics(h=0.3, z=0.2, a=40.0)
    assert step_reward(m, True, False, CFG) == CFG.success_bonus
    assert step_reward(m, False, True, CFG) == CFG.collision_reward
    assert step_reward(m, True, True, CFG) == CFG.collision_reward  # a collision is a failure, success or not
    assert CFG.collision_reward < -CFG.max_episode_steps * CFG.max_step_penalty


def _episode_return(env, policy, seed):
    obs, info = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        done = terminated or truncated
    return total, info


def test_crashing_earns_less_than_holding_still_which_earns_less_than_succeeding(env):
    scripted = ScriptedIKPolicy(env.config)
    dive = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0], dtype=np.float32)  # shoulder down: the cup hits the ground
    for seed in range(10):
        crash, crash_info = _episode_return(env, lambda obs: dive, seed)
        still, still_info = _episode_return(env, lambda obs: np.zeros(6, np.float32), seed)
        success, success_info = _episode_return(env, scripted.act, seed)
        assert crash_info["collision"] and not still_info["is_success"] and success_info["is_success"]
        assert crash < still < success
