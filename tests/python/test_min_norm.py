"""Tests of pcrl_core.min_norm against independent QP solvers, KKT conditions and degenerate cases."""

import itertools

import numpy as np
import pytest
import quadprog
import scipy.optimize

import pcrl_core as pc


def f(G, u, lam, w):
    return float(w @ G @ w + 2 * lam * w @ G @ u)


def quadprog_solve(G, u, lam):
    """min w^T G w + 2 lam w^T G u on the simplex with quadprog (needs G positive definite)."""
    m = len(G)
    C = np.hstack([np.ones((m, 1)), np.eye(m)])
    b = np.concatenate([[1.0], np.zeros(m)])
    return quadprog.solve_qp(2 * G, -2 * lam * G @ u, C, b, meq=1)[0]


def enumerate_supports(G, u, lam):
    """Exact reference for small m that tolerates singular G: for every support S, the KKT system
    G_SS w_S + lam (G u)_S = mu 1, sum w_S = 1 solved by least squares; the best feasible point wins."""
    m = len(G)
    a = lam * G @ u
    best, best_w = np.inf, None
    for k in range(1, m + 1):
        for S in itertools.combinations(range(m), k):
            S = list(S)
            K = np.zeros((k + 1, k + 1))
            K[:k, :k] = G[np.ix_(S, S)]
            K[:k, k] = -1.0
            K[k, :k] = 1.0
            rhs = np.concatenate([-a[S], [1.0]])
            sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
            w = np.zeros(m)
            w[S] = sol[:k]
            if w.min() < -1e-12 or abs(w.sum() - 1) > 1e-9:
                continue
            w = np.clip(w, 0, None)
            w /= w.sum()
            val = f(G, u, lam, w)
            if val < best:
                best, best_w = val, w
    return best, best_w


def checked_objective(G, u, lam, r, seed):
    """f(w) recomputed here from the solver's w, after checking that w lies on the simplex and that the
    objective the solver reports is that f(w); the tests compare this value, not the reported one."""
    w = np.asarray(r.w)
    assert w.shape == (len(G),) and np.all(np.isfinite(w)), f"seed {seed}: w = {w}"
    assert w.min() >= 0.0 and abs(w.sum() - 1.0) <= 1e-12, f"seed {seed}: w = {w} is off the simplex"
    value = f(G, u, lam, w)
    assert abs(r.objective - value) <= 1e-12 * (1 + abs(value) + np.abs(G).max()), (seed, r.objective, value)
    return value


def kkt_residual(G, u, lam, w):
    q = G @ w + lam * G @ u
    mu = w @ q
    scale = max(np.max(np.diag(G)), lam * np.abs(G @ u).max() + lam**2 * u @ G @ u, 1e-300)
    res = max(abs(w.sum() - 1), max(0.0, -w.min()), (mu - q.min()) / scale)
    active = w > 1e-9
    if active.any():
        res = max(res, np.abs(q[active] - mu).max() / scale)
    return res


def random_instance(seed):
    rng = np.random.default_rng(seed)
    m = 2 + seed % 6
    B = m + 3 + seed % 20
    J = rng.normal(size=(m, B))
    if seed % 2:
        J += 1.5 * J[0]
    u = rng.dirichlet(np.ones(m))
    lam = 0.0 if seed % 4 == 0 else 0.07 * (seed % 29)
    return pc.gram(J), u, lam


@pytest.mark.parametrize("seed", range(150))
def test_matches_quadprog_and_kkt(seed):
    G, u, lam = random_instance(seed)
    r = pc.min_norm(G, u, lam)
    assert r.converged, f"seed {seed}"
    assert kkt_residual(G, u, lam, r.w) < 1e-10, f"seed {seed}"
    value = checked_objective(G, u, lam, r, seed)
    w_ref = quadprog_solve(G, u, lam)
    scale = 1 + abs(f(G, u, lam, w_ref))
    assert abs(value - f(G, u, lam, w_ref)) <= 1e-8 * scale, f"seed {seed}"
    assert value <= f(G, u, lam, w_ref) + 1e-12 * scale, f"seed {seed}"
    # Well-conditioned G has a unique minimiser: the weights agree too.
    if np.linalg.eigvalsh(G).min() > 1e-3 * np.linalg.eigvalsh(G).max():
        np.testing.assert_allclose(r.w, w_ref, atol=1e-8, err_msg=f"seed {seed}")


@pytest.mark.parametrize("seed", range(40))
def test_matches_scipy_slsqp(seed):
    G, u, lam = random_instance(500 + seed)
    m = len(G)
    res = scipy.optimize.minimize(
        lambda w: f(G, u, lam, w),
        np.full(m, 1 / m),
        jac=lambda w: 2 * G @ w + 2 * lam * G @ u,
        bounds=[(0, 1)] * m,
        constraints=[{"type": "eq", "fun": lambda w: w.sum() - 1}],
        method="SLSQP",
        options={"ftol": 1e-15, "maxiter": 1000},
    )
    r = pc.min_norm(G, u, lam)
    assert checked_objective(G, u, lam, r, seed) <= res.fun + 1e-9 * (1 + abs(res.fun)), f"seed {seed}"


