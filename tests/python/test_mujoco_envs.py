"""pcrl's native MuJoCo envs against MO-Gymnasium, and their Python-facing behaviour.

The parity reference is MO-Gymnasium 1.3.2 on mujoco 2.3.3 (bit-identical to Debian's
MuJoCo 2.2.2 on these models), run in its own venv through tests/python/mujoco_reference.py.
Its interpreter is $PCRL_REF_PYTHON, by default <repo>/.venv-ref/bin/python.
"""

from __future__ import annotations

import os
import subprocess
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


def reference_env() -> dict:
    """The environment of a reference subprocess: without the sanitizer runtime that
    scripts/sanitize preloads into pytest (the reference venv is not instrumented)."""
    drop = ("LD_PRELOAD", "ASAN_OPTIONS", "LSAN_OPTIONS", "UBSAN_OPTIONS")
    return {k: v for k, v in os.environ.items() if k not in drop}


def reference_site_packages() -> Path:
    """Returns the site-packages directory of the reference interpreter."""
    out = subprocess.run(
        [reference_python(), "-c", "import gymnasium, os; print(os.path.dirname(os.path.dirname(gymnasium.__file__)))"],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
        env=reference_env(),
    )
    return Path(out.stdout.strip())


def make_actions(
    kind: str, rng: np.random.Generator, episodes: int, horizon: int, nu: int, dtype: type = np.float32
) -> np.ndarray:
    """Action sequences of several kinds: random, extreme, out of range, small, zero."""
    if kind == "discrete":
        return rng.integers(0, 9, size=(episodes, horizon)).astype(np.int64)
    styles = rng.integers(0, 5, size=episodes)
    actions = np.empty((episodes, horizon, nu), dtype=dtype)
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


# (pcrl id, MO-Gymnasium id, episodes, horizon, time limit, action dtype). float64 actions are
# what np.array([...]) gives; Gymnasium's control cost then rounds in float64.
CASES = [
    ("mo-reacher-v5", "mo-reacher-v5", 12, 50, 50, np.int64),
    ("mo-reacher-v5", "mo-reacher-v5", 3, 250, 250, np.int64),
    ("mo-hopper-v5", "mo-hopper-v5", 30, 250, 1000, np.float32),
    ("mo-hopper-2obj-v5", "mo-hopper-2obj-v5", 10, 250, 1000, np.float32),
    ("mo-ant-v5", "mo-ant-v5", 10, 250, 1000, np.float32),
    ("mo-ant-2obj-v5", "mo-ant-2obj-v5", 5, 250, 1000, np.float32),
    ("mo-hopper-v5", "mo-hopper-v5", 12, 200, 1000, np.float64),
    ("mo-hopper-2obj-v5", "mo-hopper-2obj-v5", 6, 200, 1000, np.float64),
    ("mo-ant-v5", "mo-ant-v5", 6, 200, 1000, np.float64),
    ("mo-ant-2obj-v5", "mo-ant-2obj-v5", 4, 200, 1000, np.float64),
]
# Mid-episode set_state calls per episode (Gymnasium-style: nothing else is reset).
SETS_PER_EPISODE = 2
# The reference's mujoco version, bit-identical to Debian's MuJoCo 2.2.2 on these models.
REFERENCE_MUJOCO = "2.3.3"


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


def state_changes(env, rng: np.random.Generator, episodes: int, horizon: int) -> tuple:
    """Mid-episode set_state calls: at which steps (-1: none) and to which states."""
    set_at = np.full((episodes, SETS_PER_EPISODE), -1, dtype=np.int64)
    for e in range(episodes):
        if e % 4 != 3:  # every fourth episode keeps its trajectory
            set_at[e] = np.sort(rng.choice(np.arange(1, min(horizon, 60)), SETS_PER_EPISODE, replace=False))
    qpos, qvel = initial_states(env, rng, episodes * SETS_PER_EPISODE)
    return (set_at, qpos.reshape(episodes, SETS_PER_EPISODE, -1), qvel.reshape(episodes, SETS_PER_EPISODE, -1))


def post_reset_warmstarts(env, episodes: int) -> np.ndarray:
    """pcrl's solver warm start after reset with seed e, for each episode e."""
    rows = []
    for e in range(episodes):
        env.seed(e)
        env.reset()
        rows.append(env.qacc_warmstart)
    return np.array(rows)


