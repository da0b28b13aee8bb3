"""pcrl's native Fruit-Tree against MO-Gymnasium's fruit-tree-v0, plus its Gymnasium contract."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pcrl
import pcrl_core
from pcrl.envs import FruitTreeEnv, NativeEnv

DEPTHS = (5, 6, 7)

# Exact HV of the non-dominated leaves (first k nutrients, undiscounted, reference = origin),
# as moocore / pygmo / pymoo give them (reference notes, table 1.1).
KNOWN_HV = {
    (5, 3): 235.707290,
    (5, 4): 669.122569,
    (5, 5): 2540.447719,
    (5, 6): 8808.418720,
    (6, 3): 262.878852,
    (6, 4): 1168.798075,
    (6, 5): 3459.622158,
    (6, 6): 12575.873297,
    (7, 3): 309.825541,
    (7, 4): 1384.028883,
    (7, 5): 5391.782917,
    (7, 6): 17665.284404,
}
KNOWN_ND = {
    (5, 3): 13,
    (5, 4): 24,
    (5, 5): 30,
    (5, 6): 32,
    (6, 3): 24,
    (6, 4): 48,
    (6, 5): 59,
    (6, 6): 64,
    (7, 3): 29,
    (7, 4): 70,
    (7, 5): 106,
    (7, 6): 128,
}


def reference(depth: int) -> gym.Env:
    """MO-Gymnasium's fruit-tree-v0, the oracle."""
    return mo_gym.make("fruit-tree-v0", depth=depth)


def assert_same_step(ours, theirs, k: int, where: str) -> None:
    obs, r, term, trunc, info = ours
    obs_ref, r_ref, term_ref, trunc_ref, _ = theirs
    assert obs.dtype == obs_ref.dtype == np.int32, where
    assert np.array_equal(obs, obs_ref), f"{where}: obs {obs} != {obs_ref}"
    assert r.dtype == np.float32 and r.shape == (k,), where
    # Bitwise float32 equality of the rewards.
    assert r.tobytes() == r_ref[:k].tobytes(), f"{where}: reward {r} != {r_ref[:k]}"
    assert term == term_ref and trunc == trunc_ref is False, where
    assert info == {}, where


# ---- parity with MO-Gymnasium ----


@pytest.mark.parametrize("depth", DEPTHS)
def test_every_leaf_path_matches_mo_gymnasium(depth):
    ours, theirs = gym.make("pcrl/fruit-tree-v0", depth=depth), reference(depth)
    for leaf in range(2**depth):
        actions = [int(b) for b in format(leaf, f"0{depth}b")]
        o, _ = ours.reset(seed=leaf)
        o_ref, _ = theirs.reset(seed=leaf)
        assert np.array_equal(o, o_ref) and o.dtype == o_ref.dtype
        for t, a in enumerate(actions):
            assert_same_step(ours.step(a), theirs.step(a), 6, f"depth {depth} leaf {leaf} step {t}")
        assert np.array_equal(ours.unwrapped.current_state, [depth, leaf])


@pytest.mark.parametrize("depth", DEPTHS)
@pytest.mark.parametrize("reward_dim", (3, 4, 5, 6))
def test_random_episodes_match_mo_gymnasium(depth, reward_dim):
    seed = 1000 * depth + reward_dim
    rng = np.random.default_rng(seed)
    ours, theirs = FruitTreeEnv(depth=depth, reward_dim=reward_dim), reference(depth)
    for episode in range(150):
        ours.reset()
        theirs.reset()
        for t in range(depth):
            a = int(rng.integers(2))
            assert_same_step(ours.step(a), theirs.step(a), reward_dim, f"seed {seed} episode {episode} step {t}")


