"""The one off-policy core behind DDPG, DDPG-Single, MADDPG and CD-MADDPG.

``n_agents`` actors and ``n_agents`` critics live in stacked networks (one batched matmul per layer).
What tells the variants apart is wiring only (see :mod:`algorithms.registry`):

- the critic's input: its own agent's ``(obs_i, a_i)`` (independent learners, and the single agent), or
  the global ``(state, a_1..a_n)`` (centralized critics, MADDPG);
- the replay: uniform, TD-error prioritized, or curiosity prioritized (forward-model residuals, CD-PER).

Shapes: observations are agent-major ``[n_agents, obs_dim]`` and actions ``[n_agents, act_dim]`` in [-1, 1];
a single agent may pass ``[obs_dim]`` and gets ``[act_dim]`` back.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from .buffers import Batch, ObsFromState, PrioritizedReplayBuffer, ReplayBuffer, Transition, linear_schedule
from .config import LearnerConfig
from .forward_model import ForwardDynamicsModel
from .networks import StackedMLP, polyak_update


class DivergenceError(RuntimeError):
    """Training produced NaN or inf; the message names the update and the loss or parameter."""


@dataclass(frozen=True)
class Dims:
    """Sizes a learner is built for: agents, each agent's observation and action, and the global state."""

    n_agents: int
    obs_dim: int
    state_dim: int
    act_dim: int


