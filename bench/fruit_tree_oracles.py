"""What a perfect policy of each kind scores on Fruit-Tree's test grid.

For every test preference p of the 0.1 grid (66 / 286 / 1001 / 3003 preferences for k = 3..6)
a greedy policy ends in one leaf. This script picks, for each p, the leaf that a perfect
policy of each kind would reach and scores the set the way ``pcrl eval`` does (HV with the
origin as reference, CS, distinct values):

- LS: the leaf maximizing p . v (what linear scalarization converges to at its optimum);
- CS: the leaf maximizing cos(p, v);
- CS-ND: the non-dominated leaf maximizing cos(p, v) (the Pareto leaf nearest the ray along
  p, what PreCo's Pareto-improving, similarity-seeking update aims at);
- Psi-ND: the non-dominated leaf maximizing Psi(p, v) of eq. 8. (Over all leaves Psi favours
  small leaves near the ray, which is why PreCo pairs it with Pareto improvement.)

These are upper bounds of what training can reach with the mode of the policy, so they say
how far HV on this grid can separate the methods at all.

Usage:
    PYTHONPATH=build:python python bench/fruit_tree_oracles.py [--depth 6] [--gamma 1.0]
"""

from __future__ import annotations

import argparse

import numpy as np

import pcrl_core


def oracle_leaves(values: np.ndarray, prefs: np.ndarray) -> dict[str, np.ndarray]:
    """Index of the leaf each perfect policy picks for every preference (row of prefs)."""
    unit_p = prefs / np.linalg.norm(prefs, axis=1, keepdims=True)
    unit_v = values / np.linalg.norm(values, axis=1, keepdims=True)
    cos = unit_p @ unit_v.T
    nd = np.zeros(len(values), dtype=bool)
    nd[pcrl_core.non_dominated(values)] = True
    psi = np.array([[pcrl_core.psi(p, v) if nd[j] else -np.inf for j, v in enumerate(values)] for p in prefs])
    return {
        "LS": np.argmax(prefs @ values.T, axis=1),
        "CS": np.argmax(cos, axis=1),
        "CS-ND": np.argmax(np.where(nd, cos, -np.inf), axis=1),
        "Psi-ND": np.argmax(psi, axis=1),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--depth", type=int, default=6, help="Fruit-Tree depth (5, 6 or 7)")
    parser.add_argument("--gamma", type=float, default=1.0, help="discount of the leaf returns")
    parser.add_argument("--resolution", type=float, default=0.1, help="test grid step")
    args = parser.parse_args(argv)
    print(f"{'k':>2} {'prefs':>5} {'policy':>6} {'distinct':>8} {'HV':>10} {'% of max':>8} {'CS':>6}")
    for k in range(3, 7):
        env = pcrl_core.FruitTreeEnv(depth=args.depth, reward_dim=k)
        values = np.asarray(env.leaf_returns(args.gamma), dtype=np.float64)
        prefs = pcrl_core.preference_grid(k, args.resolution)
        best = pcrl_core.hypervolume(values, np.zeros(k))
        for name, idx in oracle_leaves(values, prefs).items():
            chosen = values[idx]
            hv = pcrl_core.hypervolume(np.unique(chosen, axis=0), np.zeros(k))
            cs = np.mean(
                np.sum(prefs * chosen, axis=1) / np.linalg.norm(prefs, axis=1) / np.linalg.norm(chosen, axis=1)
            )
            print(
                f"{k:>2} {len(prefs):>5} {name:>6} {len(np.unique(idx)):>8} {hv:>10.1f} "
                f"{100 * hv / best:>7.1f}% {cs:>6.3f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
