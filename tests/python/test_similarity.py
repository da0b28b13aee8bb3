"""Tests of pcrl_core's similarity functions: Psi (eq. 8), eq. 44, its exact derivative, Psi', cosine."""

import numpy as np
import pytest
import torch

import pcrl_core as pc


def ref_psi_grad(p, v):
    """Eq. 44 in numpy, with the max over the support of p."""
    s = p > 0
    d = np.max(v[s] / p[s])
    return d * p - v


def ref_psi(p, v):
    """Eq. 8 in numpy."""
    return -0.5 * float(np.sum(ref_psi_grad(p, v) ** 2))


def fd_grad(f, v, h=1e-6):
    """Central finite differences of a scalar function of v."""
    g = np.empty_like(v)
    for i in range(len(v)):
        a, b = v.copy(), v.copy()
        a[i] += h
        b[i] -= h
        g[i] = (f(a) - f(b)) / (2 * h)
    return g


def clear_argmax(p, v, margin=1e-3):
    r = np.sort((v / p)[p > 0])
    return r[-1] - r[-2] > margin


def test_hand_values():
    p, v = np.array([0.2, 0.3, 0.5]), np.array([1.0, 2.0, 0.5])
    # ratios 5, 20/3, 1: d = 20/3, r = (1/3, 0, 17/6).
    np.testing.assert_allclose(pc.psi_grad(p, v), [1 / 3, 0.0, 17 / 6], rtol=1e-14)
    assert pc.psi(p, v) == pytest.approx(-0.5 * ((1 / 3) ** 2 + (17 / 6) ** 2), rel=1e-14)
    # The exact derivative differs only at the argmax: -(r.p)/p_1.
    np.testing.assert_allclose(pc.psi_exact_grad(p, v), [1 / 3, -(1 / 15 + 17 / 12) / 0.3, 17 / 6], rtol=1e-13)
    assert pc.cosine_similarity([0.5, 0.5], [3.0, 0.0]) == pytest.approx(np.sqrt(0.5))
    assert pc.cosine_similarity([0.5, 0.5], [-1.0, -1.0]) == pytest.approx(-1.0)


@pytest.mark.parametrize("seed", range(60))
def test_psi_grad_is_eq44_and_non_negative_on_open_simplex(seed):
    rng = np.random.default_rng(seed)
    m = 2 + seed % 5
    p = rng.dirichlet(np.ones(m))
    v = rng.normal(0, 5, m)
    g = pc.psi_grad(p, v)
    np.testing.assert_allclose(g, ref_psi_grad(p, v), rtol=1e-12, atol=1e-12, err_msg=f"seed {seed}")
    assert g.min() >= 0.0, f"seed {seed}"
    assert pc.psi(p, v) == pytest.approx(ref_psi(p, v), rel=1e-12), f"seed {seed}"


@pytest.mark.parametrize("seed", range(60))
def test_exact_grad_and_cosine_grad_match_finite_differences(seed):
    rng = np.random.default_rng(1000 + seed)
    m = 2 + seed % 5
    p = rng.dirichlet(np.ones(m))
    v = rng.normal(0, 2, m)
    if clear_argmax(p, v):
        fd = fd_grad(lambda x: pc.psi(p, x), v)
        np.testing.assert_allclose(
            pc.psi_exact_grad(p, v), fd, atol=1e-6 * (1 + np.abs(fd).max()), err_msg=f"seed {seed}"
        )
    fd = fd_grad(lambda x: pc.cosine_similarity(p, x), v)
    np.testing.assert_allclose(
        pc.cosine_similarity_grad(p, v), fd, atol=1e-7 * (1 + 1 / np.linalg.norm(v)), err_msg=f"seed {seed}"
    )


def test_cosine_grad_matches_torch_autograd():
    rng = np.random.default_rng(5)
    p, v = rng.dirichlet(np.ones(4)), rng.normal(size=4)
    vt = torch.tensor(v, requires_grad=True)
    torch.nn.functional.cosine_similarity(torch.tensor(p), vt, dim=0).backward()
    np.testing.assert_allclose(pc.cosine_similarity_grad(p, v), vt.grad.numpy(), rtol=1e-10, atol=1e-12)