def run_pcrl(
    pcrl_id: str,
    limit: int,
    qpos: np.ndarray,
    qvel: np.ndarray,
    actions: np.ndarray,
    set_at: np.ndarray,
    set_qpos: np.ndarray,
    set_qvel: np.ndarray,
) -> dict:
    """pcrl's rollouts of the reference's call sequence, in the layout mujoco_reference.py writes."""
    env = pcrl_core.make_env(pcrl_id, max_episode_steps=limit)
    episodes, horizon = actions.shape[:2]
    out = {
        "obs0": np.zeros((episodes, env.spec.obs_dim)),
        "obs": np.zeros((episodes, horizon, env.spec.obs_dim)),
        "set_obs": np.zeros((episodes, set_at.shape[1], env.spec.obs_dim)),
        "rewards": np.zeros((episodes, horizon, env.spec.reward_dim), dtype=np.float32),
        "terminated": np.zeros((episodes, horizon), dtype=bool),
        "truncated": np.zeros((episodes, horizon), dtype=bool),
        "length": np.zeros(episodes, dtype=np.int64),
    }
    for e in range(episodes):
        env.seed(e)
        env.reset()
        env.set_state(qpos[e], qvel[e])
        out["obs0"][e] = env.observe()
        for t in range(horizon):
            for k in np.flatnonzero(set_at[e] == t):
                env.set_state(set_qpos[e, k], set_qvel[e, k])
                out["set_obs"][e, k] = env.observe()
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


# Reset-noise comparison: resets per env and the per-coordinate two-sample KS threshold. With
# n = m = 10000, c(alpha) sqrt(2 / n) at alpha = 1e-3 (c = 1.949) is 0.0276; a 20 % error in a
# noise scale moves the KS distance to about 0.083 for a uniform and 0.044 for a normal coordinate.
NOISE_SEEDS = 10000
KS_THRESHOLD = 1.949 * np.sqrt(2.0 / NOISE_SEEDS)
NOISE_IDS = ["mo-reacher-v5", "mo-hopper-v5", "mo-ant-v5"]


@pytest.fixture(scope="module")
def parity(tmp_path_factory):
    """Runs every case in pcrl and, in one subprocess, in the reference."""
    python = reference_python()
    rng = np.random.default_rng(20260513)
    cases, inputs = [], {"n_cases": np.array(len(CASES))}
    for k, (pcrl_id, ref_id, episodes, horizon, limit, dtype) in enumerate(CASES):
        env = pcrl_core.make_env(pcrl_id)
        qpos, qvel = initial_states(env, rng, episodes)
        kind = "discrete" if env.spec.is_discrete else "continuous"
        actions = make_actions(kind, rng, episodes, horizon, env.spec.action_dim, dtype)
        set_at, set_qpos, set_qvel = state_changes(env, rng, episodes, horizon)
        inputs.update(
            {
                f"id_{k}": np.array(ref_id),
                f"max_steps_{k}": np.array(limit),
                f"warmstart_{k}": post_reset_warmstarts(env, episodes),
                f"qpos_{k}": qpos,
                f"qvel_{k}": qvel,
                f"actions_{k}": actions,
                f"set_at_{k}": set_at,
                f"set_qpos_{k}": set_qpos,
                f"set_qvel_{k}": set_qvel,
            }
        )
        cases.append((pcrl_id, limit, qpos, qvel, actions, set_at, set_qpos, set_qvel))
    # Reset noise of each env, and the warm-start demonstration on the ant.
    inputs["noise_seeds"] = np.arange(NOISE_SEEDS)
    inputs["noise_ids"] = np.array(NOISE_IDS)
    ant = pcrl_core.make_env("mo-ant-v5")
    ant.seed(5)
    ant.reset()
    inputs.update(
        {"warm_seeds": np.arange(8), "warm_qpos": ant.qpos, "warm_qvel": ant.qvel, "warm_action": np.full(8, 0.4)}
    )
    tmp = tmp_path_factory.mktemp("mujoco_parity")
    np.savez(tmp / "in.npz", **inputs)
    proc = subprocess.run(
        [python, str(REFERENCE_SCRIPT), str(tmp / "in.npz"), str(tmp / "out.npz")],
        capture_output=True,
        text=True,
        timeout=600,
        env=reference_env(),
    )
    assert proc.returncode == 0, f"reference run failed:\n{proc.stdout}\n{proc.stderr}"
    ref = np.load(tmp / "out.npz")
    ours = [run_pcrl(*case) for case in cases]
    return cases, ours, ref


