"""The suction-reach task: metrics at the cup tip, success, the composite reward, and where targets are drawn.

Metrics, success and reward are pure functions that also work on batches (arrays of any common shape),
so tests and relabelling can call them without a simulator. The task never imports the robot: target
reachability is decided by IK plus a collision callback that the environment hands in.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .config import EnvConfig
from .kinematics import forward_kinematics, solve_downward_ik

TARGET_RGBA = (1.0, 0.41, 0.71, 1.0)  # pink, as in the paper's figures


class Metrics(NamedTuple):
    """The paper's three criteria at the cup tip (arrays or floats of one shape)."""

    horizontal_distance_m: np.ndarray
    """Distance in the xy plane from the tip to the target's centre axis."""
    height_m: np.ndarray
    """Tip height above the target's top face; negative means contact or penetration."""
    angle_deg: np.ndarray
    """Angle between the cup axis and straight down."""


def compute_metrics(
    tip_position: np.ndarray, cup_axis: np.ndarray, target_position: np.ndarray, target_height_m: float
) -> Metrics:
    """Metrics for tips ``[..., 3]``, unit cup axes ``[..., 3]`` and target base centres ``[..., 3]`` (on the ground)."""
    tip, axis, target = np.asarray(tip_position), np.asarray(cup_axis), np.asarray(target_position)
    horizontal = np.hypot(tip[..., 0] - target[..., 0], tip[..., 1] - target[..., 1])
    height = tip[..., 2] - (target[..., 2] + target_height_m)
    angle = np.degrees(np.arccos(np.minimum(np.maximum(-axis[..., 2], -1.0), 1.0)))
    return Metrics(horizontal, height, angle)


def is_success(metrics: Metrics, config: EnvConfig) -> np.ndarray:
    """All three criteria met at the config's thresholds; every threshold is inclusive."""
    return meets_thresholds(
        metrics, config.success_horizontal_m, config.success_height_min_m, config.success_height_max_m, config.success_angle_deg
    )


def meets_thresholds(
    metrics: Metrics, horizontal_m: float, height_min_m: float, height_max_m: float, angle_deg: float
) -> np.ndarray:
    """The success rule at any thresholds (the tolerance study varies them); NaN metrics never meet it (a comparison
    with NaN is False, and numpy warns of none)."""
    return (
        (metrics.horizontal_distance_m <= horizontal_m)
        & (metrics.height_m >= height_min_m)
        & (metrics.height_m <= height_max_m)
        & (metrics.angle_deg <= angle_deg)
    )


def shaping_reward(metrics: Metrics, config: EnvConfig) -> np.ndarray:
    """Dense step reward in ``[-config.max_step_penalty, 0]``: horizontal proximity, angular alignment, height band."""
    below = config.success_height_min_m - metrics.height_m
    above = metrics.height_m - config.success_height_max_m
    outside_band = np.maximum(np.maximum(below, above), 0.0)
    return -(
        config.reward_horizontal_weight * np.tanh(metrics.horizontal_distance_m / config.reward_horizontal_scale_m)
        + config.reward_angle_weight * metrics.angle_deg / 180.0
        + config.reward_height_weight * np.tanh(outside_band / config.reward_height_scale_m)
    )


def step_reward(metrics: Metrics, success: np.ndarray, collision: np.ndarray, config: EnvConfig) -> np.ndarray:
    """Global reward of a step: the shaping term, replaced by the bonus on success and by the collision reward on contact.

    Ending an episode never pays: a collision costs more than the worst possible rest of an episode, and a
    success (shaping terms at most 0) earns a non-negative bonus.
    """
    if isinstance(success, bool) and isinstance(collision, bool):  # one env's step: the same choice, no array calls
        if collision:
            return np.float64(config.collision_reward)
        return np.float64(config.success_bonus) if success else shaping_reward(metrics, config)
    reward = np.where(success, config.success_bonus, shaping_reward(metrics, config))
    return np.where(collision, config.collision_reward, reward)


