"""What a perfect policy of each kind scores on Fruit-Tree's test grid.

For every test preference p of the 0.1 grid (66 / 286 / 1001 / 3003 preferences for k = 3..6)
a greedy policy ends in one leaf. This script picks, for each p, the leaf that a perfect
policy of each kind would reach (``pcrl.oracles.oracle_leaves``) and scores the set the way
``pcrl eval`` does (HV with the origin as reference, CS, distinct values):

- ls: the leaf maximizing p . v (what linear scalarization converges to at its optimum);
- cs: the leaf maximizing cos(p, v);
- aligned: the non-dominated leaf maximizing cos(p, v) (the Pareto leaf nearest the ray along
  p, what PreCo's Pareto-improving, similarity-seeking update aims at);
- psi: the non-dominated leaf maximizing Psi(p, v) of eq. 8. (Over all leaves Psi favours
  small leaves near the ray, which is why PreCo pairs it with Pareto improvement.)
- supported: the supported leaf (a maximizer of w . v for some w >= 0) maximizing cos(p, v),
  the greedy ceiling of a policy whose mode is a supported leaf (see ``pcrl.oracles``).

These are upper bounds of what training can reach with the mode of the policy, so they say
how far HV on this grid can separate the methods at all. A second table counts the leaves:
non-dominated, supported, and the unsupported ones split by ``hull_ray_factor`` (> 1: a mixture
of leaves on the leaf's own ray is better in every objective).

Usage:
    python bench/fruit_tree_oracles.py [--depth 6] [--gamma 1.0] [--resolution 0.1]
"""

from __future__ import annotations

import argparse

import numpy as np

import pcrl_core
from pcrl.oracles import hull_ray_factor, oracle_leaves, score_choice, supported_leaves


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--depth", type=int, default=6, help="Fruit-Tree depth (5, 6 or 7)")
    parser.add_argument("--gamma", type=float, default=1.0, help="discount of the leaf returns")
    parser.add_argument("--resolution", type=float, default=0.1, help="test grid step")
    args = parser.parse_args(argv)
    print(f"{'k':>2} {'prefs':>5} {'policy':>9} {'distinct':>8} {'HV':>10} {'% of max':>8} {'CS':>6}")
    counts = []
    for k in range(3, 7):
        env = pcrl_core.FruitTreeEnv(depth=args.depth, reward_dim=k)
        values = np.asarray(env.leaf_returns(args.gamma), dtype=np.float64)
        prefs = np.asarray(pcrl_core.preference_grid(k, args.resolution))
        front = np.asarray(pcrl_core.non_dominated(values))
        best = pcrl_core.hypervolume(np.ascontiguousarray(values[front]), np.zeros(k))
        for name, idx in oracle_leaves(values, prefs).items():
            s = score_choice(values, prefs, idx, np.zeros(k))
            print(
                f"{k:>2} {len(prefs):>5} {name:>9} {s['distinct_values']:>8} {s['hypervolume']:>10.1f} "
                f"{100 * s['hypervolume'] / best:>7.1f}% {s['cosine_similarity']:>6.3f}"
            )
        mask = supported_leaves(values)
        beyond = sum(hull_ray_factor(values, j) > 1 + 1e-6 for j in front if not mask[j])
        counts.append((k, len(front), int(mask.sum()), int(len(front) - mask.sum()), beyond))
    print(f"\n{'k':>2} {'non-dominated':>13} {'supported':>9} {'unsupported':>11} {'of them t > 1':>13}")
    for k, nd, sup, uns, beyond in counts:
        print(f"{k:>2} {nd:>13} {sup:>9} {uns:>11} {beyond:>13}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
