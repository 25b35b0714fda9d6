"""The Gymnasium contract, seeding, both control modes, input validation and configuration validation."""

import pickle

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from envs import EnvConfig, UR5SuctionEnv

INFO_KEYS = {"is_success", "horizontal_distance_m", "height_m", "angle_deg", "collision"}


@pytest.mark.parametrize("control_mode", ["kinematic", "dynamic"])
@pytest.mark.parametrize("target_sampling", ["reachable", "box"])
def test_gymnasium_env_checker_passes(control_mode, target_sampling):
    environment = UR5SuctionEnv(control_mode=control_mode, target_sampling=target_sampling)
    check_env(environment, skip_render_check=True)
    environment.close()


def test_gymnasium_make_builds_it_with_overrides():
    # gymnasium.make consumes its own `max_episode_steps` (a TimeLimit wrapper); the task's limit lives in the config.
    environment = gymnasium.make(envs.ENV_ID, config=EnvConfig(max_episode_steps=7), success_angle_deg=5.0)
    assert environment.unwrapped.config.max_episode_steps == 7
    assert environment.unwrapped.config.success_angle_deg == 5.0
    environment.reset(seed=0)
    truncated = False
    for step in range(7):
        _, _, terminated, truncated, info = environment.step(np.zeros(6, np.float32))
        assert not terminated and set(info) >= INFO_KEYS
    assert truncated
    environment.close()


def _rollout(environment, seed, actions):
    obs, info = environment.reset(seed=seed)
    trace = [obs]
    for a in actions:
        obs, reward, terminated, truncated, info = environment.step(a)
        trace.append(np.concatenate([obs, [reward, terminated, truncated, info["horizontal_distance_m"]]]))
        if terminated or truncated:
            break
    return environment.target.copy(), trace


@pytest.mark.parametrize("control_mode", ["kinematic", "dynamic"])
def test_same_seed_same_target_and_trajectory_bit_for_bit(control_mode):
    actions = np.random.default_rng(0).uniform(-1, 1, size=(60, 6)).astype(np.float32)
    first, second = UR5SuctionEnv(control_mode=control_mode), UR5SuctionEnv(control_mode=control_mode)
    target_a, trace_a = _rollout(first, 7, actions)
    _rollout(first, 8, actions)  # a different episode in between must not leak into the next one
    target_b, trace_b = _rollout(second, 7, actions)
    target_c, trace_c = _rollout(first, 7, actions)
    np.testing.assert_array_equal(target_a, target_b)
    np.testing.assert_array_equal(target_a, target_c)
    for a, b, c in zip(trace_a, trace_b, trace_c):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    assert len(trace_a) == len(trace_b) == len(trace_c)
    first.close(), second.close()


def test_different_seeds_draw_different_targets(env):
    targets = {tuple(env.reset(seed=s)[0][12:14]) for s in range(20)}
    assert len(targets) == 20


def test_kinematic_mode_moves_each_joint_by_the_scaled_action(env):
    env.reset(seed=0)
    q0 = env.q.copy()
    action = np.array([1.0, -0.5, 0.25, 0.0, -1.0, 2.0], np.float32)  # 2.0 is clipped to 1
    obs, *_ = env.step(action)
    expected = q0 + np.clip(action, -1, 1) * env.config.max_joint_step_rad
    np.testing.assert_allclose(env.q, expected, atol=1e-12)
    np.testing.assert_allclose(obs[:6], expected / np.pi, atol=1e-6)


def test_dynamic_mode_tracks_the_commanded_joints():
    dyn = UR5SuctionEnv(control_mode="dynamic")
    dyn.reset(seed=0)
    q0 = dyn.q.copy()
    action = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0], np.float32)
    for _ in range(5):
        dyn.step(action)
    moved = dyn.q - q0
    expected = 5 * action * dyn.config.max_joint_step_rad
    assert np.all(np.sign(moved) == np.sign(expected))
    np.testing.assert_allclose(moved, expected, atol=0.06)  # motors lag behind the targets a little
    for _ in range(20):  # holding the target, the joints settle onto it
        dyn.step(np.zeros(6, np.float32))
    np.testing.assert_allclose(dyn.q - q0, expected, atol=0.03)
    dyn.close()


def test_info_carries_the_metrics_every_step(env):
    _, info = env.reset(seed=3)
    assert set(info) >= INFO_KEYS
    for _ in range(5):
        _, _, _, _, info = env.step(env.action_space.sample())
        assert set(info) >= INFO_KEYS
        assert isinstance(info["is_success"], bool) and isinstance(info["collision"], bool)


