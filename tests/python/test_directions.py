"""Tests of pcrl_core.gram and the direction functions (single batch and grouped)."""

import threading
import time
import tracemalloc

import numpy as np
import pytest
import quadprog
import scipy.optimize
import torch

import pcrl_core as pc

METHODS = ["preco", "ls", "mgda", "sdmgrad", "epo", "cagrad"]


def ref_psi_grad(p, v):
    s = p > 0
    return np.max(v[s] / p[s]) * p - v


def ref_psi_prime_grad(p, v, eta):
    """App. F.2 (eq. 38) with the exponent's sign that makes its weight convex: a p + (1 - a) r+ / |r+|_1."""
    nv = np.linalg.norm(v)
    cs = 0.0 if nv == 0 else p @ v / (np.linalg.norm(p) * nv)
    a = np.exp(-(1 - cs) / eta)
    r = np.maximum(ref_psi_grad(p, v), 0.0)
    return p.copy() if r.sum() <= 0 else a * p + (1 - a) * r / r.sum()


def qp_weights(G, u, lam):
    """Independent min-norm weights (quadprog; a tiny ridge keeps G positive definite)."""
    m = len(G)
    C = np.hstack([np.ones((m, 1)), np.eye(m)])
    b = np.concatenate([[1.0], np.zeros(m)])
    ridge = 1e-13 * max(1.0, np.trace(G))
    return quadprog.solve_qp(2 * G + ridge * np.eye(m), -2 * lam * G @ u, C, b, meq=1)[0]


def ref_coeffs(method, J, p, v, lam=1.0, eps=1e-4, c=0.5, eta=0.0):
    """A straightforward numpy reference of every method's coefficients (eta > 0: eq. 38's similarity gradient)."""
    G = J @ J.T
    m = len(G)
    if eta > 0:
        ref_psi_grad = lambda p, v: ref_psi_prime_grad(p, v, eta)  # noqa: E731
    else:
        ref_psi_grad = globals()["ref_psi_grad"]
    if method == "ls":
        return p.copy()
    if method == "mgda":
        return qp_weights(G, np.zeros(m), 0.0)
    if method == "preco":
        u = ref_psi_grad(p, v)
        return qp_weights(G, u, lam) + lam * u
    if method == "sdmgrad":
        return qp_weights(G, p, lam) + lam * p
    if method == "epo":
        cs = p @ v / (np.linalg.norm(p) * np.linalg.norm(v))
        return ref_psi_grad(p, v) if 1 - cs > eps else qp_weights(G, np.zeros(m), 0.0)
    if method == "cagrad":
        # The CAGrad dual, min_w w^T G u + rho ||J^T w||, by SLSQP, then c = u + rho / ||J^T w|| w.
        u = ref_psi_grad(p, v)
        rho = c * np.sqrt(u @ G @ u)
        obj = lambda w: w @ G @ u + rho * np.sqrt(max(w @ G @ w, 1e-300))
        res = scipy.optimize.minimize(
            obj,
            np.full(m, 1 / m),
            bounds=[(0, 1)] * m,
            method="SLSQP",
            constraints=[{"type": "eq", "fun": lambda w: w.sum() - 1}],
            options={"ftol": 1e-15, "maxiter": 2000},
        )
        w = res.x
        return u + rho / np.sqrt(w @ G @ w) * w
    raise AssertionError(method)


def call(method, J, p, v, lam=1.0, eps=1e-4, c=0.5, **kw):
    if method == "preco":
        return pc.preco_direction(J, p, lam, v, **kw)
    if method == "ls":
        return pc.ls_direction(J, p, **kw)
    if method == "mgda":
        return pc.mgda_direction(J, **kw)
    if method == "sdmgrad":
        return pc.sdmgrad_direction(J, p, lam, **kw)
    if method == "epo":
        return pc.epo_direction(J, p, v, eps, **kw)
    return pc.cagrad_direction(J, p, v, c, **kw)


def instance(seed, m=None, B=None):
    rng = np.random.default_rng(seed)
    m = m or 2 + seed % 5
    B = B or 20 + seed % 50
    J = rng.normal(size=(m, B)) + 1.0 * rng.normal(size=(1, B))
    return J, rng.dirichlet(np.ones(m)), rng.normal(0, 2, m)


# ---- gram ----


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("B", [1, 9, 256, 10_000, 300_000])
def test_gram_matches_numpy(dtype, B):
    J = np.random.default_rng(B).normal(size=(4, B)).astype(dtype)
    G = pc.gram(J)
    assert G.dtype == np.float64 and G.shape == (4, 4)
    Jd = J.astype(np.float64)
    np.testing.assert_allclose(G, Jd @ Jd.T, rtol=1e-12, atol=1e-12 * B)