def clip_grad_norm_per_member(parameters: list[torch.nn.Parameter], max_norm: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Clips each member's gradient norm separately (leading axis of stacked parameters), so agents stay independent.
    Returns each member's pre-clip norm and whether it was clipped (diagnostics: how often the clip sets the step)."""
    grads = [p.grad for p in parameters if p.grad is not None]
    squared = sum(g.pow(2).flatten(1).sum(dim=1) for g in grads)
    norm = squared.sqrt()
    scale = (max_norm / (norm + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))
    return norm, scale < 1.0


class OffPolicyLearner:
    """DDPG-family learner: act, store, update, save and load, whatever the wiring."""

    def __init__(
        self,
        dims: Dims,
        config: LearnerConfig,
        seed: int,
        centralized_critic: bool,
        priority: str | None = None,
        obs_from_state: ObsFromState | None = None,
    ) -> None:
        if priority not in (None, "td", "curiosity"):
            raise ValueError(f"priority must be None, 'td' or 'curiosity', got {priority!r}")
        self.dims, self.config, self.seed = dims, config, seed
        self.centralized_critic, self.priority = centralized_critic, priority
        self.device = torch.device(config.device)
        self.rng = np.random.default_rng(seed)
        generator = torch.Generator().manual_seed(seed)
        n, h = dims.n_agents, config.hidden_sizes
        critic_in = dims.state_dim + n * dims.act_dim if centralized_critic else dims.obs_dim + dims.act_dim
        self.actor = StackedMLP(n, dims.obs_dim, h, dims.act_dim, "tanh", generator).to(self.device)
        self.critic = StackedMLP(n, critic_in, h, 1, None, generator).to(self.device)
        self.actor_target, self.critic_target = copy.deepcopy(self.actor), copy.deepcopy(self.critic)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.critic_lr)
        self.forward_model: ForwardDynamicsModel | None = None
        if priority == "curiosity":
            self.forward_model = ForwardDynamicsModel(
                dims.state_dim, n * dims.act_dim, config.forward_hidden_sizes, generator
            ).to(self.device)
            self.forward_opt = torch.optim.Adam(self.forward_model.parameters(), lr=config.forward_lr)
        buffer_args = (config.buffer_size, n, dims.obs_dim, dims.state_dim, dims.act_dim)
        if priority:
            self.buffer = PrioritizedReplayBuffer(*buffer_args, config.per_alpha, config.per_eps, obs_from_state=obs_from_state)
        else:
            self.buffer = ReplayBuffer(*buffer_args, obs_from_state=obs_from_state)
        # Mask selecting agent i's slots in the flat joint action, for member i of the centralized critic.
        own_slots = torch.zeros(n, 1, n * dims.act_dim, dtype=torch.bool)
        for i in range(n):
            own_slots[i, 0, i * dims.act_dim : (i + 1) * dims.act_dim] = True
        self.own_slots = own_slots.to(self.device)
        self.env_steps = 0
        self.updates = 0

    # ----------------------------------------------------------------------------------------- acting
    def noise_sigma(self) -> float:
        c = self.config
        return linear_schedule(c.noise_sigma_start, c.noise_sigma_end, c.noise_decay_steps, self.env_steps)

    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        """Actions in [-1, 1]: uniform during warm-up, policy plus Gaussian noise when exploring, else the policy."""
        obs = np.asarray(obs, np.float32)
        single = obs.ndim == 1
        agent_obs = obs[None] if single else obs
        if agent_obs.shape != (self.dims.n_agents, self.dims.obs_dim):
            raise ValueError(f"observation shape {obs.shape} does not match {self.dims}")
        if explore and self.env_steps < self.config.warmup_steps:
            action = self.rng.uniform(-1.0, 1.0, (self.dims.n_agents, self.dims.act_dim)).astype(np.float32)
        else:
            with torch.inference_mode():
                action = self.actor(torch.from_numpy(agent_obs[:, None, :]).to(self.device)).cpu().numpy()[:, 0, :]
            if explore:
                noisy = action + self.rng.normal(0.0, self.noise_sigma(), action.shape)
                action = np.minimum(np.maximum(noisy, -1.0), 1.0).astype(np.float32)
        return action[0] if single else action

    # ---------------------------------------------------------------------------------------- storing
    def store(self, transition: Transition) -> None:
        """Adds one transition (single-agent arrays may omit the agent axis) and counts an env step."""
        if transition.obs.ndim == 1:
            transition = transition._replace(obs=transition.obs[None], next_obs=transition.next_obs[None])
        if np.ndim(transition.action) == 1 and self.dims.n_agents == 1:
            transition = transition._replace(action=np.asarray(transition.action)[None])
        self.buffer.add(transition)
        if self.forward_model is not None:
            self.forward_model.observe(transition.state, transition.next_state)
        self.env_steps += 1

    # --------------------------------------------------------------------------------------- updating
    def update_due(self) -> bool:
        c = self.config
        return self.env_steps >= c.warmup_steps and self.env_steps % c.train_every == 0 and len(self.buffer) >= c.batch_size

    def update(self) -> dict[str, float]:
        """Runs ``gradient_steps`` gradient steps when an update is due; returns the last step's diagnostics (or {})."""
        if not self.update_due():
            return {}
        diagnostics: dict[str, float] = {}
        for _ in range(self.config.gradient_steps):
            diagnostics = self._gradient_step()
        return diagnostics

    def _tensors(self, batch: Batch) -> dict[str, torch.Tensor]:
        t = {name: torch.from_numpy(getattr(batch, name)).to(self.device) for name in Transition._fields}
        for name in ("obs", "next_obs", "action"):
            t[name] = t[name].transpose(0, 1)  # agent-major: [n_agents, batch, dim]
        t["weights"] = torch.from_numpy(batch.weights).to(self.device)
        return t

    def _flat(self, agent_actions: torch.Tensor) -> torch.Tensor:
        """Joint action ``[batch, n_agents * act_dim]`` from agent-major ``[n_agents, batch, act_dim]``."""
        return agent_actions.transpose(0, 1).reshape(agent_actions.shape[1], -1)

    def _member_actions(self, agent_actions: torch.Tensor) -> torch.Tensor:
        """What each critic member sees of the actions: its own ``a_i``, or (centralized) the joint action of all agents."""
        if not self.centralized_critic:
            return agent_actions
        return self._flat(agent_actions)[None].expand(self.dims.n_agents, -1, -1)

    def _actor_loss_actions(self, policy_action: torch.Tensor, replay_action: torch.Tensor) -> torch.Tensor:
        """Critic actions for the actor loss: member i sees mu_i(o_i) in its own slots and, when centralized,
        the other agents' actions from the replay batch (MADDPG) or from their current policies, without gradient."""
        if not self.centralized_critic:
            return policy_action
        others = self._flat(policy_action).detach() if self.config.actor_others == "current" else self._flat(replay_action)
        return torch.where(self.own_slots, self._flat(policy_action)[None], others[None])

    def _critic_input(self, obs: torch.Tensor, state: torch.Tensor, member_actions: torch.Tensor) -> torch.Tensor:
        """Critic inputs ``[n_agents, batch, in]``: ``(obs_i, a_i)``, or ``(state, joint action)`` when centralized."""
        if not self.centralized_critic:
            return torch.cat([obs, member_actions], dim=-1)
        return torch.cat([state.expand(self.dims.n_agents, -1, -1), member_actions], dim=-1)

    def _gradient_step(self) -> dict[str, float]:
        c = self.config
        beta = linear_schedule(c.per_beta_start, 1.0, c.per_beta_steps, self.env_steps)
        if self.priority:
            batch = self.buffer.sample(c.batch_size, self.rng, beta)
        else:
            batch = self.buffer.sample(c.batch_size, self.rng)
        t = self._tensors(batch)

        with torch.no_grad():
            next_action = self.actor_target(t["next_obs"])
            q_next = self.critic_target(self._critic_input(t["next_obs"], t["next_state"], self._member_actions(next_action)))[
                ..., 0
            ]
            target = t["reward"] + c.gamma * (1.0 - t["terminated"]) * q_next  # [n_agents, batch]
        q = self.critic(self._critic_input(t["obs"], t["state"], self._member_actions(t["action"])))[..., 0]
        td = target - q
        critic_loss = (t["weights"] * td.pow(2)).mean(dim=1).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        critic_norm, critic_clipped = clip_grad_norm_per_member(list(self.critic.parameters()), c.grad_clip_norm)
        self.critic_opt.step()

        policy_action = self.actor(t["obs"])
        member_actions = self._actor_loss_actions(policy_action, t["action"])
        actor_loss = -self.critic(self._critic_input(t["obs"], t["state"], member_actions))[..., 0].mean(dim=1).sum()
        actor_params = list(self.actor.parameters())
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward(inputs=actor_params)
        actor_norm, actor_clipped = clip_grad_norm_per_member(actor_params, c.grad_clip_norm)
        self.actor_opt.step()

        polyak_update(self.actor_target, self.actor, c.tau)
        polyak_update(self.critic_target, self.critic, c.tau)

        losses = {"critic_loss": critic_loss / self.dims.n_agents, "actor_loss": actor_loss / self.dims.n_agents}
        if self.priority == "td":
            scores = td.detach().abs().mean(dim=0)
            self.buffer.update_priorities(batch.indices, scores.cpu().numpy())
        elif self.priority == "curiosity":
            residuals = self.forward_model.residuals(t["state"], self._flat(t["action"]), t["next_state"])
            forward_loss = residuals.mean()
            self.forward_opt.zero_grad(set_to_none=True)
            forward_loss.backward()
            self.forward_opt.step()
            losses["forward_loss"] = forward_loss
            self.buffer.update_priorities(batch.indices, residuals.detach().cpu().numpy())
        self.updates += 1

        losses.update(
            q_mean=q.detach().mean(),
            critic_grad_norm=critic_norm.mean(),
            critic_clipped=critic_clipped.float().mean(),
            actor_grad_norm=actor_norm.mean(),
            actor_clipped=actor_clipped.float().mean(),
        )
        if self.priority:  # Kish's effective sample size of the batch's importance weights, as a share of the batch
            w = t["weights"]
            losses["per_ess"] = w.sum().square() / (w.numel() * w.square().sum())
        values = dict(zip(losses, torch.stack([v.detach().reshape(()).to(torch.float32) for v in losses.values()]).tolist()))
        bad = [name for name, value in values.items() if not np.isfinite(value)]
        if bad:
            raise DivergenceError(f"update {self.updates} (env step {self.env_steps}): {bad[0]} = {values[bad[0]]}")
        if self.updates % c.divergence_check_every == 0:
            self.check_finite()
        values["noise_sigma"] = self.noise_sigma()
        if self.priority:
            values["per_beta"] = beta
        return values

    def check_finite(self) -> None:
        """Raises :class:`DivergenceError` naming the first network parameter that holds NaN or inf."""
        for owner, module in self._modules().items():
            for name, p in module.named_parameters():
                if not torch.isfinite(p).all():
                    raise DivergenceError(
                        f"update {self.updates} (env step {self.env_steps}): parameter {owner}.{name} is not finite"
                    )

    # -------------------------------------------------------------------------------- saving / loading
    def _modules(self) -> dict[str, torch.nn.Module]:
        modules = {
            "actor": self.actor,
            "critic": self.critic,
            "actor_target": self.actor_target,
            "critic_target": self.critic_target,
        }
        if self.forward_model is not None:
            modules["forward_model"] = self.forward_model
        return modules

    def _optimizers(self) -> dict[str, torch.optim.Optimizer]:
        optimizers = {"actor_opt": self.actor_opt, "critic_opt": self.critic_opt}
        if self.forward_model is not None:
            optimizers["forward_opt"] = self.forward_opt
        return optimizers

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume bit for bit: networks, optimizers, replay, RNG and counters."""
        state: dict[str, Any] = {name: m.state_dict() for name, m in {**self._modules(), **self._optimizers()}.items()}
        if self.forward_model is not None:
            state["forward_stats"] = self.forward_model.extra_state_dict()
        state.update(
            buffer=self.buffer.state_dict(), rng=self.rng.bit_generator.state, env_steps=self.env_steps, updates=self.updates
        )
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name, m in {**self._modules(), **self._optimizers()}.items():
            m.load_state_dict(state[name])
        if self.forward_model is not None:
            self.forward_model.load_extra_state_dict(state["forward_stats"])
        self.buffer.load_state_dict(state["buffer"])
        self.rng.bit_generator.state = state["rng"]
        self.env_steps, self.updates = state["env_steps"], state["updates"]

    def policy_state_dict(self) -> dict[str, Any]:
        """The actor's weights only: a small checkpoint for evaluation."""
        return {"actor": self.actor.state_dict()}

    def load_policy_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
