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
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from . import step
from .buffers import Batch, ObsFromState, PrioritizedReplayBuffer, ReplayBuffer, Transition, linear_schedule
from .config import LearnerConfig, Wiring
from .forward_model import ForwardDynamicsModel
from .networks import StackedMLP, stacked_forward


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

    @functools.cached_property
    def spec(self) -> step.StepSpec:
        """The constants of this learner's gradient step (:mod:`algorithms.step`)."""
        c = self.config
        return step.StepSpec(
            n_agents=self.dims.n_agents,
            act_dim=self.dims.act_dim,
            centralized=self.centralized_critic,
            others_current=c.actor_others == "current",
            priority=self.priority,
            gamma=c.gamma,
            tau=c.tau,
            grad_clip_norm=c.grad_clip_norm,
            action_l2=c.action_l2,
            actor_lr=c.actor_lr,
            critic_lr=c.critic_lr,
            forward_lr=c.forward_lr,
            forward_normalize=self.forward_model is not None and self.forward_model.normalize,
        )

    def _gradient_step(self) -> tuple[Batch, float, dict[str, torch.Tensor]]:
        """Samples a batch and takes one pure step (:func:`algorithms.step.gradient_step`, eager or compiled as
        ``config.update`` says), then makes its results this learner's networks and optimizer states."""
        c = self.config
        beta = linear_schedule(c.per_beta_start, 1.0, c.per_beta_steps, self.env_steps)
        batch = self.buffer.sample(c.batch_size, self.rng, beta) if self.priority else self.buffer.sample(c.batch_size, self.rng)
        tensors = self._tensors(batch)
        compiled = c.update == "compiled"
        params = self._stepped_parameters
        nets = {name: [p.detach() for p in group] for name, group in params.items()}
        opts = {name: _adam_state(opt, compiled) for name, opt in self._stepped_optimizers().items()}
        new_nets, new_opts, out = (compiled_step(self.spec) if compiled else functools.partial(step.gradient_step, self.spec))(
            nets, opts, tensors
        )
        for name, group in params.items():
            for p, new in zip(group, new_nets[name]):
                p.data = new
        for name, opt in self._stepped_optimizers().items():
            _set_adam_state(opt, new_opts[name])
        return batch, beta, out | {"weights": tensors["weights"]}

    def _tensors(self, batch: Batch) -> dict[str, torch.Tensor]:
        """The batch as the step takes it: agent-major observations and actions, and for CD-PER the forward model's
        running statistics (float32, as its standardization uses them)."""
        t = {name: torch.from_numpy(getattr(batch, name)).to(self.device) for name in Transition._fields}
        for name in ("obs", "next_obs", "action"):
            t[name] = t[name].transpose(0, 1)  # agent-major: [n_agents, batch, dim]
        t["weights"] = torch.from_numpy(batch.weights).to(self.device)
        if self.spec.forward_normalize:
            model, like = self.forward_model, t["state"]
            for name, stats in (("state", model.state_stats), ("delta", model.delta_stats)):
                t[f"{name}_mean"], t[f"{name}_std"] = model._stats(stats, like)
        return t

    def _record(self, batch: Batch, beta: float, out: dict[str, torch.Tensor]) -> dict[str, float]:
        """After a step: the batch's new priorities, then the step's diagnostics as floats, checked for NaN and inf
        (and, now and then, every parameter); counts the step."""
        n = self.dims.n_agents
        losses = {"critic_loss": out["critic_loss"].sum() / n, "actor_loss": out["actor_loss"].sum() / n}
        if self.priority == "td":
            self.buffer.update_priorities(batch.indices, out["td"].detach().abs().mean(dim=0).cpu().numpy())
        elif self.priority == "curiosity":
            losses["forward_loss"] = out["forward_loss"]
            self.buffer.update_priorities(batch.indices, out["residuals"].detach().cpu().numpy())
        losses.update(
            q_mean=out["q"].detach().mean(),
            critic_grad_norm=out["critic_norm"].mean(),
            critic_clipped=out["critic_clipped"].float().mean(),
            actor_grad_norm=out["actor_norm"].mean(),
            actor_clipped=out["actor_clipped"].float().mean(),
        )
        if self.priority:  # Kish's effective sample size of the batch's importance weights, as a share of the batch
            w = out["weights"]
            losses["per_ess"] = w.sum().square() / (w.numel() * w.square().sum())
        return self._finish_step(losses, beta)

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

    def _stepped_modules(self) -> dict[str, torch.nn.Module]:
        """The networks the step updates, by the names :func:`algorithms.step.gradient_step` gives them."""
        modules = self._modules()
        if "forward_model" in modules:
            modules["forward"] = modules.pop("forward_model").net
        return modules

    @functools.cached_property
    def _stepped_parameters(self) -> dict[str, list[torch.nn.Parameter]]:
        """Each stepped network's parameters, listed once: a step replaces their values (``.data``), never the
        parameters themselves (so loading a checkpoint, which copies into them, keeps this list valid)."""
        return {name: list(module.parameters()) for name, module in self._stepped_modules().items()}

    def _stepped_optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """Their optimizers, by the same names."""
        return {name.removesuffix("_opt"): opt for name, opt in self._optimizers().items()}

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


