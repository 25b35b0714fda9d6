"""The task a result rests on - success thresholds, target region, episode length - read from a trial's resolved env
config (a ``meta.json`` section), and how it differs from the paper's."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from . import paper

# criterion of the tolerance study -> its EnvConfig field
CRITERIA = {"horizontal_m": "success_horizontal_m", "height_max_m": "success_height_max_m", "angle_deg": "success_angle_deg"}


def thresholds_of(env: Mapping[str, Any]) -> dict[str, float]:
    """An env configuration's value of each criterion of the tolerance study."""
    return {criterion: float(env[field]) for criterion, field in CRITERIA.items()}


def task_description(env: Mapping[str, Any]) -> str:
    """The thresholds and target region in words, as every claims table states them."""
    low, high = env["target_xy_low"], env["target_xy_high"]
    region = "the reachable part of" if env["target_sampling"] == "reachable" else "the literal box"
    return (
        f"success = horizontal distance <= {env['success_horizontal_m'] * 100:g} cm, height "
        f"{env['success_height_min_m'] * 100:g}-{env['success_height_max_m'] * 100:g} cm above the target, cup within "
        f"{env['success_angle_deg']:g} deg of vertical; targets from {region} [{low[0]:g}, {high[0]:g}] x [{low[1]:g}, "
        f"{high[1]:g}] m; "
        f"{env['max_episode_steps']}-step episodes"
    )


def task_differences(env: Mapping[str, Any]) -> list[str]:
    """Where a result's task differs from :data:`paper.TASK`, one ``key = ours (paper's task: value)`` per key."""
    return [f"{key} = {env[key]!r} (paper's task: {value!r})" for key, value in paper.TASK.items() if _listed(env[key]) != value]


def _listed(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value