def test_fixed_target_and_start_pose_options(env):
    obs, info = env.reset(seed=0, options={"target_xy": (0.4, 0.3)})
    np.testing.assert_allclose(obs[12:15], [0.4, 0.3, env.config.target_height_m], atol=1e-6)
    q = env.home_q + 0.1
    obs, _ = env.reset(options={"home_q": q})
    np.testing.assert_allclose(obs[:6], q / np.pi, atol=1e-6)
    with pytest.raises(ValueError, match="target_xy"):
        env.reset(options={"target_xy": (0.4, np.nan)})


@pytest.mark.parametrize(
    "action, message",
    [
        (np.zeros(5), "shape"),
        (np.zeros((2, 6)), "shape"),
        (np.array([0, 0, np.nan, 0, 0, 0]), "NaN or inf"),
        (np.array([0, 0, 0, np.inf, 0, 0]), "NaN or inf"),
    ],
)
def test_bad_actions_raise_value_error(env, action, message):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"success_horizontal_m": 0.0}, "success_horizontal_m"),
        ({"success_height_min_m": 0.03, "success_height_max_m": 0.02}, "success_height_max_m"),
        ({"success_angle_deg": 0.0}, "success_angle_deg"),
        ({"success_angle_deg": 181.0}, "success_angle_deg"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"max_joint_step_rad": -0.1}, "max_joint_step_rad"),
        ({"control_mode": "torque"}, "control_mode"),
        ({"target_sampling": "anywhere"}, "target_sampling"),
        ({"target_xy_low": (0.5, 0.5), "target_xy_high": (0.4, 0.8)}, "target_xy_high"),
        ({"reward_angle_weight": -1.0}, "reward_angle_weight"),
        ({"success_bonus": float("nan")}, "success_bonus"),
    ],
)
def test_impossible_configs_are_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        EnvConfig(**overrides)


def test_wrong_types_and_unknown_keys_are_refused():
    with pytest.raises(TypeError, match="max_episode_steps"):
        EnvConfig(max_episode_steps=10.5)
    with pytest.raises(TypeError, match="success_angle_deg"):
        EnvConfig(success_angle_deg="ten")
    with pytest.raises(ValueError, match="unknown EnvConfig keys: bogus"):
        EnvConfig.from_dict({"bogus": 1})
    assert EnvConfig.from_dict(EnvConfig().to_dict()) == EnvConfig()


def test_render_rgb_array_headless():
    environment = UR5SuctionEnv(render_mode="rgb_array", render_width=64, render_height=48)
    environment.reset(seed=0)
    frame = environment.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not a blank image
    top = environment.render_camera("top")
    assert top.shape == (48, 64, 3) and not np.array_equal(top, frame)
    assert UR5SuctionEnv().render() is None
    with pytest.raises(ValueError, match="render_mode"):
        UR5SuctionEnv(render_mode="human")


def test_bad_env_input_is_refused_by_name(env):
    import numpy as np

    env.reset(seed=0)
    for action in (np.ones(6, bool), np.ones(6, np.complex64), np.array(["a"] * 6), np.ones(6, np.float16)):
        with pytest.raises(ValueError, match="action must be real numbers"):
            env.step(action)
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['targte_xy'\]"):
        env.reset(options={"targte_xy": (0.3, 0.3)})
    from envs import EnvConfig

    with pytest.raises(TypeError, match="EnvConfig.home_q_deg=.*expected numbers"):
        EnvConfig(home_q_deg=("0",) * 6)


def test_copies_and_pickles_are_fresh_envs_and_a_closed_env_says_so():
    import copy

    import numpy as np

    from envs import UR5SuctionEnv

    original = UR5SuctionEnv()
    original.reset(seed=0, options={"target_xy": (0.4, 0.3)})
    tip = original.robot.tip_pose()[0].copy()
    for twin in (copy.deepcopy(original), pickle.loads(pickle.dumps(original))):
        assert twin.sim.client != original.sim.client and twin.config == original.config
        twin.reset(seed=1)
        twin.step(np.ones(6, np.float32))
        twin.close()
    assert np.array_equal(original.robot.tip_pose()[0], tip)  # stepping a copy never moves the original
    original.close()
    with pytest.raises(RuntimeError, match="closed"):
        original.step(np.zeros(6, np.float32))


def test_an_env_dropped_without_close_releases_its_client():
    import gc

    import pybullet as p

    from envs import UR5SuctionEnv

    env = UR5SuctionEnv()
    client = env.sim.client
    del env
    gc.collect()
    assert not p.isConnected(client)
