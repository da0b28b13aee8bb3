"""bench/fruit_tree_oracle_probe.py: the oracle scores of outcomes, and the trainer running on them."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from tiny_configs import TINY_TREE

from pcrl.algos import ppo
from pcrl.config import make_config
from pcrl.envs.profiles import get_profile
from pcrl.oracles import oracle_leaves

_PATH = Path(__file__).resolve().parents[2] / "bench" / "fruit_tree_oracle_probe.py"
_SPEC = importlib.util.spec_from_file_location("fruit_tree_oracle_probe", _PATH)
probe = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(probe)

LEAVES = np.asarray(get_profile("fruit-tree").leaves(SimpleNamespace(depth=6, reward_dim=3, eval_gamma=1.0)))


@pytest.mark.parametrize("seed", range(4))
def test_discounted_leaves_are_matched_to_their_leaf(seed):
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(LEAVES), size=20)
    discount = 0.99 ** rng.integers(0, 6, size=(20, 1))
    np.testing.assert_array_equal(probe.outcome_leaves(LEAVES[idx] * discount, LEAVES), idx, err_msg=f"seed {seed}")


def test_the_target_leaf_scores_best_under_every_score():
    prefs = np.asarray([[0.2, 0.3, 0.5], [0.8, 0.1, 0.1], [0.0, 1.0, 0.0]])
    goal = oracle_leaves(LEAVES, prefs, ("aligned",))["aligned"]
    for i, p in enumerate(prefs):
        every = np.repeat(p[None], len(LEAVES), axis=0)
        for score in probe.SCORES:
            d = probe.oracle_scores(LEAVES, every, LEAVES, score)
            assert d[goal[i]] == d.max(), (score, i)
        hits = probe.oracle_scores(LEAVES, every, LEAVES, "hit")
        assert hits.sum() == 1 and hits[goal[i]] == 1
        dist = probe.oracle_scores(LEAVES, every, LEAVES, "dist")
        np.testing.assert_allclose(-dist, np.linalg.norm(LEAVES - LEAVES[goal[i]], axis=1))


def test_bad_score_names_the_argument():
    with pytest.raises(ValueError, match=r"^score: expected one of hit, cos, dist, got 'best'"):
        probe.oracle_scores(LEAVES[:2], np.full((2, 3), 1 / 3), LEAVES, "best")


def test_the_trainer_runs_on_the_oracle_direction(monkeypatch):
    monkeypatch.setattr(ppo, "update_direction", probe.oracle_direction(LEAVES, "dist", "aligned"))
    config = make_config(**TINY_TREE)
    trainer = ppo.Trainer(config)
    before = [p.detach().clone() for p in trainer.actor.parameters()]
    record = trainer.run_round(0)
    trainer.close()
    assert np.isfinite(record["train/direction_norm"]) and record["train/direction_norm"] > 0
    assert any((a != b).any() for a, b in zip(before, trainer.actor.parameters()))


def test_the_leaf_report_gives_an_exact_distribution(tmp_path):
    spec = importlib.util.spec_from_file_location("fruit_tree_leaf_report", _PATH.parent / "fruit_tree_leaf_report.py")
    report = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(report)
    config = make_config(reward_dim=3, num_preference_samples=2, num_envs=2, hidden_units=16, progress=False)
    trainer = ppo.Trainer(config)
    trainer.run_round(0)
    agent = trainer.agent()
    prefs = np.asarray([[0.2, 0.3, 0.5], [1.0, 0.0, 0.0]])
    env = config.profile.make_vec(config, 64, 0)
    mass = report.leaf_distribution(agent, env, prefs, LEAVES, 6)
    env.close()
    trainer.close()
    np.testing.assert_allclose(mass.sum(1), 1.0, rtol=1e-6)  # float32 probabilities
    # Every path ends in a leaf and the policy gives every path mass: each distinct leaf value gets some.
    assert (np.count_nonzero(mass, axis=1) == len(np.unique(LEAVES, axis=0))).all()
