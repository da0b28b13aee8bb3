"""Evaluation: hand-computed metrics for fixed policies, the best-HV constants, the agent API."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import pcrl_core
from pcrl import evaluate as ev
from pcrl.agent import Agent
from pcrl.algos.networks import Actor, Critic
from pcrl.config import make_config
from pcrl.loading import load
from pcrl.plots import reacher_tip_xy

#: Depth-6 leaves of the reference Fruit-Tree (MO-Gymnasium's table), 6 nutrients each.
LEAVES = {
    0: [0.26745039, 3.54435815, 4.39088762, 0.5898826, 7.7984232, 2.63110921],
    32: [3.94583726, 0.62586462, 0.72667245, 9.06686254, 1.13056724, 0.15630224],
    58: [9.59164585, 1.48925818, 0.72278285, 2.04850964, 1.0181982, 0.16402902],
    63: [4.72502594, 5.38532887, 5.40386645, 1.57883722, 0.24912224, 4.11288237],
}


def _leaf(i: int, k: int = 6) -> np.ndarray:
    return np.array(LEAVES[i][:k])


def _always(action: int):
    return lambda obs, p: np.full(len(obs), action, dtype=np.int64)


@pytest.mark.parametrize("action,leaf", [(0, 0), (1, 63)])
def test_fixed_leaf_policy_metrics_by_hand(action, leaf):
    config = make_config(reward_dim=3, eval_envs=16)
    result = ev.evaluate(_always(action), config)
    value = _leaf(leaf, 3)
    assert result.prefs.shape == (66, 3)
    np.testing.assert_allclose(result.values, np.tile(value, (66, 1)), atol=1e-6)
    # One point: HV against the origin is the box volume; CS is the mean cosine by hand.
    m = result.metrics
    assert m["eval/hypervolume"] == pytest.approx(np.prod(value), rel=1e-5)
    cos = [p @ value / (np.linalg.norm(p) * np.linalg.norm(value)) for p in result.prefs]
    assert m["eval/cosine_similarity"] == pytest.approx(np.mean(cos), rel=1e-6)
    assert m["eval/distinct_values"] == 1
    assert m["eval/num_preferences"] == 66
    assert m["eval/hv_fraction"] == pytest.approx(np.prod(value) / 262.878852, rel=1e-5)


def test_episode_mean_and_discount():
    # Alternating first action (per preference row), then left: two leaves averaged over 2 episodes.
    calls = {"n": 0}

    def policy(obs, p):
        calls["n"] += 1
        return np.where(obs[:, 0] == 0, p[:, 0] > 0.5, 0).astype(np.int64)

    config = make_config(reward_dim=3, eval_envs=3, eval_gamma=0.5)
    prefs = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    values = ev.rollout_values(policy, lambda n: ev_make(config, n), prefs, episodes=2, gamma=0.5, num_envs=3)
    np.testing.assert_allclose(values[0], 0.5**5 * _leaf(32, 3), atol=1e-6)  # R then L x5: leaf 100000b
    np.testing.assert_allclose(values[1], 0.5**5 * _leaf(0, 3), atol=1e-6)
    assert calls["n"] >= 6


def ev_make(config, n):
    return config.profile.make_vec(config, n, 0)


@pytest.mark.parametrize("k,best", [(3, 262.878852), (4, 1168.798075), (6, 12575.873297)])
def test_best_hypervolume_matches_envs_table(k, best):
    config = make_config(reward_dim=k)
    assert ev.best_hypervolume(config) == pytest.approx(best, abs=3e-4)
    leaves = config.profile.leaves(config)
    assert leaves.shape == (64, k)
    for i in LEAVES:
        np.testing.assert_allclose(leaves[i], _leaf(i, k), atol=1e-6)


def test_compute_metrics_two_points_by_hand():
    prefs = np.array([[1.0, 0.0], [0.0, 1.0]])
    values = np.array([[3.0, 1.0], [1.0, 2.0]])
    m = ev.compute_metrics(prefs, values, np.zeros(2), best_hv=10.0)
    # Union of [0,3]x[0,1] and [0,1]x[0,2]: 3 + 2 - 1.
    assert m["eval/hypervolume"] == pytest.approx(4.0)
    assert m["eval/cosine_similarity"] == pytest.approx((3 / np.sqrt(10) + 2 / np.sqrt(5)) / 2)
    assert m["eval/distinct_values"] == 2
    assert m["eval/hv_fraction"] == pytest.approx(0.4)
    before = values.copy()
    ev.compute_metrics(prefs, values, np.zeros(2))
    np.testing.assert_array_equal(values, before)


def test_reference_points():
    np.testing.assert_array_equal(ev.reference_point(make_config(reward_dim=5)), np.zeros(5))
    reacher = make_config(env="mo-reacher", max_episode_steps=250)
    np.testing.assert_allclose(ev.reference_point(reacher), np.full(4, -0.4 * 250))
    reacher.eval_gamma = 0.99
    np.testing.assert_allclose(ev.reference_point(reacher), np.full(4, -0.4 * (1 - 0.99**250) / 0.01))


def test_onr_across_runs():
    a = np.array([[3.0, 3.0], [1.0, 1.0]])
    b = np.array([[2.0, 2.0], [4.0, 0.5]])
    # Union front: (3,3) and (4,0.5); a keeps 1 of 2, b keeps 1 of 2.
    assert ev.onr_across([a, b]) == pytest.approx([0.5, 0.5])
    # Doubling a: (6, 6) dominates everything, (2, 2) is dominated by it.
    assert ev.onr_across([a, a * 2]) == pytest.approx([0.0, 0.5])


def _agent(reward_dim=3, obs_dim=2, num_actions=2) -> Agent:
    torch.manual_seed(0)
    config = make_config(reward_dim=reward_dim)
    return Agent(config, Actor(obs_dim, reward_dim, num_actions, 1, 8), Critic(obs_dim, reward_dim, 1, 8))


def test_agent_act_shapes_and_broadcast():
    agent = _agent()
    p = np.array([0.2, 0.3, 0.5])
    a = agent.act(np.array([0, 0]), p)
    assert isinstance(a, int) and a in (0, 1)
    batch = agent.act(np.zeros((4, 2)), p)
    assert batch.shape == (4,) and batch.dtype == np.int64
    probs = agent.action_probs(np.zeros((4, 2)), np.tile(p, (4, 1)))
    np.testing.assert_allclose(probs.sum(-1), 1.0, rtol=1e-6)
    assert np.all(batch == probs.argmax(-1))
    assert agent.value(np.array([0, 0]), p).shape == (3,)
    sampled = agent.act(np.zeros((200, 2)), p, deterministic=False, rng=np.random.default_rng(0))
    assert set(np.unique(sampled)) <= {0, 1}


@pytest.mark.parametrize(
    "bad,match",
    [
        (np.array([0.5, 0.5]), "expected 3 entries"),
        (np.array([0.5, 0.6, -0.1]), "non-negative"),
        (np.array([0.5, 0.6, 0.1]), "summing to 1"),
        (np.array([np.nan, 0.5, 0.5]), "finite"),
        (np.full((3, 3), 1 / 3), "one per observation"),
    ],
)
def test_agent_rejects_bad_preferences(bad, match):
    with pytest.raises(ValueError, match=match):
        _agent().act(np.zeros((2, 2)), bad)


def test_load_rejects_missing_runs(tmp_path):
    with pytest.raises(FileNotFoundError, match="run_dir"):
        load(tmp_path / "nope")
    (tmp_path / "config.json").write_text(make_config().to_json())
    with pytest.raises(FileNotFoundError, match="neither"):
        load(tmp_path)


def test_reacher_tip_from_observation():
    def obs(q0, q1):
        return np.array([np.cos(q0), np.cos(q1), np.sin(q0), np.sin(q1), 0.0, 0.0])

    np.testing.assert_allclose(reacher_tip_xy(obs(0.0, 0.0)), [[0.21, 0.0]], atol=1e-12)
    # The reset pose (0, 3.1415/2) puts the tip at (0.1000051, 0.11) (envs.md §2.2).
    np.testing.assert_allclose(reacher_tip_xy(obs(0.0, 3.1415 / 2)), [[0.1000051, 0.11]], atol=1e-7)
    np.testing.assert_allclose(reacher_tip_xy(obs(np.pi / 2, 0.0)), [[0.0, 0.21]], atol=1e-12)


def test_metrics_against_an_independent_computation():
    # CS by the cosine formula in numpy, HV by moocore (an independent WFG, minimizing: the negated set).
    import moocore

    rng = np.random.default_rng(0)
    prefs = np.asarray(pcrl_core.preference_grid(3, 0.25))
    values = rng.uniform(0.5, 5.0, size=(len(prefs), 3))
    values[4] = values[3]  # a duplicate value: one distinct value less
    values[5] = 0.0  # a zero value: cos(p, 0) is defined as 0
    m = ev.compute_metrics(prefs, values, np.zeros(3), best_hv=200.0)
    norms = np.linalg.norm(prefs, axis=1) * np.linalg.norm(values, axis=1)
    cos = np.divide(np.sum(prefs * values, axis=1), norms, out=np.zeros(len(prefs)), where=norms > 0)
    assert m["eval/cosine_similarity"] == pytest.approx(cos.mean(), rel=1e-12)
    hv = float(moocore.hypervolume(-values, ref=np.zeros(3)))
    assert m["eval/hypervolume"] == pytest.approx(hv, rel=1e-12)
    assert m["eval/hv_fraction"] == pytest.approx(hv / 200.0, rel=1e-12)
    assert m["eval/distinct_values"] == len(prefs) - 1 and m["eval/num_preferences"] == len(prefs)
    # Two objectives by hand: (1, 3) for p = (0.2, 0.8), the staircase {(1, 3), (2, 1)} from the origin.
    two = ev.compute_metrics(np.array([[0.2, 0.8], [1.0, 0.0]]), np.array([[1.0, 3.0], [2.0, 1.0]]), np.zeros(2))
    assert two["eval/cosine_similarity"] == pytest.approx((2.6 / np.sqrt(0.68 * 10) + 2 / np.sqrt(5)) / 2, rel=1e-12)
    assert two["eval/hypervolume"] == pytest.approx(1 * 3 + 1 * 1, rel=1e-12)


def test_pcrl_load_is_lazy_and_loads_a_run(tmp_path):
    import subprocess
    import sys

    code = "import sys, pcrl; assert 'torch' not in sys.modules; assert 'load' in pcrl.__all__"
    env = {**__import__("os").environ, "PYTHONPATH": __import__("os").pathsep.join(p for p in sys.path if p)}
    assert subprocess.run([sys.executable, "-c", code], env=env, timeout=60).returncode == 0
    import pcrl
    from pcrl.algos.ppo import Trainer

    config = make_config(
        reward_dim=3,
        num_preference_samples=2,
        episodes_per_preference=1,
        num_envs=2,
        timesteps_per_update=4,
        hidden_units=8,
        progress=False,
    )
    trainers = []
    result = pcrl.train(
        config, tmp_path, evaluate=False, plots=False, trainer=lambda c: trainers.append(Trainer(c)) or trainers[-1]
    )
    trainer = trainers[0]
    assert result.metrics is None and result.run_dir == tmp_path
    agent = pcrl.load(tmp_path)
    obs = np.array([0, 0])
    p = np.array([0.2, 0.3, 0.5])
    assert agent.act(obs, p) == int(
        torch.softmax(trainer.actor(torch.zeros(1, 2), torch.as_tensor(p[None], dtype=torch.float32)), -1).argmax()
    )


@pytest.mark.parametrize(
    "stochastic,episodes,resolution,stem",
    [
        (False, None, None, "eval"),
        (False, 1, 0.1, "eval"),
        (True, 10, None, "eval-stochastic-e10-r0.1"),
        (False, 3, None, "eval-mode-e3-r0.1"),
        (False, None, 0.25, "eval-mode-e1-r0.25"),
    ],
)
def test_eval_stem_names_other_protocols(stochastic, episodes, resolution, stem):
    assert ev.eval_stem(make_config(), stochastic, episodes, resolution) == stem


def test_write_eval_with_a_stem_leaves_eval_json_alone(tmp_path):
    config = make_config(reward_dim=3, eval_envs=16)
    result = ev.evaluate(_always(0), config)
    ev.write_eval(tmp_path, result, "eval-mode-e1-r0.1")
    assert not (tmp_path / "eval.json").exists()
    assert (tmp_path / "eval-mode-e1-r0.1.json").exists() and (tmp_path / "eval-mode-e1-r0.1.csv").exists()
