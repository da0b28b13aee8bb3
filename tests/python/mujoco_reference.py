"""Reference rollouts of MO-Gymnasium's MuJoCo envs for pcrl's parity tests.

Run by the reference interpreter (a venv with mo-gymnasium 1.3.2 on mujoco 2.3.3 and
numpy<2), never imported by pytest::

    .venv-ref/bin/python tests/python/mujoco_reference.py IN.npz OUT.npz

IN.npz holds, for each case k = 0..n_cases-1: ``id_k`` (the MO-Gymnasium id),
``max_steps_k`` (the time limit), ``warmstart_k`` (E, nv), ``qpos_k`` / ``qvel_k`` (one
initial state per episode, shape (E, nq) / (E, nv)), ``actions_k`` (shape (E, T) int64, or
(E, T, nu) float32 or float64: each step gets ``actions[e, t]`` with the array's dtype, as a
Gymnasium user passes it) and the mid-episode state changes ``set_at_k`` (E, S) int64 (the
step before which ``set_state`` is called, -1 for none), ``set_qpos_k`` (E, S, nq) and
``set_qvel_k`` (E, S, nv).

Each episode is Gymnasium's own call sequence: ``env.reset(seed=e)``; then mjData's
``qacc_warmstart`` is overwritten with ``warmstart[e]`` (pcrl's value after its own reset:
mj_forward writes the warm start, so after a reset it carries the reset noise, and the two
noise streams differ by design); then ``set_state(qpos[e], qvel[e])``, and steps through the
actions until terminated or truncated, calling ``set_state`` (qpos and qvel, then
mj_forward, nothing reset) before the steps listed in ``set_at``.

With ``noise_seeds`` (S,) in IN.npz, OUT.npz also gets ``noise_<id>`` (S, nq + nv): the
state after ``reset(seed=s)`` of each id in ``noise_ids``. With ``warm_seeds`` it gets
``warm_obs`` (len(warm_seeds), 20, obs_dim): mo-ant-v5 reset with each seed, then the same
``set_state(warm_qpos, warm_qvel)`` and 20 steps of ``warm_action``, untouched otherwise.

OUT.npz holds per case: ``obs0_k`` (E, obs_dim), ``obs_k`` (E, T, obs_dim), ``set_obs_k``
(E, S, obs_dim: the observation right after each mid-episode set_state), ``rewards_k``
(E, T, reward_dim) float32, ``terminated_k`` / ``truncated_k`` (E, T) bool and ``length_k``
(E,) (steps actually taken; entries past it are zero), and ``mujoco_version``. It is written
atomically (temporary file + os.replace).
"""

from __future__ import annotations

import os
import sys
import warnings

import numpy as np


def run_case(
    env_id: str,
    max_steps: int,
    warmstart: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    actions: np.ndarray,
    set_at: np.ndarray,
    set_qpos: np.ndarray,
    set_qvel: np.ndarray,
) -> dict:
    """Runs every episode of one case and returns its arrays."""
    import mo_gymnasium as mo_gym

    env = mo_gym.make(env_id, max_episode_steps=max_steps)
    u = env.unwrapped
    episodes, horizon = actions.shape[0], actions.shape[1]
    obs_dim = env.observation_space.shape[0]
    reward_dim = u.reward_dim
    out = {
        "obs0": np.zeros((episodes, obs_dim)),
        "obs": np.zeros((episodes, horizon, obs_dim)),
        "set_obs": np.zeros((episodes, set_at.shape[1], obs_dim)),
        "rewards": np.zeros((episodes, horizon, reward_dim), dtype=np.float32),
        "terminated": np.zeros((episodes, horizon), dtype=bool),
        "truncated": np.zeros((episodes, horizon), dtype=bool),
        "length": np.zeros(episodes, dtype=np.int64),
    }
    for e in range(episodes):
        # Gymnasium's reset, pcrl's warm start, then Gymnasium's set_state.
        env.reset(seed=e)
        u.data.qacc_warmstart[:] = warmstart[e]
        u.set_state(qpos[e].copy(), qvel[e].copy())
        out["obs0"][e] = u._get_obs()
        # Step until the episode ends or the actions run out, changing the state where asked.
        for t in range(horizon):
            for s in np.flatnonzero(set_at[e] == t):
                u.set_state(set_qpos[e, s].copy(), set_qvel[e, s].copy())
                out["set_obs"][e, s] = u._get_obs()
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


def reset_noise(env_id: str, seeds: np.ndarray) -> np.ndarray:
    """The state [qpos, qvel] right after reset(seed=s), one row per seed."""
    import mo_gymnasium as mo_gym

    env = mo_gym.make(env_id)
    rows = []
    for s in seeds:
        env.reset(seed=int(s))
        rows.append(env.unwrapped.state_vector().copy())
    env.close()
    return np.array(rows)


def warm_start_spread(seeds: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, action: np.ndarray) -> np.ndarray:
    """mo-ant-v5: reset(seed), set_state(qpos, qvel), 20 steps; the observations per seed."""
    import mo_gymnasium as mo_gym

    env = mo_gym.make("mo-ant-v5")
    out = []
    for s in seeds:
        env.reset(seed=int(s))
        env.unwrapped.set_state(qpos.copy(), qvel.copy())
        out.append([env.step(action)[0] for _ in range(20)])
    env.close()
    return np.array(out)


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
            cases[f"warmstart_{k}"],
            cases[f"qpos_{k}"],
            cases[f"qvel_{k}"],
            cases[f"actions_{k}"],
            cases[f"set_at_{k}"],
            cases[f"set_qpos_{k}"],
            cases[f"set_qvel_{k}"],
        )
        for name, value in arrays.items():
            result[f"{name}_{k}"] = value
    if "noise_seeds" in cases:
        for env_id in cases["noise_ids"]:
            result[f"noise_{env_id}"] = reset_noise(str(env_id), cases["noise_seeds"])
    if "warm_seeds" in cases:
        result["warm_obs"] = warm_start_spread(
            cases["warm_seeds"], cases["warm_qpos"], cases["warm_qvel"], cases["warm_action"]
        )
    import mujoco

    result["mujoco_version"] = np.array(mujoco.__version__)
    tmp = argv[2] + ".tmp.npz"
    np.savez(tmp, **result)
    os.replace(tmp, argv[2])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
