"""One gradient step of the off-policy core as a pure function of tensors: critic, actor, targets and (for CD-PER)
the forward model, with Adam, per-member gradient clipping and Polyak averaging written out, for one seed.

The same function runs two ways (``learner.update``): eagerly (``reference``), where it computes today's bits, op
for op as ``torch.optim.Adam``'s single-tensor loop and ``.backward()`` did; or under ``torch.compile``
(``compiled``), where it is one graph per learner shape and process. It reads nothing but its arguments and
changes none of them: sampling, the sum-tree, importance weights, the forward model's running statistics and the
finite checks stay outside, so that a compiled seed in a stack computes exactly what it computes alone.

Shapes (one seed): ``obs``/``next_obs`` ``[n, B, obs_dim]``, ``action`` ``[n, B, act_dim]``, ``state``/
``next_state`` ``[B, state_dim]``, ``reward``/``terminated``/``weights`` ``[B]``. A network is a list of tensors
``[w0, b0, w1, b1, ...]`` with weights ``[members, in, out]`` and biases ``[members, 1, out]``
(:class:`algorithms.networks.StackedMLP`'s parameters, in its order).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import torch

Net = list[torch.Tensor]
BETAS, EPS = (0.9, 0.999), 1e-8
"""torch.optim.Adam's defaults, which every learner uses."""


@dataclass(frozen=True)
class StepSpec:
    """Everything constant in a learner's step: its wiring and settings (one compiled graph per spec and shape)."""

    n_agents: int
    act_dim: int
    centralized: bool
    others_current: bool
    priority: str | None
    gamma: float
    tau: float
    grad_clip_norm: float
    action_l2: float
    actor_lr: float
    critic_lr: float
    forward_lr: float
    forward_normalize: bool


class AdamState(NamedTuple):
    """One network's Adam moments (one tensor per parameter) and its step count: a Python int when run eagerly (as
    ``torch.optim.Adam`` computes its bias corrections in Python floats), a 0-dim tensor when compiled (a number
    would recompile every step)."""

    exp_avg: Net
    exp_avg_sq: Net
    step: int | torch.Tensor


