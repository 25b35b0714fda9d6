"""Configuration of the UR5 suction-reach task: one frozen dataclass, validated when built.

Every value the paper leaves open is a field here; paper_repro.md ('Assumptions') gives each choice's reason.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

ControlMode = Literal["kinematic", "dynamic"]
TargetSampling = Literal["reachable", "box"]


ADDED_LATER = {"collision_reward_value": 0.0}  # field -> its default (see EnvConfig.to_dict)


@dataclass(frozen=True)
class EnvConfig:
    """Task, robot and reward settings. Lengths in metres, angles in degrees unless the name says rad."""

    control_mode: ControlMode = "kinematic"
    """'kinematic': joint positions set directly (contacts still checked); 'dynamic': position-controlled motors with physics."""
    max_episode_steps: int = 100
    """Time limit; reaching it truncates (never terminates) the episode."""
    max_joint_step_rad: float = 0.05
    """Joint increment (rad) that an action of +-1 commands on each joint per step."""
    home_q_deg: tuple[float, ...] = (-145.0, -90.0, 100.0, -100.0, -90.0, 0.0)
    """Start pose (standard DH angles): cup straight down, about 0.31 m above the ground, turned toward the target box."""
    home_jitter_rad: float = 0.0
    """Half-width of the uniform noise added to every home joint at reset (seeded)."""

    target_xy_low: tuple[float, float] = (0.2, 0.2)
    """Lower corner (x, y) of the box the target centre is drawn from (paper: [20, 80] cm on both axes)."""
    target_xy_high: tuple[float, float] = (0.8, 0.8)
    target_sampling: TargetSampling = "reachable"
    """'reachable': uniform over the part of the box a cup-down pose can reach; 'box': the literal box."""
    reach_margin_m: float = 0.0
    """Optional band (m) kept clear inside both IK reach limits, e.g. to keep targets off the singular stretched-arm rim."""
    target_radius_m: float = 0.025
    """Target cylinder: 5 cm diameter (paper)."""
    target_height_m: float = 0.03
    """Target cylinder: 3 cm tall (paper), standing on the ground."""

    cup_length_m: float = 0.05
    """Distance from the tool flange to the suction cup's tip, along the flange z-axis."""
    cup_radius_m: float = 0.015

    success_horizontal_m: float = 0.025
    """Success needs the tip's horizontal distance to the target axis at most this."""
    success_height_min_m: float = 0.0
    """... and its height above the target's top face in [min, max] ..."""
    success_height_max_m: float = 0.02
    success_angle_deg: float = 10.0
    """... and the cup axis within this angle of straight down."""

    reward_horizontal_weight: float = 0.5
    reward_angle_weight: float = 0.25
    reward_height_weight: float = 0.25
    reward_horizontal_scale_m: float = 0.5
    """Horizontal term is -w * tanh(distance / scale): nearly linear over the target box (distances up to ~0.9 m)."""
    reward_height_scale_m: float = 0.25
    """Height term is -w * tanh(distance outside the success band / scale)."""
    success_bonus: float = 10.0
    """Reward of the terminal, successful step (its shaping terms are zero: a success pays no step penalty)."""
    collision_penalty: float = 10.0
    """Extra penalty on a collision, on top of forfeiting the worst possible return of a whole episode."""
    collision_reward_value: float = 0.0
    """The terminal reward of a collision as a value of its own (< 0), instead of the one derived above; 0 keeps the
    derived one. A run checks that a crash still never pays for its learner's discount (harness.config)."""

    sim_timestep_s: float = 1.0 / 240.0
    """Physics step in dynamic mode."""
    dynamic_substeps: int = 8
    """Physics steps per env step in dynamic mode (8 x 1/240 s: time for a 0.05 rad move at the UR5's 180 deg/s)."""
    render_width: int = 480
    render_height: int = 360

    def __post_init__(self) -> None:
        self.validate()

    @property
    def max_step_penalty(self) -> float:
        """Largest penalty one ordinary step can give (the sum of the shaping weights)."""
        return self.reward_horizontal_weight + self.reward_angle_weight + self.reward_height_weight

    @property
    def collision_reward(self) -> float:
        """Terminal reward of a collision: less than any return obtainable by carrying on, so crashing never pays
        (``collision_reward_value`` when set)."""
        if self.collision_reward_value != 0:
            return self.collision_reward_value
        return -(self.collision_penalty + self.max_episode_steps * self.max_step_penalty)

    @property
    def goal_height_m(self) -> float:
        """Tip height above the target's top face that the reference controller and reachability aim for."""
        return 0.5 * (self.success_height_min_m + self.success_height_max_m)

    def validate(self) -> None:
        """Refuses impossible or inconsistent values, naming the field."""

        def need(ok: bool, field: str, why: str) -> None:
            if not ok:
                raise ValueError(f"EnvConfig.{field}={getattr(self, field)!r}: {why}")

        for f in dataclasses.fields(self):
            value, expected = getattr(self, f.name), type(f.default)
            numeric = expected is float and isinstance(value, (int, float))
            if isinstance(value, bool) or not (numeric or isinstance(value, expected)):
                raise TypeError(f"EnvConfig.{f.name}={value!r}: expected {expected.__name__}")
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"EnvConfig.{f.name}={value!r}: must be finite")
            if isinstance(value, tuple) and not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                raise TypeError(f"EnvConfig.{f.name}={value!r}: expected numbers")
        need(self.control_mode in ("kinematic", "dynamic"), "control_mode", "must be 'kinematic' or 'dynamic'")
        need(self.target_sampling in ("reachable", "box"), "target_sampling", "must be 'reachable' or 'box'")
        need(
            isinstance(self.max_episode_steps, int) and self.max_episode_steps >= 1, "max_episode_steps", "must be a positive int"
        )
        need(0 < self.max_joint_step_rad <= 0.5, "max_joint_step_rad", "must be in (0, 0.5] rad")
        need(len(self.home_q_deg) == 6, "home_q_deg", "needs 6 joint angles")
        need(all(abs(v) <= 360 for v in self.home_q_deg), "home_q_deg", "outside the UR5's +-360 deg joint limits")
        need(self.home_jitter_rad >= 0, "home_jitter_rad", "must be >= 0")
        need(len(self.target_xy_low) == 2 and len(self.target_xy_high) == 2, "target_xy_low", "corners need (x, y)")
        need(
            all(lo < hi for lo, hi in zip(self.target_xy_low, self.target_xy_high)),
            "target_xy_high",
            "must exceed target_xy_low on both axes",
        )
        need(self.reach_margin_m >= 0, "reach_margin_m", "must be >= 0")
        need(self.target_radius_m > 0, "target_radius_m", "must be > 0")
        need(self.target_height_m > 0, "target_height_m", "must be > 0")
        need(self.cup_length_m > 0, "cup_length_m", "must be > 0")
        need(self.cup_radius_m > 0, "cup_radius_m", "must be > 0")
        need(self.success_horizontal_m > 0, "success_horizontal_m", "must be > 0: no pose can be closer than 0")
        need(self.success_height_max_m > self.success_height_min_m, "success_height_max_m", "must exceed success_height_min_m")
        need(0 < self.success_angle_deg <= 180, "success_angle_deg", "must be in (0, 180]")
        for name in (
            "reward_horizontal_weight",
            "reward_angle_weight",
            "reward_height_weight",
            "success_bonus",
            "collision_penalty",
        ):
            need(getattr(self, name) >= 0, name, "must be >= 0 (signs are built into the reward)")
        need(self.collision_reward_value <= 0, "collision_reward_value", "must be < 0 (0: the derived collision reward)")
        need(self.reward_horizontal_scale_m > 0, "reward_horizontal_scale_m", "must be > 0")
        need(self.reward_height_scale_m > 0, "reward_height_scale_m", "must be > 0")
        need(self.sim_timestep_s > 0, "sim_timestep_s", "must be > 0")
        need(isinstance(self.dynamic_substeps, int) and self.dynamic_substeps >= 1, "dynamic_substeps", "must be a positive int")
        need(self.render_width >= 16 and self.render_height >= 16, "render_width", "image must be at least 16x16")

    def replace(self, **changes: Any) -> EnvConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict of every field, except those added after results were first stored while they hold
        their default (:data:`ADDED_LATER`): a stored config, and its hash, stays what it was."""
        values = dataclasses.asdict(self)
        return {k: v for k, v in values.items() if not (k in ADDED_LATER and v == ADDED_LATER[k])}

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> EnvConfig:
        """Builds a config from a dict, refusing unknown keys by name."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown EnvConfig keys: {', '.join(unknown)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
        return cls(**values)