def first_difference(a: np.ndarray, b: np.ndarray) -> str:
    """Describes where two arrays first differ."""
    idx = np.argwhere(~((a == b) | (np.isnan(a) & np.isnan(b))))[0]
    return f"first at index {tuple(idx)}: pcrl {a[tuple(idx)]!r} vs reference {b[tuple(idx)]!r}"


def case_id(case: tuple) -> str:
    """A readable test id: env, time limit, action dtype."""
    return f"{case[0]}-limit{case[4]}-{np.dtype(case[5]).name}"


def test_reference_runs_the_pinned_mujoco(parity):
    """The reference really is mujoco 2.3.3 (the version bit-identical to Debian's MuJoCo 2.2.2)."""
    _, _, ref = parity
    version = str(ref["mujoco_version"])
    assert version == REFERENCE_MUJOCO, (
        f"the parity reference runs mujoco {version}, expected {REFERENCE_MUJOCO}: recreate .venv-ref with "
        f"mujoco=={REFERENCE_MUJOCO} (other versions step hopper and ant differently)"
    )


@pytest.mark.parametrize("k", range(len(CASES)), ids=[case_id(c) for c in CASES])
def test_bitwise_parity_with_mo_gymnasium(parity, k):
    """The same Gymnasium call sequence (reset, set_state, steps, mid-episode set_state) gives the
    same obs, rewards and episode ends, bit for bit, for float32 and float64 actions."""
    cases, ours, ref = parity
    mine = ours[k]
    for name in ("length", "obs0", "obs", "set_obs", "rewards", "terminated", "truncated"):
        a, b = mine[name], ref[f"{name}_{k}"]
        assert a.shape == b.shape, f"case {CASES[k]} {name}: shapes {a.shape} vs {b.shape}"
        assert a.dtype == b.dtype, f"case {CASES[k]} {name}: dtypes {a.dtype} vs {b.dtype}"
        same = (a == b) | (np.isnan(a) & np.isnan(b)) if a.dtype.kind == "f" else a == b
        assert same.all(), f"case {CASES[k]} {name} differs: {first_difference(a, b)}"


def test_parity_covers_state_changes_and_both_action_precisions(parity):
    """Mid-episode set_state calls were applied, and float64 actions change the reward bits."""
    cases, ours, _ = parity
    applied = 0
    for (_, _, _, _, _, set_at, _, _), o in zip(cases, ours):
        applied += int(((set_at >= 0) & (set_at < o["length"][:, None])).sum())
    assert applied > 40
    # The float64 case, replayed with the same actions as float32 arrays: other energy rewards
    # (so the float64 parity above would fail if pcrl rounded every action to float32).
    pcrl_id, limit, qpos, qvel, actions, set_at, set_qpos, set_qvel = cases[6]
    assert actions.dtype == np.float64
    as32 = run_pcrl(pcrl_id, limit, qpos, qvel, actions.astype(np.float32), set_at, set_qpos, set_qvel)
    steps = min(ours[6]["length"].min(), as32["length"].min())
    assert not np.array_equal(ours[6]["rewards"][:, :steps, 2], as32["rewards"][:, :steps, 2])