def mlp(net: Net, x: torch.Tensor, tanh: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """A stacked MLP's output and its last layer's output before the activation (``baddbmm`` per layer, ReLU
    between, optional ``tanh`` on the output), as :class:`~algorithms.networks.StackedMLP` computes them."""
    last = len(net) // 2 - 1
    for i in range(last + 1):
        x = torch.baddbmm(net[2 * i + 1], x, net[2 * i])
        if i < last:
            x = torch.relu(x)
    return (torch.tanh(x) if tanh else x), x


def joint(agent_actions: torch.Tensor) -> torch.Tensor:
    """The joint action ``[B, n * act_dim]`` from agent-major ``[n, B, act_dim]``."""
    return agent_actions.transpose(0, 1).reshape(agent_actions.shape[1], -1)


def critic_input(spec: StepSpec, obs: torch.Tensor, state: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """Each critic member's input ``[n, B, in]``: ``(obs_i, a_i)``, or, centralized, ``(state, joint action)``;
    ``actions`` is what the members see of the actions (:func:`member_actions`)."""
    if not spec.centralized:
        return torch.cat([obs, actions], dim=-1)
    return torch.cat([state.expand(spec.n_agents, -1, -1), actions], dim=-1)


def member_actions(spec: StepSpec, agent_actions: torch.Tensor) -> torch.Tensor:
    """What each critic member sees of the actions: its own ``a_i``, or (centralized) the joint action."""
    if not spec.centralized:
        return agent_actions
    return joint(agent_actions)[None].expand(spec.n_agents, -1, -1)


def actor_loss_actions(spec: StepSpec, policy_action: torch.Tensor, replay_action: torch.Tensor) -> torch.Tensor:
    """What each critic member sees in the actor loss: mu_i(o_i) in its own slots and, when centralized, the other
    agents' actions from the replay batch (MADDPG) or from their current policies, without gradient."""
    if not spec.centralized:
        return policy_action
    others = joint(policy_action).detach() if spec.others_current else joint(replay_action)
    return torch.where(own_slots(spec), joint(policy_action)[None], others[None])


def own_slots(spec: StepSpec) -> torch.Tensor:
    """``[n, 1, n * act_dim]``: True where member i's own action sits in the joint action."""
    slots = torch.zeros(spec.n_agents, 1, spec.n_agents * spec.act_dim, dtype=torch.bool)
    for i in range(spec.n_agents):
        slots[i, 0, i * spec.act_dim : (i + 1) * spec.act_dim] = True
    return slots


def clip_per_member(grads: Net, max_norm: float) -> tuple[Net, torch.Tensor, torch.Tensor]:
    """Each member's gradient clipped to ``max_norm`` (leading axis; 0: no clipping), its pre-clip norm and whether
    it was clipped, so that agents stay independent."""
    squared = sum(g.pow(2).flatten(1).sum(dim=1) for g in grads)
    norm = squared.sqrt()
    if max_norm == 0:
        return grads, norm, torch.zeros_like(norm, dtype=torch.bool)
    scale = (max_norm / (norm + 1e-6)).clamp(max=1.0)
    return [g * scale.view(-1, *([1] * (g.dim() - 1))) for g in grads], norm, scale < 1.0


def adam(params: Net, grads: Net, state: AdamState, lr: float) -> tuple[Net, AdamState]:
    """One Adam step of every parameter, as ``torch.optim.Adam``'s single-tensor loop computes it (with a tensor step
    count, as its capturable form does)."""
    beta1, beta2 = BETAS
    step = state.step + 1
    new_params, exp_avgs, exp_avg_sqs = [], [], []
    for param, grad, exp_avg, exp_avg_sq in zip(params, grads, state.exp_avg, state.exp_avg_sq):
        exp_avg = torch.lerp(exp_avg, grad, 1 - beta1)
        exp_avg_sq = torch.addcmul(exp_avg_sq * beta2, grad, grad, value=1 - beta2)
        if isinstance(step, torch.Tensor):
            step_size_neg = -(lr / (1 - beta1**step))
            denom = exp_avg_sq.sqrt() / ((1 - beta2**step).sqrt() * step_size_neg) + EPS / step_size_neg
            param = torch.addcdiv(param, exp_avg, denom)
        else:
            step_size = lr / (1 - beta1**step)
            denom = exp_avg_sq.sqrt() / (1 - beta2**step) ** 0.5 + EPS
            param = torch.addcdiv(param, exp_avg, denom, value=-step_size)
        new_params.append(param)
        exp_avgs.append(exp_avg)
        exp_avg_sqs.append(exp_avg_sq)
    return new_params, AdamState(exp_avgs, exp_avg_sqs, step)


def polyak(target: Net, source: Net, tau: float) -> Net:
    """``target <- (1 - tau) target + tau source``, parameter by parameter."""
    return [torch.lerp(t, s, tau) for t, s in zip(target, source)]


def grad_and_value(loss: object, net: Net) -> tuple[Net, tuple[torch.Tensor, object]]:
    """The gradient of ``loss(net) -> (value, aux)`` with respect to ``net``, and ``(value, aux)``: under
    ``torch.compile`` through ``torch.func`` (a transform the compiler traces into the graph), eagerly through
    ``torch.autograd.grad`` on leaf copies, the engine ``.backward()`` uses (``torch.func``'s per-op wrapping costs
    eager code two to three times its time). Both compute the same gradients; eagerly they are today's bits."""
    if torch.compiler.is_compiling():
        return torch.func.grad_and_value(loss, has_aux=True)(net)
    leaves = [p.detach().requires_grad_(True) for p in net]
    value, aux = loss(leaves)
    grads = torch.autograd.grad(value, leaves)
    return list(grads), (value.detach(), _detached(aux))


def _detached(values: object) -> object:
    """``values`` (a tensor or a tuple of them) without their autograd history."""
    return tuple(v.detach() for v in values) if isinstance(values, tuple) else values.detach()


def gradient_step(
    spec: StepSpec, nets: dict[str, Net], opts: dict[str, AdamState], batch: dict[str, torch.Tensor]
) -> tuple[dict[str, Net], dict[str, AdamState], dict[str, torch.Tensor]]:
    """One step: the critics on the TD target of the target networks, the actors through the updated critics, the
    targets averaged, then (CD-PER) the forward model. ``nets``: ``actor``, ``critic``, ``actor_target``,
    ``critic_target`` (and ``forward``); ``opts``: ``actor``, ``critic`` (and ``forward``); ``batch``: the sampled
    tensors (and, for CD-PER, ``state_mean``, ``state_std``, ``delta_mean``, ``delta_std`` of the running
    statistics). Returns the new networks and optimizer states, and what the learner records and prioritizes by:
    ``critic_loss``/``actor_loss`` per member, ``q``, ``td``, the gradient norms and clip flags, and (CD-PER) the
    ``residuals`` and ``forward_loss``."""
    obs, next_obs, action, state = batch["obs"], batch["next_obs"], batch["action"], batch["state"]
    with torch.no_grad():
        next_action, _ = mlp(nets["actor_target"], next_obs, tanh=True)
        next_input = critic_input(spec, next_obs, batch["next_state"], member_actions(spec, next_action))
        q_next = mlp(nets["critic_target"], next_input, tanh=False)[0][..., 0]
        target = batch["reward"] + spec.gamma * (1.0 - batch["terminated"]) * q_next

    def critic_loss(critic: Net) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor, torch.Tensor]]:
        q = mlp(critic, critic_input(spec, obs, state, member_actions(spec, action)), tanh=False)[0][..., 0]
        td = target - q
        per_member = (batch["weights"] * td.pow(2)).mean(dim=1)
        return per_member.sum(), (per_member, q, td)

    critic_grads, (_, (member_critic_loss, q, td)) = grad_and_value(critic_loss, nets["critic"])
    critic_grads, critic_norm, critic_clipped = clip_per_member(critic_grads, spec.grad_clip_norm)
    critic, critic_opt = adam(nets["critic"], critic_grads, opts["critic"], spec.critic_lr)

    def actor_loss(actor: Net) -> tuple[torch.Tensor, torch.Tensor]:
        policy_action, pre_tanh = mlp(actor, obs, tanh=True)
        actions = actor_loss_actions(spec, policy_action, action)
        per_member = -mlp(critic, critic_input(spec, obs, state, actions), tanh=False)[0][..., 0].mean(dim=1)
        if spec.action_l2 > 0:  # the penalty on saturated actions, per member
            per_member = per_member + spec.action_l2 * pre_tanh.pow(2).mean(dim=(1, 2))
        return per_member.sum(), per_member

    actor_grads, (_, member_actor_loss) = grad_and_value(actor_loss, nets["actor"])
    actor_grads, actor_norm, actor_clipped = clip_per_member(actor_grads, spec.grad_clip_norm)
    actor, actor_opt = adam(nets["actor"], actor_grads, opts["actor"], spec.actor_lr)
    new_nets = {
        "actor": actor,
        "critic": critic,
        "actor_target": polyak(nets["actor_target"], actor, spec.tau),
        "critic_target": polyak(nets["critic_target"], critic, spec.tau),
    }
    new_opts = {"actor": actor_opt, "critic": critic_opt}
    out = {
        "critic_loss": member_critic_loss,
        "actor_loss": member_actor_loss,
        "q": q,
        "td": td,
        "critic_norm": critic_norm,
        "critic_clipped": critic_clipped,
        "actor_norm": actor_norm,
        "actor_clipped": actor_clipped,
    }
    if spec.priority == "curiosity":
        new_nets["forward"], new_opts["forward"], out["residuals"], out["forward_loss"] = _forward_model_step(
            spec, nets["forward"], opts["forward"], batch
        )
    return new_nets, new_opts, out


def _forward_model_step(
    spec: StepSpec, net: Net, opt: AdamState, batch: dict[str, torch.Tensor]
) -> tuple[Net, AdamState, torch.Tensor, torch.Tensor]:
    """One step of the forward model f(s, a) -> s' - s on the batch (standardized by the running statistics passed
    in, or raw); the per-sample residuals (the next priorities) and the loss, both from before the step."""
    state, next_state, flat = batch["state"], batch["next_state"], joint(batch["action"])
    if spec.forward_normalize:
        inputs = torch.cat([(state - batch["state_mean"]) / batch["state_std"], flat], dim=-1)
        targets = (next_state - state - batch["delta_mean"]) / batch["delta_std"]
    else:
        inputs, targets = torch.cat([state, flat], dim=-1), next_state - state

    def loss(model: Net) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        predicted = mlp(model, inputs[None], tanh=False)[0][0]
        residuals = (predicted - targets).pow(2).mean(dim=-1)
        mean = residuals.mean()
        return mean[None].sum(), (residuals, mean)

    grads, (_, (residuals, mean)) = grad_and_value(loss, net)
    new_net, new_opt = adam(net, grads, opt, spec.forward_lr)
    return new_net, new_opt, residuals, mean
