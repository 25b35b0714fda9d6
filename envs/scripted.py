"""The scripted reference policy: damped-least-squares IK on the project's own Jacobian, one clipped step at a time.

It reads only the global observation, so the harness can evaluate it beside the learners; it is the
ceiling they are measured against.
"""

from __future__ import annotations

import numpy as np

from .config import EnvConfig
from .kinematics import dls_step, downward_pose_error
from .ur5_env import OBS_SLICES


class ScriptedIKPolicy:
    """Drives the cup tip to the middle of the success height band above the target, cup pointing down."""

    def __init__(self, config: EnvConfig, damping: float = 0.05, approach_clearance_m: float = 0.04) -> None:
        self.config, self.damping, self.approach_clearance_m = config, damping, approach_clearance_m

    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
        """Action in [-1, 1]^6 for a global observation (``explore`` is ignored: the policy is deterministic)."""
        obs = np.asarray(obs, dtype=np.float64)
        q = obs[OBS_SLICES["q_over_pi"]] * np.pi
        target_top = obs[OBS_SLICES["target_position"]]
        # Approach from above: hold a clearance over the goal height until the tip is over the target.
        horizontal = np.linalg.norm(obs[OBS_SLICES["target_minus_tip"]][:2])
        clearance = self.approach_clearance_m * min(1.0, horizontal / (2 * self.config.target_radius_m))
        goal = target_top + (0.0, 0.0, self.config.goal_height_m + clearance)
        error, jac = downward_pose_error(q, goal, self.config.cup_length_m)
        dq = dls_step(error, jac, self.damping)
        return np.clip(dq / self.config.max_joint_step_rad, -1.0, 1.0).astype(np.float32)
