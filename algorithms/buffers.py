"""Replay: a preallocated numpy ring buffer, a vectorized sum-tree, and proportional prioritized replay on top.

Transitions are agent-major: ``obs [n_agents, obs_dim]``, ``action [n_agents, act_dim]`` and a global
``state [state_dim]`` (a single agent is ``n_agents = 1``). ``terminated`` is stored, never ``done``:
a time limit is not the end of the task, and the critic target bootstraps through it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numba
import numpy as np


class Transition(NamedTuple):
    """One environment step as the learner stores it."""

    obs: np.ndarray
    state: np.ndarray
    action: np.ndarray
    reward: float
    next_obs: np.ndarray
    next_state: np.ndarray
    terminated: bool


class Batch(NamedTuple):
    """A sampled batch (numpy, leading axis = batch), its buffer indices and importance weights (ones if uniform)."""

    obs: np.ndarray
    state: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    next_state: np.ndarray
    terminated: np.ndarray
    indices: np.ndarray
    weights: np.ndarray


ObsFromState = Callable[[np.ndarray], np.ndarray]
"""Agent observations ``[batch, n_agents, obs_dim]`` computed from global states ``[batch, state_dim]``."""


class ReplayBuffer:
    """Uniform replay over a fixed-capacity ring of preallocated float32 arrays.

    With ``obs_from_state`` the agent observations are not stored but recomputed from the states of the
    sampled batch: when they are a function of the state (the per-joint views are), this keeps a
    six-agent buffer and its checkpoints about 7x smaller.
    """

    def __init__(
        self, capacity: int, n_agents: int, obs_dim: int, state_dim: int, act_dim: int, obs_from_state: ObsFromState | None = None
    ) -> None:
        if capacity < 1:
            raise ValueError(f"buffer capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.obs_from_state = obs_from_state
        shapes = {
            "obs": (n_agents, obs_dim),
            "state": (state_dim,),
            "action": (n_agents, act_dim),
            "reward": (),
            "next_obs": (n_agents, obs_dim),
            "next_state": (state_dim,),
            "terminated": (),
        }
        if obs_from_state is not None:
            del shapes["obs"], shapes["next_obs"]
        self.arrays = {name: np.zeros((capacity, *shape), np.float32) for name, shape in shapes.items()}
        self.position = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, transition: Transition) -> int:
        """Stores a transition over the oldest one when full; returns its index."""
        index = self.position
        for name, value in zip(Transition._fields, transition):
            if name in self.arrays:
                self.arrays[name][index] = value
        self.position = (self.position + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        return index

    def gather(self, indices: np.ndarray, weights: np.ndarray | None = None) -> Batch:
        """The batch at ``indices``."""
        weights = np.ones(len(indices), np.float32) if weights is None else weights.astype(np.float32)
        fields = {name: array[indices] for name, array in self.arrays.items()}
        if self.obs_from_state is not None:
            fields["obs"], fields["next_obs"] = self.obs_from_state(fields["state"]), self.obs_from_state(fields["next_state"])
        return Batch(**fields, indices=indices, weights=weights)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """A uniform batch (with replacement)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty buffer")
        return self.gather(rng.integers(0, self.size, size=batch_size))

    def state_dict(self) -> dict:
        return {
            "arrays": {k: v[: self.size].copy() for k, v in self.arrays.items()},
            "position": self.position,
            "size": self.size,
        }

    def load_state_dict(self, state: dict) -> None:
        size = state["size"]
        for name, values in state["arrays"].items():
            self.arrays[name][:size] = values
        self.position, self.size = state["position"], size


# Both walks go level by level across the whole batch rather than leaf by leaf: the loads of one level are
# independent, so the CPU overlaps their cache misses (3x faster at capacity 2^20 than one walk at a time).
@numba.njit(cache=True, nogil=True)
def _set_leaves(tree: np.ndarray, capacity: int, indices: np.ndarray, values: np.ndarray) -> None:
    """Sets the leaves (duplicates: the last value wins), then recomputes their ancestors one level at a time."""
    nodes = np.empty(indices.shape[0], np.int64)
    for k in range(indices.shape[0]):
        nodes[k] = capacity + indices[k]
        tree[nodes[k]] = values[k]
    while capacity > 1:
        for k in range(nodes.shape[0]):
            nodes[k] >>= 1
            tree[nodes[k]] = tree[2 * nodes[k]] + tree[2 * nodes[k] + 1]
        capacity >>= 1


@numba.njit(cache=True, nogil=True)
def _find_leaves(tree: np.ndarray, capacity: int, prefix_sums: np.ndarray) -> np.ndarray:
    """Descends from the root for every prefix sum, going right whenever the mass exceeds the left subtree's."""
    n = prefix_sums.shape[0]
    nodes = np.ones(n, np.int64)
    mass = np.minimum(prefix_sums, np.nextafter(tree[1], 0.0))
    level = capacity
    while level > 1:
        for k in range(n):
            left = 2 * nodes[k]
            if mass[k] >= tree[left]:
                mass[k] -= tree[left]
                nodes[k] = left + 1
            else:
                nodes[k] = left
        level >>= 1
    return nodes - capacity


