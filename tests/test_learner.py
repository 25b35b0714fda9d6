"""The learner core: critic wiring, target updates, priorities, determinism, save/load and divergence."""

import copy

import numpy as np
import pytest
import torch

from algorithms import Dims, DivergenceError, LearnerConfig, Transition, Wiring, make_learner
from algorithms import step as pure_step
from algorithms.forward_model import ForwardDynamicsModel
from harness.cast import LEARNERS, wiring

SMALL = LearnerConfig(
    hidden_sizes=(16, 16), forward_hidden_sizes=(16,), batch_size=32, buffer_size=2048, warmup_steps=64, train_every=1
)
MULTI, SINGLE = Dims(n_agents=3, obs_dim=7, state_dim=5, act_dim=1), Dims(n_agents=1, obs_dim=5, state_dim=5, act_dim=3)


def _dims(algo_id):
    return MULTI if wiring(algo_id).multi_agent else SINGLE


def _learner(algo_id, dims, config, seed):
    """The learner the cast wires as ``algo_id``."""
    return make_learner(wiring(algo_id), dims, config, seed)


def _fill(learner, steps, seed=0, update=True):
    """Stores ``steps`` random transitions, each followed by the learner's ``update`` (unless not ``update``)."""
    rng = np.random.default_rng(seed)
    d = learner.dims
    losses = []
    for _ in range(steps):
        obs = rng.normal(size=(d.n_agents, d.obs_dim)).astype(np.float32)
        state = rng.normal(size=d.state_dim).astype(np.float32)
        action = learner.act(obs, explore=True)
        learner.store(Transition(obs, state, action, float(rng.normal()), obs * 0.9, state * 0.9, bool(rng.random() < 0.05)))
        out = learner.update() if update else None
        if out:
            losses.append(out)
    return losses


@pytest.mark.parametrize("algo_id", list(LEARNERS))
def test_same_seed_same_losses_to_the_last_bit(algo_id):
    a = _fill(_learner(algo_id, _dims(algo_id), SMALL, seed=3), 200)
    b = _fill(_learner(algo_id, _dims(algo_id), SMALL, seed=3), 200)
    c = _fill(_learner(algo_id, _dims(algo_id), SMALL, seed=4), 200)
    assert len(a) == 200 - SMALL.warmup_steps + 1
    assert a == b
    assert a != c


@pytest.mark.parametrize("algo_id", list(LEARNERS))
def test_save_load_round_trips_and_resumes_identically(algo_id):
    original = _learner(algo_id, _dims(algo_id), SMALL, seed=1)
    _fill(original, 150, seed=0)
    saved = copy.deepcopy(original.state_dict())
    continued = _fill(original, 60, seed=1)
    resumed = _learner(algo_id, _dims(algo_id), SMALL, seed=99)  # a different seed: the checkpoint must override it
    resumed.load_state_dict(saved)
    assert _fill(resumed, 60, seed=1) == continued
    for p, q in zip(original.actor.parameters(), resumed.actor.parameters()):
        torch.testing.assert_close(p, q, rtol=0, atol=0)


def _critic_q(learner, obs, state, actions):
    with torch.no_grad():
        inputs = pure_step.critic_input(learner.spec, obs, state, pure_step.member_actions(learner.spec, actions))
        return learner.critic(inputs)[..., 0]


@pytest.mark.parametrize("algo_id, centralized", [("maddpg", True), ("cd_maddpg", True), ("ddpg", False)])
def test_centralized_critics_receive_the_joint_action_of_all_agents(algo_id, centralized):
    learner = _learner(algo_id, MULTI, SMALL, seed=0)
    n, b = MULTI.n_agents, 4
    expected_in = MULTI.state_dim + n * MULTI.act_dim if centralized else MULTI.obs_dim + MULTI.act_dim
    assert learner.critic.layers[0].weight.shape[1] == expected_in
    obs, state = torch.randn(n, b, MULTI.obs_dim), torch.randn(1, b, MULTI.state_dim)
    actions = torch.rand(n, b, 1) * 2 - 1
    q = _critic_q(learner, obs, state, actions)
    changed = actions.clone()
    changed[2] = -changed[2]  # only agent 2 acts differently
    q_changed = _critic_q(learner, obs, state, changed)
    assert not torch.equal(q[2], q_changed[2])
    # Agents 0 and 1's critics see agent 2's action only when centralized.
    assert torch.equal(q[:2], q_changed[:2]) is (not centralized)


