"""TD3-Single: one TD3 agent (Fujimoto et al. 2018, "Addressing Function Approximation Error in Actor-Critic
Methods") driving all six joints from the global observation, written as a stranger to this harness would write it:
against the public learner contract in README ("A learner of your own") and nothing else of the harness.

TD3's three changes to DDPG: twin critics, the smaller of their targets (clipped double Q); delayed actor and
target updates (one per ``policy_delay`` critic updates); target-policy smoothing (clipped Gaussian noise on the
target action). Everything else is the task's: uniform actions for the first 2,000 steps, a 1e6 replay, batch 256,
64 x 64 networks (the cast's widths), one update every ``train_every`` steps.

Run it from the repository root (so ``examples`` is importable) as ``--algos examples.td3_single:td3_single``, or
through the paper-budget protocol: ``python -m harness enter examples.td3_single:td3_single --space
examples/td3_single/space.toml``. Its knobs come from the configuration's ``[entrant]`` section (their defaults
below, TD3's own), the discount from ``config.learner.gamma``.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import torch
from torch import nn

DEFAULTS = {
    "actor_lr": 1e-3,
    "critic_lr": 1e-3,
    "tau": 0.005,
    "train_every": 10,
    "grad_clip_norm": 0.0,
    "exploration_sigma": 0.1,
    "policy_delay": 2,
    "target_noise": 0.2,
    "target_noise_clip": 0.5,
}
HIDDEN, BATCH, BUFFER, WARMUP = (64, 64), 256, 1_000_000, 2_000


def mlp(inputs: int, outputs: int, out: nn.Module | None = None) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in HIDDEN:
        layers += [nn.Linear(inputs, width), nn.ReLU()]
        inputs = width
    layers.append(nn.Linear(inputs, outputs))
    return nn.Sequential(*layers, *([out] if out is not None else []))


class Replay:
    """A ring buffer of transitions as numpy arrays (its contents are part of the checkpoint)."""

    def __init__(self, obs_dim: int, action_dim: int, capacity: int) -> None:
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.action = np.zeros((capacity, action_dim), np.float32)
        self.reward = np.zeros(capacity, np.float32)
        self.done = np.zeros(capacity, np.float32)
        self.size, self.next, self.capacity = 0, 0, capacity

    def add(self, obs, action, reward, next_obs, done) -> None:
        i = self.next
        self.obs[i], self.action[i], self.reward[i], self.next_obs[i], self.done[i] = obs, action, reward, next_obs, done
        self.next, self.size = (i + 1) % self.capacity, min(self.size + 1, self.capacity)

    def sample(self, rng: np.random.Generator, n: int) -> tuple[torch.Tensor, ...]:
        idx = rng.integers(0, self.size, n)
        return tuple(torch.from_numpy(a[idx]) for a in (self.obs, self.action, self.reward, self.next_obs, self.done))

    def state(self) -> dict[str, Any]:
        n = self.size  # only the filled rows: a checkpoint early in training stays small
        return {
            "size": n,
            "next": self.next,
            **{k: getattr(self, k)[:n].copy() for k in ("obs", "next_obs", "action", "reward", "done")},
        }

    def load(self, state: dict[str, Any]) -> None:
        n = self.size = int(state["size"])
        self.next = int(state["next"])
        for k in ("obs", "next_obs", "action", "reward", "done"):
            getattr(self, k)[:n] = state[k]


class TD3Single:
    """The agent, behind the learner contract: act, store, update, state_dict, policy_state_dict."""

    label = "TD3-Single"
    multi_agent = False

    def __init__(self, obs_dim: int, action_dim: int, gamma: float, knobs: dict[str, Any], seed: int) -> None:
        self.k = {**DEFAULTS, **knobs}
        unknown = sorted(set(knobs) - set(DEFAULTS))
        if unknown:
            raise ValueError(f"TD3-Single: unknown [entrant] knob(s) {', '.join(unknown)} (known: {', '.join(DEFAULTS)})")
        self.gamma, self.action_dim = gamma, action_dim
        self.rng = np.random.default_rng(seed)
        self.generator = torch.Generator().manual_seed(seed)
        with torch.random.fork_rng():  # initial weights from the seed, not from whatever drew from torch before
            torch.manual_seed(seed)
            self.actor = mlp(obs_dim, action_dim, nn.Tanh())
            self.critics = nn.ModuleList([mlp(obs_dim + action_dim, 1) for _ in range(2)])
        self.actor_target, self.critics_target = copy.deepcopy(self.actor), copy.deepcopy(self.critics)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=self.k["actor_lr"])
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=self.k["critic_lr"])
        self.replay = Replay(obs_dim, action_dim, BUFFER)
        self.env_steps = self.updates = self.critic_updates = 0

    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        if explore and self.env_steps < WARMUP:
            return self.rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32)
        with torch.no_grad():
            action = self.actor(torch.as_tensor(obs, dtype=torch.float32)).numpy()
        if explore:
            action = action + self.k["exploration_sigma"] * self.rng.standard_normal(self.action_dim)
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def store(self, transition: Any) -> None:
        t = transition
        self.replay.add(t.state, np.asarray(t.action).reshape(-1), float(t.reward), t.next_state, float(t.terminated))
        self.env_steps += 1

    def _clip(self, parameters) -> None:
        if self.k["grad_clip_norm"] > 0:
            nn.utils.clip_grad_norm_(parameters, self.k["grad_clip_norm"])

    def update(self) -> dict[str, float]:
        if self.env_steps < WARMUP or self.env_steps % self.k["train_every"] or self.replay.size < BATCH:
            return {}
        obs, action, reward, next_obs, done = self.replay.sample(self.rng, BATCH)
        with torch.no_grad():
            noise = torch.randn(action.shape, generator=self.generator) * self.k["target_noise"]
            noise = noise.clamp(-self.k["target_noise_clip"], self.k["target_noise_clip"])
            next_action = (self.actor_target(next_obs) + noise).clamp(-1.0, 1.0)
            joined = torch.cat([next_obs, next_action], 1)
            target_q = torch.min(*(c(joined).squeeze(1) for c in self.critics_target))
            target = reward + self.gamma * (1.0 - done) * target_q
        joined = torch.cat([obs, action], 1)
        critic_loss = sum(nn.functional.mse_loss(c(joined).squeeze(1), target) for c in self.critics)
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self._clip(self.critics.parameters())
        self.critic_opt.step()
        self.critic_updates += 1
        self.updates += 1
        out = {"critic_loss": float(critic_loss.detach())}
        if self.critic_updates % self.k["policy_delay"] == 0:
            actor_loss = -self.critics[0](torch.cat([obs, self.actor(obs)], 1)).mean()
            self.actor_opt.zero_grad()
            actor_loss.backward()
            self._clip(self.actor.parameters())
            self.actor_opt.step()
            with torch.no_grad():
                for net, target_net in ((self.actor, self.actor_target), (self.critics, self.critics_target)):
                    for p, tp in zip(net.parameters(), target_net.parameters()):
                        tp.lerp_(p, self.k["tau"])
            out["actor_loss"] = float(actor_loss.detach())
        return out

    def state_dict(self) -> dict[str, Any]:
        nets = ("actor", "critics", "actor_target", "critics_target", "actor_opt", "critic_opt")
        return {
            **{name: getattr(self, name).state_dict() for name in nets},
            "replay": self.replay.state(),
            "rng": self.rng.bit_generator.state,
            "generator": self.generator.get_state(),
            "counts": [self.env_steps, self.updates, self.critic_updates],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name in ("actor", "critics", "actor_target", "critics_target", "actor_opt", "critic_opt"):
            getattr(self, name).load_state_dict(state[name])
        self.replay.load(state["replay"])
        self.rng.bit_generator.state = state["rng"]
        self.generator.set_state(state["generator"])
        self.env_steps, self.updates, self.critic_updates = state["counts"]

    def policy_state_dict(self) -> dict[str, Any]:
        return {"actor": self.actor.state_dict()}

    def load_policy_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])


def td3_single(env, config, seed: int) -> TD3Single:
    """The factory the harness calls: ``factory(env, config, seed)``."""
    return TD3Single(env.observation_space.shape[0], env.action_space.shape[0], config.learner.gamma, config.entrant_knobs, seed)
