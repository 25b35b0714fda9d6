"""Stacked networks: ``n_members`` independent MLPs evaluated by one batched matmul per layer.

Weights are ``[members, in, out]`` and biases ``[members, 1, out]``; inputs ``[members, batch, in]``.
A member is an agent (six joint agents) or, later, an independent seed. Each member's initialization is
PyTorch's default for ``nn.Linear`` so a stacked net equals a loop of ordinary MLPs with the same weights.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn


class StackedLinear(nn.Module):
    """``n_members`` affine layers: ``y[m] = x[m] @ W[m] + b[m]`` in one ``baddbmm``."""

    def __init__(self, n_members: int, in_features: int, out_features: int, generator: torch.Generator | None = None) -> None:
        super().__init__()
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default: kaiming_uniform(a=sqrt(5)) == U(-1/sqrt(in), 1/sqrt(in))
        self.weight = nn.Parameter(torch.empty(n_members, in_features, out_features).uniform_(-bound, bound, generator=generator))
        self.bias = nn.Parameter(torch.empty(n_members, 1, out_features).uniform_(-bound, bound, generator=generator))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


class StackedMLP(nn.Module):
    """``n_members`` MLPs with ReLU hidden layers and an optional output activation ('tanh' or None)."""

    def __init__(
        self,
        n_members: int,
        in_features: int,
        hidden_sizes: Sequence[int],
        out_features: int,
        output_activation: str | None = None,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        sizes = [in_features, *hidden_sizes, out_features]
        self.layers = nn.ModuleList(StackedLinear(n_members, a, b, generator) for a, b in zip(sizes[:-1], sizes[1:]))
        if output_activation not in (None, "tanh"):
            raise ValueError(f"output_activation must be None or 'tanh', got {output_activation!r}")
        self.output_activation = output_activation
        self.n_members = n_members

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # Plain baddbmm calls rather than one module call per layer: at acting time (batch 1) the
        # per-call module overhead was two thirds of the forward pass (tests/bench).
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x = torch.baddbmm(layer.bias, x, layer.weight)
            if i < last:
                x = torch.relu(x)
        return torch.tanh(x) if self.output_activation == "tanh" else x


@torch.no_grad()
def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """``target <- (1 - tau) target + tau source``, parameter by parameter."""
    for t, s in zip(target.parameters(), source.parameters()):
        t.lerp_(s, tau)
