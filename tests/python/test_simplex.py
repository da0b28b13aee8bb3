"""Tests of pcrl_core's preference utilities: project_simplex, sample_preferences, preference_grid."""

import math

import numpy as np
import pytest
import quadprog
import torch

import pcrl_core as pc


def quadprog_projection(x):
    """Independent projection onto the simplex: min ||y - x||^2 s.t. sum y = 1, y >= 0 (quadprog)."""
    m = len(x)
    C = np.hstack([np.ones((m, 1)), np.eye(m)])
    b = np.concatenate([[1.0], np.zeros(m)])
    return quadprog.solve_qp(np.eye(m), np.asarray(x, float), C, b, meq=1)[0]


def test_project_simplex_hand_values():
    np.testing.assert_allclose(pc.project_simplex([0.5, 0.9, -1.0]), [0.3, 0.7, 0.0], atol=1e-15)
    np.testing.assert_allclose(pc.project_simplex([5.0, 5.0]), [0.5, 0.5])
    np.testing.assert_array_equal(pc.project_simplex([10.0, 0.0, -3.0]), [1.0, 0.0, 0.0])
    x = np.array([0.2, 0.3, 0.5])
    np.testing.assert_allclose(pc.project_simplex(x), x, atol=1e-15)


@pytest.mark.parametrize("seed", range(100))
def test_project_simplex_matches_quadprog(seed):
    rng = np.random.default_rng(seed)
    m = 2 + seed % 7
    x = rng.normal(0.0, 3.0, m)
    y = pc.project_simplex(x)
    assert y.dtype == np.float64 and y.shape == (m,)
    np.testing.assert_allclose(y, quadprog_projection(x), atol=1e-10, err_msg=f"seed {seed}")


def test_project_simplex_accepts_lists_tensors_and_ints_without_mutation():
    x = np.array([0.4, -0.2, 1.3, 0.1])
    copy = x.copy()
    expected = pc.project_simplex(x)
    np.testing.assert_array_equal(x, copy)
    np.testing.assert_array_equal(pc.project_simplex(list(x)), expected)
    np.testing.assert_array_equal(pc.project_simplex(torch.tensor(x)), expected)
    np.testing.assert_allclose(pc.project_simplex(np.array([3, 1])), [1.0, 0.0])


def test_sample_preferences_shape_determinism_and_support():
    a = pc.sample_preferences(5000, 4, 11)
    assert a.shape == (5000, 4) and a.dtype == np.float64
    np.testing.assert_array_equal(a, pc.sample_preferences(5000, 4, 11))
    assert not np.array_equal(a, pc.sample_preferences(5000, 4, 12))
    assert a.min() > 0.0
    np.testing.assert_allclose(a.sum(axis=1), 1.0, atol=1e-14)
    assert pc.sample_preferences(0, 3, 0).shape == (0, 3)
    assert pc.sample_preferences(2, 3, 2**64 - 1).shape == (2, 3)


def test_sample_preferences_is_uniform_on_the_simplex():
    # Dirichlet(1,...,1) in m = 3: each marginal is Beta(1, 2), CDF 1 - (1 - x)^2.
    a = pc.sample_preferences(40000, 3, 3)
    for i in range(3):
        xs = np.sort(a[:, i])
        cdf = 1.0 - (1.0 - xs) ** 2
        ks = np.max(np.abs(cdf - np.arange(1, len(xs) + 1) / len(xs)))
        assert ks < 1.36 / math.sqrt(len(xs)) * 1.5, f"marginal {i}: KS statistic {ks}"
    # Uniform density: the sub-triangle p_0 > 1/2 has a quarter of the area.
    assert abs(np.mean(a[:, 0] > 0.5) - 0.25) < 0.01


@pytest.mark.parametrize("m,count", [(2, 11), (3, 66), (4, 286), (5, 1001), (6, 3003)])
def test_preference_grid_sizes_and_contents(m, count):
    g = pc.preference_grid(m)
    assert g.shape == (count, m) and g.dtype == np.float64
    np.testing.assert_allclose(g.sum(axis=1), 1.0, atol=1e-14)
    k = np.rint(g * 10)
    np.testing.assert_allclose(g * 10, k, atol=1e-12)
    assert len({tuple(r) for r in k.astype(int)}) == count
    # Ascending lexicographic order, zeros and every vertex included.
    rows = [tuple(r) for r in k.astype(int)]
    assert rows == sorted(rows)
    assert g.min() == 0.0
    for i in range(m):
        assert any(np.array_equal(r, np.eye(m)[i]) for r in g)


def test_preference_grid_other_resolutions():
    g = pc.preference_grid(2, 0.25)
    np.testing.assert_allclose(g[:, 0], [0.0, 0.25, 0.5, 0.75, 1.0])
    assert pc.preference_grid(3, 1.0).shape == (3, 3)
    assert pc.preference_grid(3, resolution=0.05).shape == (231, 3)


@pytest.mark.parametrize(
    "call,message",
    [
        (lambda: pc.project_simplex([1.0]), "x: expected m >= 2"),
        (lambda: pc.project_simplex([1.0, np.nan]), "x: expected finite"),
        (lambda: pc.project_simplex(np.ones((2, 2))), "x: expected a 1-D array"),
        (lambda: pc.project_simplex(np.array([1 + 1j, 0])), "x: expected a real-valued array"),
        (lambda: pc.project_simplex(["a", "b"]), "x: expected a real-valued array"),
        (lambda: pc.sample_preferences(3, 1, 0), "m: expected m >= 2"),
        (lambda: pc.sample_preferences(-1, 3, 0), "n: expected n >= 0"),
        (lambda: pc.sample_preferences(3, 3, -1), "seed: expected an integer in [0, 2**64)"),
        (lambda: pc.sample_preferences(3, 3, 2**64), "seed: expected an integer in [0, 2**64)"),
        (lambda: pc.preference_grid(1), "m: expected m >= 2"),
        (lambda: pc.preference_grid(3, 0.3), "resolution: expected 1/k"),
        (lambda: pc.preference_grid(3, -0.1), "resolution"),
        (lambda: pc.preference_grid(3, float("nan")), "resolution"),
        (lambda: pc.preference_grid(40, 0.01), "at most 10^7"),
    ],
)
def test_bad_input_raises_value_error(call, message):
    with pytest.raises(ValueError, match=None) as info:
        call()
    assert message in str(info.value)