DEGENERATE = {
    "collinear_through_origin": np.array([[1.0, 2, 3], [2, 4, 6], [-0.5, -1, -1.5], [3, 6, 9]]),
    "collinear_same_direction": np.array([[3.0, 4], [1.5, 2], [6, 8]]),
    "zero_gradient": np.array([[1.0, 2, 0, 1], [0, 0, 0, 0], [-1, 3, 2, 0]]),
    "all_zero": np.zeros((4, 3)),
    "duplicated": np.array([[1.0, 0, 2], [0, 1, -1], [1, 0, 2], [0, 1, -1], [2, 2, 2]]),
    "rank_one_m6": np.outer([1.0, 0.5, -0.2, 2.0, -1.0, 0.7], [0.3, -1.0, 2.0, 0.5]),
    "fewer_columns_than_objectives": np.random.default_rng(0).normal(size=(6, 2)),
    "nearly_collinear": np.outer([1.0, 2.0, 3.0], [1.0, -2.0, 0.5])
    + 1e-7 * np.random.default_rng(1).normal(size=(3, 3)),
}


@pytest.mark.parametrize("name", sorted(DEGENERATE))
@pytest.mark.parametrize("lam", [0.0, 0.5])
def test_degenerate_instances_reach_the_optimum(name, lam):
    J = DEGENERATE[name]
    G = J @ J.T
    m = len(G)
    u = np.random.default_rng(3).dirichlet(np.ones(m))
    r = pc.min_norm(G, u, lam)
    assert r.converged
    best, _ = enumerate_supports(G, u, lam)
    value = checked_objective(G, u, lam, r, name)
    assert abs(value - best) <= 1e-10 * (1 + abs(best)), (value, best)
    assert kkt_residual(G, u, lam, r.w) < 1e-9


def test_m2_closed_form_hand_values():
    r = pc.min_norm(np.eye(2))
    np.testing.assert_allclose(r.w, [0.5, 0.5])
    assert r.iterations == 0 and r.converged and r.objective == pytest.approx(0.5)
    r = pc.min_norm(np.array([[4.0, -2.0], [-2.0, 1.0]]))
    np.testing.assert_allclose(r.w, [1 / 3, 2 / 3], rtol=1e-14)
    assert abs(r.objective) < 1e-14
    # With a linear term: g1 = (1, 0), g2 = (0, 1), u = (1, 0), lam = 1 -> minimise |(t + 1, 1 - t)|^2 at t = 0.
    r = pc.min_norm(np.eye(2), np.array([1.0, 0.0]), 1.0)
    np.testing.assert_allclose(r.w, [0.0, 1.0])


def test_result_object_and_options():
    G, u, lam = random_instance(7)
    r = pc.min_norm(G, u, lam, tol=1e-14, max_iter=500)
    assert isinstance(r.w, np.ndarray) and r.w.shape == (len(G),)
    assert isinstance(r.iterations, int) and isinstance(r.converged, bool)
    assert isinstance(r.objective, float) and r.gap >= 0.0
    assert "MinNormResult(w=" in repr(r)
    G5 = pc.gram(np.random.default_rng(2).normal(size=(6, 30)))
    capped = pc.min_norm(G5, max_iter=1)
    assert capped.iterations == 1 and abs(capped.w.sum() - 1) < 1e-12
    full = pc.min_norm(G5)
    assert full.iterations > 1 and full.converged
    # The cap stops it before the gap closes: it says so.
    assert not capped.converged and capped.gap > full.gap
    assert checked_objective(G5, np.zeros(6), 0.0, capped, "capped") >= full.objective


def test_inputs_not_mutated():
    G, u, lam = random_instance(9)
    G0, u0 = G.copy(), u.copy()
    pc.min_norm(G, u, lam)
    np.testing.assert_array_equal(G, G0)
    np.testing.assert_array_equal(u, u0)


@pytest.mark.parametrize(
    "call,message",
    [
        (lambda: pc.min_norm(np.eye(1)), "G: expected a square (m, m) array with m >= 2"),
        (lambda: pc.min_norm(np.ones((2, 3))), "G: expected a square"),
        (lambda: pc.min_norm(np.ones(3)), "G: expected a 2-D array"),
        (lambda: pc.min_norm(np.array([[1.0, np.nan], [np.nan, 1.0]])), "G: expected finite"),
        (lambda: pc.min_norm(np.array([[1.0, 3.0], [0.0, 1.0]])), "G: expected a symmetric"),
        (lambda: pc.min_norm(np.array([[1.0, 2.0], [2.0, 1.0]])), "positive semi-definite"),
        (lambda: pc.min_norm(np.eye(2), [1.0, 2.0, 3.0], 1.0), "u: expected 2 entries"),
        (lambda: pc.min_norm(np.eye(2), [1.0, np.inf], 1.0), "u: expected finite"),
        (lambda: pc.min_norm(np.eye(2), [1.0, 0.0], -1.0), "lam: expected"),
        (lambda: pc.min_norm(np.eye(2), None, 1.0), "u: required when lam != 0"),
        (lambda: pc.min_norm(np.eye(2), tol=-1.0), "tol: expected"),
        (lambda: pc.min_norm(np.eye(2), max_iter=0), "max_iter"),
    ],
)
def test_bad_input_raises_value_error(call, message):
    with pytest.raises(ValueError) as info:
        call()
    assert message in str(info.value)
