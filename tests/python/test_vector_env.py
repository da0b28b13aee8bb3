"""pcrl's batched vector env against N single envs stepped in a loop (SAME_STEP autoreset)."""

from __future__ import annotations

import pickle

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import pytest
import torch
from gymnasium.vector import AutoresetMode, VectorEnv

import pcrl_core
from pcrl.envs import FruitTreeEnv, NativeVectorEnv, make_vec


class LoopOracle:
    """N single envs stepped one by one with Gymnasium's SAME_STEP autoreset."""

    def __init__(self, make, n):
        self.envs = [make() for _ in range(n)]

    def reset(self):
        return np.stack([e.reset()[0] for e in self.envs])

    def step(self, actions):
        out = [list(e.step(int(a))) for e, a in zip(self.envs, actions)]
        final = [None] * len(self.envs)
        for i, (e, o) in enumerate(zip(self.envs, out)):
            if o[2] or o[3]:
                final[i] = o[0]
                o[0] = e.reset()[0]
        obs = np.stack([o[0] for o in out])
        rewards = np.stack([o[1] for o in out])
        term = np.array([o[2] for o in out])
        trunc = np.array([o[3] for o in out])
        return obs, rewards, term, trunc, final


def assert_batch_equal(ours, theirs, where):
    obs, r, term, trunc, info = ours
    obs_ref, r_ref, term_ref, trunc_ref, final_ref = theirs
    assert obs.dtype == np.int32 and np.array_equal(obs, obs_ref), where
    assert r.dtype == np.float32 and r.tobytes() == np.ascontiguousarray(r_ref).tobytes(), where
    assert term.dtype == np.bool_ and np.array_equal(term, term_ref), where
    assert np.array_equal(trunc, trunc_ref), where
    ended = [i for i, f in enumerate(final_ref) if f is not None]
    if not ended:
        assert info == {}, where
        return
    assert set(info) == {"final_obs", "_final_obs", "final_info", "_final_info"}, where
    assert np.array_equal(np.flatnonzero(info["_final_obs"]), ended), where
    assert np.array_equal(info["_final_info"], info["_final_obs"]) and info["final_info"] == {}, where
    for i in range(len(final_ref)):
        if final_ref[i] is None:
            assert info["final_obs"][i] is None, where
        else:
            assert info["final_obs"][i].dtype == np.int32, where
            assert np.array_equal(info["final_obs"][i], final_ref[i]), where


@pytest.mark.parametrize("threads", (1, 2))
@pytest.mark.parametrize("depth", (5, 6, 7))
def test_vector_env_equals_mo_gymnasium_loop(depth, threads):
    n, seed = 33, 17 * depth + threads
    rng = np.random.default_rng(seed)
    venv = make_vec("pcrl/fruit-tree-v0", num_envs=n, seed=seed, threads=threads, depth=depth)
    assert venv.threads == threads
    oracle = LoopOracle(lambda: mo_gym.make("fruit-tree-v0", depth=depth), n)
    obs, info = venv.reset()
    assert np.array_equal(obs, oracle.reset()) and info == {}
    for t in range(12 * depth):
        actions = rng.integers(0, 2, size=n)
        assert_batch_equal(venv.step(actions), oracle.step(actions), f"seed {seed} step {t}")


@pytest.mark.parametrize("reward_dim", (3, 5))
def test_vector_env_equals_pcrl_single_envs(reward_dim):
    n, seed = 64, 5 + reward_dim
    rng = np.random.default_rng(seed)
    venv = make_vec("fruit-tree-v0", n, seed=seed, depth=6, reward_dim=reward_dim)
    oracle = LoopOracle(lambda: FruitTreeEnv(depth=6, reward_dim=reward_dim), n)
    oracle.reset()
    venv.reset(seed=seed)
    for t in range(50):
        actions = rng.integers(0, 2, size=n)
        assert_batch_equal(venv.step(actions), oracle.step(actions), f"seed {seed} step {t}")


def test_threads_do_not_change_the_bits():
    seed = 2024
    rng = np.random.default_rng(seed)
    a = make_vec("pcrl/fruit-tree-v0", 500, seed=seed, threads=1, depth=7)
    b = make_vec("pcrl/fruit-tree-v0", 500, seed=seed, threads=2, depth=7)
    for t in range(40):
        actions = rng.integers(0, 2, size=500)
        ra, rb = a.step(actions), b.step(actions)
        for x, y in zip(ra[:4], rb[:4]):
            assert x.tobytes() == y.tobytes(), f"seed {seed} step {t}"
    b.threads = None
    assert b.threads == 1  # 500 Fruit-Trees are not worth a second thread


