"""Measures the task's reference numbers: the reachable region, and the scripted IK controller's success.

``python -m harness env-report --out results/reference/env_report.json`` (what ``make reproduce`` runs for the task).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from envs import ScriptedIKPolicy, UR5SuctionEnv
from envs.config import EnvConfig
from envs.rollout import run_episode

from ..cpukind import cpu_kind
from ..store import write_json


def scripted_summary(config: EnvConfig, episodes: int, first_seed: int = 0) -> dict[str, Any]:
    """Success rate, collision rate and steps to success of the scripted controller on seeded draws."""
    env = UR5SuctionEnv(config)
    policy = ScriptedIKPolicy(env.config)
    rows = [run_episode(env, policy.act, {"seed": first_seed + i}) for i in range(episodes)]
    env.close()
    steps = np.array([r["length"] for r in rows if r["success"]])
    return {
        "episodes": episodes,
        "seeds": [first_seed, first_seed + episodes - 1],
        "success_rate": float(np.mean([r["success"] for r in rows])),
        "collision_rate": float(np.mean([r["collision"] for r in rows])),
        "steps_to_success_median": float(np.median(steps)) if steps.size else None,
        "steps_to_success_p99": float(np.percentile(steps, 99)) if steps.size else None,
        "steps_to_success_max": int(steps.max()) if steps.size else None,
        "mean_return": float(np.mean([r["return"] for r in rows])),
    }


def env_report(episodes: int = 1000, dynamic_episodes: int = 200) -> dict[str, Any]:
    """The task's reference numbers for the default configuration."""
    config = EnvConfig()
    env = UR5SuctionEnv(config)
    region = env.region
    env.close()
    return {
        "config": config.to_dict(),
        "reachable_radius_m": [region.r_min, region.r_max],
        "literal_box_unreachable_fraction": region.unreachable_fraction(),
        "scripted_ik": {
            "kinematic": scripted_summary(config, episodes),
            "dynamic": scripted_summary(config.replace(control_mode="dynamic"), dynamic_episodes),
            "kinematic_literal_box": scripted_summary(config.replace(target_sampling="box"), episodes),
        },
    }


def write_env_report(out: Path, episodes: int = 1000, dynamic_episodes: int = 200) -> dict[str, Any]:
    """Measures :func:`env_report`, with its wall time and the machine (CPU kind and cores), into ``out``; returns it."""
    if episodes < 1 or dynamic_episodes < 1:
        raise ValueError("--episodes and --dynamic-episodes must be >= 1")
    start = time.perf_counter()
    report = env_report(episodes, dynamic_episodes)
    report["wall_time_s"] = round(time.perf_counter() - start, 1)
    report["host"] = {"cpu_kind": cpu_kind(), "cpus": os.cpu_count()}
    write_json(out, report)
    return report
