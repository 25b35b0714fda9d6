"""Replay: the sum-tree against brute force, prioritized sampling frequencies, IS weights and the beta schedule."""

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from algorithms.buffers import (
    Batch,
    PrioritizedReplayBuffer,
    ReplayBuffer,
    SumTree,
    Transition,
    importance_weights,
    linear_schedule,
)


def _transition(i: float, n_agents: int = 1) -> Transition:
    obs = np.full((n_agents, 3), i, np.float32)
    return Transition(obs, np.full(2, i), np.full((n_agents, 1), i), i, obs + 1, np.full(2, i + 1), i % 2 == 0)


@settings(max_examples=60, deadline=None)
@given(
    capacity=st.integers(1, 100),
    updates=st.lists(st.tuples(st.integers(0, 99), st.floats(0.0, 10.0)), min_size=1, max_size=60),
    u=st.floats(0.0, 1.0, exclude_max=True),
)
def test_sum_tree_matches_brute_force(capacity, updates, u):
    tree, reference = SumTree(capacity), np.zeros(capacity)
    indices = np.array([i % capacity for i, _ in updates])
    values = np.array([v for _, v in updates])
    tree.update(indices, values)  # one batched call, duplicates included: the last write wins, as in numpy
    reference[indices] = values
    assert tree.total == pytest.approx(reference.sum(), rel=1e-12, abs=1e-12)
    np.testing.assert_array_equal(tree.leaves(np.arange(capacity)), reference)
    if reference.sum() > 0:
        mass = u * reference.sum()
        found = int(tree.find(np.array([mass]))[0])
        cumulative = np.cumsum(reference)
        # The found leaf's interval [cumulative - own, cumulative) holds the mass (up to rounding), and it is not empty.
        assert reference[found] > 0
        assert cumulative[found] - reference[found] - 1e-9 <= mass < cumulative[found] + 1e-9


def test_sum_tree_never_returns_an_empty_leaf():
    tree = SumTree(8)
    tree.update(np.array([2, 5]), np.array([1.0, 3.0]))
    found = tree.find(np.linspace(0, tree.total, 1001))  # includes the very top of the range
    assert set(found.tolist()) == {2, 5}


def test_prioritized_sampling_frequencies_follow_priorities():
    buffer = PrioritizedReplayBuffer(capacity=16, n_agents=1, obs_dim=3, state_dim=2, act_dim=1, alpha=1.0, eps=1e-9)
    for i in range(10):
        buffer.add(_transition(i))
    scores = np.arange(1, 11, dtype=np.float64)
    buffer.update_priorities(np.arange(10), scores)
    rng = np.random.default_rng(0)
    counts = np.zeros(10)
    draws = 2000
    for _ in range(draws):
        counts += np.bincount(buffer.sample(64, rng).indices, minlength=10)
    expected = scores / scores.sum()
    observed = counts / counts.sum()
    # Stratified sampling has less variance than multinomial; 4 multinomial standard errors is a safe bound.
    se = np.sqrt(expected * (1 - expected) / counts.sum())
    assert np.all(np.abs(observed - expected) < 4 * se)


def test_alpha_zero_is_uniform_and_new_entries_get_the_max_priority():
    buffer = PrioritizedReplayBuffer(8, 1, 3, 2, 1, alpha=0.6, eps=0.01)
    buffer.add(_transition(0))
    buffer.update_priorities(np.array([0]), np.array([5.0]))
    buffer.add(_transition(1))
    assert buffer.tree.leaves([1])[0] == pytest.approx(buffer.max_priority) == pytest.approx(5.01**0.6)
    flat = PrioritizedReplayBuffer(8, 1, 3, 2, 1, alpha=0.0, eps=0.01)
    for i in range(4):
        flat.add(_transition(i))
    flat.update_priorities(np.arange(4), np.array([0.0, 1.0, 10.0, 100.0]))
    np.testing.assert_allclose(flat.tree.leaves(np.arange(4)), 1.0)


