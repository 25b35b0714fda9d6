"""UR5SuctionEnv: the Gymnasium environment that joins the simulator, the robot and the task."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .config import EnvConfig
from .kinematics import N_JOINTS
from .robot import UR5Suction
from .sim import BulletSim
from .task import TARGET_RGBA, Metrics, TargetRegion, compute_metrics, is_success, reachable_radii, step_reward, target_region

# Layout of the global observation (float32): joint angles / pi, cup tip (m), cup axis, target top centre (m),
# target top centre minus tip (m). The bounds are the physical ones, with margin.
OBS_SLICES = {
    "q_over_pi": slice(0, 6),
    "tip_position": slice(6, 9),
    "cup_axis": slice(9, 12),
    "target_position": slice(12, 15),
    "target_minus_tip": slice(15, 18),
}
OBS_BOUNDS = np.concatenate([np.full(6, 2.0), np.full(3, 1.5), np.ones(3), np.full(3, 1.5), np.full(3, 3.0)]).astype(np.float32)
OBS_DIM = OBS_BOUNDS.size

# Orbit cameras (look-at point, distance m, yaw deg, pitch deg) for rgb_array renders and the scene figures.
# Reachable radii depend only on the arm's geometry and the goal height: computed once per process per geometry.
_REACHABLE_RADII_CACHE: dict[tuple, tuple[float, float]] = {}

CAMERAS = {
    "front": ((0.3, 0.3, 0.2), 1.7, -135.0, -20.0),
    "top": ((0.4, 0.4, 0.0), 1.9, -90.0, -89.9),
}


class UR5SuctionEnv(gym.Env):
    """UR5 with a suction cup reaching a pink cylinder; each step increments all six joints.

    ``reset(options={"target_xy": (x, y)})`` fixes the target (evaluation sets); ``options={"home_q": q}``
    fixes the start joints (rad). ``info`` of every step holds ``is_success``, ``horizontal_distance_m``,
    ``height_m``, ``angle_deg`` and ``collision``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self, config: EnvConfig | None = None, render_mode: str | None = None, camera: str = "front", **overrides: Any
    ) -> None:
        self.config = (config or EnvConfig()).replace(**overrides) if overrides else (config or EnvConfig())
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if camera not in CAMERAS:
            raise ValueError(f"camera must be one of {sorted(CAMERAS)}, got {camera!r}")
        self.render_mode, self.camera = render_mode, camera
        cfg = self.config
        self.sim = BulletSim(timestep_s=cfg.sim_timestep_s)
        self.sim.create_ground()
        self.robot = UR5Suction(self.sim, cfg.cup_length_m, cfg.cup_radius_m)
        if self._collides_at(np.radians(np.asarray(cfg.home_q_deg, dtype=np.float64))):
            self.sim.close()
            raise ValueError(f"EnvConfig.home_q_deg={cfg.home_q_deg!r}: the home pose already touches the ground")
        key = (cfg.home_q_deg, cfg.cup_length_m, cfg.cup_radius_m, cfg.target_height_m, cfg.goal_height_m)
        if key not in _REACHABLE_RADII_CACHE:
            _REACHABLE_RADII_CACHE[key] = reachable_radii(cfg, self._collides_at)
        self.region: TargetRegion = target_region(cfg, _REACHABLE_RADII_CACHE[key])
        self.sim.create_cylinder(
            "target", cfg.target_radius_m, cfg.target_height_m, (0.5, 0.5, cfg.target_height_m / 2), TARGET_RGBA
        )
        self.home_q = np.radians(np.asarray(cfg.home_q_deg, dtype=np.float64))
        self.action_space = spaces.Box(-1.0, 1.0, (N_JOINTS,), np.float32)
        self.observation_space = spaces.Box(-OBS_BOUNDS, OBS_BOUNDS, dtype=np.float32)
        self.q = self.home_q.copy()
        self.target = np.zeros(3)
        self._target_top = self.target + (0.0, 0.0, cfg.target_height_m)
        self.steps = 0

    def _collides_at(self, q: np.ndarray) -> bool:
        self.robot.set_joint_positions(q)
        self.sim.update_contacts()
        return self.robot.in_collision("ground")

    RESET_OPTIONS = ("target_xy", "home_q")

    def __reduce__(self) -> tuple:
        """Copies and pickles are fresh envs of the same config and render settings (a new PyBullet client, reset
        before use): the simulator's state is never shared between two envs, nor carried into another process."""
        return (_rebuild, (self.config, self.render_mode, self.camera))

    def _check_open(self) -> None:
        if self.sim.closed:
            raise RuntimeError("this UR5SuctionEnv is closed: make a new one (UR5SuctionEnv(env.config))")

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        self._check_open()
        options = options or {}
        unknown = sorted(set(options) - set(self.RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; known: {', '.join(self.RESET_OPTIONS)}")
        super().reset(seed=seed)
        if "target_xy" in options:
            xy = np.asarray(options["target_xy"], dtype=np.float64)
            if xy.shape != (2,) or not np.all(np.isfinite(xy)):
                raise ValueError(f"options['target_xy'] must be 2 finite numbers, got {options['target_xy']!r}")
        else:
            xy = self.region.sample(self.np_random)
        self.target = np.array([xy[0], xy[1], 0.0])
        self._target_top = self.target + (0.0, 0.0, self.config.target_height_m)  # what observations show, once
        self.sim.set_base_position("target", (xy[0], xy[1], self.config.target_height_m / 2))
        if "home_q" in options:
            q = self._check_vector(options["home_q"], "options['home_q']")
        else:
            jitter = self.config.home_jitter_rad
            q = self.home_q + (self.np_random.uniform(-jitter, jitter, N_JOINTS) if jitter > 0 else 0.0)
        self.q = self.robot.clip_to_limits(q.astype(np.float64))
        self.robot.set_joint_positions(self.q)
        if self.config.control_mode == "dynamic":
            self.robot.command_joint_positions(self.q)
        self.sim.update_contacts()
        self.steps = 0
        obs, info, _ = self._observe()
        return obs, info

    @staticmethod
    def _check_vector(value: Any, what: str) -> np.ndarray:
        array = np.asarray(value, dtype=np.float64)
        if array.shape != (N_JOINTS,):
            raise ValueError(f"{what} must have shape ({N_JOINTS},), got {array.shape}")
        if not np.isfinite(array).all():
            raise ValueError(f"{what} contains NaN or inf: {array}")
        return array

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self._check_open()
        action = np.asarray(action)
        if action.dtype.kind not in "fiu" or action.dtype == np.float16:
            raise ValueError(f"action must be real numbers (float32, float64 or integers), got dtype {action.dtype}")
        a = np.minimum(np.maximum(self._check_vector(action, "action"), -1.0), 1.0)
        q_command = self.robot.clip_to_limits(self.q + a * self.config.max_joint_step_rad)
        if self.config.control_mode == "kinematic":
            self.robot.set_joint_positions(q_command)
            self.sim.update_contacts()
            self.q = q_command
        else:
            self.robot.command_joint_positions(q_command)
            self.sim.step(self.config.dynamic_substeps)
            self.q = self.robot.joint_positions()
        self.steps += 1
        obs, info, metrics = self._observe()
        success, collision = info["is_success"], info["collision"]
        reward = float(step_reward(metrics, success, collision, self.config))
        terminated = success or collision
        truncated = not terminated and self.steps >= self.config.max_episode_steps
        return obs, reward, terminated, truncated, info

    def _observe(self) -> tuple[np.ndarray, dict[str, Any], Metrics]:
        tip, axis = self.robot.tip_pose()
        target_top = self._target_top
        obs = np.concatenate([self.q / np.pi, tip, axis, target_top, target_top - tip]).astype(np.float32)
        np.minimum(np.maximum(obs, -OBS_BOUNDS, out=obs), OBS_BOUNDS, out=obs)
        m = compute_metrics(tip, axis, self.target, self.config.target_height_m)
        collision = self.robot.in_collision("ground")
        info = {
            "is_success": not collision and bool(is_success(m, self.config)),
            "horizontal_distance_m": float(m.horizontal_distance_m),
            "height_m": float(m.height_m),
            "angle_deg": float(m.angle_deg),
            "collision": collision,
        }
        return obs, info, m

    def render(self) -> np.ndarray | None:
        """An RGB frame from this env's camera when ``render_mode='rgb_array'`` (headless TinyRenderer)."""
        if self.render_mode != "rgb_array":
            return None
        return self.render_camera(self.camera)

    def render_camera(self, camera: str) -> np.ndarray:
        """An RGB frame ``[H, W, 3]`` from one of :data:`CAMERAS` ('front', 'top'), whatever the render mode."""
        look_at, distance, yaw, pitch = CAMERAS[camera]
        return self.sim.render(self.config.render_width, self.config.render_height, look_at, distance, yaw, pitch)

    def close(self) -> None:
        self.sim.close()


def _rebuild(config: EnvConfig, render_mode: str | None, camera: str) -> UR5SuctionEnv:
    return UR5SuctionEnv(config, render_mode=render_mode, camera=camera)
