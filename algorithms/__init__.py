"""Off-policy learners: one small core (stacked networks, replay, prioritized replay, forward model) and its variants."""

from .buffers import Batch, PrioritizedReplayBuffer, ReplayBuffer, SumTree, Transition
from .config import LearnerConfig
from .learner import Dims, DivergenceError, OffPolicyLearner
from .registry import ALGORITHMS, PAPER_ALGORITHMS, AlgorithmSpec, get_spec, make_learner

__all__ = [
    "ALGORITHMS",
    "PAPER_ALGORITHMS",
    "AlgorithmSpec",
    "Batch",
    "Dims",
    "DivergenceError",
    "LearnerConfig",
    "OffPolicyLearner",
    "PrioritizedReplayBuffer",
    "ReplayBuffer",
    "SumTree",
    "Transition",
    "get_spec",
    "make_learner",
]
