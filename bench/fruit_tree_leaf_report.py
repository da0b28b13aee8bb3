"""Which leaves a Fruit-Tree PPO run's agent reaches, against the leaves perfect policies pick.

For every test preference of the run's grid (0.1) this reads the greedy leaf from the run's
eval.csv and compares it with the perfect-LS leaf (argmax p . v) and the aligned leaf (the
non-dominated leaf nearest the ray of p, ``pcrl.oracles``), and counts the greedy leaves that
are supported (maximizers of w . v for some w >= 0, ``pcrl.oracles.supported_leaves``) and those
that are unsupported with a better mixture on their own ray (``hull_ray_factor`` > 1). It then
computes the agent's exact leaf distribution under sampling (all 2^depth action paths, their
probabilities multiplied along the path): the mass on the aligned and on the LS leaf, the mass
of the most likely leaf, the entropy of the leaf distribution (nats) and the CS of the exact mean
return.

Usage:
    python bench/fruit_tree_leaf_report.py RUN [RUN ...]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from types import SimpleNamespace

import numpy as np

import pcrl
import pcrl_core
from pcrl.envs.profiles import get_profile
from pcrl.oracles import hull_ray_factor, oracle_leaves, supported_leaves


def greedy_leaves(run: Path, leaves: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The test preferences (K, m) of a run's eval.csv and the index of the leaf its greedy agent reached for each."""
    with open(run / "eval.csv", newline="") as f:
        rows = list(csv.reader(f))
    head, data = rows[0], np.asarray(rows[1:], dtype=np.float64)
    m = sum(name.startswith("p") and name[1:].isdigit() for name in head)
    prefs, values = data[:, :m], data[:, m : 2 * m]
    return prefs, np.array([np.argmin(np.abs(leaves - v).sum(1)) for v in values])


def leaf_distribution(agent, env, prefs: np.ndarray, leaves: np.ndarray, depth: int) -> np.ndarray:
    """(K, leaves) probability of each leaf under the agent's sampling policy, exactly, for every preference."""
    n = 1 << depth
    paths = np.array([[(j >> (depth - 1 - t)) & 1 for t in range(depth)] for j in range(n)])
    out = np.zeros((len(prefs), len(leaves)))
    for i, p in enumerate(prefs):
        obs, _ = env.reset()
        log_mass = np.zeros(n)
        returns = np.zeros((n, leaves.shape[1]))
        for t in range(depth):
            probs = agent.action_probs(np.asarray(obs), np.repeat(p[None], n, 0))
            log_mass += np.log(probs[np.arange(n), paths[:, t]] + 1e-300)
            obs, rewards, _, _, _ = env.step(paths[:, t])
            returns += np.asarray(rewards)
        index = np.array([np.argmin(np.abs(leaves - v).sum(1)) for v in returns])
        np.add.at(out[i], index, np.exp(log_mass))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="Fruit-Tree PPO run directories (with eval.csv)")
    args = parser.parse_args(argv)
    for run in args.runs:
        agent = pcrl.load(run)
        config = agent.config
        settings = SimpleNamespace(depth=config.depth, reward_dim=config.reward_dim, eval_gamma=1.0)
        leaves = np.asarray(get_profile("fruit-tree").leaves(settings), dtype=np.float64)
        prefs, got = greedy_leaves(run, leaves)
        picks = oracle_leaves(leaves, prefs, ("ls", "aligned"))
        supported = supported_leaves(leaves)
        beyond = np.array([not supported[j] and hull_ray_factor(leaves, j) > 1 + 1e-6 for j in range(len(leaves))])
        env = config.profile.make_vec(config, 1 << config.depth, 0)
        try:
            mass = leaf_distribution(agent, env, prefs, leaves, config.depth)
        finally:
            env.close()
        rows = np.arange(len(prefs))
        entropy = -np.sum(mass * np.log(np.where(mass > 0, mass, 1.0)), axis=1)
        mean = mass @ leaves
        cs = np.mean([pcrl_core.cosine_similarity(p, v) for p, v in zip(prefs, mean)])
        hit_aligned, hit_ls = np.mean(got == picks["aligned"]), np.mean(got == picks["ls"])
        on_aligned, on_ls = mass[rows, picks["aligned"]].mean(), mass[rows, picks["ls"]].mean()
        print(
            f"{run.name}: k={config.reward_dim} greedy distinct {np.unique(got).size} "
            f"(aligned {np.unique(picks['aligned']).size}), greedy = aligned leaf {hit_aligned:.2f}, "
            f"= LS leaf {hit_ls:.2f}, on a supported leaf {supported[got].mean():.3f}, "
            f"on an unsupported leaf below a mixture on its ray {beyond[got].mean():.3f}; "
            f"sampling: mass on aligned {on_aligned:.3f}, on LS {on_ls:.3f}, "
            f"top leaf {mass.max(1).mean():.3f}, leaf entropy {entropy.mean():.2f} nats, "
            f"CS of the exact mean return {cs:.4f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