@dataclass(frozen=True)
class TargetRegion:
    """Where target centres are drawn: the configured box, optionally cut to the annulus the cup can reach pointing down.

    Reachability with the cup pointing down depends only on the radius from the base axis (joint 1 turns
    the whole arm about it), so it is an interval ``[r_min, r_max]`` found once by IK along one ray.
    """

    low: tuple[float, float]
    high: tuple[float, float]
    r_min: float
    r_max: float
    reachable_only: bool

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Whether target centres ``[..., 2]`` lie in the region."""
        xy = np.asarray(xy)
        inside = np.all((xy >= self.low) & (xy <= self.high), axis=-1)
        if self.reachable_only:
            r = np.linalg.norm(xy, axis=-1)
            inside &= (r >= self.r_min) & (r <= self.r_max)
        return inside

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A uniform draw (x, y) from the region, by rejection from the box."""
        for _ in range(100_000):
            xy = rng.uniform(self.low, self.high)
            if self.contains(xy):
                return xy
        raise RuntimeError("target region is (almost) empty: no sample accepted in 100000 draws")

    def unreachable_fraction(self, resolution: int = 1000) -> float:
        """Share of the configured box's area outside the reachable annulus (midpoint rule on a grid)."""
        xs = np.linspace(self.low[0], self.high[0], resolution, endpoint=False) + (self.high[0] - self.low[0]) / (2 * resolution)
        ys = np.linspace(self.low[1], self.high[1], resolution, endpoint=False) + (self.high[1] - self.low[1]) / (2 * resolution)
        r = np.hypot(*np.meshgrid(xs, ys))
        return float(np.mean((r < self.r_min) | (r > self.r_max)))


CollisionFn = Callable[[np.ndarray], bool]


def reachable_radii(
    config: EnvConfig, collides: CollisionFn, resolution_m: float = 0.002, r_scan_max: float = 1.2
) -> tuple[float, float]:
    """The radius interval over which a cup-down pose at the goal height is reachable (IK from home, no collision).

    Scans radii along the home pose's heading, solves batched IK seeded at home, keeps converged poses
    that ``collides(q)`` rejects, and returns the contiguous run of reachable radii that holds most of them.
    """
    home = np.radians(np.asarray(config.home_q_deg))
    heading = np.arctan2(*_home_tip_xy(config)[::-1])
    radii = np.arange(resolution_m, r_scan_max, resolution_m)
    goal = np.stack(
        [radii * np.cos(heading), radii * np.sin(heading), np.full_like(radii, config.target_height_m + config.goal_height_m)],
        axis=-1,
    )
    ik = solve_downward_ik(goal, home, config.cup_length_m, iterations=400)
    ok = ik.converged & np.array([not collides(q) for q in ik.q])
    runs = _true_runs(ok)
    if not runs:
        raise ValueError("no radius is reachable with the cup pointing down: check cup_length_m and home_q_deg")
    start, stop = max(runs, key=lambda run: run[1] - run[0])
    return float(radii[start]), float(radii[stop - 1])


def _home_tip_xy(config: EnvConfig) -> np.ndarray:
    return forward_kinematics(np.radians(np.asarray(config.home_q_deg)), config.cup_length_m).tip[:2, 3]


def _true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open index ranges of the runs of True in a 1-D boolean array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def target_region(config: EnvConfig, reachable: tuple[float, float]) -> TargetRegion:
    """The region targets are drawn from, given :func:`reachable_radii`; refuses a box with no reachable part,
    whether targets are drawn from that part (``reachable``) or from the whole box (``box``)."""
    r_min, r_max = reachable[0] + config.reach_margin_m, reachable[1] - config.reach_margin_m
    region = TargetRegion(
        tuple(config.target_xy_low), tuple(config.target_xy_high), r_min, r_max, config.target_sampling == "reachable"
    )
    if region.unreachable_fraction(resolution=400) >= 1.0:  # the literal box too: no target there could ever be met
        raise ValueError(
            f"EnvConfig target box {config.target_xy_low}..{config.target_xy_high} has no reachable part "
            f"(reachable radii {r_min:.3f}..{r_max:.3f} m)"
        )
    return region
