"""Calibration on a public benchmark: this project's single-agent core (DDPG-Single) and stable-baselines3's DDPG
on panda-gym's ``PandaReachDense-v3``, in one setting both can express, before either judges a paper.

SB3's DDPG has one learning rate, no gradient clipping and constant Gaussian noise, so ours runs with equal actor and
critic learning rates, clipping off, constant noise, no output init or pre-tanh penalty and uniform replay; both get
the same network, tau, gamma, batch, warm-up (``warmup_steps`` = ``learning_starts``) and update schedule
(``train_every`` = ``train_freq``). The loop is a small one of its own (the trial loop builds the UR5 env), but the
trials are written in the store's format (tables, ``meta.json``, ``policy.pt``, a manifest written last), so the
analysis reads them verified and regenerates its table byte for byte.

panda-gym's observation is a Dict: it is flattened (observation, achieved goal, desired goal). Its resets are not
deterministic from one seed at the start (it fails Gymnasium's reset-determinism check, so ``check_env`` is never run
on it): every reset is seeded from the trial's seed and the episode number. Needs ``pip install -e .[calibration]``.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from algorithms import LearnerConfig, Transition, make_learner
from envs.config import EnvConfig

from .. import calibration as plan
from ..cast import wiring
from ..config import RunConfig, TrainConfig
from ..cpukind import cpu_kind, cpu_model
from ..store import claim_trial, is_complete, tidy, write_json, write_manifest, write_table, write_torch
from . import provenance
from .agents import dims_for, observation_view

EPISODE_COLUMNS = ["episode", "env_steps", "updates", "return", "success", "final_distance_m", "length", "wall_time_s"]
EVAL_COLUMNS = ["episode", "env_steps", "success_rate", "return", "final_distance_m", "length"]


class FlatReach:
    """``PandaReachDense-v3`` with its Dict observation flattened into one Box, every reset seeded by the caller."""

    def __init__(self) -> None:
        import gymnasium
        import panda_gym  # noqa: F401  (registers the envs)

        self.env = gymnasium.make(plan.ENV_ID)
        spaces = self.env.observation_space
        low = np.concatenate([spaces[k].low for k in plan.OBS_KEYS]).astype(np.float32)
        high = np.concatenate([spaces[k].high for k in plan.OBS_KEYS]).astype(np.float32)
        self.observation_space = gymnasium.spaces.Box(low, high, dtype=np.float32)
        self.action_space = self.env.action_space

    @staticmethod
    def flat(obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([obs[k] for k in plan.OBS_KEYS]).astype(np.float32)

    def reset(self, seed: int) -> np.ndarray:
        return self.flat(self.env.reset(seed=seed)[0])

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self.flat(obs), float(reward), bool(terminated), bool(truncated), info

    def close(self) -> None:
        self.env.close()


def learner_config() -> LearnerConfig:
    """Our DDPG-Single in the common setting (:data:`harness.calibration.COMMON`)."""
    c = plan.COMMON
    return dataclasses.replace(
        LearnerConfig(),
        hidden_sizes=c.hidden_sizes,
        actor_lr=c.learning_rate,
        critic_lr=c.learning_rate,
        gamma=c.gamma,
        tau=c.tau,
        batch_size=c.batch_size,
        buffer_size=c.buffer_size,
        warmup_steps=c.warmup_steps,
        train_every=c.train_every,
        gradient_steps=1,
        noise_sigma_start=c.noise_sigma,
        noise_sigma_end=c.noise_sigma,
        grad_clip_norm=0.0,
        actor_output_init=0.0,
        action_l2=0.0,
    )


def run_config() -> RunConfig:
    """What a calibration trial records as its config: the budget and evaluation of :mod:`harness.calibration`, our
    side's learner settings (the SB3 side takes the same values, :func:`build_side`); the env section is unused."""
    train = TrainConfig(
        episodes=plan.EPISODES,
        seeds=len(plan.SEEDS),
        eval_every=plan.EVAL_EVERY,
        eval_episodes=plan.EVAL_EPISODES,
        checkpoint_every=plan.EPISODES,
    )
    return RunConfig(plan.NAME, train, EnvConfig(), learner_config())


