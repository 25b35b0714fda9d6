"""The calibration on a public benchmark, as data: the env, the one setting both sides can express, the budget and
the seeds. The runner (:mod:`harness.run.calibrate`) trains from it, the analysis (:mod:`harness.analysis.calibration`)
reads by it; it imports nothing of either wing.
"""

from __future__ import annotations

from dataclasses import dataclass

NAME = "panda_reach_dense"
"""The trials' run name in the calibration's own store (:data:`ROOT`): ``<ROOT>/panda_reach_dense/<side>/seed_<n>``."""
ROOT = "calibration"
"""The calibration's store, under ``results/`` and apart from ``results/runs`` (whose trials are all of the UR5 task)."""
ENV_ID = "PandaReachDense-v3"
OBS_KEYS = ("observation", "achieved_goal", "desired_goal")
"""The Dict observation, flattened in this order: the arm's state (6), the gripper position (3), the goal (3)."""
ACHIEVED, DESIRED = slice(6, 9), slice(9, 12)
SIDES = ("ddpg_single", "sb3_ddpg")
"""This project's single-agent core and stable-baselines3's DDPG."""
SEEDS = tuple(range(5))
EPISODES = 800
"""At most 50 steps each (the env's time limit; an episode also ends on success): at most 40,000 env steps, where
both sides have plateaued on this task."""
EVAL_EVERY, EVAL_EPISODES, EVAL_SEED = 50, 20, 900_000
"""The deterministic policy on the same 20 reset seeds every 50 episodes (and before training)."""


@dataclass(frozen=True)
class CommonSetting:
    """What both sides are set to. SB3's DDPG has one learning rate, no gradient clipping and constant Gaussian noise,
    so ours takes equal actor and critic rates, clipping off, constant noise, no output init or pre-tanh penalty and
    uniform replay (DDPG-Single's)."""

    hidden_sizes: tuple[int, ...] = (64, 64)
    learning_rate: float = 1e-3
    gamma: float = 0.95
    tau: float = 0.005
    batch_size: int = 256
    buffer_size: int = 1_000_000
    warmup_steps: int = 1_000
    """Uniform random actions and no updates before this many steps (SB3: ``learning_starts``)."""
    train_every: int = 1
    """One gradient step per env step (SB3: ``train_freq``, ``gradient_steps`` 1)."""
    noise_sigma: float = 0.1


COMMON = CommonSetting()


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of a training episode: from the trial's seed and the episode, never reused by an evaluation."""
    return seed * 100_000 + episode