def update_together(learners: list[OffPolicyLearner]) -> list[dict[str, float]]:
    """Each learner's :meth:`~OffPolicyLearner.update`, stepped together: the schedule is the learners' own, and
    learners with equal env steps fall due together. Each seed takes its own gradient step (one pure step each,
    :mod:`algorithms.step`, never one batched across seeds), so a seed's step is bit for bit the one it takes alone
    (tests/test_group.py). Returns each learner's last step's diagnostics (or {} each when no update is due)."""
    if len({learner.env_steps for learner in learners}) > 1:
        raise ValueError("stacked learners update together only at equal env steps")
    diagnostics: list[dict[str, float]] = [{} for _ in learners]
    if not learners[0].update_due():
        return diagnostics
    for _ in range(learners[0].config.gradient_steps):
        diagnostics = step_together(learners)
    return diagnostics


def step_together(learners: list[OffPolicyLearner]) -> list[dict[str, float]]:
    """One gradient step of each learner, whatever the schedule (each its own pure step; every seed steps before
    any is checked, so a seed that diverges leaves its group-mates where they would be alone). Returns each
    learner's diagnostics; a :class:`DivergenceError` names the learner that diverged."""
    stepped = [learner._gradient_step() for learner in learners]
    diagnostics = []
    for i, (learner, done) in enumerate(zip(learners, stepped)):
        try:
            diagnostics.append(learner._record(*done))
        except DivergenceError as error:
            error.learner = i
            raise
    return diagnostics


def _adam_state(opt: torch.optim.Optimizer, compiled: bool) -> step.AdamState:
    """An optimizer's moments and step count as the pure step takes them, created as ``torch.optim.Adam`` creates
    them at its first step (zeros, and a float32 step count of 0)."""
    params = opt.param_groups[0]["params"]
    for p in params:
        if not opt.state[p]:
            opt.state[p] = {
                "step": torch.tensor(0.0),
                "exp_avg": torch.zeros_like(p, memory_format=torch.preserve_format),
                "exp_avg_sq": torch.zeros_like(p, memory_format=torch.preserve_format),
            }
    states = [opt.state[p] for p in params]
    count = states[0]["step"]
    return step.AdamState(
        [s["exp_avg"] for s in states], [s["exp_avg_sq"] for s in states], count.clone() if compiled else int(count.item())
    )


def _set_adam_state(opt: torch.optim.Optimizer, new: step.AdamState) -> None:
    """Makes a step's moments and count the optimizer's (its state_dict, and so a checkpoint, as torch writes it)."""
    count = new.step if isinstance(new.step, torch.Tensor) else torch.tensor(float(new.step))
    for p, exp_avg, exp_avg_sq in zip(opt.param_groups[0]["params"], new.exp_avg, new.exp_avg_sq):
        opt.state[p] = {"step": count.clone(), "exp_avg": exp_avg, "exp_avg_sq": exp_avg_sq}


_COMPILED: dict[step.StepSpec, Any] = {}


def compiled_step(spec: step.StepSpec) -> Any:
    """:func:`algorithms.step.gradient_step` for ``spec`` under ``torch.compile`` (one graph, no graph breaks, fixed
    shapes), compiled once per spec and process; every seed of a stack calls it on its own tensors."""
    if spec not in _COMPILED:
        _COMPILED[spec] = torch.compile(functools.partial(step.gradient_step, spec), fullgraph=True, dynamic=False)
    return _COMPILED[spec]