@pytest.mark.parametrize("actor_others", ["replay", "current"])
def test_maddpg_actor_loss_puts_each_agents_own_policy_in_its_slot(actor_others):
    learner = _learner("maddpg", MULTI, SMALL.replace(actor_others=actor_others), seed=0)
    policy, replay = torch.full((3, 2, 1), 0.5, requires_grad=True), torch.full((3, 2, 1), -0.25)
    joint = pure_step.actor_loss_actions(learner.spec, policy, replay)  # [member, batch, n_agents * act_dim]
    other = 0.5 if actor_others == "current" else -0.25
    for member in range(3):
        expected = torch.full((2, 3), other)
        expected[:, member] = 0.5
        torch.testing.assert_close(joint[member].detach(), expected)
    joint.sum().backward()  # gradient reaches each agent's policy only through its own slot of its own critic
    torch.testing.assert_close(policy.grad, torch.ones(3, 2, 1))


def test_update_schedule_follows_train_every_and_gradient_steps():
    learner = _learner("maddpg", MULTI, SMALL.replace(train_every=4, gradient_steps=3), seed=0)
    _fill(learner, SMALL.warmup_steps + 19)  # update rounds at env steps 64, 68, ..., 80
    assert learner.updates == 5 * 3


def test_stacked_learners_update_on_their_own_schedule_and_only_at_equal_env_steps():
    """``update_together`` is the learners' own schedule, stacked: each learner's diagnostics and update count equal
    its own ``update``'s, step after step; learners whose env steps differ (not due together) are refused."""
    from algorithms.learner import update_together

    config = SMALL.replace(train_every=4, gradient_steps=3)
    alone = [_learner("maddpg", MULTI, config, seed=s) for s in (0, 1)]
    stacked = [_learner("maddpg", MULTI, config, seed=s) for s in (0, 1)]
    for step in range(SMALL.warmup_steps + 9):  # update rounds at env steps 64, 68 and 72
        own = [_fill(learner, 1, seed=step) or [{}] for learner in alone]
        for learner in stacked:
            _fill(learner, 1, seed=step, update=False)
        assert update_together(stacked) == [losses[-1] for losses in own]
    assert [lr.updates for lr in stacked] == [lr.updates for lr in alone] == [9, 9]
    _fill(stacked[0], 1, update=False)
    with pytest.raises(ValueError, match="equal env steps"):
        update_together(stacked)


def test_target_networks_move_by_tau():
    learner = _learner("maddpg", MULTI, SMALL, seed=0)
    _fill(learner, SMALL.warmup_steps - 1)
    actor_target = copy.deepcopy(learner.actor_target)
    critic_target = copy.deepcopy(learner.critic_target)
    _fill(learner, 1)  # exactly one gradient step
    assert learner.updates == 1
    for old, new, online in [
        (actor_target, learner.actor_target, learner.actor),
        (critic_target, learner.critic_target, learner.critic),
    ]:
        for o, n, s in zip(old.parameters(), new.parameters(), online.parameters()):
            torch.testing.assert_close(n, (1 - SMALL.tau) * o + SMALL.tau * s)


def test_curiosity_refreshes_the_sampled_priorities_from_forward_model_residuals():
    learner = _learner("cd_maddpg", MULTI, SMALL.replace(warmup_steps=10_000), seed=0)
    _fill(learner, 200)
    leaves = learner.buffer.tree.leaves(np.arange(200))
    np.testing.assert_allclose(leaves, learner.buffer.max_priority)  # before any update: all at the max priority
    learner.config = learner.config.replace(warmup_steps=0)
    out = learner.update()
    assert out["forward_loss"] > 0 and 0.4 <= out["per_beta"] < 1
    refreshed = learner.buffer.tree.leaves(np.arange(200))
    assert np.sum(refreshed != leaves) > SMALL.batch_size // 2  # the sampled (distinct) indices got new priorities