@pytest.mark.parametrize("depth", DEPTHS)
def test_spaces_match_mo_gymnasium(depth):
    ours, theirs = FruitTreeEnv(depth=depth), reference(depth).unwrapped
    assert ours.observation_space == theirs.observation_space
    assert ours.action_space == theirs.action_space
    assert ours.reward_space == theirs.reward_space
    assert ours.reward_dim == theirs.reward_dim == 6
    small = FruitTreeEnv(depth=depth, reward_dim=3)
    assert small.reward_space == gym.spaces.Box(0.0, 10.0, (3,), np.float32)
    assert small.reward_dim == 3


@pytest.mark.parametrize("depth", DEPTHS)
@pytest.mark.parametrize("gamma", (1.0, 0.99, 0.5))
def test_pareto_front_equals_mo_gymnasium(depth, gamma):
    ours = FruitTreeEnv(depth=depth).pareto_front(gamma)
    theirs = reference(depth).unwrapped.pareto_front(gamma)
    assert len(ours) == len(theirs) == 2**depth
    for i, (a, b) in enumerate(zip(ours, theirs)):
        assert a.dtype == np.float64 and np.array_equal(a, b), f"depth {depth} gamma {gamma} leaf {i}"


# ---- the front for k < 6 and the known hypervolumes ----


@pytest.mark.parametrize("depth", DEPTHS)
@pytest.mark.parametrize("k", (3, 4, 5, 6))
def test_non_dominated_front_and_hypervolume(depth, k):
    env = FruitTreeEnv(depth=depth, reward_dim=k)
    leaves = env.leaf_returns(1.0)
    assert leaves.shape == (2**depth, k)
    front = np.array(env.pareto_front(1.0))
    # The front is the non-dominated subset that pcrl's HV helper finds, in leaf order.
    assert np.array_equal(front, leaves[pcrl_core.non_dominated(leaves)])
    assert len(front) == KNOWN_ND[(depth, k)]
    hv = pcrl_core.hypervolume(front, np.zeros(k))
    assert hv == pytest.approx(KNOWN_HV[(depth, k)], rel=1e-9, abs=1e-6)
    # Discounting scales the HV by (gamma^(d-1))^k.
    hv_disc = pcrl_core.hypervolume(np.array(env.pareto_front(0.99)), np.zeros(k))
    assert hv_disc == pytest.approx(hv * 0.99 ** ((depth - 1) * k), rel=1e-12)


def test_headline_hypervolume_depth6_all_objectives():
    front = np.array(gym.make("pcrl/fruit-tree-v0", depth=6).unwrapped.pareto_front(gamma=1.0))
    assert front.shape == (64, 6)
    assert pcrl_core.hypervolume(front, np.zeros(6)) == pytest.approx(12575.873296841832, rel=1e-12)


# ---- the Gymnasium contract ----


def test_gymnasium_env_checker_passes():
    # check_env's only complaint is the vector reward itself (it says the same of MO-Gymnasium).
    for kwargs in ({}, {"depth": 5, "reward_dim": 3}):
        env = gym.make("pcrl/fruit-tree-v0", **kwargs).unwrapped
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env, skip_render_check=True)
        messages = {str(w.message) for w in caught}
        assert all("The reward returned by `step()` must be a float" in m for m in messages), messages
        with warnings.catch_warnings(record=True) as caught_ref:
            warnings.simplefilter("always")
            check_env(reference(6).unwrapped, skip_render_check=True)
        assert {str(w.message) for w in caught_ref} >= messages


def test_registered_ids_and_import_pcrl():
    assert "pcrl/fruit-tree-v0" in gym.registry
    assert pcrl.envs.FruitTreeEnv is FruitTreeEnv
    env = gym.make("pcrl/fruit-tree-v0", depth=7, reward_dim=4)
    assert isinstance(env.unwrapped, FruitTreeEnv) and isinstance(env.unwrapped, NativeEnv)
    assert env.unwrapped.depth == 7 and env.unwrapped.reward_dim == 4
    assert env.spec.max_episode_steps is None
    generic = NativeEnv("pcrl/fruit-tree-v0", depth=5)
    assert generic.observation_space == FruitTreeEnv(depth=5).observation_space
    assert isinstance(generic.core, pcrl_core.FruitTreeEnv)
    assert "fruit-tree-v0" in pcrl_core.registered_envs()


