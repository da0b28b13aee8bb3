"""Env profiles: lookups, the facts they hold, time limits from the C++ spec, reference points."""

from __future__ import annotations

import numpy as np
import pytest

import pcrl_core
from pcrl.config import make_config
from pcrl.envs.native import native_spec
from pcrl.envs.profiles import PROFILES, REACHER_MIN_STEP_REWARD, get_profile


def test_every_registered_native_env_has_a_profile():
    assert sorted(p.native_id for p in PROFILES.values()) == sorted(pcrl_core.registered_envs())
    for name, profile in PROFILES.items():
        assert profile.name == name and profile.env_id == f"pcrl/{profile.native_id}"
        assert profile.default_reward_dim in profile.reward_dims
        assert len(profile.objectives) >= max(profile.reward_dims)


@pytest.mark.parametrize("name", list(PROFILES))
def test_profile_facts_match_the_native_spec(name):
    profile = get_profile(name)
    spec = native_spec(profile.native_id)
    assert spec.reward_dim in profile.reward_dims
    assert profile.action_family == ("discrete" if spec.is_discrete else "continuous")
    assert profile.default_algo == ("ppo" if spec.is_discrete else "td3")


def test_lookup_errors_name_the_choices():
    with pytest.raises(ValueError, match="env: expected one of fruit-tree, mo-reacher, mo-hopper"):
        get_profile("hopper")


def test_time_limits_come_from_the_spec():
    reacher = make_config(env="mo-reacher")
    assert reacher.profile.time_limit(reacher) == native_spec("mo-reacher-v5").max_episode_steps == 50
    longer = make_config(env="mo-reacher", max_episode_steps=250)
    assert longer.profile.time_limit(longer) == 250
    # The Gymnasium registration reads the same spec.
    import gymnasium as gym

    assert gym.spec("pcrl/mo-hopper-v5").max_episode_steps == native_spec("mo-hopper-v5").max_episode_steps == 1000
    assert gym.spec("pcrl/mo-reacher-v5").max_episode_steps == 50


def test_reference_points():
    tree = make_config(env="fruit-tree", reward_dim=4)
    np.testing.assert_array_equal(tree.profile.reference_point(tree), np.zeros(4))
    reacher = make_config(env="mo-reacher")
    np.testing.assert_allclose(reacher.profile.reference_point(reacher), np.full(4, REACHER_MIN_STEP_REWARD * 50))
    assert REACHER_MIN_STEP_REWARD == pytest.approx(-0.4)


class _Cfg:
    """A duck-typed run config for the continuous envs (no trainer needed to read their facts)."""

    def __init__(self, reward_dim, max_episode_steps=0, eval_gamma=1.0):
        self.reward_dim, self.max_episode_steps, self.eval_gamma, self.env_threads = (
            reward_dim,
            max_episode_steps,
            eval_gamma,
            1,
        )


@pytest.mark.parametrize(
    "name,dim,actions", [("mo-hopper", 3, 3), ("mo-ant", 3, 8), ("mo-hopper-2obj", 2, 3), ("mo-ant-2obj", 2, 8)]
)
def test_locomotion_profiles_are_ready_for_a_continuous_trainer(name, dim, actions):
    profile = get_profile(name)
    cfg = _Cfg(dim, max_episode_steps=20)
    ref = profile.reference_point(cfg)
    # Speed/height objectives against 0; the energy objective's lowest return is -|A| per step.
    want = np.zeros(dim)
    if dim == 3:
        want[-1] = -actions * 20
    np.testing.assert_allclose(ref, want)
    envs = profile.make_vec(cfg, 2, 0)
    obs, _ = envs.reset()
    steps = 0
    while True:
        obs, reward, term, trunc, _ = envs.step(np.zeros((2, actions), dtype=np.float32))
        steps += 1
        if (term | trunc).all() or steps > 25:
            break
    envs.close()
    assert reward.shape == (2, dim) and steps <= 20
    assert profile.objective_names(dim)[:2] == list(profile.objectives[:2])


def test_fruit_tree_best_hypervolume_is_the_leaf_front():
    config = make_config(env="fruit-tree", reward_dim=3)
    leaves = config.profile.leaves(config)
    assert leaves.shape == (64, 3) and not leaves.flags.writeable
    front = leaves[pcrl_core.non_dominated(leaves)]
    assert config.profile.best_hypervolume(config) == pytest.approx(pcrl_core.hypervolume(front, np.zeros(3)))
    assert get_profile("mo-reacher").best_hypervolume(make_config(env="mo-reacher")) is None