def test_importance_weights_and_beta_schedule():
    p = np.array([0.5, 0.25, 0.25])
    w = importance_weights(p, size=3, beta=1.0)
    np.testing.assert_allclose(w, [0.5, 1.0, 1.0])  # (N P)^-1 = [2/3, 4/3, 4/3], divided by the max
    np.testing.assert_allclose(importance_weights(p, 3, 0.0), 1.0)
    assert linear_schedule(0.4, 1.0, 100, 0) == 0.4
    assert linear_schedule(0.4, 1.0, 100, 50) == pytest.approx(0.7)
    assert linear_schedule(0.4, 1.0, 100, 1000) == 1.0
    buffer = PrioritizedReplayBuffer(8, 1, 3, 2, 1, alpha=1.0, eps=1e-9)
    for i in range(4):
        buffer.add(_transition(i))
    buffer.update_priorities(np.arange(4), np.array([1.0, 1.0, 2.0, 4.0]))
    batch = buffer.sample(4, np.random.default_rng(1), beta=1.0)
    probabilities = buffer.tree.leaves(batch.indices) / buffer.tree.total
    np.testing.assert_allclose(batch.weights, importance_weights(probabilities, 4, 1.0), rtol=1e-6)


def test_ring_buffer_overwrites_the_oldest_and_round_trips():
    buffer = ReplayBuffer(capacity=4, n_agents=2, obs_dim=3, state_dim=2, act_dim=1)
    for i in range(6):
        buffer.add(_transition(i, n_agents=2))
    assert len(buffer) == 4 and buffer.position == 2
    np.testing.assert_array_equal(buffer.arrays["reward"], [4, 5, 2, 3])
    batch = buffer.gather(np.array([1]))
    assert batch.obs.shape == (1, 2, 3) and batch.terminated[0] == 0.0 and batch.next_state[0, 0] == 6
    clone = ReplayBuffer(4, 2, 3, 2, 1)
    clone.load_state_dict(buffer.state_dict())
    for name in buffer.arrays:
        np.testing.assert_array_equal(clone.arrays[name], buffer.arrays[name])
    with pytest.raises(ValueError):
        ReplayBuffer(4, 1, 3, 2, 1).sample(2, np.random.default_rng(0))


def test_prioritized_buffer_round_trips_its_priorities():
    buffer = PrioritizedReplayBuffer(8, 1, 3, 2, 1, alpha=0.6, eps=0.01)
    for i in range(5):
        buffer.add(_transition(i))
    buffer.update_priorities(np.arange(5), np.array([0.1, 2.0, 0.3, 4.0, 0.5]))
    clone = PrioritizedReplayBuffer(8, 1, 3, 2, 1, alpha=0.6, eps=0.01)
    clone.load_state_dict(buffer.state_dict())
    np.testing.assert_array_equal(clone.tree.tree, buffer.tree.tree)
    assert clone.max_priority == buffer.max_priority
    with pytest.raises(ValueError, match="finite"):
        buffer.update_priorities(np.array([0]), np.array([np.nan]))


def test_observations_recomputed_from_states_equal_stored_ones_and_are_not_checkpointed():
    from envs.parallel import agent_observations

    view = functools.partial(agent_observations, n_agents=6)
    stored = PrioritizedReplayBuffer(64, 6, 25, 18, 1, alpha=0.6, eps=0.01)
    derived = PrioritizedReplayBuffer(64, 6, 25, 18, 1, alpha=0.6, eps=0.01, obs_from_state=view)
    rng = np.random.default_rng(0)
    for _ in range(80):  # wraps around the ring
        state, next_state = rng.normal(size=(2, 18)).astype(np.float32)
        t = Transition(view(state), state, rng.uniform(-1, 1, (6, 1)), 0.5, view(next_state), next_state, False)
        stored.add(t)
        derived.add(t)
    a, b = stored.sample(32, np.random.default_rng(1), 0.5), derived.sample(32, np.random.default_rng(1), 0.5)
    for name in Batch._fields:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert "obs" not in derived.state_dict()["arrays"] and "obs" in stored.state_dict()["arrays"]
    assert sum(v.nbytes for v in derived.arrays.values()) * 7 < sum(v.nbytes for v in stored.arrays.values())


def test_fill_rebuilds_the_same_tree_as_leaf_updates():
    values = np.random.default_rng(2).random(300)
    a, b = SumTree(512), SumTree(512)
    a.update(np.arange(300), values)
    b.fill(values)
    np.testing.assert_allclose(a.tree, b.tree, rtol=1e-12)
    assert a.find(np.array([0.0, 10.0, a.total * 0.999])).tolist() == b.find(np.array([0.0, 10.0, b.total * 0.999])).tolist()
