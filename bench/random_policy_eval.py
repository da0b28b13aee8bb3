"""HV and CS of the uniformly random policy on an env's test grid: the floor any agent should beat.

The paper's MO-Reacher table (Table 11) lists a random policy beside the methods; its HV
reference point is not stated, so ratios to this floor are what carries over between the two.
The evaluation is ``pcrl.evaluate.evaluate`` with the env's preset (the same grid, episodes,
discount and reference point as ``pcrl eval``) and a policy that ignores obs and p.

Usage:
    PYTHONPATH=build:python python bench/random_policy_eval.py [--env mo-reacher] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np

from pcrl.config import build_config
from pcrl.evaluate import evaluate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="mo-reacher", help="an env profile with discrete actions (fruit-tree, mo-reacher)")
    parser.add_argument("--reward-dim", type=int, default=None, help="objectives (fruit-tree: 3..6)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the actions and the env resets")
    parser.add_argument("--episodes", type=int, default=None, help="episodes per test preference")
    args = parser.parse_args(argv)
    config = build_config(args.env, None, {"reward_dim": args.reward_dim, "seed": args.seed})
    probe = config.profile.make_vec(config, 1, 0)
    num_actions = int(probe.single_action_space.n)
    probe.close()
    rng = np.random.default_rng(args.seed)

    def policy(obs: np.ndarray, prefs: np.ndarray) -> np.ndarray:
        return rng.integers(num_actions, size=obs.shape[0])

    result = evaluate(policy, config, episodes=args.episodes)
    for key in sorted(result.metrics):
        print(f"{key} = {result.metrics[key]:.6g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
