"""pcrl's native MuJoCo envs against MO-Gymnasium, and their Python-facing behaviour.

The parity reference is MO-Gymnasium 1.3.2 on mujoco 2.3.3 (bit-identical to Debian's
MuJoCo 2.2.2 on these models), run in its own venv through tests/python/mujoco_reference.py.
Its interpreter is $PCRL_REF_PYTHON, by default <repo>/.venv-ref/bin/python.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pcrl_core

REPO = Path(__file__).resolve().parents[2]
REFERENCE_SCRIPT = Path(__file__).resolve().with_name("mujoco_reference.py")



def reference_python() -> str:
    """Returns the reference interpreter, or fails saying how to create it."""
    python = os.environ.get("PCRL_REF_PYTHON", str(REPO / ".venv-ref" / "bin" / "python"))
    if not Path(python).exists():
        pytest.fail(
            f"the MuJoCo parity reference interpreter {python} does not exist. Create it with\n"
            "  python3.11 -m venv .venv-ref && .venv-ref/bin/pip install mo-gymnasium==1.3.2 "
            "mujoco==2.3.3 'numpy<2' imageio packaging\n"
            "in the repository root, or point PCRL_REF_PYTHON at such an interpreter."
        )
    return python


def reference_site_packages() -> Path:
    """Returns the site-packages directory of the reference interpreter."""
    out = subprocess.run(
        [reference_python(), "-c", "import gymnasium, os; print(os.path.dirname(os.path.dirname(gymnasium.__file__)))"],
        capture_output=True, text=True, check=True, timeout=60,
    )
    return Path(out.stdout.strip())


def make_actions(kind: str, rng: np.random.Generator, episodes: int, horizon: int, nu: int) -> np.ndarray:
    """Action sequences of several kinds: random, extreme, out of range, small, zero."""
    if kind == "discrete":
        return rng.integers(0, 9, size=(episodes, horizon)).astype(np.int64)
    styles = rng.integers(0, 5, size=episodes)
    actions = np.empty((episodes, horizon, nu), dtype=np.float32)
    for e, style in enumerate(styles):
        if style == 0:
            a = rng.uniform(-1, 1, (horizon, nu))
        elif style == 1:
            a = rng.choice([-1.0, 1.0], (horizon, nu))
        elif style == 2:
            a = rng.uniform(-3, 3, (horizon, nu))
        elif style == 3:
            a = 0.1 * rng.standard_normal((horizon, nu))
        else:
            a = np.zeros((horizon, nu))
        actions[e] = a
    return actions


# (pcrl id, MO-Gymnasium id, episodes, horizon, time limit)
CASES = [
    ("mo-reacher-v5", "mo-reacher-v5", 12, 50, 50),
    ("mo-reacher-v5", "mo-reacher-v5", 3, 250, 250),
    ("mo-hopper-v5", "mo-hopper-v5", 30, 250, 1000),
    ("mo-hopper-2obj-v5", "mo-hopper-2obj-v5", 10, 250, 1000),
    ("mo-ant-v5", "mo-ant-v5", 10, 250, 1000),
    ("mo-ant-2obj-v5", "mo-ant-2obj-v5", 5, 250, 1000),
]


def initial_states(env, rng: np.random.Generator, episodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Initial states from pcrl's reset stream, some with larger velocities."""
    qpos, qvel = [], []
    for e in range(episodes):
        env.seed(int(rng.integers(0, 2**31)))
        env.reset()
        s = env.state_vector()
        p, v = s[: env.nq].copy(), s[env.nq :].copy()
        if e % 3 == 2 and env.spec.id != "mo-reacher-v5":
            v += 0.5 * rng.standard_normal(v.shape)
        if e % 3 == 2 and env.spec.id == "mo-reacher-v5":
            p[:2] += rng.uniform(-2, 2, 2)
            v[:2] += rng.uniform(-3, 3, 2)
        qpos.append(p)
        qvel.append(v)
    return np.array(qpos), np.array(qvel)


