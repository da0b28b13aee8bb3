"""pcrl.oracles: each perfect policy's leaf by brute force, the ceilings against the env profile and the core."""

from __future__ import annotations

import numpy as np
import pytest

import pcrl_core
from pcrl.config import make_config
from pcrl.oracles import (
    ORACLE_KINDS,
    fruit_tree_ceilings,
    hull_ray_factor,
    oracle_leaves,
    score_choice,
    supported_leaves,
)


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
        supported = np.flatnonzero(supported_leaves(values))
        assert picks["supported"][i] == supported[int(np.argmax([cos[j] for j in supported]))], f"seed {seed}"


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
    with pytest.raises(
        ValueError, match="kinds: expected names among ls, cs, aligned, psi, supported, got \\['best'\\]"
    ):
        oracle_leaves(np.ones((2, 3)), np.ones((1, 3)) / 3, kinds=("best",))
    with pytest.raises(ValueError, match="values, prefs: expected"):
        oracle_leaves(np.ones((2, 3)), np.ones((1, 2)) / 2)


@pytest.mark.parametrize("seed", range(4))
def test_supported_leaves_against_dense_weights(seed):
    # Independent check: every argmax of w . v over 20 000 random simplex weights is supported, and every
    # supported row is an argmax of its own LP weight, so the two sets agree on random fronts (seed in the message).
    rng = np.random.default_rng(seed)
    values = rng.uniform(0.0, 10.0, size=(25, 3))
    values[:5] = values[:5] ** 0.5 * 10**0.5  # some rows pushed up, off the line of the others
    mask = supported_leaves(values)
    weights = rng.dirichlet(np.ones(3), size=20000)
    hit = np.zeros(len(values), dtype=bool)
    hit[np.unique(np.argmax(weights @ values.T, axis=1))] = True
    assert not (hit & ~mask).any(), f"seed {seed}: an argmax row marked unsupported"
    assert (mask & ~hit).sum() <= 1, f"seed {seed}: supported rows no weight reached: {np.flatnonzero(mask & ~hit)}"
    # Supported rows are non-dominated.
    nd = set(pcrl_core.non_dominated(values).tolist())
    assert set(np.flatnonzero(mask).tolist()) <= nd, f"seed {seed}"


def test_supported_leaves_small_cases():
    # A concave middle point is not supported, a convex one is; a single row is.
    assert supported_leaves(np.array([[1.0, 0.0], [0.4, 0.4], [0.0, 1.0]])).tolist() == [True, False, True]
    assert supported_leaves(np.array([[1.0, 0.0], [0.6, 0.6], [0.0, 1.0]])).tolist() == [True, True, True]
    assert supported_leaves(np.array([[2.0, 3.0]])).tolist() == [True]
    with pytest.raises(ValueError, match="values: expected an \\(n, m\\) array"):
        supported_leaves(np.ones(3))


def test_hull_ray_factor_small_cases():
    values = np.array([[1.0, 0.0], [0.4, 0.4], [0.0, 1.0]])
    # (0.4, 0.4) scaled to (0.5, 0.5), the midpoint of the two others.
    assert hull_ray_factor(values, 1) == pytest.approx(1.25)
    assert hull_ray_factor(values, 0) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="index: expected 0 <= index < 3, got 3"):
        hull_ray_factor(values, 3)


def _dominating_mixture_margin(values: np.ndarray, index: int) -> float:
    """max s such that a mixture of the rows is >= values[index] + s in every component (the dual LP)."""
    from scipy.optimize import linprog

    n, m = values.shape
    # Variables (lambda_1..n, s): s - (V^T lambda)_i <= -v_i, sum lambda = 1, lambda >= 0.
    a_ub = np.hstack([-values.T, np.ones((m, 1))])
    a_eq = np.r_[np.ones(n), 0.0][None, :]
    res = linprog(
        np.r_[np.zeros(n), -1.0],
        A_ub=a_ub,
        b_ub=-values[index],
        A_eq=a_eq,
        b_eq=[1.0],
        bounds=[(0.0, None)] * n + [(None, None)],
        method="highs",
    )
    assert res.status == 0
    return float(-res.fun)


@pytest.mark.parametrize("k", [3, 4, 5, 6])
def test_unsupported_fruit_tree_leaves_are_strictly_dominated_by_a_mixture(k):
    # LP duality, checked with the other programme: a leaf is unsupported exactly when a mixture of leaves
    # (a sampling policy's mean return) is better in every objective. Where that mixture can also be taken on
    # the leaf's own ray (hull_ray_factor > 1), an expected-return method prefers it outright: as aligned, and
    # better everywhere.
    values = np.asarray(pcrl_core.FruitTreeEnv(depth=6, reward_dim=k).leaf_returns(1.0), dtype=np.float64)
    mask = supported_leaves(values)
    front = pcrl_core.non_dominated(values).tolist()
    assert int(mask.sum()) == {3: 10, 4: 24, 5: 43, 6: 64}[k] and len(front) == {3: 24, 4: 48, 5: 59, 6: 64}[k]
    beyond = 0
    for j in front:
        margin = _dominating_mixture_margin(values, j)
        t = hull_ray_factor(values, j)
        if mask[j]:
            assert margin <= 1e-7 and t == pytest.approx(1.0, abs=1e-7), f"k {k}, leaf {j}: {margin}, {t}"
        else:
            assert margin > 1e-7, f"k {k}, leaf {j}: margin {margin}"
            beyond += t > 1.0 + 1e-6
    assert beyond == {3: 10, 4: 17, 5: 9, 6: 0}[k]


@pytest.mark.parametrize("k", [3, 4, 5])
def test_the_supported_ceiling_lies_above_ls_and_below_aligned(k):
    c = fruit_tree_ceilings(k, kinds=("ls", "aligned", "supported"))
    assert c["ls"]["hypervolume"] < c["supported"]["hypervolume"] < c["aligned"]["hypervolume"]
    assert c["ls"]["cosine_similarity"] < c["supported"]["cosine_similarity"] < c["aligned"]["cosine_similarity"]
    assert c["supported"]["distinct_values"] == {3: 10, 4: 24, 5: 43}[k]