def test_forward_model_residual_falls_on_fixed_dynamics():
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    a_matrix, b_matrix = rng.normal(size=(4, 4)) * 0.3, rng.normal(size=(2, 4))
    model = ForwardDynamicsModel(4, 2, (32, 32), torch.Generator().manual_seed(0))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)

    def batch():
        s, a = rng.normal(size=(128, 4)), rng.uniform(-1, 1, size=(128, 2))
        return s, a, s + s @ a_matrix + a @ b_matrix

    s, a, s_next = batch()
    model.observe(s, s_next)
    as_t = lambda *xs: [torch.tensor(x, dtype=torch.float32) for x in xs]  # noqa: E731
    first = model.residuals(*as_t(s, a, s_next)).mean().item()
    for _ in range(400):
        s, a, s_next = batch()
        loss = model.residuals(*as_t(s, a, s_next)).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    s, a, s_next = batch()
    last = model.residuals(*as_t(s, a, s_next)).mean().item()
    assert last < 0.1 * first


def test_diverging_training_stops_with_the_step_and_the_loss():
    learner = _learner("maddpg", MULTI, SMALL, seed=0)
    _fill(learner, SMALL.warmup_steps + 5)
    with torch.no_grad():
        learner.critic.layers[0].weight[1, 0, 0] = float("nan")
    with pytest.raises(DivergenceError, match=r"update \d+ \(env step \d+\): critic_loss = nan"):
        _fill(learner, 1)
    fresh = _learner("maddpg", MULTI, SMALL, seed=0)
    with torch.no_grad():
        fresh.critic.layers[1].bias[0, 0, 3] = float("inf")
    with pytest.raises(DivergenceError, match="parameter critic.layers.1.bias is not finite"):
        fresh.check_finite()


def test_acting_shapes_bounds_and_warmup():
    multi = _learner("cd_maddpg", MULTI, SMALL, seed=0)
    obs = np.zeros((MULTI.n_agents, MULTI.obs_dim), np.float32)
    a = multi.act(obs, explore=True)
    assert a.shape == (3, 1) and np.all(np.abs(a) <= 1)
    np.testing.assert_array_equal(multi.act(obs, explore=False), multi.act(obs, explore=False))
    single = _learner("ddpg_single", SINGLE, SMALL, seed=0)
    assert single.act(np.zeros(5, np.float32), explore=False).shape == (3,)
    with pytest.raises(ValueError, match="observation shape"):
        single.act(np.zeros(6, np.float32), explore=False)


def test_wirings_refuse_unknown_ids_priorities_and_wrong_agent_counts():
    with pytest.raises(ValueError, match="unknown learner 'td3'; known: ddpg"):
        wiring("td3")
    with pytest.raises(ValueError, match="unknown learner 'random'"):  # an entrant, but no learner
        wiring("random")
    with pytest.raises(ValueError, match="priority must be"):
        Wiring(multi_agent=True, centralized_critic=True, priority="rank")
    with pytest.raises(ValueError, match="single-agent wiring needs dims.n_agents 1"):
        _learner("ddpg_single", MULTI, SMALL, 0)


@pytest.mark.parametrize(
    "overrides, error",
    [
        ({"gamma": 1.0}, ValueError),
        ({"hidden_sizes": (0,)}, ValueError),
        ({"batch_size": 1.5}, TypeError),
        ({"tau": 0.0}, ValueError),
    ],
)
def test_bad_learner_configs_are_refused(overrides, error):
    with pytest.raises(error, match=next(iter(overrides))):
        LearnerConfig(**overrides)
    with pytest.raises(ValueError, match="unknown LearnerConfig keys: lr"):
        LearnerConfig.from_dict({"lr": 1e-3})


