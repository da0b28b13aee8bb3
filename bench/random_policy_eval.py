"""HV and CS of the uniformly random policy on an env's test grid: the floor any agent should beat.

The paper's MO-Reacher table (Table 11) lists a random policy beside the methods; its HV
reference point is not stated, so ratios to this floor are what carries over between the two.
The evaluation is ``pcrl.evaluate.evaluate`` with the env's preset (the same grid, episodes,
discount and reference point as ``pcrl eval``) and a policy that ignores obs and p: a uniform
action index for discrete envs, a float32 action uniform in the action box for continuous ones
(MO-Hopper, MO-Ant).

Usage:
    PYTHONPATH=build:python python bench/random_policy_eval.py [--env mo-reacher] [--seed 0]
    python bench/random_policy_eval.py --env mo-hopper-2obj
"""

from __future__ import annotations

import argparse

import numpy as np

from pcrl.config import build_config
from pcrl.evaluate import evaluate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="mo-reacher", help="an env profile (fruit-tree, mo-reacher, mo-ant-2obj, ...)")
    parser.add_argument("--reward-dim", type=int, default=None, help="objectives (fruit-tree: 3..6)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the actions and the env resets")
    parser.add_argument("--episodes", type=int, default=None, help="episodes per test preference")
    args = parser.parse_args(argv)
    config = build_config(args.env, None, {"reward_dim": args.reward_dim, "seed": args.seed})
    probe = config.profile.make_vec(config, 1, 0)
    space = probe.single_action_space
    probe.close()
    rng = np.random.default_rng(args.seed)

    def policy(obs: np.ndarray, prefs: np.ndarray) -> np.ndarray:
        # Continuous actions: uniform in the box; discrete: a uniform action index.
        if hasattr(space, "low"):
            return rng.uniform(space.low, space.high, size=(obs.shape[0], *space.shape)).astype(np.float32)
        return rng.integers(int(space.n), size=obs.shape[0])

    result = evaluate(policy, config, episodes=args.episodes)
    for key in sorted(result.metrics):
        print(f"{key} = {result.metrics[key]:.6g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
