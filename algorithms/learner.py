"""The one off-policy core behind DDPG, DDPG-Single, MADDPG and CD-MADDPG.

``n_agents`` actors and ``n_agents`` critics live in stacked networks (one batched matmul per layer).
What tells the variants apart is wiring only (:class:`algorithms.config.Wiring`; the harness's cast names them):

- the critic's input: its own agent's ``(obs_i, a_i)`` (independent learners, and the single agent), or
  the global ``(state, a_1..a_n)`` (centralized critics, MADDPG);
- the replay: uniform, TD-error prioritized, or curiosity prioritized (forward-model residuals, CD-PER).

Shapes: observations are agent-major ``[n_agents, obs_dim]`` and actions ``[n_agents, act_dim]`` in [-1, 1];
a single agent may pass ``[obs_dim]`` and gets ``[act_dim]`` back.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from .buffers import Batch, ObsFromState, PrioritizedReplayBuffer, ReplayBuffer, Transition, linear_schedule
from .config import LearnerConfig, Wiring
from .forward_model import ForwardDynamicsModel
from .networks import StackedMLP, polyak_update, stacked_forward


class DivergenceError(RuntimeError):
    """Training produced NaN or inf; the message names the update and the loss or parameter. ``learner``: which of
    the learners of a stacked step (:func:`gradient_step`) diverged, so that a group can go on without that seed."""

    def __init__(self, message: str, learner: int = 0) -> None:
        super().__init__(message)
        self.learner = learner


@dataclass(frozen=True)
class Dims:
    """Sizes a learner is built for: agents, each agent's observation and action, and the global state."""

    n_agents: int
    obs_dim: int
    state_dim: int
    act_dim: int


