"""How much of Fruit-Tree's aligned targets the PPO trainer can learn when its update already knows them.

A probe of the learner, not a method: PCRL-PPO trains as ``pcrl train fruit-tree`` does, except
that the MOO core's direction d is replaced by an oracle score of each sample's own outcome
against the leaf a perfect policy picks for the sample's preference (``pcrl.oracles``:
``aligned``, the non-dominated leaf nearest the ray of p, or ``ls``). The outcome of a sample is
the leaf whose direction is nearest its return-to-go (a leaf's return-to-go is the leaf discounted,
so its direction is the leaf's; returns bootstrapped at an update boundary are matched the same way).
Scores:

- ``hit``: 1 where the outcome is the target leaf, else 0;
- ``cos``: the cosine between the outcome's return and the target leaf;
- ``dist``: minus the distance between the outcome leaf and the target leaf.

d is then normalized as the run's ``--direction-normalization`` says, and the PPO epochs, the
critic, the entropy bonus and the evaluation are the trainer's own. If the trainer cannot reach a
target with the answer in its update signal, no direction can make it reach it at that budget
(bench/RESULTS.md, issue 15).

Usage (every argument after ``--`` goes to ``pcrl train fruit-tree``):

    python bench/fruit_tree_oracle_probe.py --score dist [--target aligned] -- --reward-dim 3 --seed 0 \\
        --direction-normalization batch --run-dir DIR --no-plots
"""

from __future__ import annotations

import argparse
import sys
from types import SimpleNamespace
from typing import Any

import numpy as np
import torch

from pcrl.algos import ppo
from pcrl.envs.profiles import get_profile
from pcrl.oracles import oracle_leaves

#: The oracle scores of a sample's outcome.
SCORES = ("hit", "cos", "dist")


def outcome_leaves(returns: np.ndarray, leaves: np.ndarray) -> np.ndarray:
    """Index of the leaf whose direction is nearest each return (B, m) (cosine; a zero return gets leaf 0)."""
    unit_leaves = leaves / np.linalg.norm(leaves, axis=1, keepdims=True)
    norms = np.linalg.norm(returns, axis=1, keepdims=True)
    unit = np.divide(returns, norms, out=np.zeros_like(returns), where=norms > 0)
    return np.argmax(unit @ unit_leaves.T, axis=1)


def oracle_scores(
    returns: np.ndarray, prefs: np.ndarray, leaves: np.ndarray, score: str, target: str = "aligned"
) -> np.ndarray:
    """The oracle's d (B,) float64 for samples with returns (B, m) and preferences (B, m)."""
    if score not in SCORES:
        raise ValueError(f"score: expected one of {', '.join(SCORES)}, got {score!r}")
    returns = np.asarray(returns, dtype=np.float64)
    goal = oracle_leaves(leaves, np.asarray(prefs, dtype=np.float64), (target,))[target]
    got = outcome_leaves(returns, leaves)
    if score == "hit":
        return (got == goal).astype(np.float64)
    if score == "cos":
        norms = np.linalg.norm(returns, axis=1)
        dots = np.sum(returns * leaves[goal], axis=1)
        return np.divide(dots, norms * np.linalg.norm(leaves[goal], axis=1), out=np.zeros(len(norms)), where=norms > 0)
    return -np.linalg.norm(leaves[got] - leaves[goal], axis=1)


def oracle_direction(leaves: np.ndarray, score: str, target: str) -> Any:
    """A drop-in for ``ppo.update_direction`` that returns the oracle's d (and the batch's J and groups)."""

    def direction(config, batch, group_prefs, group_values, lam, sphere=False):
        present, groups = np.unique(batch.env_index.numpy(), return_inverse=True)
        prefs = np.asarray(group_prefs)[present][groups]
        d = oracle_scores(batch.returns.numpy(), prefs, leaves, score, target)
        return torch.as_tensor(d, dtype=torch.float32), batch.J.numpy(), groups.astype(np.int64)

    return direction


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    train_args = argv[argv.index("--") + 1 :] if "--" in argv else []
    own = argv[: argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--score", choices=SCORES, default="dist", help="the oracle's score of an outcome")
    parser.add_argument("--target", choices=("aligned", "ls"), default="aligned", help="the perfect policy aimed at")
    args = parser.parse_args(own)
    train = argparse.ArgumentParser(add_help=False)
    train.add_argument("--reward-dim", type=int, default=6)
    train.add_argument("--depth", type=int, default=6)
    known, _ = train.parse_known_args(train_args)
    settings = SimpleNamespace(depth=known.depth, reward_dim=known.reward_dim, eval_gamma=1.0)
    leaves = np.asarray(get_profile("fruit-tree").leaves(settings), dtype=np.float64)
    ppo.update_direction = oracle_direction(leaves, args.score, args.target)
    import pcrl.cli

    return pcrl.cli.main(["train", "fruit-tree", *train_args])


if __name__ == "__main__":
    sys.exit(main())
