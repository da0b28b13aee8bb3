"""Property-based fuzzing (hypothesis) of pcrl_core's Python API: hypervolume and non_dominated,
min_norm and every direction, Psi and its gradients, MJCF loading from arbitrary bytes and
env stepping with arbitrary actions and states.

Every call either returns a result with the documented properties or raises the documented
error (ValueError for bad input, TypeError for a wrong type, RuntimeError for MuJoCo's own
failures); anything else (another exception, a crash) fails. The number of examples per test
comes from the hypothesis profile: ``PCRL_HYPOTHESIS_PROFILE=ci`` (the default here, bounded
for CI) or ``long``. Run with ``python -m pytest tests/fuzz``.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import pcrl_core

settings.register_profile(
    "ci",
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.register_profile(
    "long",
    max_examples=5000,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.load_profile(os.environ.get("PCRL_HYPOTHESIS_PROFILE", "ci"))

# Any float64, and moderate finite ones.
ANY = st.floats(allow_nan=True, allow_infinity=True, width=64)
MODERATE = st.floats(-4.0, 4.0, allow_nan=False, width=64)


def arrays(shape, elements=ANY):
    """float64 arrays of a given shape strategy."""
    return hnp.arrays(np.float64, shape, elements=elements)


@given(
    st.integers(0, 30).flatmap(
        lambda n: st.integers(0, 6).flatmap(
            lambda d: st.tuples(arrays((n, d), st.one_of(MODERATE, ANY)), arrays((d,), st.one_of(MODERATE, ANY)))
        )
    )
)
# Found by this test: two points at the origin with ref = -5.6e102 gave NaN (now +inf).
@example((np.zeros((2, 3)), np.full(3, -5.64380309e102)))
def test_hypervolume_returns_or_rejects(case):
    """HV is thread independent, equal on the non-dominated subset, and >= 0; bad input is a ValueError."""
    points, ref = case
    try:
        hv1 = pcrl_core.hypervolume(points, ref, threads=1)
    except ValueError:
        assert not (np.isfinite(points).all() and np.isfinite(ref).all()) or points.shape[1] == 0
        return
    # Never NaN (a volume beyond double's range is +inf), and the same for any thread count.
    assert hv1 == pcrl_core.hypervolume(points, ref, threads=2)
    assert hv1 >= 0.0
    if np.abs(points).max(initial=0) < 1e6 and np.abs(ref).max(initial=0) < 1e6:
        keep = pcrl_core.non_dominated(points)
        assert keep.dtype == np.int64 and (np.diff(keep) > 0).all()
        assert pcrl_core.hypervolume(points[keep], ref) == pytest.approx(hv1, rel=1e-9, abs=1e-12)
        contrib = pcrl_core.hv_contributions(points, ref, threads=1)
        assert not np.isnan(contrib).any()
        assert np.array_equal(contrib, pcrl_core.hv_contributions(points, ref, threads=2))
        assert (contrib >= 0).all() and (contrib <= hv1 * (1 + 1e-9) + 1e-12).all()


@given(
    st.integers(2, 7).flatmap(
        lambda m: st.integers(1, 6).flatmap(
            lambda b: st.tuples(arrays((m, b), MODERATE), arrays((m,), MODERATE), st.floats(0, 5))
        )
    )
)
def test_min_norm_on_gram_matrices(case):
    """min_norm of G = J J^T: w on the simplex, objective = f(w)."""
    J, u, lam = case
    G = J @ J.T
    r = pcrl_core.min_norm(G, u, lam=lam)
    w = np.asarray(r.w)
    assert (w >= 0).all() and abs(w.sum() - 1) < 1e-9
    f = w @ G @ w + 2 * lam * w @ G @ u
    assert r.objective == pytest.approx(f, rel=1e-8, abs=1e-8 * (1 + np.abs(G).max() * (1 + lam) ** 2))


@given(
    st.sampled_from(pcrl_core.methods()),
    st.integers(0, 7).flatmap(
        lambda m: st.tuples(
            arrays((m, 5), st.one_of(MODERATE, ANY)),
            arrays((m,), st.one_of(st.floats(0, 1), ANY)),
            arrays((m,), st.one_of(MODERATE, ANY)),
        )
    ),
    st.booleans(),
)
# Found by this test: a float32 d beyond float32's range is +-inf (documented), c stays finite.
@example("preco", (np.full((2, 5), 3.0), np.array([0.0, 1.0]), np.array([1.13427452e38, 1.13427452e38])), True)
# Found by this test: entries of J near 5e12 cancel to 2e-4 in J^T c, which the core sums in another
# order (0.0); the tolerance was relative to |c| alone.
@example(
    "preco",
    (
        np.array([[-5.26181672e12] + [4.39804651e12] * 4, [4.39804651e12] * 5]),
        np.array([1.0, 1.0]),
        np.array([0.0, 0.0]),
    ),
    False,
)
# Found by this test: p = (1, 1e-308) gives c near 9e307 (finite); J^T c is then near the float64 limit.
@example("preco", (np.array([[2.0, 0, 0, 0, 0], [0, 0, 0, 0, 0]]), np.array([1.0, 1.11253693e-308]), np.ones(2)), False)
# Found by this test: 3 * -6e307 in J^T c lies beyond float64's range (d is -inf, c finite).
@example("preco", (np.full((2, 5), 3.0), np.array([0.0, 1.0]), np.full(2, 5.99231045e307)), False)
@example("preco", (np.zeros((3, 5)), np.array([1.0, 0.0, 0.0]), np.full(3, 8.98846567e307)), False)
def test_every_direction_returns_or_rejects(method, case, as_float32):
    """direction(method, J, p, v): d = J^T c with finite c, or a ValueError for bad input."""
    J, p, v = case
    if as_float32:
        with np.errstate(over="ignore", invalid="ignore"):
            J = J.astype(np.float32)
    # A sum of huge finite entries overflows to inf (p / inf is then 0: the core rejects it).
    with np.errstate(over="ignore"):
        if np.isfinite(p).all() and p.sum() > 0 and (p >= 0).all():
            p = p / p.sum()
    try:
        d, c = pcrl_core.direction(method, J, p, v, return_coeffs=True)
    except ValueError:
        return
    c = np.asarray(c)
    assert np.isfinite(c).all()
    # c can be near the float64 limit (PreCo's Psi term scales like 1 / p_i for a p_i near 1e-308); J^T c is a
    # sum of m products whose rounding error scales with |J|^T |c| (cancellation can leave an entry far below
    # that bound, and then any order of summation is as right as another).
    with np.errstate(over="ignore", invalid="ignore"):
        expect = J.astype(np.float64).T @ c
        scale = np.abs(J.astype(np.float64)).T @ np.abs(c)
        eps = np.finfo(np.float32 if as_float32 else np.float64).eps
        atol = 1e-4 * (1 + np.abs(c).sum()) + 8 * (J.shape[0] + 1) * eps * scale
    # Entries whose terms reach float64's range can overflow to +-inf in any summation order: not compared.
    ok = np.isfinite(expect) & np.isfinite(atol) & (scale < 1e307)
    if as_float32:
        # A float32 d rounds J^T c to float32: beyond its range that is +-inf (documented).
        with np.errstate(over="ignore"):
            expect = expect.astype(np.float32).astype(np.float64)
    d = np.asarray(d, dtype=np.float64)
    assert np.allclose(d[ok], expect[ok], rtol=1e-4, atol=atol[ok])


@given(
    st.integers(0, 8).flatmap(
        lambda m: st.tuples(arrays((m,), st.one_of(st.floats(0, 1), ANY)), arrays((m,), st.one_of(MODERATE, ANY)))
    ),
    st.one_of(st.floats(0, 3), ANY),
)
# Found by this test: Psi overflowed to -inf although it fits (about -9e307), and the cosine
# gradient at a denormal v was inf; now a finite Psi and a ValueError.
@example((np.array([0.5, 0.5]), np.array([1.34078079e154, 0.0])), 0.5)
@example((np.array([0.5, 0.5]), np.array([2.22507386e-311, 0.0])), 0.5)
@example((np.array([0.5, 0.5]), np.array([1e160, 1e160])), 0.5)
@example((np.full(3, 5.99231045e307), np.zeros(3)), 0.0)
def test_psi_and_gradients_return_or_reject(case, eta):
    """Psi, its gradients and the cosine are finite (psi_prime_grad on the simplex), or a ValueError."""
    p, v = case
    # A sum of huge finite entries overflows to inf (p / inf is then 0: the core rejects it).
    with np.errstate(over="ignore"):
        if np.isfinite(p).all() and p.sum() > 0 and (p >= 0).all():
            p = p / p.sum()
    try:
        values = [pcrl_core.psi(p, v), pcrl_core.cosine_similarity(p, v)]
        grads = [pcrl_core.psi_grad(p, v), pcrl_core.psi_exact_grad(p, v), pcrl_core.cosine_similarity_grad(p, v)]
    except ValueError:
        return
    assert np.isfinite(values).all() and all(np.isfinite(g).all() for g in grads)
    assert values[0] <= 0.0 and -1 - 1e-12 <= values[1] <= 1 + 1e-12
    try:
        g = pcrl_core.psi_prime_grad(p, v, eta)
    except ValueError:
        return
    assert (g >= 0).all() and abs(g.sum() - 1) < 1e-9


MODEL_FILES = ["mo_reacher.xml", "mo_hopper.xml", "mo_ant.xml"]


@given(st.sampled_from(MODEL_FILES), st.integers(0, 4000), st.binary(max_size=64), st.integers(0, 64))
def test_mjcf_from_arbitrary_bytes(tmp_path_factory, name, offset, insert, cut):
    """A model file with bytes inserted or cut out: a RuntimeError or ValueError, or an env that steps."""
    with open(pcrl_core.mujoco_model_file(name), "rb") as f:
        text = f.read()
    offset = min(offset, len(text))
    data = text[:offset] + insert + text[offset + cut :]
    path = tmp_path_factory.mktemp("mjcf") / "model.xml"
    path.write_bytes(data)
    env_id = {"mo_reacher.xml": "mo-reacher-v5", "mo_hopper.xml": "mo-hopper-v5", "mo_ant.xml": "mo-ant-v5"}[name]
    try:
        env = pcrl_core.make_env(env_id, model_path=str(path), max_episode_steps=20)
    except (RuntimeError, ValueError):
        return
    try:
        env.reset()
        for t in range(20):
            action = t % 9 if env.spec.is_discrete else np.full(env.spec.action_dim, 0.5 * np.sin(t))
            if env.step(action)[3]:
                break
    except RuntimeError:
        pass  # MuJoCo failed inside a step
    assert np.isfinite(env.reset()).all()


ENV_IDS = ["fruit-tree-v0", "mo-reacher-v5", "mo-hopper-v5", "mo-hopper-2obj-v5", "mo-ant-v5", "mo-ant-2obj-v5"]


@given(
    st.sampled_from(ENV_IDS),
    st.lists(st.tuples(st.integers(0, 3), st.lists(ANY, min_size=0, max_size=40), st.booleans()), max_size=12),
)
def test_env_stepping_with_arbitrary_actions_and_states(env_id, ops):
    """Steps, set_state and restore with arbitrary numbers: results or the documented errors."""
    env = pcrl_core.make_env(env_id)
    env.reset()
    spec = env.spec
    for kind, numbers, f32 in ops:
        values = np.array(numbers, dtype=np.float64)
        try:
            if kind <= 1:
                action = (
                    values[: spec.action_dim] if kind == 0 else np.resize(np.nan_to_num(values) % 2, spec.action_dim)
                )
                if f32:
                    with np.errstate(over="ignore", invalid="ignore"):
                        action = action.astype(np.float32)
                obs, reward, terminated, truncated = env.step(action)
                assert obs.shape == (spec.obs_dim,) and reward.dtype == np.float32
                if terminated or truncated:
                    env.reset()
            elif kind == 2 and hasattr(env, "set_state"):
                n = env.nq + env.nv
                state = np.resize(values, n) if len(values) else np.zeros(n)
                env.set_state(state[: env.nq], state[env.nq :])
            else:
                snap = list(env.snapshot())
                for i, x in enumerate(numbers[:4]):
                    snap[(7 * i + 3) % len(snap)] = x
                env.restore(snap)
        except ValueError:
            pass
        except RuntimeError:
            env.reset()  # stepping a finished episode, or MuJoCo failed inside a step
    assert np.isfinite(env.reset()).all()