def test_gram_non_contiguous_and_tensor_inputs():
    J = np.random.default_rng(0).normal(size=(3, 400))
    ref = J @ J.T
    np.testing.assert_allclose(pc.gram(J[:, ::2]), J[:, ::2] @ J[:, ::2].T, rtol=1e-12)
    np.testing.assert_allclose(pc.gram(np.asfortranarray(J)), ref, rtol=1e-12)
    np.testing.assert_allclose(pc.gram(torch.tensor(J)), ref, rtol=1e-12)
    np.testing.assert_allclose(pc.gram(torch.tensor(J, dtype=torch.float32)), pc.gram(J.astype(np.float32)), rtol=0)
    np.testing.assert_allclose(pc.gram(np.arange(6).reshape(2, 3)), [[5, 14], [14, 50]])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_contiguous_jacobians_are_not_copied(dtype):
    # numpy reports its buffers to tracemalloc: a copy of J would show up as J-sized peak memory.
    J = np.random.default_rng(0).normal(size=(4, 500_000)).astype(dtype)
    p, v = np.full(4, 0.25), np.ones(4)
    groups = np.zeros(J.shape[1], np.int64)
    pc.preco_direction(J, p, 1.0, v)
    tracemalloc.start()
    try:
        pc.gram(J)
        pc.mgda_direction(J)
        pc.group_directions("preco", J, groups, p[None], v[None])
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        pc.gram(np.asfortranarray(J))
        _, peak_copy = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # Outputs (d: B entries, a quarter of J) are allowed; a copy of J is not.
    assert peak < 0.5 * J.nbytes, peak
    assert peak_copy >= J.nbytes, "the Fortran-order J should have been converted (sanity check of the probe)"


# ---- directions: each method against the numpy reference ----


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("seed", range(15))
def test_directions_match_numpy_reference(method, seed):
    J, p, v = instance(seed)
    aligned = method == "epo" and seed % 2 == 1
    if aligned:
        # v close to the ray along p (1 - cos ~ 1e-7 < eps = 1e-4): EPO's MGDA branch.
        v = 2.5 * p * (1 + 1e-3 * np.random.default_rng(seed).normal(size=len(p)))
    d, c = call(method, J, p, v, lam=0.3 * (seed % 5), return_coeffs=True)
    if method == "epo":
        # The branch taken: the MGDA weights when aligned, the similarity gradient (eq. 44) otherwise.
        want = pc.mgda_direction(J, return_coeffs=True)[1] if aligned else ref_psi_grad(p, v)
        np.testing.assert_allclose(c, want, rtol=1e-12, atol=1e-14, err_msg=f"seed {seed}")
    assert d.dtype == np.float64 and d.shape == (J.shape[1],) and c.shape == (J.shape[0],)
    np.testing.assert_allclose(d, J.T @ c, rtol=1e-12, atol=1e-12 * (1 + np.abs(c).sum()), err_msg=f"seed {seed}")
    c_ref = ref_coeffs(method, J, p, v, lam=0.3 * (seed % 5))
    # Compare the directions (unique even when the weights are not); CAGrad's SLSQP reference is less exact.
    tol = 1e-5 if method == "cagrad" else 1e-7
    np.testing.assert_allclose(d, J.T @ c_ref, atol=tol * (1 + np.abs(J.T @ c_ref).max()), err_msg=f"seed {seed}")
    np.testing.assert_array_equal(call(method, J, p, v, lam=0.3 * (seed % 5)), d)