def test_gradient_clipping_can_be_turned_off_and_still_reports_the_norms():
    from algorithms.learner import clip_grad_norm_per_member

    p = torch.nn.Parameter(torch.zeros(2, 3, 1))
    p.grad = torch.tensor([[[3.0], [4.0], [0.0]], [[0.1], [0.0], [0.0]]])
    norm, clipped = clip_grad_norm_per_member([p], 0.0)
    assert torch.allclose(norm, torch.tensor([5.0, 0.1])) and not clipped.any() and p.grad[0, 1, 0] == 4.0
    norm, clipped = clip_grad_norm_per_member([p], 1.0)
    assert clipped.tolist() == [True, False] and torch.allclose(p.grad[0].norm(), torch.tensor(1.0), atol=1e-5)
    with pytest.raises(ValueError, match="grad_clip_norm"):
        LearnerConfig(grad_clip_norm=-1.0)


@pytest.mark.parametrize("algo_id", ["ddpg_single", "maddpg"])
def test_a_small_actor_output_init_rescales_only_the_actors_last_layer(algo_id):
    default = _learner(algo_id, _dims(algo_id), SMALL, seed=3)
    small = _learner(algo_id, _dims(algo_id), SMALL.replace(actor_output_init=3e-3), seed=3)
    last = small.actor.layers[-1]
    assert last.weight.abs().max() <= 3e-3 and last.bias.abs().max() <= 3e-3 and last.weight.abs().max() > 1e-3
    torch.testing.assert_close(last.weight / 3e-3, default.actor.layers[-1].weight * 16**0.5, rtol=1e-6, atol=0)
    for a, b in zip(small.critic.parameters(), default.critic.parameters()):  # the generator's stream is untouched
        assert torch.equal(a, b)
    assert torch.equal(small.actor_target.layers[-1].weight, last.weight)


@pytest.mark.parametrize("algo_id", ["ddpg_single", "maddpg", "cd_maddpg"])
def test_the_pre_tanh_penalty_pulls_saturated_actions_back(algo_id):
    def pre_tanh_after_steps(action_l2):
        learner = _learner(algo_id, _dims(algo_id), SMALL.replace(action_l2=action_l2, actor_lr=1e-2), seed=0)
        with torch.no_grad():  # saturate the actors: huge output weights
            learner.actor.layers[-1].weight.mul_(50.0)
        _fill(learner, 200)
        obs = torch.randn(learner.dims.n_agents, 64, learner.dims.obs_dim, generator=torch.Generator().manual_seed(1))
        return learner.actor(obs, pre_activation=True)[1].pow(2).mean().item()

    assert pre_tanh_after_steps(1.0) < 0.5 * pre_tanh_after_steps(0.0)


def test_knobs_added_later_leave_old_configs_and_their_hashes_as_they_were():
    from harness.store import config_hash

    assert "action_l2" not in LearnerConfig().to_dict() and "actor_output_init" not in LearnerConfig().to_dict()
    assert LearnerConfig(action_l2=0.1).to_dict()["action_l2"] == 0.1
    assert LearnerConfig.from_dict(LearnerConfig().to_dict()) == LearnerConfig()
    assert config_hash({"learner": LearnerConfig().to_dict()}) != config_hash({"learner": LearnerConfig(action_l2=0.1).to_dict()})


def test_the_forward_model_can_score_raw_state_changes():
    normalized = ForwardDynamicsModel(3, 2, (8,), torch.Generator().manual_seed(0))
    raw = ForwardDynamicsModel(3, 2, (8,), torch.Generator().manual_seed(0), normalize=False)
    states = np.random.default_rng(0).normal(5.0, 2.0, size=(50, 3))
    for model in (normalized, raw):
        model.observe(states, states + 1.0)
    s, a = torch.tensor(states[:4], dtype=torch.float32), torch.zeros(4, 2)
    assert torch.equal(raw.standardized_input(s, a)[:, :3], s)
    torch.testing.assert_close(raw.standardized_target(s, s + 1.0), torch.ones(4, 3))
    assert not torch.equal(normalized.standardized_input(s, a), raw.standardized_input(s, a))
    learner = _learner("cd_maddpg", MULTI, SMALL.replace(forward_normalization="none"), seed=0)
    assert learner.forward_model.normalize is False and len(_fill(learner, 100)) > 0
    with pytest.raises(ValueError, match="forward_normalization"):
        LearnerConfig(forward_normalization="batch")