def clip_grad_norm_per_member(parameters: list[torch.nn.Parameter], max_norm: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Clips each member's gradient norm separately (leading axis of stacked parameters), so agents stay independent
    (``max_norm`` 0: no clipping). Returns each member's pre-clip norm and whether it was clipped (diagnostics: how
    often the clip sets the step)."""
    grads = [p.grad for p in parameters if p.grad is not None]
    squared = sum(g.pow(2).flatten(1).sum(dim=1) for g in grads)
    norm = squared.sqrt()
    if max_norm == 0:  # clipping off: the norms are still reported
        return norm, torch.zeros_like(norm, dtype=torch.bool)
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
        if config.actor_output_init > 0:  # rescale PyTorch's draw: the generator's stream, and so the critic, stay as they are
            last = self.actor.layers[-1]
            with torch.no_grad():
                factor = config.actor_output_init * math.sqrt(last.weight.shape[1])
                last.weight.mul_(factor)
                last.bias.mul_(factor)
        self.critic = StackedMLP(n, critic_in, h, 1, None, generator).to(self.device)
        self.actor_target, self.critic_target = copy.deepcopy(self.actor), copy.deepcopy(self.critic)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.critic_lr)
        self.forward_model: ForwardDynamicsModel | None = None
        if priority == "curiosity":
            self.forward_model = ForwardDynamicsModel(
                dims.state_dim,
                n * dims.act_dim,
                config.forward_hidden_sizes,
                generator,
                config.forward_normalization == "running",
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
        return act_together([self], [obs], explore)[0]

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
        return update_together([self])[0]

    def _tensors(self, batch: Batch) -> dict[str, torch.Tensor]:
        t = {name: torch.from_numpy(getattr(batch, name)).to(self.device) for name in Transition._fields}
        for name in ("obs", "next_obs", "action"):
            t[name] = t[name].transpose(0, 1)  # agent-major: [n_agents, batch, dim]
        t["weights"] = torch.from_numpy(batch.weights).to(self.device)
        return t

    def _finish_step(self, losses: dict[str, torch.Tensor], beta: float) -> dict[str, float]:
        """Counts a gradient step, turns its diagnostics into floats and checks them (and, now and then, every
        parameter) for NaN and inf."""
        c = self.config
        self.updates += 1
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


def make_learner(
    wiring: Wiring, dims: Dims, config: LearnerConfig, seed: int, obs_from_state: ObsFromState | None = None
) -> OffPolicyLearner:
    """The core wired as ``wiring`` says, for the given sizes (``obs_from_state``: see :class:`ReplayBuffer`)."""
    if not wiring.multi_agent and dims.n_agents != 1:
        raise ValueError(f"a single-agent wiring needs dims.n_agents 1, got {dims.n_agents}")
    return OffPolicyLearner(dims, config, seed, wiring.centralized_critic, wiring.priority, obs_from_state)


class _Wiring:
    """How the critics of K seeds' learners (stacked seed-major: member ``k * n + i`` is agent ``i`` of seed ``k``)
    see observations and actions. Joint actions are formed seed by seed with the formula (and so the memory layout)
    one learner alone uses, and with K = 1 every tensor is the one it computes alone."""

    def __init__(self, learners: list[OffPolicyLearner]) -> None:
        first = learners[0]
        self.k, self.n, self.centralized = len(learners), first.dims.n_agents, first.centralized_critic
        self.own_slots = first.own_slots
        self.others_current = first.config.actor_others == "current"

    def seeds(self, stacked: torch.Tensor | list[torch.Tensor]) -> list[torch.Tensor]:
        """Each seed's block ``[n, batch, ...]`` of a member-stacked tensor (or the blocks themselves)."""
        return stacked if isinstance(stacked, list) else list(stacked.split(self.n))

    def per_member(self, per_seed: torch.Tensor) -> torch.Tensor:
        """``[K, batch, ...]`` (one row per seed) -> ``[K * n, batch, ...]`` (one row per member)."""
        return per_seed.repeat_interleave(self.n, dim=0)

    @staticmethod
    def joint(agent_actions: torch.Tensor) -> torch.Tensor:
        """One seed's joint action ``[batch, n * act_dim]`` from its agent-major ``[n, batch, act_dim]``."""
        return agent_actions.transpose(0, 1).reshape(agent_actions.shape[1], -1)

    def member_actions(self, agent_actions: torch.Tensor | list[torch.Tensor]) -> torch.Tensor:
        """What each critic member sees of the actions: its own ``a_i``, or (centralized) its seed's joint action."""
        if not self.centralized:
            return _stack(self.seeds(agent_actions)) if isinstance(agent_actions, list) else agent_actions
        return _stack([self.joint(a)[None].expand(self.n, -1, -1) for a in self.seeds(agent_actions)])

    def actor_loss_actions(self, policy_action: torch.Tensor | list[torch.Tensor], replay_action: torch.Tensor) -> torch.Tensor:
        """Critic actions for the actor loss: member i sees mu_i(o_i) in its own slots and, when centralized, the other
        agents' actions from the replay batch (MADDPG) or from their current policies, without gradient."""
        if not self.centralized:
            return self.member_actions(policy_action)
        blocks = []
        for policy, replay in zip(self.seeds(policy_action), self.seeds(replay_action)):
            others = self.joint(policy).detach() if self.others_current else self.joint(replay)
            blocks.append(torch.where(self.own_slots, self.joint(policy)[None], others[None]))
        return _stack(blocks)

    def critic_input(self, obs: torch.Tensor, state: torch.Tensor, member_actions: torch.Tensor) -> torch.Tensor:
        """Critic inputs ``[K * n, batch, in]``: ``(obs_i, a_i)``, or ``(state, joint action)`` when centralized."""
        if not self.centralized:
            return torch.cat([obs, member_actions], dim=-1)
        states = [state] if self.k == 1 else list(state)
        return torch.cat([_stack([s.expand(self.n, -1, -1) for s in states]), member_actions], dim=-1)