@pytest.mark.parametrize("method", ["preco", "epo", "cagrad"])
@pytest.mark.parametrize("seed", range(10))
def test_eta_gives_the_eq38_similarity_gradient(method, seed):
    J, p, v = instance(seed + 100)
    v = np.abs(v) + 0.1
    eta, lam = 0.05 + 0.05 * (seed % 4), 0.5 + 0.5 * (seed % 3)
    d, c = call(method, J, p, v, lam=lam, eps=0.0, c=0.4, eta=eta, return_coeffs=True)
    c_ref = ref_coeffs(method, J, p, v, lam=lam, eps=0.0, c=0.4, eta=eta)
    tol = 1e-5 if method == "cagrad" else 1e-7
    np.testing.assert_allclose(d, J.T @ c_ref, atol=tol * (1 + np.abs(J.T @ c_ref).max()), err_msg=f"seed {seed}")
    u = np.asarray(pc.psi_prime_grad(p, v, eta))
    np.testing.assert_allclose(u, ref_psi_prime_grad(p, v, eta), rtol=1e-12, err_msg=f"seed {seed}")
    # eta = 0 (the default) is eq. 44, a different direction unless v lies on the ray along p.
    d44 = call(method, J, p, v, lam=lam, eps=0.0, c=0.4)
    np.testing.assert_array_equal(call(method, J, p, v, lam=lam, eps=0.0, c=0.4, eta=0.0), d44)
    assert np.abs(d44 - d).max() > 1e-6, f"seed {seed}"
    # Grouped: the same coefficients per group.
    groups = np.zeros(J.shape[1], np.int64)
    dg, C = pc.group_directions(method, J, groups, p[None], v[None], lam=lam, eps=0.0, c=0.4, eta=eta)
    np.testing.assert_allclose(C[0], c, rtol=0, atol=1e-12 * (1 + np.abs(c).max()), err_msg=f"seed {seed}")


@pytest.mark.parametrize("seed", range(30))
def test_mgda_is_a_common_ascent_direction(seed):
    J, _, _ = instance(seed)
    d = pc.mgda_direction(J)
    # At the min-norm point, g_i . d >= ||d||^2 for every objective.
    assert (J @ d).min() >= d @ d - 1e-10 * np.max(np.sum(J * J, axis=1)), f"seed {seed}"
    if d @ d > 1e-8:
        assert (J @ d).min() > 0, f"seed {seed}"


