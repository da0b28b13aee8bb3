"""Reference rollouts of MO-Gymnasium's MuJoCo envs for pcrl's parity tests.

Run by the reference interpreter (a venv with mo-gymnasium 1.3.2 on mujoco 2.3.3 and
numpy<2), never imported by pytest::

    .venv-ref/bin/python tests/python/mujoco_reference.py IN.npz OUT.npz

IN.npz holds, for each case k = 0..n_cases-1: ``id_k`` (the MO-Gymnasium id),
``max_steps_k`` (the time limit), ``qpos_k`` / ``qvel_k`` (one initial state per episode,
shape (E, nq) / (E, nv)) and ``actions_k`` (shape (E, T) int64 or (E, T, nu) float32).
Each episode is: ``env.reset(seed=e)``, then ``mj_resetData`` and ``set_state(qpos, qvel)``
(so the state depends on (qpos, qvel) alone, as pcrl's set_state guarantees), then steps
through the actions until terminated or truncated.

OUT.npz holds per case: ``obs0_k`` (E, obs_dim), ``obs_k`` (E, T, obs_dim),
``rewards_k`` (E, T, reward_dim) float32, ``terminated_k`` / ``truncated_k`` (E, T) bool
and ``length_k`` (E,) (steps actually taken; entries past it are zero). It is written
atomically (temporary file + os.replace).
"""

from __future__ import annotations

import os
import sys
import warnings

import numpy as np


def run_case(env_id: str, max_steps: int, qpos: np.ndarray, qvel: np.ndarray, actions: np.ndarray) -> dict:
    """Runs every episode of one case and returns its arrays."""
    import mo_gymnasium as mo_gym
    import mujoco

    env = mo_gym.make(env_id, max_episode_steps=max_steps)
    u = env.unwrapped
    episodes, horizon = actions.shape[0], actions.shape[1]
    obs_dim = env.observation_space.shape[0]
    reward_dim = u.reward_dim
    out = {
        "obs0": np.zeros((episodes, obs_dim)),
        "obs": np.zeros((episodes, horizon, obs_dim)),
        "rewards": np.zeros((episodes, horizon, reward_dim), dtype=np.float32),
        "terminated": np.zeros((episodes, horizon), dtype=bool),
        "truncated": np.zeros((episodes, horizon), dtype=bool),
        "length": np.zeros(episodes, dtype=np.int64),
    }
    for e in range(episodes):
        # Reset, then make the state a function of (qpos, qvel) alone.
        env.reset(seed=e)
        mujoco.mj_resetData(u.model, u.data)
        u.set_state(qpos[e].copy(), qvel[e].copy())
        out["obs0"][e] = u._get_obs()
        # Step until the episode ends or the actions run out.
        for t in range(horizon):
            a = int(actions[e, t]) if actions.ndim == 2 else actions[e, t]
            obs, reward, terminated, truncated, _ = env.step(a)
            out["obs"][e, t] = obs
            out["rewards"][e, t] = reward
            out["terminated"][e, t] = terminated
            out["truncated"][e, t] = truncated
            out["length"][e] = t + 1
            if terminated or truncated:
                break
    env.close()
    return out


def main(argv: list[str]) -> int:
    """Reads the cases, runs them and writes the results."""
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    warnings.simplefilter("ignore")
    cases = np.load(argv[1])
    n_cases = int(cases["n_cases"])
    result = {}
    for k in range(n_cases):
        arrays = run_case(
            str(cases[f"id_{k}"]),
            int(cases[f"max_steps_{k}"]),
            cases[f"qpos_{k}"],
            cases[f"qvel_{k}"],
            cases[f"actions_{k}"],
        )
        for name, value in arrays.items():
            result[f"{name}_{k}"] = value
    import mujoco

    result["mujoco_version"] = np.array(mujoco.__version__)
    tmp = argv[2] + ".tmp.npz"
    np.savez(tmp, **result)
    os.replace(tmp, argv[2])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