def test_reset_noise_distributions_match_mo_gymnasium(parity):
    """pcrl's reset stream is its own, but every state coordinate has MO-Gymnasium's distribution:
    a two-sample Kolmogorov-Smirnov distance below KS_THRESHOLD (alpha = 1e-3) per coordinate over
    NOISE_SEEDS resets each, identical deterministic coordinates, and a threshold that a 20 %
    error in a noise scale exceeds."""
    _, _, ref = parity

    def ks(a: np.ndarray, b: np.ndarray) -> float:
        grid = np.sort(np.concatenate([a, b]))
        fa = np.searchsorted(np.sort(a), grid, side="right") / len(a)
        fb = np.searchsorted(np.sort(b), grid, side="right") / len(b)
        return float(np.max(np.abs(fa - fb)))

    for env_id in NOISE_IDS:
        theirs = ref[f"noise_{env_id}"]
        env = pcrl_core.make_env(env_id)
        mine = []
        for s in range(NOISE_SEEDS):
            env.seed(10**6 + s)
            env.reset()
            mine.append(env.state_vector())
        mine = np.array(mine)
        assert mine.shape == theirs.shape
        random_columns = 0
        for c in range(mine.shape[1]):
            a, b = mine[:, c], theirs[:, c]
            if np.ptp(b) == 0:
                assert np.ptp(a) == 0 and a[0] == b[0], f"{env_id} coordinate {c}: constant {b[0]} in the reference"
                continue
            random_columns += 1
            center = np.median(b)
            d = ks(a, b)
            assert d < KS_THRESHOLD, f"{env_id} coordinate {c}: KS distance {d:.4f} >= {KS_THRESHOLD:.4f}"
            # The test has power: a 20 % wider noise around the same center is rejected.
            wide = center + 1.2 * (a - center)
            assert ks(wide, b) > KS_THRESHOLD, f"{env_id} coordinate {c}: a 20 % scale error went unnoticed"
        assert random_columns == {"mo-reacher-v5": 2, "mo-hopper-v5": 12, "mo-ant-v5": 29}[env_id]


def test_gymnasium_state_after_reset_depends_on_its_own_noise(parity):
    """Why reset(seed) + set_state cannot match Gymnasium bit for bit without its numpy stream:
    mj_forward writes the solver's warm start, so after reset it carries the reset noise, and
    Gymnasium's set_state keeps it. The reference's own trajectories from one set_state after
    resets with different seeds differ in the last bits (and only there)."""
    _, _, ref = parity
    runs = ref["warm_obs"]
    assert runs.shape[0] == 8
    spread = np.abs(runs - runs[0]).max()
    assert any(not np.array_equal(runs[0], r) for r in runs[1:]), "the warm start left no trace"
    assert spread < 1e-6, f"the warm start changed the trajectory by {spread}"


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


def test_gym_make_path_matches_the_reference(parity):
    """Through gymnasium.make, reset(seed=e) and env.unwrapped.set_state, the same numbers come out
    (float32 and float64 actions)."""
    import gymnasium as gym

    import pcrl.envs  # noqa: F401  (registers the pcrl/ ids)

    cases, ours, ref = parity
    for k in (0, 2, 6):
        pcrl_id, limit, qpos, qvel, actions, set_at, set_qpos, set_qvel = cases[k]
        env = gym.make(f"pcrl/{pcrl_id}", max_episode_steps=limit)
        for e in range(3):
            env.reset(seed=e)
            env.unwrapped.set_state(qpos[e], qvel[e])
            np.testing.assert_array_equal(env.unwrapped.state_vector(), np.concatenate([qpos[e], qvel[e]]))
            for t in range(int(ref[f"length_{k}"][e])):
                for j in np.flatnonzero(set_at[e] == t):
                    env.unwrapped.set_state(set_qpos[e, j], set_qvel[e, j])
                a = int(actions[e, t]) if actions.ndim == 2 else actions[e, t]
                obs, reward, terminated, truncated, info = env.step(a)
                assert info == {}
                assert reward.dtype == np.float32
                assert np.array_equal(obs, ref[f"obs_{k}"][e, t]), f"case {k} episode {e} step {t}"
                assert np.array_equal(reward, ref[f"rewards_{k}"][e, t]), f"case {k} episode {e} step {t}"
                assert terminated == ref[f"terminated_{k}"][e, t]
                assert truncated == ref[f"truncated_{k}"][e, t]