def test_zero_preference_entries_and_zero_values():
    # Max over the support only; the p_i = 0 component of eq. 44 is -v_i.
    p, v = np.array([0.5, 0.5, 0.0]), np.array([1.0, 3.0, 2.0])
    np.testing.assert_allclose(pc.psi_grad(p, v), [2.0, 0.0, -2.0])
    assert pc.psi(p, v) == pytest.approx(-4.0)
    np.testing.assert_allclose(pc.psi_exact_grad(p, v), fd_grad(lambda x: pc.psi(p, x), v), atol=1e-6)
    # Every grid point gives finite values.
    rng = np.random.default_rng(0)
    for q in pc.preference_grid(4):
        x = rng.normal(size=4)
        assert np.isfinite(pc.psi(q, x)) and np.all(np.isfinite(pc.psi_grad(q, x)))
        s = pc.psi_prime_grad(q, x, 0.3)
        assert s.min() >= 0.0 and abs(s.sum() - 1.0) < 1e-12
    # v = 0: Psi = 0, zero gradients, Psi' = p, cosine 0.
    q, z = np.array([0.2, 0.3, 0.5]), np.zeros(3)
    assert pc.psi(q, z) == 0.0
    np.testing.assert_array_equal(pc.psi_grad(q, z), 0.0)
    np.testing.assert_array_equal(pc.psi_exact_grad(q, z), 0.0)
    np.testing.assert_array_equal(pc.psi_prime_grad(q, z, 1.0), q)
    assert pc.cosine_similarity(q, z) == 0.0
    np.testing.assert_array_equal(pc.cosine_similarity_grad(q, z), 0.0)


def test_psi_prime_grad_convex_weight():
    p, v = np.array([0.5, 0.5]), np.array([1.0, 3.0])
    cs = 2.0 / (np.sqrt(0.5) * np.sqrt(10.0))
    a = np.exp(-(1 - cs) / 0.2)
    # r = (2, 0) normalises to (1, 0): a p + (1 - a) e_0.
    np.testing.assert_allclose(pc.psi_prime_grad(p, v, 0.2), [0.5 * a + 1 - a, 0.5 * a], rtol=1e-14)
    # Aligned: exactly p; a large eta also pulls towards p.
    np.testing.assert_allclose(pc.psi_prime_grad(p, [2.0, 2.0], 0.2), p, atol=1e-15)
    far = pc.psi_prime_grad(p, v, 1e-3)
    near = pc.psi_prime_grad(p, v, 1e3)
    assert np.linalg.norm(near - p) < np.linalg.norm(far - p)


def test_inputs_are_not_mutated_and_tensors_and_lists_work():
    p, v = np.array([0.2, 0.3, 0.5]), np.array([1.0, -2.0, 0.5])
    p0, v0 = p.copy(), v.copy()
    for f in (pc.psi, pc.psi_grad, pc.psi_exact_grad, pc.cosine_similarity, pc.cosine_similarity_grad):
        ref = f(p, v)
        np.testing.assert_array_equal(f(torch.tensor(p), torch.tensor(v)), ref)
        np.testing.assert_array_equal(f(list(p), list(v)), ref)
        np.testing.assert_array_equal(
            f(p.astype(np.float32), v.astype(np.float32)),
            f(p.astype(np.float32).astype(float), v.astype(np.float32).astype(float)),
        )
    pc.psi_prime_grad(p, v, 0.5)
    np.testing.assert_array_equal(p, p0)
    np.testing.assert_array_equal(v, v0)


@pytest.mark.parametrize(
    "call,message",
    [
        (lambda: pc.psi([0.2, 0.3, 0.6], [1, 2, 3]), "p: expected a preference on the simplex"),
        (lambda: pc.psi([-0.2, 0.7, 0.5], [1, 2, 3]), "p: expected a preference on the simplex"),
        (lambda: pc.psi([1.0], [1.0]), "p: expected a preference with m >= 2"),
        (lambda: pc.psi([0.5, 0.5], [1, 2, 3]), "v: expected 2 entries"),
        (lambda: pc.psi_grad([0.5, 0.5], [1, np.nan]), "v: expected finite"),
        (lambda: pc.psi_grad([0.5, np.inf], [1, 1]), "p: expected"),
        (lambda: pc.psi_exact_grad(np.ones((2, 2)) / 4, [1, 1]), "p: expected a 1-D array"),
        (lambda: pc.psi_prime_grad([0.5, 0.5], [1, 2], 0.0), "eta: expected"),
        (lambda: pc.psi_prime_grad([0.5, 0.5], [1, 2], -1.0), "eta: expected"),
        (lambda: pc.cosine_similarity([0.5, 0.5], [1 + 2j, 0]), "v: expected a real-valued array"),
        (lambda: pc.cosine_similarity_grad([0.5, 0.5], "ab"), "v: expected"),
    ],
)
def test_bad_input_raises_value_error(call, message):
    with pytest.raises(ValueError) as info:
        call()
    assert message in str(info.value)