def test_docstring_sections():
    doc = FruitTreeEnv.__doc__
    for section in (
        "## Description",
        "## Observation Space",
        "## Action Space",
        "## Reward Space",
        "## Starting State",
        "## Episode Termination",
        "## Version History",
    ):
        assert section in doc, section


def test_pickle_round_trip_mid_episode():
    for depth, k, prefix in ((6, 6, [1, 0, 1]), (5, 3, [0]), (7, 4, [])):
        env = FruitTreeEnv(depth=depth, reward_dim=k)
        env.reset(seed=3)
        for a in prefix:
            env.step(a)
        clone = pickle.loads(pickle.dumps(env))
        assert type(clone) is FruitTreeEnv and clone.reward_space == env.reward_space
        assert np.array_equal(clone.current_state, env.current_state)
        for a in [1] * (depth - len(prefix)):
            a_out, b_out = env.step(a), clone.step(a)
            assert np.array_equal(a_out[0], b_out[0]) and a_out[1].tobytes() == b_out[1].tobytes()
            assert a_out[2] == b_out[2]
        core = pickle.loads(pickle.dumps(env.core))
        assert core.terminated and core.depth == depth and core.reward_dim == k


def test_actions_of_any_integer_type():
    env = FruitTreeEnv(depth=5)
    for a in (1, np.int64(1), np.int32(1), np.array(1), np.array([1]), 1.0, True):
        env.reset()
        obs, *_ = env.step(a)
        assert np.array_equal(obs, [1, 1]), repr(a)


# ---- bad inputs ----


def test_bad_inputs_give_clear_errors():
    with pytest.raises(ValueError, match="depth: expected 5, 6 or 7, got 4"):
        gym.make("pcrl/fruit-tree-v0", depth=4)
    with pytest.raises(ValueError, match="depth: expected 5, 6 or 7, got 8"):
        FruitTreeEnv(depth=8)
    with pytest.raises(ValueError, match="reward_dim: expected an integer in 3..6, got 7"):
        FruitTreeEnv(reward_dim=7)
    with pytest.raises(ValueError, match="reward_dim"):
        FruitTreeEnv(reward_dim=2)
    with pytest.raises(ValueError, match="depth: expected an integer"):
        FruitTreeEnv(depth=5.5)
    with pytest.raises(TypeError, match="option depth"):
        NativeEnv("fruit-tree-v0", depth=[5])
    with pytest.raises(ValueError, match="takes depth and reward_dim, got height"):
        NativeEnv("fruit-tree-v0", height=3)
    with pytest.raises(ValueError, match="expected a registered env id"):
        NativeEnv("pcrl/no-such-env")
    with pytest.raises(ValueError, match="render_mode"):
        FruitTreeEnv(render_mode="human")
    env = FruitTreeEnv(depth=5)
    env.reset()
    for bad in (2, -1, 0.5, np.nan):
        with pytest.raises(ValueError, match="action: expected 0 \\(left\\) or 1 \\(right\\)"):
            env.step(bad)
    with pytest.raises(ValueError, match="action: expected 1 value"):
        env.step([0, 1])
    with pytest.raises(TypeError, match="action"):
        env.step("left")
    # Rejected actions did not move the env.
    assert np.array_equal(env.current_state, [0, 0])
    for _ in range(5):
        env.step(0)
    with pytest.raises(RuntimeError, match="after the episode terminated.*reset"):
        env.step(0)
    with pytest.raises(ValueError, match="gamma"):
        env.pareto_front(float("nan"))
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"x": 1})


def test_step_does_not_mutate_the_action():
    env = FruitTreeEnv(depth=6)
    env.reset()
    a = np.array([1], dtype=np.int64)
    env.step(a)
    assert a.tolist() == [1]