def build_side(side: str, env: FlatReach, seed: int) -> Any:
    """The agent of one side (:data:`harness.calibration.SIDES`), behind the Agent protocol."""
    if side == "ddpg_single":
        dims = dims_for(env, False)
        return make_learner(wiring("ddpg_single"), dims, learner_config(), seed, obs_from_state=observation_view(dims, False))
    from stable_baselines3 import DDPG

    from peers.sb3 import SB3Peer

    c = plan.COMMON
    overrides = {"learning_rate": c.learning_rate, "gamma": c.gamma, "tau": c.tau, "batch_size": c.batch_size}
    overrides["learning_starts"] = c.warmup_steps
    return SB3Peer(DDPG, env, run_config(), seed, overrides, sigma=c.noise_sigma)


def _episode(env: FlatReach, agent: Any, reset_seed: int, explore: bool) -> dict[str, float]:
    obs, total, steps, start = env.reset(reset_seed), 0.0, 0, time.perf_counter()
    env_s = update_s = 0.0
    while True:
        action = np.asarray(agent.act(obs, explore), np.float32).reshape(env.action_space.shape)
        tick = time.perf_counter()
        next_obs, reward, terminated, truncated, info = env.step(action)
        env_s += time.perf_counter() - tick
        total, steps = total + reward, steps + 1
        if explore:
            agent.store(Transition(obs, obs, action, reward, next_obs, next_obs, terminated))
            tick = time.perf_counter()
            agent.update()
            update_s += time.perf_counter() - tick
        obs = next_obs
        if terminated or truncated:
            distance = float(np.linalg.norm(obs[plan.ACHIEVED] - obs[plan.DESIRED]))
            row = {"return": total, "success": float(info["is_success"]), "final_distance_m": distance, "length": steps}
            return row | {"wall_time_s": time.perf_counter() - start, "env_time_s": env_s, "update_time_s": update_s}


def _evaluate(env: FlatReach, agent: Any, episode: int) -> dict[str, float]:
    rows = [_episode(env, agent, plan.EVAL_SEED + i, explore=False) for i in range(plan.EVAL_EPISODES)]
    mean = {key: float(np.mean([r[key] for r in rows])) for key in ("return", "final_distance_m", "length")}
    return {"episode": episode, "env_steps": agent.env_steps, "success_rate": float(np.mean([r["success"] for r in rows]))} | mean


def run_trial(side: str, seed: int, root: Path) -> str:
    """Trains one side on one seed into ``root/calibration/<side>/seed_<n>`` (skipped when complete); a trial is
    written whole at its end (a kill loses that trial, minutes, and nothing else)."""
    run_dir = root / plan.NAME / side / f"seed_{seed}"
    if is_complete(run_dir):
        return "skipped"
    with claim_trial(run_dir) as mine:
        if not mine:
            return "busy"
        torch.manual_seed(seed)
        env = FlatReach()
        try:
            agent, started = build_side(side, env, seed), provenance.now()
            episodes, evals, start, env_s, update_s = [], [_evaluate(env, agent, 0)], time.perf_counter(), 0.0, 0.0
            for episode in range(1, plan.EPISODES + 1):
                row = _episode(env, agent, plan.episode_seed(seed, episode), explore=True)
                env_s, update_s = env_s + row.pop("env_time_s"), update_s + row.pop("update_time_s")
                episodes.append({"episode": episode, "env_steps": agent.env_steps, "updates": agent.updates, **row})
                if episode % plan.EVAL_EVERY == 0 or episode == plan.EPISODES:
                    evals.append(_evaluate(env, agent, episode))
            wall = time.perf_counter() - start
        finally:
            env.close()
        write_table(run_dir / "episodes.parquet", tidy(episodes, EPISODE_COLUMNS, plan.NAME, side, seed))
        write_table(run_dir / "evals.parquet", tidy(evals, EVAL_COLUMNS, plan.NAME, side, seed))
        write_torch(run_dir / "policy.pt", agent.policy_state_dict())
        meta = {"algo": side, "seed": seed, "profile": plan.NAME, "status": "complete", "config": run_config().to_dict()}
        meta |= {"task": plan.ENV_ID, "versions": provenance.versions(), "git_commit": provenance.code_commit()}
        meta |= {"cpu": cpu_model(), "cpu_kind": cpu_kind(), "torch_threads": torch.get_num_threads(), "stack": 1}
        meta |= {"started_at": started, "finished_at": provenance.now(), "wall_time_s": wall, "env_time_s": env_s}
        meta |= {"update_time_s": update_s, "env_steps": agent.env_steps, "updates": agent.updates}
        write_json(run_dir / "meta.json", meta)
        write_manifest(run_dir)
    return "complete"