@pytest.mark.parametrize("seed", range(20))
def test_preco_lam0_is_mgda_and_ls_coeffs_are_p(seed):
    J, p, v = instance(seed)
    d0, c0 = pc.preco_direction(J, p, 0.0, v, return_coeffs=True)
    dm, cm = pc.mgda_direction(J, return_coeffs=True)
    np.testing.assert_array_equal(c0, cm)
    np.testing.assert_array_equal(d0, dm)
    d, c = pc.ls_direction(J, p, return_coeffs=True)
    np.testing.assert_array_equal(c, p)
    np.testing.assert_allclose(d, J.T @ p, rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("seed", range(20))
def test_preco_sdmgrad_mgda_coefficients_are_non_negative_on_the_open_simplex(seed):
    # Why greedy agents of these methods end on supported leaves (bench/RESULTS.md, issue 15): for p in the open
    # simplex every update ascends c . v with c >= 0, whatever the sign of v.
    rng = np.random.default_rng(1000 + seed)
    m = int(rng.integers(2, 7))
    J = rng.normal(size=(m, int(rng.integers(1, 40))))
    p = rng.dirichlet(np.ones(m))
    v = rng.normal(scale=10.0, size=m)
    lam = float(rng.uniform(0.0, 20.0))
    for name, (_, c) in {
        "preco": pc.preco_direction(J, p, lam, v, return_coeffs=True),
        "sdmgrad": pc.sdmgrad_direction(J, p, lam, return_coeffs=True),
        "mgda": pc.mgda_direction(J, return_coeffs=True),
    }.items():
        assert (np.asarray(c) >= -1e-12).all(), f"seed {seed}, {name}: {c}"
    # A zero entry of p lets u, and so PreCo's c, go negative there: u_i = -v_i.
    p0 = np.r_[0.0, p[1:] / p[1:].sum()]
    u = pc.psi_grad(p0, np.abs(v) + 1.0)
    assert u[0] < 0, f"seed {seed}: {u}"


def test_epo_switches_on_cosine_threshold():
    J, p, _ = instance(3, m=3)
    v = np.array([3.0, 1.0, 0.2])
    gap = 1 - p @ v / (np.linalg.norm(p) * np.linalg.norm(v))
    _, c_far = pc.epo_direction(J, p, v, 0.99 * gap, return_coeffs=True)
    np.testing.assert_allclose(c_far, ref_psi_grad(p, v), rtol=1e-14)
    _, c_near = pc.epo_direction(J, p, v, 1.01 * gap, return_coeffs=True)
    np.testing.assert_array_equal(c_near, pc.mgda_direction(J, return_coeffs=True)[1])


@pytest.mark.parametrize("seed", range(20))
def test_cagrad_strong_duality(seed):
    J, p, v = instance(seed)
    cb = 0.1 + 0.08 * (seed % 10)
    d, c = pc.cagrad_direction(J, p, v, cb, return_coeffs=True)
    u = ref_psi_grad(p, v)
    gs = J.T @ u
    radius = cb * np.linalg.norm(gs)
    assert np.linalg.norm(d - gs) <= radius * (1 + 1e-9) + 1e-12, f"seed {seed}"
    w = (c - u) / (c - u).sum()
    gw = J.T @ w
    primal, dual = (J @ d).min(), gw @ gs + radius * np.linalg.norm(gw)
    assert abs(primal - dual) <= 1e-8 * (1 + np.abs(J).max() ** 2 * J.shape[1]), f"seed {seed}"


@pytest.mark.parametrize("method", METHODS)
def test_float32_in_float32_out(method):
    J, p, v = instance(4, m=4, B=2000)
    J32 = J.astype(np.float32)
    d32, c32 = call(method, J32, p, v, return_coeffs=True)
    assert d32.dtype == np.float32 and c32.dtype == np.float64
    d64, c64 = call(method, J32.astype(np.float64), p, v, return_coeffs=True)
    np.testing.assert_allclose(c32, c64, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(d32, d64, rtol=1e-5, atol=1e-5)


def test_inputs_tensors_lists_and_layouts():
    J, p, v = instance(5, m=3, B=300)
    ref = pc.preco_direction(J, p, 1.0, v)
    np.testing.assert_array_equal(pc.preco_direction(torch.tensor(J), torch.tensor(p), 1.0, torch.tensor(v)), ref)
    np.testing.assert_array_equal(pc.preco_direction(J, list(p), 1, list(v)), ref)
    np.testing.assert_array_equal(pc.preco_direction(np.asfortranarray(J), p, 1.0, v), ref)
    Jbig = np.zeros((3, 600))
    Jbig[:, ::2] = J
    np.testing.assert_allclose(pc.preco_direction(Jbig[:, ::2], p, 1.0, v), ref, rtol=1e-15)


@pytest.mark.parametrize("method", METHODS)
def test_no_input_is_mutated(method):
    J, p, v = instance(6)
    J0, p0, v0 = J.copy(), p.copy(), v.copy()
    call(method, J, p, v, return_coeffs=True)
    pc.group_directions(method, J, np.zeros(J.shape[1], dtype=np.int64), p[None], v[None])
    np.testing.assert_array_equal(J, J0)
    np.testing.assert_array_equal(p, p0)
    np.testing.assert_array_equal(v, v0)


# ---- grouped batches ----


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("B,sorted_ids", [(64, True), (500, False), (200_000, True), (200_000, False)])
def test_group_directions_equal_per_group_calls(method, B, sorted_ids):
    rng = np.random.default_rng(B + sorted_ids)
    m, ng = 3, 6
    J = rng.normal(size=(m, B)) + 0.7 * rng.normal(size=(1, B))
    groups = np.sort(rng.integers(0, ng - 1, B)) if sorted_ids else rng.integers(0, ng - 1, B)
    P = rng.dirichlet(np.ones(m), ng)
    V = rng.normal(0, 2, (ng, m))
    # Every other group's value on its preference's ray: EPO takes its MGDA branch there, its first mode elsewhere.
    V[::2] = 1.5 * P[::2]
    d, C = pc.group_directions(method, J, groups, P, V, lam=0.7, eps=1e-3, c=0.4)
    assert d.shape == (B,) and C.shape == (ng, m)
    if method == "epo":
        for g in range(ng - 1):
            mgda = pc.mgda_direction(np.ascontiguousarray(J[:, groups == g]), return_coeffs=True)[1]
            want = mgda if g % 2 == 0 else ref_psi_grad(P[g], V[g])
            np.testing.assert_allclose(C[g], want, rtol=1e-12, atol=1e-14, err_msg=f"group {g}")
    for g in range(ng - 1):
        cols = groups == g
        dg, cg = call(
            method, np.ascontiguousarray(J[:, cols]), P[g], V[g], lam=0.7, eps=1e-3, c=0.4, return_coeffs=True
        )
        scale = 1 + np.abs(cg).max()
        np.testing.assert_allclose(C[g], cg, rtol=0, atol=1e-12 * scale, err_msg=f"group {g}")
        np.testing.assert_allclose(d[cols], dg, rtol=1e-12 * scale, atol=1e-12 * scale, err_msg=f"group {g}")


def test_group_directions_float32_and_empty_values():
    rng = np.random.default_rng(1)
    J = rng.normal(size=(4, 1000)).astype(np.float32)
    groups = rng.integers(0, 3, 1000)
    P = rng.dirichlet(np.ones(4), 3)
    d, C = pc.group_directions("sdmgrad", J, groups.astype(np.int32), P, None, lam=0.5)
    assert d.dtype == np.float32
    d64, C64 = pc.group_directions("sdmgrad", J.astype(np.float64), groups, P, np.zeros((3, 4)), lam=0.5)
    np.testing.assert_allclose(C, C64, rtol=1e-10)
    np.testing.assert_allclose(d, d64, rtol=1e-5, atol=1e-5)
    d_ls, C_ls = pc.group_directions("ls", J, groups, P, None)
    np.testing.assert_array_equal(C_ls, P)


def _python_progress_during(call) -> bool:
    """Whether a Python thread runs in the middle half of ``call`` (made in this thread).

    The other thread stamps the time at most once a millisecond. While ``call`` holds the GIL that
    thread runs no Python at all, apart from at most one switch interval (5 ms) before the call
    starts and after it ends; the middle half of a call of 100 ms or more gets no stamp then.
    """
    stamps, stop, running = [], threading.Event(), threading.Event()

    def stamp():
        running.set()
        last = 0.0
        while not stop.is_set():
            now = time.perf_counter()
            if now - last > 1e-3:
                stamps.append(now)
                last = now

    thread = threading.Thread(target=stamp)
    thread.start()
    running.wait()
    start = time.perf_counter()
    call()
    end = time.perf_counter()
    stop.set()
    thread.join()
    assert end - start > 0.1, f"the call took {end - start:.3f} s, too short to tell"
    lo, hi = start + 0.25 * (end - start), start + 0.75 * (end - start)
    return any(lo < t < hi for t in stamps)


def test_gil_is_released_during_a_long_direction_call():
    rng = np.random.default_rng(0)
    m, B, ng = 6, 200_000, 20_000
    J = rng.normal(size=(m, B))
    groups = np.sort(rng.integers(0, ng, B))
    groups = np.searchsorted(np.unique(groups), groups).astype(np.int64)
    n = int(groups.max()) + 1
    P, V = rng.dirichlet(np.ones(m), n), rng.normal(size=(n, m))

    def core():
        pc.group_directions("cagrad", J, groups, P, V, c=0.4)

    # A call that holds the GIL (list.sort of floats runs no Python code): the probe must see no progress.
    floats = rng.random(1_500_000).tolist()
    assert not _python_progress_during(lambda: sorted(floats))
    # The core call: the other thread runs meanwhile (up to 3 tries, for a machine busy with other work).
    assert any(_python_progress_during(core) for _ in range(3))


def test_threads_agree():
    J, p, v = instance(8, m=6, B=400_000)
    ref = pc.preco_direction(J, p, 1.0, v)
    out = [None] * 4

    def work(i):
        out[i] = pc.preco_direction(J, p, 1.0, v)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for o in out:
        np.testing.assert_array_equal(o, ref)


# ---- bad input ----


def test_preco_without_v_says_v_is_required():
    J, p, _ = instance(0, m=3)
    with pytest.raises(TypeError, match=r"missing required argument 'v'.*value estimate"):
        pc.preco_direction(J, p, 1.0)
    with pytest.raises(TypeError, match="missing required argument 'v'"):
        pc.epo_direction(J, p, eps=1e-3)
    with pytest.raises(TypeError, match="missing required argument 'v'"):
        pc.cagrad_direction(J, p, c=0.5)
    with pytest.raises(TypeError, match="missing required argument 'V'"):
        pc.group_directions("preco", J, np.zeros(J.shape[1], np.int64), p[None], None)


GOOD_J = np.random.default_rng(0).normal(size=(3, 10))
GOOD_P = np.array([0.2, 0.3, 0.5])
GOOD_V = np.array([1.0, 2.0, 3.0])


def with_nan(a, idx):
    a = np.array(a, dtype=float)
    a[idx] = np.nan
    return a


BAD = [
    (lambda: pc.preco_direction(GOOD_J[0], GOOD_P, 1.0, GOOD_V), "J: expected a 2-D array of shape (m, B)"),
    (lambda: pc.preco_direction(GOOD_J[:1], GOOD_P[:1], 1.0, GOOD_V[:1]), "J: expected m >= 2 rows"),
    (lambda: pc.mgda_direction(np.zeros((3, 0))), "J: expected B >= 1 columns"),
    (lambda: pc.mgda_direction(with_nan(GOOD_J, (1, 4))), "J: expected finite entries, got nan at [1, 4]"),
    (lambda: pc.gram(with_nan(GOOD_J, (2, 0)).astype(np.float32)), "J: expected finite entries, got nan at [2, 0]"),
    (lambda: pc.gram(np.full((2, 3), np.inf)), "J: expected finite entries"),
    (lambda: pc.gram(GOOD_J.astype(complex)), "J: expected a real-valued array"),
    (lambda: pc.gram(GOOD_J > 0), "J: expected a real-valued array"),
    (lambda: pc.gram(np.array([[object()] * 2] * 2)), "J: expected a real-valued array"),
    (lambda: pc.preco_direction(GOOD_J, [0.2, 0.3, 0.6], 1.0, GOOD_V), "p: expected a preference on the simplex"),
    (lambda: pc.preco_direction(GOOD_J, [0.5, 0.5], 1.0, GOOD_V), "p: expected 3 entries"),
    (lambda: pc.ls_direction(GOOD_J, [1.2, -0.1, -0.1]), "p: expected a preference"),
    (lambda: pc.preco_direction(GOOD_J, GOOD_P, -1.0, GOOD_V), "lam: expected a finite weight >= 0"),
    (lambda: pc.preco_direction(GOOD_J, GOOD_P, float("nan"), GOOD_V), "lam: expected"),
    (lambda: pc.sdmgrad_direction(GOOD_J, GOOD_P, -0.5), "lam: expected"),
    (lambda: pc.preco_direction(GOOD_J, GOOD_P, 1.0, [1.0, 2.0]), "v: expected 3 value estimates"),
    (lambda: pc.preco_direction(GOOD_J, GOOD_P, 1.0, with_nan(GOOD_V, 0)), "v: expected finite"),
    (lambda: pc.epo_direction(GOOD_J, GOOD_P, GOOD_V, -1e-3), "eps: expected"),
    (lambda: pc.cagrad_direction(GOOD_J, GOOD_P, GOOD_V, -0.1), "c: expected"),
    (
        lambda: pc.group_directions("adam", GOOD_J, np.zeros(10, np.int64), GOOD_P[None], GOOD_V[None]),
        'method: expected one of "preco"',
    ),
    (
        lambda: pc.group_directions("ls", GOOD_J, np.zeros(9, np.int64), GOOD_P[None], None),
        "groups: expected shape (10,)",
    ),
    (lambda: pc.group_directions("ls", GOOD_J, np.zeros(10), GOOD_P[None], None), "groups: expected an integer array"),
    (
        lambda: pc.group_directions("ls", GOOD_J, np.arange(10), GOOD_P[None], None),
        "groups: expected group ids in [0, 1), got 1 at column 1",
    ),
    (lambda: pc.group_directions("ls", GOOD_J, -np.ones(10, np.int64), GOOD_P[None], None), "got -1 at column 0"),
    (
        lambda: pc.group_directions("ls", GOOD_J, np.zeros(10, np.int64), GOOD_P[None, :2], None),
        "P: expected shape (G, 3)",
    ),
    (
        lambda: pc.group_directions("ls", GOOD_J, np.zeros(10, np.int64), np.array([[0.5, 0.6, 0.0]]), None),
        "P[0]: expected a preference on the simplex",
    ),
    (
        lambda: pc.group_directions("preco", GOOD_J, np.zeros(10, np.int64), GOOD_P[None], np.ones((2, 3))),
        "V: expected shape (1, 3)",
    ),
    (
        lambda: pc.group_directions(
            "preco", GOOD_J, np.zeros(10, np.int64), GOOD_P[None], with_nan(GOOD_V[None], (0, 1))
        ),
        "V[0]: expected finite",
    ),
    (
        lambda: pc.group_directions("preco", GOOD_J, np.zeros(10, np.int64), GOOD_P[None], GOOD_V[None], lam=-1.0),
        "lam: expected",
    ),
    (
        lambda: pc.preco_direction(torch.ones(3, 4, requires_grad=True), GOOD_P, 1.0, GOOD_V),
        "J: expected an array-like",
    ),
    (lambda: pc.preco_direction(GOOD_J, GOOD_P, 1.0, GOOD_V, eta=-0.1), "eta: expected 0 (the eq. 44"),
    (lambda: pc.cagrad_direction(GOOD_J, GOOD_P, GOOD_V, 0.4, eta=float("inf")), "eta: expected"),
    (
        lambda: pc.group_directions("epo", GOOD_J, np.zeros(10, np.int64), GOOD_P[None], GOOD_V[None], eta=-1.0),
        "eta: expected",
    ),
]


@pytest.mark.parametrize("index", range(len(BAD)))
def test_bad_input_raises_value_error(index):
    func, message = BAD[index]
    with pytest.raises(ValueError) as info:
        func()
    assert message in str(info.value)


# ---- the method registry and the generic direction entry ----

# What each method reads, as the core's docs state it (directions.hpp).
DOCUMENTED_PARAMS = {
    "preco": ("lam", "eta"),
    "ls": (),
    "sdmgrad": ("lam",),
    "epo": ("eps", "eta"),
    "cagrad": ("c", "eta"),
    "mgda": (),
}
# Base scalars and a changed value of each that moves d of a method that reads it (eps = 2.5 > 1 - CS
# always selects EPO's MGDA mode; eta > 0 selects eq. 38).
BASE_PARAMS = dict(lam=1.0, eps=1e-4, c=0.5, eta=0.0)
CHANGED_PARAMS = dict(lam=0.3, eps=2.5, c=0.2, eta=0.2)


def test_methods_lists_the_registry_in_documented_order():
    assert pc.methods() == ("preco", "ls", "sdmgrad", "epo", "cagrad", "mgda")
    assert sorted(pc.methods()) == sorted(METHODS) == sorted(pc.toy_methods())
    # The toy keeps its own order.
    assert pc.toy_methods() == ["preco", "mgda", "sdmgrad", "cagrad", "ls", "epo"]


@pytest.mark.parametrize("method", ["preco", "ls", "sdmgrad", "epo", "cagrad", "mgda"])
def test_method_info_matches_the_documented_params(method):
    info = pc.method_info(method)
    assert info == {
        "name": method,
        "uses_preference": method != "mgda",
        "uses_values": method in ("preco", "epo", "cagrad"),
        "params": DOCUMENTED_PARAMS[method],
    }
    assert isinstance(info["params"], tuple)


@pytest.mark.parametrize("seed", range(8))
def test_method_info_says_what_changes_the_direction(seed):
    # A scalar, p or v changes d exactly when method_info says the method reads it.
    J, p, v = instance(seed + 200)
    p2 = np.roll(p, 1) if not np.allclose(p, np.roll(p, 1)) else np.full_like(p, 1 / len(p))
    v2 = v + np.linspace(1.0, 2.0, len(v))
    for method in pc.methods():
        info = pc.method_info(method)
        d0 = pc.direction(method, J, p, v, **BASE_PARAMS)
        for name, value in CHANGED_PARAMS.items():
            d1 = pc.direction(method, J, p, v, **{**BASE_PARAMS, name: value})
            assert (not np.array_equal(d1, d0)) == (name in info["params"]), f"seed {seed} {method} {name}"
        d_p = pc.direction(method, J, p2, v, **BASE_PARAMS)
        assert (not np.array_equal(d_p, d0)) == info["uses_preference"], f"seed {seed} {method} p"
        d_v = pc.direction(method, J, p, v2, **BASE_PARAMS)
        assert (not np.array_equal(d_v, d0)) == info["uses_values"], f"seed {seed} {method} v"


def per_method(method, J, p, v, lam, eps, c, eta, return_coeffs):
    """The method's own function with the scalars it takes."""
    if method == "preco":
        return pc.preco_direction(J, p, lam, v, eta=eta, return_coeffs=return_coeffs)
    if method == "ls":
        return pc.ls_direction(J, p, return_coeffs=return_coeffs)
    if method == "mgda":
        return pc.mgda_direction(J, return_coeffs=return_coeffs)
    if method == "sdmgrad":
        return pc.sdmgrad_direction(J, p, lam, return_coeffs=return_coeffs)
    if method == "epo":
        return pc.epo_direction(J, p, v, eps, eta=eta, return_coeffs=return_coeffs)
    return pc.cagrad_direction(J, p, v, c, eta=eta, return_coeffs=return_coeffs)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("method", ["preco", "ls", "sdmgrad", "epo", "cagrad", "mgda"])
@pytest.mark.parametrize("seed", range(6))
def test_direction_equals_the_per_method_function_bitwise(method, dtype, seed):
    J, p, v = instance(seed + 300, B=50 + 4000 * (seed % 3))
    J = J.astype(dtype)
    scalars = dict(
        lam=0.2 + 0.4 * (seed % 3), eps=[1e-4, 0.3, 2.5][seed % 3], c=0.1 + 0.2 * (seed % 4), eta=[0.0, 0.1][seed % 2]
    )
    d, c = pc.direction(method, J, p, v, **scalars, return_coeffs=True)
    d_ref, c_ref = per_method(method, J, p, v, **scalars, return_coeffs=True)
    assert d.dtype == d_ref.dtype == dtype and c.dtype == np.float64
    np.testing.assert_array_equal(d, d_ref, err_msg=f"seed {seed}")
    np.testing.assert_array_equal(c, c_ref, err_msg=f"seed {seed}")
    # Without coefficients, and with the defaults of group_directions' keywords.
    np.testing.assert_array_equal(pc.direction(method, J, p, v, **scalars), d_ref, err_msg=f"seed {seed}")
    d_def = pc.direction(method, J, p, v)
    d_def_ref = per_method(method, J, p, v, 1.0, 1e-4, 0.5, 0.0, False)
    np.testing.assert_array_equal(d_def, d_def_ref, err_msg=f"seed {seed}")


def test_direction_takes_none_for_what_a_method_does_not_read():
    J, p, v = instance(7, m=3)
    np.testing.assert_array_equal(pc.direction("mgda", J, None), pc.mgda_direction(J))
    np.testing.assert_array_equal(pc.direction("ls", J, p), pc.ls_direction(J, p))
    np.testing.assert_array_equal(pc.direction("sdmgrad", J, p, None, lam=0.4), pc.sdmgrad_direction(J, p, 0.4))
    # Values a method ignores are still shape-checked.
    with pytest.raises(ValueError, match="v: expected 3 value estimates"):
        pc.direction("ls", J, p, v[:2])
    with pytest.raises(ValueError, match="p: expected 3 entries"):
        pc.direction("mgda", J, p[:2])


def test_direction_requires_p_and_v_where_the_method_reads_them():
    J, p, _ = instance(0, m=3)
    for method in ("preco", "epo", "cagrad"):
        with pytest.raises(TypeError, match=rf"direction\(\) missing required argument 'v': method \"{method}\""):
            pc.direction(method, J, p)
    for method in ("preco", "ls", "sdmgrad", "epo", "cagrad"):
        with pytest.raises(TypeError, match=rf"direction\(\) missing required argument 'p': method \"{method}\""):
            pc.direction(method, J, None, np.ones(3))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_direction_does_not_copy_j(dtype):
    # As test_contiguous_jacobians_are_not_copied: a copy of J would show as J-sized peak memory.
    J = np.random.default_rng(1).normal(size=(4, 500_000)).astype(dtype)
    p, v = np.full(4, 0.25), np.ones(4)
    pc.direction("preco", J, p, v)
    tracemalloc.start()
    try:
        for method in pc.methods():
            pc.direction(method, J, p, v, return_coeffs=True)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 0.5 * J.nbytes, peak


@pytest.mark.parametrize(
    "func",
    [
        lambda name: pc.method_info(name),
        lambda name: pc.direction(name, GOOD_J, GOOD_P, GOOD_V),
        lambda name: pc.group_directions(name, GOOD_J, np.zeros(10, np.int64), GOOD_P[None], GOOD_V[None]),
    ],
)
@pytest.mark.parametrize("name", ["adam", "PreCo", ""])
def test_unknown_method_names_list_the_valid_ones(func, name):
    with pytest.raises(ValueError) as info:
        func(name)
    assert str(info.value) == (
        f'method: expected one of "preco", "ls", "sdmgrad", "epo", "cagrad", "mgda", got "{name}"'
    )


TRANSPOSED = "J: expected an m x B array with one row per objective (m = 3, {}), got 10 x 3; pass J.T"


@pytest.mark.parametrize("method", ["preco", "ls", "sdmgrad", "epo", "cagrad", "mgda"])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_a_transposed_jacobian_says_pass_j_t(method, dtype):
    Jt = GOOD_J.T.astype(dtype)
    single = TRANSPOSED.format("the length of p")
    with pytest.raises(ValueError) as info:
        pc.direction(method, Jt, GOOD_P, GOOD_V)
    assert str(info.value) == single
    if method != "mgda":
        with pytest.raises(ValueError) as info:
            per_method(method, Jt, GOOD_P, GOOD_V, 1.0, 1e-4, 0.5, 0.0, False)
        assert str(info.value) == single
    with pytest.raises(ValueError) as info:
        pc.group_directions(method, Jt, np.zeros(10, np.int64), GOOD_P[None], GOOD_V[None])
    assert str(info.value) == TRANSPOSED.format("the columns of P")
    # The right orientation works, and a J with B = m cannot be told apart (no error).
    pc.direction(method, Jt.T.copy(), GOOD_P, GOOD_V)
    pc.direction(method, np.ones((3, 3), dtype), GOOD_P, GOOD_V)
