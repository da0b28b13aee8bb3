"""pcrl.algos.networks: the fruit-tree-path lookup, in-place gradients of the written-out passes."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from pcrl.algos.networks import Actor, MLPLayers, ObsTransform, TwinCritic, mlp_backward, mlp_forward, mlp_layers


def _nodes(depth: int) -> torch.Tensor:
    """Every node [row, col] of a tree of the given depth (float64, as the env gives them)."""
    return torch.tensor([[r, c] for r in range(depth + 1) for c in range(2**r)], dtype=torch.float64)


@pytest.mark.parametrize("depth", [3, 6, 7])
def test_fruit_tree_path_lookup_equals_the_formula_on_nodes(depth):
    """Batches of nodes (any size and leading shape, float64 or float32) give the formula's rows bit for bit."""
    transform = ObsTransform("fruit-tree-path", depth=depth)
    nodes = _nodes(depth)
    gen = torch.Generator().manual_seed(depth)
    for shape in [(1,), (10,), (100,), (333,), (4, 10)]:
        obs = nodes[torch.randint(0, nodes.shape[0], shape, generator=gen)]
        for batch in (obs, obs.to(torch.float32)):
            assert transform._lookup(batch.to(torch.float32).numpy()) is not None
            got, want = transform(batch), transform._formula(batch)
            assert got.dtype == want.dtype == torch.float32 and got.shape == want.shape
            assert torch.equal(got, want)


@pytest.mark.parametrize(
    "bad", [[3.0, 1.5], [7.0, 0.0], [2.0, 4.0], [-1.0, 0.0], [2.0, -1.0], [float("nan"), 0.0], [float("inf"), 0.0]]
)
def test_fruit_tree_path_of_a_non_node_goes_through_the_formula(bad):
    """A batch holding anything but a node of the depth-6 tree is not looked up; the formula's rows come back."""
    transform = ObsTransform("fruit-tree-path", depth=6)
    obs = torch.tensor([[2.0, 1.0], bad], dtype=torch.float64)
    with np.errstate(all="raise"):
        assert transform._lookup(obs.to(torch.float32).numpy()) is None
    got, want = transform(obs), transform._formula(obs)
    assert torch.equal(torch.nan_to_num(got, nan=-9.0), torch.nan_to_num(want, nan=-9.0))


def test_fruit_tree_path_table_is_left_out_for_deep_trees_and_other_kinds():
    """Beyond TABLE_MAX_DEPTH (and for the other kinds) there is no table; the formula runs."""
    deep = ObsTransform("fruit-tree-path", depth=ObsTransform.TABLE_MAX_DEPTH + 1)
    assert deep._table is None
    obs = torch.tensor([[3.0, 5.0], [13.0, 8191.0]])
    assert torch.equal(deep(obs), deep._formula(obs))
    assert ObsTransform("fruit-tree", depth=6)._table is None
    assert ObsTransform("fruit-tree-path", depth=6)._table.shape == (127, 7)


def test_mlp_layers_transposed_views_follow_in_place_updates():
    """MLPLayers.transposed are views of the weights: an in-place change shows in a forward with the old list."""
    torch.manual_seed(0)
    actor = Actor(2, 2, 3, hidden_layers=2, hidden_units=8)
    layers = mlp_layers(actor.body)
    assert isinstance(layers, MLPLayers) and len(layers.transposed) == len(layers) == 3
    x = torch.randn(5, actor.body[0].in_features)
    with torch.no_grad():
        for p in actor.parameters():
            p.mul_(0.5)
    assert torch.equal(mlp_forward(layers, x)[0], actor.body(x).detach())
    # A plain list of pairs works too.
    assert torch.equal(mlp_forward(list(layers), x)[0], actor.body(x).detach())


def test_mlp_backward_overwrites_existing_gradients_with_the_fresh_values():
    """A second backward writes into the first one's gradient tensors, with the values a fresh backward gives."""
    torch.manual_seed(1)
    actor = Actor(2, 2, 3, hidden_layers=3, hidden_units=16)
    layers = mlp_layers(actor.body)
    x, up1, up2 = torch.randn(12, actor.body[0].in_features), torch.randn(12, 3), torch.randn(12, 3)
    _, kept = mlp_forward(layers, x, keep=True)
    mlp_backward(layers, kept, up1)
    first = [p.grad for p in actor.body.parameters()]
    mlp_backward(layers, kept, up2)
    assert all(p.grad is g for p, g in zip(actor.body.parameters(), first))
    got = [p.grad.clone() for p in actor.body.parameters()]
    for p in actor.body.parameters():
        p.grad = None
    mlp_backward(layers, kept, up2)
    for a, p in zip(got, actor.body.parameters()):
        assert torch.equal(a, p.grad)
    # The kept layer inputs are not changed by the in-place ReLU derivative.
    _, again = mlp_forward(layers, x, keep=True)
    assert all(torch.equal(a, b) for a, b in zip(kept, again))


def test_twin_critic_pass_overwrites_existing_gradients_with_the_fresh_values():
    """squared_error_backward into existing gradient tensors gives what it gives from none."""
    torch.manual_seed(2)
    critic = TwinCritic(5, 2, 3, hidden_layers=2, hidden_units=16)
    fresh = copy.deepcopy(critic)
    obs, a, p, target = torch.randn(9, 5), torch.randn(9, 3), torch.rand(9, 2), torch.randn(9, 2)
    critic.squared_error_backward(obs, a, p, torch.randn(9, 2))
    held = [q.grad for q in critic.parameters()]
    loss = critic.squared_error_backward(obs, a, p, target)
    want = fresh.squared_error_backward(obs, a, p, target)
    assert torch.equal(loss, want)
    for q, q_fresh, g in zip(critic.parameters(), fresh.parameters(), held):
        assert q.grad is g and torch.equal(q.grad, q_fresh.grad)


@pytest.mark.parametrize("kind", ["identity", "fruit-tree", "fruit-tree-path"])
def test_numpy_rows_equal_forward(kind):
    """numpy_rows of float64 numpy observations is forward of the same observations, bit for bit (nodes or not)."""
    transform = ObsTransform(kind, depth=6, obs_dim=2)
    nodes = _nodes(6).numpy()
    gen = np.random.default_rng(0)
    for obs in (nodes[gen.integers(0, nodes.shape[0], 10)], np.array([[3.0, 1.5], [2.0, 1.0]]), gen.random((7, 2))):
        got = transform.numpy_rows(obs)
        want = transform(torch.as_tensor(obs)).numpy()
        assert got.dtype == np.float32 and got.shape == want.shape
        assert np.array_equal(got, want)