def act_together(learners: list[OffPolicyLearner], observations: list[np.ndarray], explore: bool) -> list[np.ndarray]:
    """Each learner's :meth:`~OffPolicyLearner.act` on its observation, with one stacked actor forward for all of them
    (each draws its warm-up actions and noise from its own generator, so a seed acts as alone)."""
    agent_obs = []
    for learner, obs in zip(learners, observations):
        obs = np.asarray(obs, np.float32)
        agent_obs.append(obs[None] if obs.ndim == 1 else obs)
        if agent_obs[-1].shape != (learner.dims.n_agents, learner.dims.obs_dim):
            raise ValueError(f"observation shape {obs.shape} does not match {learner.dims}")
    warming = [explore and learner.env_steps < learner.config.warmup_steps for learner in learners]
    policy = [i for i, warm in enumerate(warming) if not warm]
    greedy = {}
    if policy:
        x = np.concatenate([agent_obs[i][:, None, :] for i in policy]) if len(policy) > 1 else agent_obs[policy[0]][:, None, :]
        with torch.inference_mode():
            out = stacked_forward([learners[i].actor for i in policy], torch.from_numpy(x).to(learners[0].device))
        greedy = dict(zip(policy, out.cpu().numpy()[:, 0, :].reshape(len(policy), learners[0].dims.n_agents, -1)))
    actions = []
    for i, (learner, obs) in enumerate(zip(learners, observations)):
        shape = (learner.dims.n_agents, learner.dims.act_dim)
        if warming[i]:
            action = learner.rng.uniform(-1.0, 1.0, shape).astype(np.float32)
        else:
            action = greedy[i]
            if explore:
                noisy = action + learner.rng.normal(0.0, learner.noise_sigma(), action.shape)
                action = np.minimum(np.maximum(noisy, -1.0), 1.0).astype(np.float32)
        actions.append(action[0] if np.ndim(obs) == 1 else action)
    return actions


def _stack(values: list[torch.Tensor]) -> torch.Tensor:
    return values[0] if len(values) == 1 else torch.cat(values)


def update_together(learners: list[OffPolicyLearner]) -> list[dict[str, float]]:
    """Each learner's :meth:`~OffPolicyLearner.update`, with their gradient steps stacked (:func:`gradient_step`):
    the schedule is the learners' own, and learners with equal env steps fall due together. Returns each learner's
    last step's diagnostics (or {} each when no update is due)."""
    if len({learner.env_steps for learner in learners}) > 1:
        raise ValueError("stacked learners update together only at equal env steps")
    diagnostics: list[dict[str, float]] = [{} for _ in learners]
    if not learners[0].update_due():
        return diagnostics
    for _ in range(learners[0].config.gradient_steps):
        diagnostics = gradient_step(learners)
    return diagnostics


