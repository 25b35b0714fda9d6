"""What the paper reports, in one place (the claims, figures and docs read their values from here), and how a result's
task differs from the paper's."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, NamedTuple

from envs.config import EnvConfig, TargetSampling

SUCCESS_RATE = 0.96
"""CD-MADDPG's final success rate."""
MIN_DISTANCE_M = 0.0145
"""CD-MADDPG's converged minimum distance (1.45 cm)."""
HEADLINE = {"success": 0.19, "min_horizontal_distance_m": 0.44}
"""CD-MADDPG's improvement over the single-agent DDPG: +19% success rate, +44% distance accuracy."""
DESCENT_ORDER = ("cd_maddpg", "ddpg_single", "maddpg", "ddpg")
"""The initial descent of the distance curve (figure 7), fastest first; also the order the docs list the four in."""
PEAK_EPISODE, PEAK_BAND = 13_000, (0.8, 1.0)
"""CD-MADDPG's success peaks near 13,000 episodes, then stays within 80-100% (figure 5)."""


class PaperFigure(NamedTuple):
    """One of the paper's convergence figures: what its text says, and how we draw and tabulate the same quantity."""

    number: int
    says: str
    column: str
    """The per-episode column it plots."""
    stem: str
    """Our figure file's name after ``<profile>_``."""
    ylabel: str
    plot_scale: float
    table_scale: float
    unit: str
    """Of the tabulated value."""


FIGURES = (
    PaperFigure(
        5,
        "success rate: CD-MADDPG best; peaks near 13,000 episodes, then fluctuates between 80% and 100%; converges at 96%",
        "success",
        "fig5_success_rate",
        "success rate",
        1.0,
        100.0,
        "%",
    ),
    PaperFigure(
        6, "cumulative reward converges (values lost with the figure)", "return", "fig6_reward", "episode return", 1.0, 1.0, ""
    ),
    PaperFigure(
        7,
        "minimum distance: fastest initial descent CD-MADDPG, then DDPG-Single, MADDPG, DDPG; DDPG fails to learn; "
        "CD-MADDPG converges to 1.45 cm",
        "min_horizontal_distance_m",
        "fig7_min_distance",
        "minimum horizontal distance (cm)",
        100.0,
        100.0,
        " cm",
    ),
    PaperFigure(
        8,
        "angular error converges (values lost)",
        "final_angle_deg",
        "fig8_angular_error",
        "final angular error (deg)",
        1.0,
        1.0,
        " deg",
    ),
    PaperFigure(
        9,
        "height converges (values lost)",
        "final_height_m",
        "fig9_height",
        "final height above the target (cm)",
        100.0,
        100.0,
        " cm",
    ),
)


@dataclass(frozen=True)
class PaperTask:
    """The paper's task as this project reads it (paper_repro.md, "Measurement assumptions"): the success thresholds,
    the target region and the episode length, as a typed subset of :class:`envs.config.EnvConfig`'s fields (a test
    keeps their names and types equal). Its values are the paper's, written here on purpose rather than taken from
    the code's defaults: a change of default shows up as a result no longer on the paper's task."""

    success_horizontal_m: float = 0.025
    success_height_min_m: float = 0.0
    success_height_max_m: float = 0.02
    success_angle_deg: float = 10.0
    target_sampling: TargetSampling = "reachable"
    target_xy_low: tuple[float, float] = (0.2, 0.2)
    target_xy_high: tuple[float, float] = (0.8, 0.8)
    max_episode_steps: int = 100


TASK = PaperTask()
"""A claim is judged only on results of this task."""


def task_description(env: EnvConfig) -> str:
    """The thresholds and target region in words, as every claims table states them."""
    low, high = env.target_xy_low, env.target_xy_high
    region = "the reachable part of" if env.target_sampling == "reachable" else "the literal box"
    return (
        f"success = horizontal distance <= {env.success_horizontal_m * 100:g} cm, height "
        f"{env.success_height_min_m * 100:g}-{env.success_height_max_m * 100:g} cm above the target, cup within "
        f"{env.success_angle_deg:g} deg of vertical; targets from {region} [{low[0]:g}, {high[0]:g}] x [{low[1]:g}, "
        f"{high[1]:g}] m; "
        f"{env.max_episode_steps}-step episodes"
    )


def task_differences(env: EnvConfig) -> list[str]:
    """Where a result's task differs from :data:`TASK`, field by field, one ``field = ours (paper's task: value)`` per
    field (pairs written as lists, as a stored config holds them)."""
    differences = []
    for field in dataclasses.fields(TASK):
        ours, papers = getattr(env, field.name), getattr(TASK, field.name)
        if ours != papers:
            differences.append(f"{field.name} = {_listed(ours)!r} (paper's task: {_listed(papers)!r})")
    return differences


def common_task(envs: Iterable[EnvConfig]) -> EnvConfig:
    """The task several results ran, as one of their env configurations: they may differ in reward shaping (each tuned
    learner's collision reward) but not in a field of :data:`TASK`, which a claim is judged on (a ValueError)."""
    first, *others = envs
    for other in others:
        fields = [f.name for f in dataclasses.fields(TASK) if getattr(other, f.name) != getattr(first, f.name)]
        if fields:
            raise ValueError(f"results on different tasks cannot share a claims table: {', '.join(fields)} differ")
    return first


def _listed(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value