def test_gymnasium_vector_api():
    venv = make_vec("pcrl/fruit-tree-v0", num_envs=8, seed=0, depth=6, reward_dim=4)
    assert isinstance(venv, VectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert venv.num_envs == 8
    assert venv.single_observation_space == FruitTreeEnv(depth=6).observation_space
    assert venv.single_action_space == gym.spaces.Discrete(2)
    assert venv.action_space == gym.spaces.MultiDiscrete([2] * 8)
    assert venv.observation_space.shape == (8, 2)
    assert venv.reward_space == gym.spaces.Box(0.0, 10.0, (4,), np.float32) and venv.reward_dim == 4
    obs, _ = venv.reset(seed=1)
    assert obs in venv.observation_space
    obs, r, term, trunc, _ = venv.step(venv.action_space.sample())
    assert obs in venv.observation_space and r.shape == (8, 4) and term.shape == trunc.shape == (8,)
    # gymnasium.make_vec uses the native vector entry point.
    gvenv = gym.make_vec("pcrl/fruit-tree-v0", num_envs=4, depth=5)
    assert isinstance(gvenv, NativeVectorEnv) and gvenv.num_envs == 4
    assert gvenv.single_observation_space.high.tolist() == [31, 31]


def test_episode_statistics_and_copies():
    venv = make_vec("pcrl/fruit-tree-v0", num_envs=3, seed=0, depth=5)
    venv.reset()
    first = venv.step([1, 0, 1])
    for _ in range(3):
        venv.step([1, 0, 1])
    assert np.array_equal(venv.episode_lengths, [4, 4, 4])
    last = venv.step([1, 0, 0])
    # copy=True: earlier results are not overwritten by later steps.
    assert np.array_equal(first[0], [[1, 1], [1, 0], [1, 1]])
    assert last[2].all() and np.array_equal(venv.final_lengths, [5, 5, 5])
    leaves = pcrl_core.FruitTreeEnv.leaves(5)
    for i, leaf in enumerate((31, 0, 30)):
        assert np.array_equal(venv.final_returns[i], leaves[leaf].astype(np.float32).astype(np.float64))
        assert np.array_equal(last[4]["final_obs"][i], [5, leaf])
    assert np.array_equal(venv.episode_lengths, [0, 0, 0])
    views = NativeVectorEnv("fruit-tree-v0", 2, 0, copy=False, depth=5)
    _, r, term, _, _ = views.step([0, 1])
    assert not r.flags.writeable and not term.flags.writeable


def test_actions_of_any_dtype_and_torch_tensors():
    base = np.array([1, 0, 1, 1], dtype=np.int64)
    expected = None
    for actions in (
        base,
        base.astype(np.int32),
        base.astype(np.float32),
        base.astype(np.uint8),
        base.tolist(),
        torch.tensor(base),
        base.reshape(4, 1),
        base.astype(np.float64),
    ):
        venv = make_vec("pcrl/fruit-tree-v0", num_envs=4, seed=0, depth=6)
        out = venv.step(actions)[0]
        if expected is None:
            expected = out
        assert np.array_equal(out, expected), type(actions)
    assert base.tolist() == [1, 0, 1, 1]  # the input is not mutated


def test_seeding_list_and_reproducibility():
    a = make_vec("pcrl/fruit-tree-v0", num_envs=4, seed=7, depth=5)
    a.reset(seed=[1, 2, 3, 4])
    assert a.core.base_seed == 1
    with pytest.raises(ValueError, match="seed: expected 4 seeds, got 2"):
        a.reset(seed=[1, 2])
    rng = np.random.default_rng(0)
    acts = rng.integers(0, 2, size=(30, 4))
    runs = []
    for _ in range(2):
        v = make_vec("pcrl/fruit-tree-v0", num_envs=4, seed=3, depth=5)
        v.reset(seed=3)
        runs.append(np.stack([v.step(x)[0] for x in acts]))
    assert np.array_equal(runs[0], runs[1])


def test_pickle_round_trip_mid_episode():
    seed = 11
    rng = np.random.default_rng(seed)
    venv = make_vec("pcrl/fruit-tree-v0", num_envs=16, seed=seed, depth=6, reward_dim=3)
    for _ in range(3):
        venv.step(rng.integers(0, 2, size=16))
    clone = pickle.loads(pickle.dumps(venv))
    assert isinstance(clone, NativeVectorEnv) and clone.num_envs == 16 and clone.reward_dim == 3
    assert np.array_equal(clone.episode_lengths, venv.episode_lengths)
    for t in range(20):
        actions = rng.integers(0, 2, size=16)
        x, y = venv.step(actions), clone.step(actions)
        for u, w in zip(x[:4], y[:4]):
            assert u.tobytes() == w.tobytes(), f"seed {seed} step {t}"
    core = pickle.loads(pickle.dumps(venv.core))
    assert np.array_equal(core.obs, venv.core.obs) and core.options == {"depth": 6, "reward_dim": 3}


def test_bad_inputs_give_clear_errors():
    venv = make_vec("pcrl/fruit-tree-v0", num_envs=4, seed=0, depth=5)
    venv.step([1, 1, 1, 1])
    before = venv.core.obs.copy()
    with pytest.raises(ValueError, match=r"actions\[2\]: expected an integer action in \[0, 2\), got 2"):
        venv.step([0, 1, 2, 0])
    with pytest.raises(ValueError, match=r"actions\[1\]"):
        venv.step(np.array([0, np.nan, 0, 0]))
    with pytest.raises(ValueError, match=r"actions\[0\].*got 0.5"):
        venv.step(np.array([0.5, 0, 0, 0]))
    with pytest.raises(ValueError, match=r"actions: expected shape \(4,\) or \(4, 1\), got \(3,\)"):
        venv.step([0, 1, 0])
    with pytest.raises(ValueError, match=r"actions: expected shape"):
        venv.step(np.zeros((4, 2)))
    with pytest.raises((TypeError, ValueError), match="actions"):
        venv.step(np.array(["a", "b", "c", "d"]))
    assert np.array_equal(venv.core.obs, before)  # nothing moved
    with pytest.raises(ValueError, match="num_envs"):
        make_vec("pcrl/fruit-tree-v0", num_envs=0)
    with pytest.raises(ValueError, match="seed"):
        make_vec("pcrl/fruit-tree-v0", num_envs=2, seed=-1)
    with pytest.raises(ValueError, match="threads"):
        make_vec("pcrl/fruit-tree-v0", num_envs=2, threads=0)
    with pytest.raises(ValueError, match="depth: expected 5, 6 or 7"):
        make_vec("pcrl/fruit-tree-v0", num_envs=2, depth=3)
    with pytest.raises(ValueError, match="expected a registered env id"):
        make_vec("pcrl/nope-v0", num_envs=2)
    with pytest.raises(ValueError, match="options"):
        venv.reset(options={"a": 1})
    with pytest.raises(ValueError, match="render_mode"):
        make_vec("pcrl/fruit-tree-v0", num_envs=2, render_mode="human")
    with pytest.raises(TypeError, match="option depth"):
        make_vec("pcrl/fruit-tree-v0", num_envs=2, depth=None)
    # The native batch accepts the Gymnasium id too.
    assert pcrl_core.VectorEnv("pcrl/fruit-tree-v0", 2, 0, depth=7).spec.obs_high.tolist() == [127, 127]


def test_envs_out_of_phase_give_partial_final_obs_masks():
    # Restore a batch whose envs sit at different rows, so they end on different steps.
    depth, n = 5, 7
    template = make_vec("pcrl/fruit-tree-v0", num_envs=n, seed=0, depth=depth)
    state = list(template.core.__getstate__())
    rows = [i % depth for i in range(n)]
    state[5] = [[float(r), 0.0, 0.0] for r in rows]
    state[6] = np.array([[r, 0] for r in rows], dtype=np.float64)
    state[8] = np.array(rows, dtype=np.int64)
    core = pcrl_core.VectorEnv.__new__(pcrl_core.VectorEnv)
    core.__setstate__(tuple(state))
    venv = NativeVectorEnv.__new__(NativeVectorEnv)
    venv.__setstate__(
        {
            "core": core,
            "id": "fruit-tree-v0",
            "options": {"depth": depth},
            "copy": True,
            "np_random": None,
            "np_random_seed": None,
        }
    )
    oracle = LoopOracle(lambda: FruitTreeEnv(depth=depth), n)
    oracle.reset()
    for env, r in zip(oracle.envs, rows):
        env.core.restore([float(r), 0.0, 0.0])
    rng = np.random.default_rng(99)
    for t in range(3 * depth):
        actions = rng.integers(0, 2, size=n)
        ours = venv.step(actions)
        theirs = oracle.step(actions)
        assert_batch_equal(ours, theirs, f"seed 99 step {t}")
        if t < depth:
            assert ours[2].sum() == sum(1 for r in rows if r == depth - 1 - t), f"step {t}"


def test_final_obs_array_format_matches_object_format():
    seed = 8
    rng = np.random.default_rng(seed)
    a = make_vec("pcrl/fruit-tree-v0", num_envs=10, seed=seed, depth=5)
    b = make_vec("pcrl/fruit-tree-v0", num_envs=10, seed=seed, depth=5, final_obs="array")
    ended_steps = 0
    for t in range(20):
        actions = rng.integers(0, 2, size=10)
        (_, _, _, _, ia), (_, _, _, _, ib) = a.step(actions), b.step(actions)
        assert set(ia) == set(ib), f"seed {seed} step {t}"
        if ia:
            ended_steps += 1
            assert ib["final_obs"].shape == (10, 2) and ib["final_obs"].dtype == np.int32
            assert np.array_equal(ia["_final_obs"], ib["_final_obs"])
            for i in np.flatnonzero(ia["_final_obs"]):
                assert np.array_equal(ia["final_obs"][i], ib["final_obs"][i]), f"seed {seed} step {t} env {i}"
    assert ended_steps == 4
    with pytest.raises(ValueError, match="final_obs: expected 'object' or 'array'"):
        make_vec("pcrl/fruit-tree-v0", num_envs=2, final_obs="list")