def test_compiled_models_equal_the_reference_files():
    """pcrl's models and the reference XML files (loaded as model_path) compile alike."""
    site = reference_site_packages()
    pairs = {
        "mo-reacher-v5": site / "mo_gymnasium" / "envs" / "mujoco" / "assets" / "mo_reacher.xml",
        "mo-hopper-v5": site / "gymnasium" / "envs" / "mujoco" / "assets" / "hopper.xml",
        "mo-ant-v5": site / "gymnasium" / "envs" / "mujoco" / "assets" / "ant.xml",
    }
    for env_id, path in pairs.items():
        ours = pcrl_core.make_env(env_id).model_info
        theirs = pcrl_core.make_env(env_id, model_path=str(path)).model_info
        assert ours.keys() == theirs.keys()
        for key in ours:
            if key in ("body_names",):  # pcrl names the ant's feet; the reference leaves them unnamed
                continue
            a, b = ours[key], theirs[key]
            if isinstance(a, np.ndarray):
                assert a.shape == b.shape and np.array_equal(a, b), f"{env_id} {key}: {a} vs {b}"
            else:
                assert a == b, f"{env_id} {key}: {a} vs {b}"


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("env_id", ["mo-reacher-v5", "mo-hopper-v5", "mo-ant-2obj-v5"])
def test_vector_env_equals_single_env_loop(env_id, threads, dtype):
    """N copies stepped in parallel equal N single envs stepped one by one, bitwise, with float32
    and float64 actions (each row keeps the batch's dtype, as in Gymnasium's vector envs)."""
    n, steps, seed = 5, 120, 11
    rng = np.random.default_rng(seed)
    vec = pcrl_core.VectorEnv(env_id, n, seed, threads=threads)
    spec = vec.spec
    singles = [pcrl_core.make_env(env_id) for _ in range(n)]
    for i, env in enumerate(singles):
        env.seed(seed + i)
    # The batch resets every env once on construction.
    single_obs = np.array([env.reset() for env in singles])
    assert np.array_equal(vec.obs, single_obs), f"reset differs (seed {seed}, threads {threads})"
    for t in range(steps):
        if spec.is_discrete:
            actions = rng.integers(0, spec.num_actions, n).astype(np.float64).reshape(n, 1)
        else:
            actions = rng.uniform(-1.5, 1.5, (n, spec.action_dim)).astype(dtype)
        vec.step(actions)
        for i, env in enumerate(singles):
            a = actions[i, 0] if spec.is_discrete else actions[i]
            obs, reward, terminated, truncated = env.step(a)
            assert np.array_equal(vec.rewards[i], reward), f"env {i} step {t} (seed {seed}, threads {threads})"
            assert bool(vec.terminated[i]) == terminated and bool(vec.truncated[i]) == truncated
            if terminated or truncated:
                assert np.array_equal(vec.final_obs[i], obs)
                obs = env.reset()
            assert np.array_equal(vec.obs[i], obs), f"env {i} step {t} (seed {seed}, threads {threads})"


def test_action_dtype_picks_the_reward_precision():
    """float32 arrays, numpy float32 scalars' arrays and float32 tensors take the float32 path;
    float64 arrays and lists the float64 one. Some action tells them apart."""
    import torch

    rng = np.random.default_rng(3)
    seen_difference = False
    for _ in range(50):
        a = rng.uniform(-1, 1, 3)
        results = {}
        for name, action in (
            ("f64", a),
            ("list", list(a)),
            ("f32", a.astype(np.float32)),
            ("tensor", torch.tensor(a, dtype=torch.float32)),
            ("f32->f64", a.astype(np.float32).astype(np.float64)),
        ):
            env = pcrl_core.make_env("mo-hopper-v5")
            env.reset()
            results[name] = env.step(action)[1]
        assert np.array_equal(results["f64"], results["list"])
        assert np.array_equal(results["f32"], results["tensor"])
        seen_difference |= not np.array_equal(results["f32"], results["f32->f64"])
        # Same physics either way: the float32 values are exact in float64.
        assert np.array_equal(results["f32"][:2], results["f32->f64"][:2])
    assert seen_difference
    # The vector env follows the array's dtype too.
    vec32 = pcrl_core.VectorEnv("mo-hopper-v5", 2, 0)
    vec64 = pcrl_core.VectorEnv("mo-hopper-v5", 2, 0)
    differs = False
    for _ in range(50):
        a = rng.uniform(-1, 1, (2, 3)).astype(np.float32)
        vec32.step(a)
        vec64.step(a.astype(np.float64))
        differs |= not np.array_equal(vec32.rewards, vec64.rewards)
    assert differs


