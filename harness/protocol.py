"""The tuning study's pre-registered protocol, as data: what is searched, for how many trials, on which seeds, how
a trial is scored and pruned, and how a configuration is selected.

Both wings read it and it imports nothing of theirs: the runner (:mod:`harness.run.tune`) samples and trains from
it, the analysis (:mod:`harness.analysis.tuning`) scores, selects and reports from it and the committed files.
paper_repro.md's pre-registration section is generated from it, and a test keeps the two equal: a protocol edited
after the search started fails that test, so a change shows as a change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from .cast import PAPER_ALGORITHMS

PROFILE = "tune"
"""The profile every tuning trial runs (configs/tune.toml): the paper's task at a budget of 3,000 episodes."""
EPISODES = 3000
SEEDS = (1000, 1001, 1002)
EVAL_EVERY = 300
EVAL_TARGETS = 30
"""The tuning profile's budget, tuning seeds and evaluations, stated here for the pre-registration (a test checks
them against the profile)."""
TEST_PROFILE = "tune_test"
TEST_SEEDS = (2000, 2001, 2002, 2003, 2004)
TEST_TARGETS = 50
"""The held-out check's profile: the tuning budget on test seeds and targets that selection never saw."""
ALGORITHMS = PAPER_ALGORITHMS
TRIALS = 20
"""Trials per algorithm, the same for all four; trial 0 is today's configuration, trials 1-19 are sampled."""
SAMPLER_SEED = 20_261_214
"""TPE is reseeded before every trial with SAMPLER_SEED + the trial's number, so a study resumed after a kill
samples what it would have sampled uninterrupted."""
STARTUP_TRIALS = 8
"""Trials (today's included) before TPE models the results: the first seven sampled ones are uniform random."""
PRUNER_STARTUP_TRIALS = 5
PRUNER_WARMUP_EPISODES = 1200
"""Optuna's MedianPruner: from the evaluation at episode 1,200 on, a trial whose intermediate score is below the
median of the earlier complete trials' scores at the same evaluation stops there; never before 5 trials completed."""
SCORE_DISTANCE_WEIGHT = 0.5
SCORE_DISTANCE_SCALE_M = 0.30
SCORE_LAST_EVALUATIONS = 3
"""An evaluation scores success_rate + 0.5 * clip(1 - min_horizontal_distance_m / 0.30, 0, 1): success counts most,
and a learner that comes closer scores higher before it ever succeeds (0.30 m is about the start distance). A trial's
score at an evaluation is the mean of the last 3 evaluation scores up to it, then the mean over the tuning seeds."""


@dataclass(frozen=True)
class Knob:
    """One searched setting: its distribution, the config value it sets, and which learners it applies to."""

    name: str
    kind: Literal["log", "uniform", "choice"]
    low: float = 0.0
    high: float = 0.0
    choices: tuple[Any, ...] = ()
    sets: str = ""
    """The config key it sets; a derived knob names the rule in :func:`knob_overrides`."""
    algos: tuple[str, ...] = ALGORITHMS
    why: str = ""

    def contains(self, value: Any) -> bool:
        """Whether ``value`` lies in this knob's range (a test checks every committed trial against it)."""
        if self.kind == "choice":
            return value in self.choices
        return self.low <= value <= self.high

    def describe(self) -> str:
        if self.kind == "choice":
            return "one of " + ", ".join(str(c) for c in self.choices)
        return f"{self.low:g} to {self.high:g}, {'log-uniform' if self.kind == 'log' else 'uniform'}"


