"""The forward dynamics model behind curiosity-driven replay: f(s, a) predicts the standardized change s' - s.

Its per-sample residual (mean squared error over state dimensions, in standardized units) is the novelty
score that CD-PER turns into a replay priority. States and state changes are standardized per dimension
with running statistics of every stored transition (ICM's advice for low-dimensional states).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from .networks import StackedMLP


class RunningMeanStd:
    """Per-dimension running mean and variance (Chan et al.'s parallel update), in float64 numpy."""

    def __init__(self, dim: int) -> None:
        self.mean = np.zeros(dim)
        self.var = np.ones(dim)
        self.count = 0.0

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, np.float64).reshape(-1, self.mean.size)
        n = x.shape[0]
        # One row per env step is the common case: its mean is itself and its variance zero (skips two reductions).
        batch_mean, batch_var = (x[0], 0.0) if n == 1 else (x.mean(axis=0), x.var(axis=0))
        delta, total = batch_mean - self.mean, self.count + n
        self.mean = self.mean + delta * n / total
        self.var = (self.var * self.count + batch_var * n + delta**2 * self.count * n / total) / total
        self.count = total

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.var, 1e-8))

    def state_dict(self) -> dict:
        return {"mean": self.mean.copy(), "var": self.var.copy(), "count": self.count}

    def load_state_dict(self, state: dict) -> None:
        self.mean, self.var, self.count = state["mean"].copy(), state["var"].copy(), state["count"]


class ForwardDynamicsModel(nn.Module):
    """MLP f(standardized s, a) -> standardized (s' - s); ``residuals`` scores transitions by its error."""

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        hidden_sizes: Sequence[int],
        generator: torch.Generator | None = None,
        normalize: bool = True,
    ) -> None:
        """``normalize``: standardize states and state changes with running statistics (else they are used raw)."""
        super().__init__()
        self.net = StackedMLP(1, state_dim + action_dim, hidden_sizes, state_dim, generator=generator)
        self.normalize = normalize
        self.state_stats = RunningMeanStd(state_dim)
        self.delta_stats = RunningMeanStd(state_dim)

    def observe(self, state: np.ndarray, next_state: np.ndarray) -> None:
        """Updates the standardization statistics with stored transitions ``[..., state_dim]``."""
        self.state_stats.update(state)
        self.delta_stats.update(np.asarray(next_state, np.float64) - state)

    def residuals(self, state: torch.Tensor, action: torch.Tensor, next_state: torch.Tensor) -> torch.Tensor:
        """Per-sample squared prediction error ``[batch]`` for ``state [B, S]``, flat ``action [B, A]``, ``next_state [B, S]``."""
        predicted = self.net(self.standardized_input(state, action)[None])[0]
        return (predicted - self.standardized_target(state, next_state)).pow(2).mean(dim=-1)

    def standardized_input(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The model's input ``[B, S + A]``: the standardized state and the action."""
        if not self.normalize:
            return torch.cat([state, action], dim=-1)
        s_mean, s_std = self._stats(self.state_stats, state)
        return torch.cat([(state - s_mean) / s_std, action], dim=-1)

    def standardized_target(self, state: torch.Tensor, next_state: torch.Tensor) -> torch.Tensor:
        """What the model predicts ``[B, S]``: the standardized state change."""
        if not self.normalize:
            return next_state - state
        d_mean, d_std = self._stats(self.delta_stats, state)
        return (next_state - state - d_mean) / d_std

    @staticmethod
    def _stats(stats: RunningMeanStd, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return torch.as_tensor(stats.mean, dtype=like.dtype, device=like.device), torch.as_tensor(
            stats.std, dtype=like.dtype, device=like.device
        )

    def extra_state_dict(self) -> dict:
        return {"state_stats": self.state_stats.state_dict(), "delta_stats": self.delta_stats.state_dict()}

    def load_extra_state_dict(self, state: dict) -> None:
        self.state_stats.load_state_dict(state["state_stats"])
        self.delta_stats.load_state_dict(state["delta_stats"])