def test_set_state_keeps_the_rest_of_mjdata_as_gymnasium_does():
    """set_state writes qpos and qvel and runs mj_forward, nothing else: the warm start that the
    step left is the one mj_forward starts from, and the ant's stale cfrc_ext stays observed."""
    ant = pcrl_core.make_env("mo-ant-v5")
    ant.seed(2)
    ant.reset()
    for _ in range(10):
        ant.step(np.full(8, 0.5))
    qpos, qvel = ant.qpos, ant.qvel
    obs_before = ant.observe()
    ant.set_state(qpos, qvel)
    # Same qpos and qvel: the contact forces of the last step are still what is observed.
    assert np.array_equal(ant.observe()[27:], obs_before[27:])
    assert np.abs(obs_before[27:]).max() > 0
    # Two envs in the same (qpos, qvel) with different histories may differ in the last bits,
    # but never by more than the solver tolerance allows.
    fresh = pcrl_core.make_env("mo-ant-v5")
    fresh.reset()
    fresh.set_state(qpos, qvel)
    a = ant.step(np.full(8, -0.3))[0]
    b = fresh.step(np.full(8, -0.3))[0]
    assert np.allclose(a, b, rtol=0, atol=1e-6)


def test_make_vec_through_pcrl_envs():
    """pcrl.envs.make_vec builds the batched MuJoCo env with Gymnasium's spaces."""
    import pcrl.envs

    venv = pcrl.envs.make_vec("pcrl/mo-hopper-v5", num_envs=4, seed=0)
    obs, _ = venv.reset()
    assert obs.shape == (4, 11) and obs.dtype == np.float64
    obs, rewards, terminated, truncated, _ = venv.step(venv.action_space.sample())
    assert rewards.shape == (4, 3) and rewards.dtype == np.float32
    assert venv.single_action_space.shape == (3,) and venv.single_action_space.dtype == np.float32
    assert venv.reward_dim == 3


def test_determinism_and_seeds():
    """Equal seeds give equal episodes; different seeds different starts."""

    def run(seed):
        env = pcrl_core.make_env("mo-ant-v5")
        env.seed(seed)
        out = [env.reset()]
        for t in range(30):
            obs, reward, terminated, truncated = env.step(np.full(8, 0.5 * np.sin(t)))
            out += [obs, reward]
        return np.concatenate(out)

    for seed in (0, 3, 99):
        assert np.array_equal(run(seed), run(seed)), f"seed {seed}"
    assert not np.array_equal(run(1), run(2))


def test_invalid_actions_and_states_raise_value_error():
    """Wrong shapes, NaN, out-of-range indices and bad states are ValueErrors naming the argument."""
    reacher = pcrl_core.make_env("mo-reacher-v5")
    reacher.reset()
    for bad in (9, -1, 2.5, float("nan")):
        with pytest.raises(ValueError, match="action"):
            reacher.step(bad)
    hopper = pcrl_core.make_env("mo-hopper-v5")
    hopper.reset()
    with pytest.raises(ValueError, match="action"):
        hopper.step(np.zeros(4))
    with pytest.raises(ValueError, match="action"):
        hopper.step(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="qpos"):
        hopper.set_state(np.zeros(5), np.zeros(6))
    with pytest.raises(ValueError, match="qvel"):
        hopper.set_state(np.zeros(6), np.full(6, np.inf))
    vec = pcrl_core.VectorEnv("mo-hopper-v5", 2, 0)
    vec.reset(None)
    with pytest.raises(ValueError):
        vec.step(np.zeros((2, 2)))
    # A finished episode must be reset first.
    short = pcrl_core.make_env("mo-reacher-v5", max_episode_steps=1)
    short.reset()
    assert short.step(4)[3]
    with pytest.raises(RuntimeError, match="reset"):
        short.step(4)


def test_model_errors_carry_mujoco_messages(tmp_path):
    """A missing file is a ValueError; a broken MJCF a RuntimeError with MuJoCo's message."""
    with pytest.raises(ValueError, match="model_path"):
        pcrl_core.make_env("mo-hopper-v5", model_path=str(tmp_path / "missing.xml"))
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><geom type='sphere' size='0.1' colour='red'/></worldbody></mujoco>")
    with pytest.raises(RuntimeError, match="colour"):
        pcrl_core.make_env("mo-hopper-v5", model_path=str(broken))
    truncated_xml = tmp_path / "cut.xml"
    truncated_xml.write_text("<mujoco><worldbody><body>")
    with pytest.raises(RuntimeError, match="MuJoCo could not load"):
        pcrl_core.make_env("mo-ant-v5", model_path=str(truncated_xml))
    with pytest.raises(ValueError, match="nq=10"):
        pcrl_core.make_env("mo-reacher-v5", model_path=pcrl_core.mujoco_model_file("mo_hopper.xml"))
    with pytest.raises(ValueError, match="unknown option"):
        pcrl_core.make_env("mo-ant-v5", frame_skip=2)