def run_pcrl(pcrl_id: str, limit: int, qpos: np.ndarray, qvel: np.ndarray, actions: np.ndarray) -> dict:
    """pcrl's rollouts, in the layout mujoco_reference.py writes."""
    env = pcrl_core.make_env(pcrl_id, max_episode_steps=limit)
    episodes, horizon = actions.shape[:2]
    out = {
        "obs0": np.zeros((episodes, env.spec.obs_dim)),
        "obs": np.zeros((episodes, horizon, env.spec.obs_dim)),
        "rewards": np.zeros((episodes, horizon, env.spec.reward_dim), dtype=np.float32),
        "terminated": np.zeros((episodes, horizon), dtype=bool),
        "truncated": np.zeros((episodes, horizon), dtype=bool),
        "length": np.zeros(episodes, dtype=np.int64),
    }
    for e in range(episodes):
        env.reset()
        env.set_state(qpos[e], qvel[e])
        out["obs0"][e] = env.observe()
        for t in range(horizon):
            a = float(actions[e, t]) if actions.ndim == 2 else actions[e, t]
            obs, reward, terminated, truncated = env.step(a)
            out["obs"][e, t] = obs
            out["rewards"][e, t] = reward
            out["terminated"][e, t] = terminated
            out["truncated"][e, t] = truncated
            out["length"][e] = t + 1
            if terminated or truncated:
                break
    return out


@pytest.fixture(scope="module")
def parity(tmp_path_factory):
    """Runs every case in pcrl and, in one subprocess, in the reference."""
    python = reference_python()
    rng = np.random.default_rng(20260513)
    cases, inputs = [], {"n_cases": np.array(len(CASES))}
    for k, (pcrl_id, ref_id, episodes, horizon, limit) in enumerate(CASES):
        env = pcrl_core.make_env(pcrl_id)
        qpos, qvel = initial_states(env, rng, episodes)
        kind = "discrete" if env.spec.is_discrete else "continuous"
        actions = make_actions(kind, rng, episodes, horizon, env.spec.action_dim)
        inputs.update({f"id_{k}": np.array(ref_id), f"max_steps_{k}": np.array(limit),
                       f"qpos_{k}": qpos, f"qvel_{k}": qvel, f"actions_{k}": actions})
        cases.append((pcrl_id, limit, qpos, qvel, actions))
    tmp = tmp_path_factory.mktemp("mujoco_parity")
    np.savez(tmp / "in.npz", **inputs)
    proc = subprocess.run([python, str(REFERENCE_SCRIPT), str(tmp / "in.npz"), str(tmp / "out.npz")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"reference run failed:\n{proc.stdout}\n{proc.stderr}"
    ref = np.load(tmp / "out.npz")
    ours = [run_pcrl(pcrl_id, limit, qpos, qvel, actions) for pcrl_id, limit, qpos, qvel, actions in cases]
    return cases, ours, ref


def first_difference(a: np.ndarray, b: np.ndarray) -> str:
    """Describes where two arrays first differ."""
    idx = np.argwhere(~((a == b) | (np.isnan(a) & np.isnan(b))))[0]
    return f"first at index {tuple(idx)}: pcrl {a[tuple(idx)]!r} vs reference {b[tuple(idx)]!r}"


@pytest.mark.parametrize("k", range(len(CASES)), ids=[f"{c[0]}-limit{c[4]}" for c in CASES])
def test_bitwise_parity_with_mo_gymnasium(parity, k):
    """From the same state and actions, obs, rewards and episode ends are bit-identical."""
    cases, ours, ref = parity
    mine = ours[k]
    for name in ("length", "obs0", "obs", "rewards", "terminated", "truncated"):
        a, b = mine[name], ref[f"{name}_{k}"]
        assert a.shape == b.shape, f"case {CASES[k]} {name}: shapes {a.shape} vs {b.shape}"
        assert a.dtype == b.dtype, f"case {CASES[k]} {name}: dtypes {a.dtype} vs {b.dtype}"
        same = (a == b) | (np.isnan(a) & np.isnan(b)) if a.dtype.kind == "f" else a == b
        assert same.all(), f"case {CASES[k]} {name} differs: {first_difference(a, b)}"


def test_parity_covers_long_runs_and_episode_ends(parity):
    """The parity data is not trivial: many steps, terminations and truncations occur."""
    cases, ours, ref = parity
    total = sum(int(o["length"].sum()) for o in ours)
    assert total > 5000
    hopper = ours[2]
    assert hopper["terminated"].any() and hopper["length"].max() > 50
    reacher = ours[0]
    assert reacher["truncated"][:, 49].all()
    assert (ours[1]["length"] == 250).all()
    ant = ours[4]
    assert ant["length"].sum() > 500
