"""Measures the task's reference numbers: the reachable region, and the scripted IK controller's success.

``python -m envs.report --out results/reference/env_report.json`` (what ``make reproduce`` runs for the task).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from .config import EnvConfig
from .rollout import run_episode
from .scripted import ScriptedIKPolicy
from .ur5_env import UR5SuctionEnv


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


def write_json_atomic(path: Path, payload: dict[str, Any]) -> None:
    """Writes JSON to a temporary file beside ``path`` and renames it over, so readers never see half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(payload, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("results/reference/env_report.json"))
    parser.add_argument("--episodes", type=int, default=1000, help="seeded targets per kinematic evaluation")
    parser.add_argument("--dynamic-episodes", type=int, default=200, help="seeded targets for the dynamic mode")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.dynamic_episodes < 1:
        parser.error("--episodes and --dynamic-episodes must be >= 1")
    start = time.perf_counter()
    report = env_report(args.episodes, args.dynamic_episodes)
    report["wall_time_s"] = round(time.perf_counter() - start, 1)
    report["host"] = {"machine": platform.machine(), "processor": platform.processor(), "cpus": os.cpu_count()}
    write_json_atomic(args.out, report)
    print(json.dumps({k: v for k, v in report.items() if k != "config"}, indent=2))


if __name__ == "__main__":
    main()
