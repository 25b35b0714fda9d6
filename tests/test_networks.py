"""Stacked networks equal a plain loop of per-member MLPs, in outputs and in gradients."""

import copy

import pytest
import torch
from torch import nn

from algorithms.networks import StackedMLP, polyak_update


def reference_loop(stacked: StackedMLP) -> list[nn.Sequential]:
    """The reference implementation: one ordinary nn.Sequential per member, with the stacked weights copied in."""
    members = []
    for m in range(stacked.n_members):
        layers: list[nn.Module] = []
        for k, layer in enumerate(stacked.layers):
            linear = nn.Linear(layer.weight.shape[1], layer.weight.shape[2])
            with torch.no_grad():
                linear.weight.copy_(layer.weight[m].T)
                linear.bias.copy_(layer.bias[m, 0])
            layers.append(linear)
            if k < len(stacked.layers) - 1:
                layers.append(nn.ReLU())
        if stacked.output_activation == "tanh":
            layers.append(nn.Tanh())
        members.append(nn.Sequential(*layers))
    return members


@pytest.mark.parametrize("members, width, activation", [(6, 64, "tanh"), (1, 32, None), (3, 16, None)])
def test_stacked_equals_the_reference_loop_in_outputs_and_gradients(members, width, activation):
    torch.manual_seed(0)
    stacked = StackedMLP(members, 10, (width, width), 2, activation, torch.Generator().manual_seed(1))
    loop = reference_loop(stacked)
    x = torch.randn(members, 32, 10)
    out = stacked(x)
    expected = torch.stack([net(x[m]) for m, net in enumerate(loop)])
    torch.testing.assert_close(out, expected, rtol=1e-5, atol=1e-6)
    out.pow(2).sum().backward()
    torch.stack([net(x[m]) for m, net in enumerate(loop)]).pow(2).sum().backward()
    for k, layer in enumerate(stacked.layers):
        for m, net in enumerate(loop):
            linear = net[2 * k]
            torch.testing.assert_close(layer.weight.grad[m], linear.weight.grad.T, rtol=1e-5, atol=1e-6)
            torch.testing.assert_close(layer.bias.grad[m, 0], linear.bias.grad, rtol=1e-5, atol=1e-6)


def test_members_are_independent():
    stacked = StackedMLP(4, 5, (8,), 1, None, torch.Generator().manual_seed(0))
    x = torch.randn(4, 7, 5)
    stacked(x)[2].sum().backward()  # a loss on member 2 only
    for layer in stacked.layers:
        assert torch.count_nonzero(layer.weight.grad[[0, 1, 3]]) == 0
        assert torch.count_nonzero(layer.weight.grad[2]) > 0


def test_initialization_is_seeded_and_like_nn_linear():
    a = StackedMLP(2, 100, (50,), 3, None, torch.Generator().manual_seed(5))
    b = StackedMLP(2, 100, (50,), 3, None, torch.Generator().manual_seed(5))
    for pa, pb in zip(a.parameters(), b.parameters()):
        torch.testing.assert_close(pa, pb, rtol=0, atol=0)
    assert a.layers[0].weight.abs().max() <= 0.1 and a.layers[0].weight.abs().max() > 0.09  # U(-1/sqrt(100), 1/sqrt(100))


def test_polyak_update_moves_targets_by_tau():
    source = StackedMLP(2, 3, (4,), 1, None, torch.Generator().manual_seed(0))
    target = StackedMLP(2, 3, (4,), 1, None, torch.Generator().manual_seed(1))
    before = copy.deepcopy(target)
    polyak_update(target, source, 0.1)
    for t, b, s in zip(target.parameters(), before.parameters(), source.parameters()):
        torch.testing.assert_close(t, 0.9 * b + 0.1 * s)