UNSHRUNK_TRAIN_EVERY = (10, 5, 2)
"""The schedules the issue asked to span (1/10 to 1/2); the estimate shows what keeping 1/2 would have cost."""
CENTRALIZED = ("maddpg", "cd_maddpg")
SPACE: tuple[Knob, ...] = (
    Knob("actor_lr", "log", 1e-4, 3e-3, sets="learner.actor_lr", why="Adam step of the actors"),
    Knob("critic_lr", "log", 1e-4, 3e-3, sets="learner.critic_lr", why="Adam step of the critics"),
    Knob("tau", "log", 1e-3, 5e-2, sets="learner.tau", why="soft target update rate"),
    Knob("gamma", "choice", choices=(0.9, 0.95, 0.98, 0.99), sets="learner.gamma", why="discount"),
    Knob(
        "train_every",
        "choice",
        choices=(10, 5),
        sets="learner.train_every",
        why="env steps per gradient step: the update schedule. 1/10 or 1/5: with 1/2 too the search would cost far "
        "more (estimate below), so the range is shrunk, for all four alike",
    ),
    Knob(
        "grad_clip_norm",
        "choice",
        choices=(0.5, 5.0, 0.0),
        sets="learner.grad_clip_norm",
        why="per-network gradient-norm clip; 0 is off",
    ),
    Knob("noise_sigma_start", "uniform", 0.1, 0.4, sets="learner.noise_sigma_start", why="exploration noise at the start"),
    Knob("noise_sigma_end", "log", 0.01, 0.1, sets="learner.noise_sigma_end", why="exploration noise floor"),
    Knob(
        "noise_decay_fraction",
        "choice",
        choices=(0.1, 0.25, 0.5, 1.0),
        sets="learner.noise_decay_steps = fraction * episodes * max_episode_steps",
        why="how early in the budget the noise reaches its floor (paper profile: 0.25)",
    ),
    Knob(
        "actor_output_init",
        "choice",
        choices=(0.0, 3e-3),
        sets="learner.actor_output_init",
        why="small uniform init of the actors' last layer (DDPG paper: 3e-3); 0 is PyTorch's default",
    ),
    Knob(
        "action_l2",
        "choice",
        choices=(0.0, 1e-3, 1e-2, 1e-1),
        sets="learner.action_l2",
        why="penalty on the actors' squared pre-tanh outputs (keeps tanh out of saturation)",
    ),
    Knob(
        "collision_scale",
        "uniform",
        1.0,
        6.0,
        sets="env.collision_reward_value = scale * worst non-crash return (for the trial's gamma), to 0.01",
        why="how much worse than the worst way of carrying on a crash is (today's -110 at gamma 0.95: 5.53)",
    ),
    Knob(
        "actor_others",
        "choice",
        choices=("replay", "current"),
        sets="learner.actor_others",
        algos=CENTRALIZED,
        why="the teammates' actions in the actor loss: from the replay batch or from their current policies",
    ),
    Knob("per_alpha", "uniform", 0.2, 1.0, sets="learner.per_alpha", algos=("cd_maddpg",), why="priority exponent"),
    Knob(
        "per_beta_start",
        "uniform",
        0.2,
        0.8,
        sets="learner.per_beta_start",
        algos=("cd_maddpg",),
        why="importance-sampling exponent at the start",
    ),
    Knob(
        "per_beta_fraction",
        "choice",
        choices=(0.25, 0.5, 1.0),
        sets="learner.per_beta_steps = fraction * episodes * max_episode_steps",
        algos=("cd_maddpg",),
        why="how early beta reaches 1 (paper profile: 0.5)",
    ),
    Knob(
        "forward_normalization",
        "choice",
        choices=("running", "none"),
        sets="learner.forward_normalization",
        algos=("cd_maddpg",),
        why="the forward model's inputs and residuals standardized by running statistics, or raw",
    ),
)
FIXED = (
    "hidden sizes 64 x 64, batch 256, replay 1e6, warm-up 2,000 steps, 1 gradient step per round, "
    "the reward's shaping terms and the success rule"
)


def space(algo: str) -> tuple[Knob, ...]:
    """The knobs searched for one algorithm."""
    if algo not in ALGORITHMS:
        raise ValueError(f"the tuning study covers {', '.join(ALGORITHMS)}; not {algo!r}")
    return tuple(k for k in SPACE if algo in k.algos)


def nominal_steps(episodes: int, max_episode_steps: int) -> int:
    """The budget in env steps that schedules are fractions of (every episode run to its step limit)."""
    return episodes * max_episode_steps


def worst_carry_on_return(max_step_penalty: float, gamma: float, max_episode_steps: int) -> float:
    """The worst discounted return of not crashing: every step of an episode at the largest step penalty."""
    return -max_step_penalty * (1 - gamma**max_episode_steps) / (1 - gamma)


def knob_overrides(params: dict[str, Any], episodes: int, max_episode_steps: int, max_step_penalty: float) -> list[str]:
    """``section.key=value`` overrides of a trial's knob values, derived knobs resolved (fractions of the budget, the
    collision reward from its scale and the trial's gamma)."""
    steps = nominal_steps(episodes, max_episode_steps)
    out = []
    for name, value in sorted(params.items()):
        if name == "noise_decay_fraction":
            out.append(f"learner.noise_decay_steps={round(value * steps)}")
        elif name == "per_beta_fraction":
            out.append(f"learner.per_beta_steps={round(value * steps)}")
        elif name == "collision_scale":
            worst = worst_carry_on_return(max_step_penalty, params["gamma"], max_episode_steps)
            reward = round(value * worst, 2)
            if reward > worst:  # rounded up past the bound: round down instead, so a crash still never pays
                reward = math.floor(value * worst * 100) / 100
            out.append(f"env.collision_reward_value={reward}")
        elif isinstance(value, str):
            out.append(f'learner.{name}="{value}"')
        else:
            out.append(f"learner.{name}={value!r}")
    return out
