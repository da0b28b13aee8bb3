"""pcrl.oracles: each perfect policy's leaf by brute force, the ceilings against the env profile and the core."""

from __future__ import annotations

import numpy as np
import pytest

import pcrl_core
from pcrl.config import make_config
from pcrl.oracles import ORACLE_KINDS, fruit_tree_ceilings, oracle_leaves, score_choice


@pytest.mark.parametrize("seed", range(4))
def test_each_kind_picks_the_leaf_that_maximizes_its_criterion(seed):
    rng = np.random.default_rng(seed)
    values = rng.uniform(0.0, 10.0, size=(20, 3))
    values[3] = 0.0  # a zero leaf: cosine 0, dominated
    prefs = rng.dirichlet(np.ones(3), size=12)
    nd = set(pcrl_core.non_dominated(values).tolist())
    picks = oracle_leaves(values, prefs)
    assert set(picks) == set(ORACLE_KINDS)
    for i, p in enumerate(prefs):
        ls = [float(p @ v) for v in values]
        cos = [pcrl_core.cosine_similarity(p, v) for v in values]
        assert picks["ls"][i] == int(np.argmax(ls)), f"seed {seed}, preference {i}"
        assert picks["cs"][i] == int(np.argmax(cos)), f"seed {seed}, preference {i}"
        front = sorted(nd)
        assert picks["aligned"][i] == front[int(np.argmax([cos[j] for j in front]))], f"seed {seed}, preference {i}"
        assert picks["psi"][i] == front[int(np.argmax([pcrl_core.psi(p, values[j]) for j in front]))]


def test_scores_are_what_pcrl_eval_computes():
    values = np.array([[1.0, 0.2], [0.2, 1.0], [0.6, 0.6]])
    prefs = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    scores = score_choice(values, prefs, np.array([0, 2, 1]), np.zeros(2))
    # HV from the origin by hand, strip by strip in x: 0.2 * 1 + 0.4 * 0.6 + 0.4 * 0.2.
    assert scores["hypervolume"] == pytest.approx(0.2 + 0.24 + 0.08)
    assert scores["cosine_similarity"] == pytest.approx((2 / np.sqrt(1.04) + 1) / 3)
    assert scores["distinct_values"] == 3


@pytest.mark.parametrize("k", [3, 4, 5, 6])
def test_fruit_tree_ceilings_against_the_profile_and_the_core(k):
    ceilings = fruit_tree_ceilings(k)
    config = make_config(env="fruit-tree", reward_dim=k)
    best = config.profile.best_hypervolume(config)
    assert ceilings["leaves"]["hypervolume"] == best
    # The env's stepped leaves and the core's own leaf table agree to float32 rounding.
    table = np.asarray(pcrl_core.FruitTreeEnv(depth=6, reward_dim=k).leaf_returns(1.0))
    assert best == pytest.approx(pcrl_core.hypervolume(table, np.zeros(k)), rel=1e-6)
    grid = len(pcrl_core.preference_grid(k, 0.1))
    for kind in ("ls", "aligned"):
        scores = ceilings[kind]
        assert 0.0 < scores["hypervolume"] <= best * (1 + 1e-12)
        assert scores["hv_fraction"] == scores["hypervolume"] / best
        assert 1 <= scores["distinct_values"] <= min(grid, 64)
    # A policy that seeks the ray reaches every non-dominated leaf's HV here; LS leaves some out below k = 6.
    assert ceilings["aligned"]["hv_fraction"] > 0.999
    assert ceilings["ls"]["hypervolume"] <= ceilings["aligned"]["hypervolume"] * (1 + 1e-12)


def test_bad_inputs_name_the_argument():
    with pytest.raises(ValueError, match="kinds: expected names among ls, cs, aligned, psi, got \\['best'\\]"):
        oracle_leaves(np.ones((2, 3)), np.ones((1, 3)) / 3, kinds=("best",))
    with pytest.raises(ValueError, match="values, prefs: expected"):
        oracle_leaves(np.ones((2, 3)), np.ones((1, 2)) / 2)
