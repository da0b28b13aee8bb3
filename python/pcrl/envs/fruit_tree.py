"""Fruit-Tree, the native C++ twin of MO-Gymnasium's ``fruit-tree-v0``."""

from __future__ import annotations

from typing import Any

import numpy as np

import pcrl_core
from pcrl.envs.native import NativeEnv

__all__ = ["FruitTreeEnv"]


class FruitTreeEnv(NativeEnv):
    """Full binary tree whose leaves carry six nutrient values; pick a path from root to leaf.

    ## Description
    The agent starts at the root of a full binary tree of depth d (5, 6 or 7) and descends one
    row per step. Each of the 2^d leaves holds a vector of six nutrients (Protein, Carbs, Fats,
    Vitamins, Minerals, Water); the objectives conflict, and every leaf is Pareto-optimal in
    6-D. This is step for step MO-Gymnasium's ``fruit-tree-v0`` (same leaf tables, same float32
    rewards), implemented in C++; ``reward_dim=k`` keeps the first k nutrients (3 <= k <= 6).

    ## Observation Space
    ``Box(0, 2^d - 1, (2,), int32)``: the pair [row, col] of the current node. Row 0 is the
    root, row d the leaves; node [row, col] has children [row + 1, 2 col] and [row + 1, 2 col + 1].

    ## Action Space
    ``Discrete(2)``: 0 goes to the left child, 1 to the right child. Leaf i is reached by the
    d-bit binary form of i, most significant bit first.

    ## Reward Space
    ``Box(0, 10, (k,), float32)``. Every step returns zeros except the d-th, which returns the
    leaf's first k nutrients cast to float32. ``pareto_front(gamma)`` gives the non-dominated
    leaf returns times gamma^(d-1) (for k = 6 all leaves, as MO-Gymnasium gives them).

    ## Starting State
    The root [0, 0]; reset is deterministic and the seed is unused.

    ## Episode Termination
    The episode terminates after exactly d steps, when a leaf is reached; it is never
    truncated. Stepping again before ``reset()`` raises RuntimeError; an action other than 0
    or 1 raises ValueError.

    ## Version History
    - v0: pcrl's native port of MO-Gymnasium 1.3.2's ``fruit-tree-v0`` (identical observations,
      rewards and termination), plus the ``reward_dim`` option.
    """

    def __init__(self, depth: int = 6, reward_dim: int = 6, render_mode: str | None = None) -> None:
        super().__init__("fruit-tree-v0", render_mode=render_mode, depth=depth, reward_dim=reward_dim)
        self.tree_depth = int(depth)

    def _init_arguments(self) -> tuple[tuple[Any, ...], dict[str, Any]]:
        return (), {"depth": self.tree_depth, "reward_dim": self.reward_dim, "render_mode": self.render_mode}

    @property
    def depth(self) -> int:
        """The tree depth d."""
        return self.tree_depth

    @property
    def current_state(self) -> np.ndarray:
        """The current node [row, col] as int32 (MO-Gymnasium's attribute name)."""
        core: pcrl_core.FruitTreeEnv = self._core
        return np.array([core.row, core.col], dtype=np.int32)

    def leaf_returns(self, gamma: float = 1.0) -> np.ndarray:
        """Every leaf's first k nutrients times gamma^(d-1): a (2^d, k) float64 array, leaf order."""
        return self._core.leaf_returns(float(gamma))

    def pareto_front(self, gamma: float = 1.0) -> list[np.ndarray]:
        """The discounted Pareto front: the non-dominated rows of ``leaf_returns(gamma)``.

        For k = 6 this is every leaf, exactly MO-Gymnasium's ``pareto_front(gamma)`` (a list
        of float64 arrays in leaf order).
        """
        return list(self._core.pareto_front(float(gamma)))