class SumTree:
    """Binary sum-tree over ``capacity`` leaves (a power of two); batched updates and searches compiled with numba.

    ``tree[1]`` is the total; node ``i`` has children ``2i`` and ``2i+1``; leaf ``j`` is ``tree[capacity + j]``.
    numba because the numpy-vectorized version spent 0.2 ms per 256 leaves in per-level call overhead
    at capacity 2^20 (tests/bench).
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = 1 << max(0, int(capacity - 1).bit_length())
        self.tree = np.zeros(2 * self.capacity, np.float64)

    @property
    def total(self) -> float:
        return float(self.tree[1])

    def leaves(self, indices: np.ndarray) -> np.ndarray:
        return self.tree[self.capacity + np.asarray(indices)]

    def update(self, indices: np.ndarray, values: np.ndarray) -> None:
        """Sets leaves ``indices`` to ``values`` (>= 0) and refreshes their ancestors, O(batch log N)."""
        indices = np.ascontiguousarray(indices, dtype=np.int64)
        values = np.ascontiguousarray(np.broadcast_to(values, indices.shape), dtype=np.float64)
        _set_leaves(self.tree, self.capacity, indices, values)

    def fill(self, values: np.ndarray) -> None:
        """Sets leaves ``0 .. len(values) - 1`` and all others to 0, rebuilding the tree level by level in O(N)."""
        self.tree[:] = 0.0
        self.tree[self.capacity : self.capacity + len(values)] = values
        level = self.capacity
        while level > 1:
            parents = np.arange(level // 2, level)
            self.tree[parents] = self.tree[2 * parents] + self.tree[2 * parents + 1]
            level //= 2

    def find(self, prefix_sums: np.ndarray) -> np.ndarray:
        """Leaf index for each prefix sum in ``[0, total)``: the first leaf whose cumulative sum exceeds it."""
        return _find_leaves(self.tree, self.capacity, np.ascontiguousarray(prefix_sums, dtype=np.float64).reshape(-1)).reshape(
            np.shape(prefix_sums)
        )


class PrioritizedReplayBuffer(ReplayBuffer):
    """Proportional prioritized replay (Schaul et al. 2016): P(i) ~ (priority_i + eps)^alpha, with IS weights.

    New transitions enter at the largest priority seen so far; ``update_priorities`` takes raw scores
    (TD errors or forward-model residuals) for the sampled indices.
    """

    def __init__(
        self,
        capacity: int,
        n_agents: int,
        obs_dim: int,
        state_dim: int,
        act_dim: int,
        alpha: float,
        eps: float,
        obs_from_state: ObsFromState | None = None,
    ) -> None:
        super().__init__(capacity, n_agents, obs_dim, state_dim, act_dim, obs_from_state)
        if alpha < 0 or eps <= 0:
            raise ValueError(f"need alpha >= 0 and eps > 0, got alpha={alpha}, eps={eps}")
        self.alpha, self.eps = alpha, eps
        self.tree = SumTree(capacity)
        self.max_priority = 1.0

    def add(self, transition: Transition) -> int:
        index = super().add(transition)
        self.tree.update(np.array([index]), np.array([self.max_priority]))
        return index

    def sample(self, batch_size: int, rng: np.random.Generator, beta: float = 1.0) -> Batch:
        """A stratified batch: one draw from each of ``batch_size`` equal slices of the total priority mass."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty buffer")
        total = self.tree.total
        prefix = (np.arange(batch_size) + rng.random(batch_size)) * (total / batch_size)
        indices = self.tree.find(prefix)
        probabilities = self.tree.leaves(indices) / total
        weights = importance_weights(probabilities, self.size, beta)
        return self.gather(indices, weights)

    def update_priorities(self, indices: np.ndarray, scores: np.ndarray) -> None:
        """Sets the priorities of ``indices`` from raw non-negative scores."""
        scores = np.asarray(scores, np.float64)
        if not np.all(np.isfinite(scores)) or np.any(scores < 0):
            raise ValueError("priority scores must be finite and >= 0")
        priorities = (scores + self.eps) ** self.alpha
        self.tree.update(indices, priorities)
        self.max_priority = max(self.max_priority, float(priorities.max()))

    def state_dict(self) -> dict:
        state = super().state_dict()
        state["priorities"] = self.tree.leaves(np.arange(self.size)).copy()
        state["max_priority"] = self.max_priority
        return state

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.tree = SumTree(self.capacity)
        self.tree.fill(state["priorities"])
        self.max_priority = state["max_priority"]


def importance_weights(probabilities: np.ndarray, size: int, beta: float) -> np.ndarray:
    """``(N P(i))^-beta``, divided by the batch maximum so that weights only ever scale updates down."""
    weights = (size * np.asarray(probabilities, np.float64)) ** (-beta)
    return weights / weights.max()


def linear_schedule(start: float, end: float, duration: int, step: int) -> float:
    """Linear interpolation from ``start`` to ``end`` over ``duration`` steps, then constant."""
    fraction = min(1.0, step / duration) if duration > 0 else 1.0
    return start + fraction * (end - start)
