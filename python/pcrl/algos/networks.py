"""Preference-conditioned networks of PCRL-PPO and the observation scaling they read.

Both networks take the pair (s, p): the (scaled) observation concatenated with the
preference. The actor outputs the logits of a categorical policy pi(a | s, p); the critic
outputs m values, one per objective (v(s, p) of eq. 27). Paper default: 3 hidden layers of
256 ReLU units each (tables 12 and 13).
"""

from __future__ import annotations

import torch
from torch import nn


def mlp(in_dim: int, out_dim: int, hidden_layers: int, hidden_units: int) -> nn.Sequential:
    """A ReLU multi-layer perceptron with ``hidden_layers`` layers of ``hidden_units`` units."""
    layers: list[nn.Module] = []
    width = in_dim
    for _ in range(hidden_layers):
        layers += [nn.Linear(width, hidden_units), nn.ReLU()]
        width = hidden_units
    layers.append(nn.Linear(width, out_dim))
    return nn.Sequential(*layers)


class ObsTransform(nn.Module):
    """Turns raw observations into network inputs; no parameters, the same at train and test time.

    ``kind="fruit-tree-path"`` (the Fruit-Tree default): the node [row, col] becomes its path
    from the root, ``depth + 1`` numbers: row / depth, then for each level j < depth the
    action taken there as -1 (left) / +1 (right), or 0 below the node's row. Action j is bit
    (row - 1 - j) of col. Nearby-looking [row, col] pairs of different subtrees get clearly
    different inputs, which a 2-number input cannot give a small MLP.
    ``kind="fruit-tree"``: the 2 numbers [row / depth, (col + 0.5) / 2^row] (the depth fraction
    and the centre of the node's interval in [0, 1]).
    ``kind="identity"``: the observation is passed through (MO-Reacher's cos/sin/0.1·velocity
    entries are already of order one).
    """

    KINDS = ("identity", "fruit-tree", "fruit-tree-path")

    def __init__(self, kind: str = "identity", depth: int = 6, obs_dim: int = 2):
        super().__init__()
        if kind not in self.KINDS:
            raise ValueError(f"kind: expected one of {self.KINDS}, got {kind!r}")
        self.kind = kind
        self.depth = int(depth)
        self.in_dim = int(obs_dim)
        self.register_buffer("levels", torch.arange(self.depth, dtype=torch.float32), persistent=False)

    @property
    def out_dim(self) -> int:
        """Length of the transformed observation."""
        return {"identity": self.in_dim, "fruit-tree": 2, "fruit-tree-path": self.depth + 1}[self.kind]

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Returns the transformed observation batch (float32, same leading shape)."""
        obs = obs.to(torch.float32)
        if self.kind == "identity":
            return obs
        row, col = obs[..., 0], obs[..., 1]
        if self.kind == "fruit-tree":
            centre = (col + 0.5) / torch.exp2(row)
            return torch.stack((row / self.depth, centre), dim=-1)
        # Level j's action is bit (row - 1 - j) of col, for the levels above the node.
        shift = (row.unsqueeze(-1) - 1.0 - self.levels).clamp(min=0.0)
        bits = torch.remainder(torch.floor(col.unsqueeze(-1) / torch.exp2(shift)), 2.0)
        above = (self.levels < row.unsqueeze(-1)).to(torch.float32)
        return torch.cat(((row / self.depth).unsqueeze(-1), above * (2.0 * bits - 1.0)), dim=-1)


class Actor(nn.Module):
    """Categorical policy pi(a | s, p): an MLP from [scaled s, p] to the action logits."""

    def __init__(self, obs_dim: int, reward_dim: int, num_actions: int, hidden_layers: int = 3,
                 hidden_units: int = 256, transform: ObsTransform | None = None):
        super().__init__()
        self.transform = transform if transform is not None else ObsTransform(obs_dim=obs_dim)
        self.body = mlp(self.transform.out_dim + reward_dim, num_actions, hidden_layers, hidden_units)

    def forward(self, obs: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """Returns the logits (..., num_actions) for observations and preferences."""
        return self.body(torch.cat((self.transform(obs), p.to(torch.float32)), dim=-1))


class Critic(nn.Module):
    """Multi-objective value v(s, p): an MLP from [scaled s, p] to m values."""

    def __init__(self, obs_dim: int, reward_dim: int, hidden_layers: int = 3, hidden_units: int = 256,
                 transform: ObsTransform | None = None):
        super().__init__()
        self.transform = transform if transform is not None else ObsTransform(obs_dim=obs_dim)
        self.body = mlp(self.transform.out_dim + reward_dim, reward_dim, hidden_layers, hidden_units)

    def forward(self, obs: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """Returns the value vectors (..., m)."""
        return self.body(torch.cat((self.transform(obs), p.to(torch.float32)), dim=-1))


__all__ = ["mlp", "ObsTransform", "Actor", "Critic"]