def gradient_step(learners: list[OffPolicyLearner]) -> list[dict[str, float]]:
    """One gradient step of each of K learners that differ only in their seed (same dims, config and wiring), with
    their networks run as one stack (:func:`stacked_forward`) and everything else - replay sampling, optimizers,
    gradient clipping, target averaging, priorities - per learner, exactly as alone: a seed's step is bit for bit
    the one it takes alone (tests/test_group.py). Returns each learner's diagnostics."""
    first = learners[0]
    c, k, n = first.config, len(learners), first.dims.n_agents
    wiring = _Wiring(learners)
    betas = [linear_schedule(c.per_beta_start, 1.0, c.per_beta_steps, learner.env_steps) for learner in learners]
    batches = [
        learner.buffer.sample(c.batch_size, learner.rng, beta)
        if learner.priority
        else learner.buffer.sample(c.batch_size, learner.rng)
        for learner, beta in zip(learners, betas)
    ]
    each = [learner._tensors(batch) for learner, batch in zip(learners, batches)]
    member_fields = ("obs", "next_obs", "action")  # [n, batch, dim] per seed -> [K * n, batch, dim]
    # the other fields per seed -> [K, batch, ...] (K = 1: as they are)
    t = {
        name: _stack([e[name] for e in each]) if name in member_fields or k == 1 else torch.stack([e[name] for e in each])
        for name in each[0]
    }
    per_member = (lambda x: x) if k == 1 else wiring.per_member

    actors, critics = [lr.actor for lr in learners], [lr.critic for lr in learners]
    with torch.no_grad():
        next_action = stacked_forward([lr.actor_target for lr in learners], t["next_obs"])
        next_input = wiring.critic_input(t["next_obs"], t["next_state"], wiring.member_actions(next_action))
        q_next = stacked_forward([lr.critic_target for lr in learners], next_input)[..., 0]
        target = per_member(t["reward"]) + c.gamma * (1.0 - per_member(t["terminated"])) * q_next  # [K * n, batch]
    q = stacked_forward(critics, wiring.critic_input(t["obs"], t["state"], wiring.member_actions(t["action"])))[..., 0]
    td = target - q
    member_critic_loss = (per_member(t["weights"]) * td.pow(2)).mean(dim=1)
    for learner in learners:
        learner.critic_opt.zero_grad(set_to_none=True)
    member_critic_loss.sum().backward()
    critic_clip = [clip_grad_norm_per_member(list(lr.critic.parameters()), c.grad_clip_norm) for lr in learners]
    for learner in learners:
        learner.critic_opt.step()

    if c.action_l2 > 0:
        policy_action, pre_tanh = stacked_forward(actors, t["obs"], split_output=wiring.centralized, pre_activation=True)
    else:
        policy_action = stacked_forward(actors, t["obs"], split_output=wiring.centralized)
    member_actions = wiring.actor_loss_actions(policy_action, t["action"])
    member_actor_loss = -stacked_forward(critics, wiring.critic_input(t["obs"], t["state"], member_actions))[..., 0].mean(dim=1)
    if c.action_l2 > 0:  # the penalty on saturated actions, per member
        pre = _stack(pre_tanh) if isinstance(pre_tanh, list) else pre_tanh
        member_actor_loss = member_actor_loss + c.action_l2 * pre.pow(2).mean(dim=(1, 2))
    actor_params = [p for lr in learners for p in lr.actor.parameters()]
    for learner in learners:
        learner.actor_opt.zero_grad(set_to_none=True)
    member_actor_loss.sum().backward(inputs=actor_params)
    actor_clip = [clip_grad_norm_per_member(list(lr.actor.parameters()), c.grad_clip_norm) for lr in learners]
    for learner in learners:
        learner.actor_opt.step()
        polyak_update(learner.actor_target, learner.actor, c.tau)
        polyak_update(learner.critic_target, learner.critic, c.tau)

    forward_losses = _forward_model_step(learners, t, wiring) if first.priority == "curiosity" else None
    results = []
    for i, (learner, batch) in enumerate(zip(learners, batches)):
        members = slice(i * n, (i + 1) * n)
        losses = {
            "critic_loss": member_critic_loss[members].sum() / n,
            "actor_loss": member_actor_loss[members].sum() / n,
        }
        if learner.priority == "td":
            learner.buffer.update_priorities(batch.indices, td[members].detach().abs().mean(dim=0).cpu().numpy())
        elif learner.priority == "curiosity":
            residuals, forward_loss = forward_losses[i]
            losses["forward_loss"] = forward_loss
            learner.buffer.update_priorities(batch.indices, residuals.detach().cpu().numpy())
        (critic_norm, critic_clipped), (actor_norm, actor_clipped) = critic_clip[i], actor_clip[i]
        losses.update(
            q_mean=q[members].detach().mean(),
            critic_grad_norm=critic_norm.mean(),
            critic_clipped=critic_clipped.float().mean(),
            actor_grad_norm=actor_norm.mean(),
            actor_clipped=actor_clipped.float().mean(),
        )
        if learner.priority:  # Kish's effective sample size of the batch's importance weights, as a share of the batch
            w = each[i]["weights"]
            losses["per_ess"] = w.sum().square() / (w.numel() * w.square().sum())
        try:
            results.append(learner._finish_step(losses, betas[i]))
        except DivergenceError as error:
            error.learner = i
            raise
    return results


def _forward_model_step(learners: list[OffPolicyLearner], t: dict[str, torch.Tensor], wiring: _Wiring) -> list:
    """One step of each seed's forward model on its batch (one stack of K models); each seed's residuals ``[batch]``
    and loss, before the step, as alone."""
    k = len(learners)
    states = [t["state"]] if k == 1 else list(t["state"])
    next_states = [t["next_state"]] if k == 1 else list(t["next_state"])
    flat = [wiring.joint(a) for a in wiring.seeds(t["action"])]
    models = [learner.forward_model for learner in learners]
    inputs = [m.standardized_input(s, a) for m, s, a in zip(models, states, flat)]
    predicted = stacked_forward([m.net for m in models], torch.stack(inputs))
    residuals = [
        (p - m.standardized_target(s, s_next)).pow(2).mean(dim=-1)
        for m, p, s, s_next in zip(models, predicted, states, next_states)
    ]
    losses = [r.mean() for r in residuals]
    for learner in learners:
        learner.forward_opt.zero_grad(set_to_none=True)
    _stack([loss[None] for loss in losses]).sum().backward()
    for learner in learners:
        learner.forward_opt.step()
    return list(zip(residuals, losses))
