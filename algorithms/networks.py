"""Stacked networks: ``n_members`` independent MLPs evaluated by one batched matmul per layer.

Weights are ``[members, in, out]`` and biases ``[members, 1, out]``; inputs ``[members, batch, in]``.
A member is an agent (six joint agents); :func:`stacked_forward` runs the nets of several seeds as one stack.
Each member's initialization is PyTorch's default for ``nn.Linear`` so a stacked net equals a loop of ordinary
MLPs with the same weights.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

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

    def forward(self, x: torch.Tensor, pre_activation: bool = False) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """The output ``[members, batch, out]``; with ``pre_activation`` also the last layer's output before its
        activation (for a penalty on saturated tanh outputs)."""
        # Plain baddbmm calls rather than one module call per layer: at acting time (batch 1) the
        # per-call module overhead was two thirds of the forward pass (tests/bench).
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x = torch.baddbmm(layer.bias, x, layer.weight)
            if i < last:
                x = torch.relu(x)
        y = torch.tanh(x) if self.output_activation == "tanh" else x
        return (y, x) if pre_activation else y


def stacked_forward(nets: Sequence[StackedMLP], x: torch.Tensor, split_output: bool = False, pre_activation: bool = False) -> Any:
    """The nets of K seeds (equal shapes, ``n`` members each) as one stack of K * n members: one ``baddbmm`` per layer
    on their concatenated weights, for inputs ``[K * n, batch, in]``. Each seed keeps its own parameter tensors, so its
    optimizer, clipping and target averaging run on the same shapes as when it trains alone; the output ``tanh`` is
    applied seed by seed for the same reason (an elementwise kernel may round a tensor's tail differently from its
    vectorized body, and a tail depends on the tensor's length). With ``split_output`` the last layer too runs seed by
    seed and each seed's output ``[n, batch, out]`` comes back on its own: a gradient that reaches it in another memory
    layout (the centralized critics' joint action is a transpose) is then reduced exactly as alone. One net is simply
    called (and its output returned in a list with ``split_output``). With ``pre_activation`` the last layer's output
    before its activation comes back too, in the same form: ``(output, pre_activation)``."""
    if len(nets) == 1:
        out = nets[0](x, pre_activation)
        if not split_output:
            return out
        return ([out[0]], [out[1]]) if pre_activation else [out]
    layers = list(zip(*(net.layers for net in nets)))
    members = nets[0].n_members
    for i, same_layer in enumerate(layers):
        last = i == len(layers) - 1
        if (last and split_output) or (members == 1 and same_layer[0].weight.shape[-1] == 1):
            # One member with one output is also computed seed by seed: torch hands it to a matrix-vector kernel,
            # whose rounding a batched matrix product does not share.
            outputs = [torch.baddbmm(layer.bias, block, layer.weight) for layer, block in zip(same_layer, x.split(members))]
        else:
            weight = torch.cat([layer.weight for layer in same_layer])
            outputs = [torch.baddbmm(torch.cat([layer.bias for layer in same_layer]), x, weight)]
        if not last:
            x = torch.relu(outputs[0] if len(outputs) == 1 else torch.cat(outputs))
    if len(outputs) == 1 and (split_output or nets[0].output_activation == "tanh"):
        outputs = list(outputs[0].split(members))  # (a split, even into one piece, changes its gradient's layout)
    pre = outputs
    if nets[0].output_activation == "tanh":
        outputs = [torch.tanh(block) for block in outputs]
    if split_output:
        return (outputs, pre) if pre_activation else outputs
    joined = outputs[0] if len(outputs) == 1 else torch.cat(outputs)
    return (joined, torch.cat(pre)) if pre_activation else joined


@torch.no_grad()
def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """``target <- (1 - tau) target + tau source``, parameter by parameter."""
    for t, s in zip(target.parameters(), source.parameters()):
        t.lerp_(s, tau)