def test_spaces_and_time_limits_through_gymnasium():
    """The registered ids expose MO-Gymnasium's spaces and time limits."""
    import gymnasium as gym

    import pcrl.envs  # noqa: F401

    expected = {
        "mo-reacher-v5": ((6,), "Discrete(9)", 4, 50),
        "mo-hopper-v5": ((11,), (3,), 3, 1000),
        "mo-hopper-2obj-v5": ((11,), (3,), 2, 1000),
        "mo-ant-v5": ((105,), (8,), 3, 1000),
        "mo-ant-2obj-v5": ((105,), (8,), 2, 1000),
    }
    for env_id, (obs_shape, action, reward_dim, limit) in expected.items():
        env = gym.make(f"pcrl/{env_id}")
        assert env.observation_space.shape == obs_shape and env.observation_space.dtype == np.float64
        if isinstance(action, str):
            assert str(env.action_space) == action
        else:
            assert env.action_space.shape == action and env.action_space.dtype == np.float32
        assert env.unwrapped.reward_dim == reward_dim
        assert env.unwrapped.reward_space.shape == (reward_dim,)
        assert env.spec.max_episode_steps == limit
    # The paper's reacher horizon, natively.
    env = pcrl.envs.mujoco.MOReacherEnv(max_episode_steps=250)
    env.reset(seed=0)
    lengths = 0
    while True:
        lengths += 1
        if env.step(env.action_space.sample())[3]:
            break
    assert lengths == 250


def test_pickling_mid_episode_continues_bit_for_bit():
    """A pickled env (through gymnasium.make) resumes the episode and the reset stream exactly."""
    import pickle

    import gymnasium as gym

    import pcrl.envs  # noqa: F401

    for env_id in ("mo-reacher-v5", "mo-ant-v5"):
        env = gym.make(f"pcrl/{env_id}")
        env.reset(seed=4)
        env.action_space.seed(4)
        for _ in range(5):
            env.step(env.action_space.sample())
        copy = pickle.loads(pickle.dumps(env.unwrapped))
        actions = [env.action_space.sample() for _ in range(30)]
        for t, a in enumerate(actions):
            o1, r1, te1, tr1, _ = env.unwrapped.step(a)
            o2, r2, te2, tr2, _ = copy.step(a)
            assert np.array_equal(o1, o2) and np.array_equal(r1, r2), f"{env_id} step {t}"
            assert (te1, tr1) == (te2, tr2)
            if te1:
                break
        assert np.array_equal(env.unwrapped.reset()[0], copy.reset()[0]), env_id


def test_mujoco_error_while_stepping_is_a_runtime_error(tmp_path):
    """A MuJoCo error inside mj_step (stack overflow) raises RuntimeError; reset recovers."""
    xml = pcrl_core.mujoco_model_file("mo_hopper.xml")
    text = Path(xml).read_text()
    option = '<option timestep="0.002" integrator="RK4"/>'
    assert option in text
    trapped = []
    for nstack in range(200, 401, 10):
        path = tmp_path / f"hopper_{nstack}.xml"
        path.write_text(text.replace(option, option + f'<size nstack="{nstack}"/>'))
        try:
            env = pcrl_core.make_env("mo-hopper-v5", model_path=str(path), max_episode_steps=0)
        except RuntimeError:
            continue  # too small to compile
        env.reset()
        try:
            for _ in range(300):
                if env.step(np.array([1.0, -1.0, 1.0]))[2]:
                    env.reset()
        except RuntimeError as err:
            trapped.append(nstack)
            assert "Stack overflow" in str(err)
            with pytest.raises(RuntimeError, match="reset"):
                env.step(np.zeros(3))
            assert np.isfinite(env.reset()).all()
            break
    assert len(trapped) == 1
