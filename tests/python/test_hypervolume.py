"""Tests of pcrl's hypervolume and Pareto utilities through the Python bindings.

Golden values checkable by hand, closed forms, the exact Fruit-Tree value, agreement with
moocore and pygmo (both minimize: called on negated points), invariances over random seeds
(the seed is in every failure message), thread determinism, no input mutation, bad input.
"""

import moocore
import numpy as np
import pygmo
import pytest
import torch

import pcrl_core

# The 64 leaves of Fruit-Tree depth 6 (Protein, Carbs, Fats, Vitamins, Minerals, Water),
# undiscounted, in leaf order.
FRUIT_TREE_DEPTH6 = np.array(
    [
        [0.26745039, 3.54435815, 4.39088762, 0.5898826, 7.7984232, 2.63110921],
        [0.46075946, 5.29084735, 7.92804145, 2.28448495, 1.01115855, 1.64300963],
        [0.5844333, 4.28059796, 7.00237899, 2.51448544, 4.32323182, 2.69974756],
        [4.01332296, 7.17080888, 1.46983043, 3.82182158, 2.20659648, 3.29195217],
        [3.74601154, 0.91228863, 5.92072559, 4.37056585, 2.73662976, 4.84656035],
        [2.42167773, 3.34415377, 6.35216354, 0.03806333, 0.66323198, 6.49313525],
        [5.26768145, 0.23364916, 0.23646111, 1.25030802, 1.41161868, 8.28161149],
        [0.19537027, 2.3433365, 6.62653841, 2.84247689, 1.71456358, 6.28809908],
        [5.9254461, 0.35473447, 5.4459742, 3.57702685, 0.95237377, 4.62628146],
        [2.22158757, 1.01733311, 7.9499714, 3.6379799, 3.77557594, 1.82692783],
        [4.43311346, 4.91328158, 5.11707495, 3.9065904, 2.22236853, 3.13406169],
        [6.44612546, 5.14526023, 1.37156642, 1.37449512, 0.62784821, 5.27343712],
        [2.39054781, 1.97492965, 4.51911017, 0.07046741, 1.74139824, 8.18077893],
        [3.26794393, 3.28877157, 2.91598351, 0.49403134, 7.86629258, 2.80694464],
        [3.96600091, 3.6266905, 4.44655634, 6.0366069, 1.58135473, 3.52204257],
        [6.15119272, 2.82397981, 4.24282686, 1.75378872, 4.80532629, 3.16535161],
        [2.7196025, 2.17993876, 2.79799651, 7.20950623, 4.70827355, 2.42446381],
        [0.29748325, 8.22965311, 0.07526586, 1.98395573, 1.77853129, 5.00793316],
        [6.37849798, 3.80507597, 2.5126212, 0.75632265, 2.49531244, 5.63243171],
        [0.79285198, 4.00586269, 0.36314749, 8.9344773, 1.82041716, 0.2318847],
        [0.24871352, 3.25946831, 3.9988045, 6.9335196, 4.81556096, 1.43535682],
        [5.2736312, 0.59346769, 0.73640014, 7.30730989, 4.09948515, 1.0448773],
        [1.74241088, 2.32320373, 9.17490044, 2.28211094, 1.47515927, 0.06168781],
        [1.65116829, 3.72063198, 5.63953167, 0.25461896, 6.35720791, 3.33875729],
        [2.5078766, 4.59291179, 0.81935207, 8.24752456, 0.33308447, 1.95237595],
        [1.05128312, 4.85979168, 3.28552824, 6.26921471, 3.39863537, 3.69171469],
        [6.30499955, 1.82204004, 1.93686289, 3.35062427, 1.83174219, 6.21238686],
        [4.74718378, 6.36499948, 4.05818821, 4.43996757, 0.42190953, 0.76864591],
        [1.25720612, 0.74301296, 1.3374366, 8.30597947, 5.08394071, 1.1148452],
        [0.63888729, 0.28507461, 4.87857435, 6.41971655, 5.85711844, 0.43757381],
        [0.74870183, 2.51804488, 6.59949427, 2.14794505, 6.05084902, 2.88429005],
        [3.57753129, 3.67307393, 5.43392619, 2.06131042, 2.63388133, 5.74420686],
        [3.94583726, 0.62586462, 0.72667245, 9.06686254, 1.13056724, 0.15630224],
        [2.53054533, 4.2406129, 2.22057705, 7.51774642, 3.47885032, 1.43654771],
        [1.63510684, 3.25906419, 0.37991887, 7.02694214, 2.53469812, 5.54598751],
        [7.11491625, 1.26647073, 5.01203819, 4.52740681, 1.16148237, 0.89835304],
        [2.75824608, 5.28476545, 2.49891273, 0.63079997, 7.07433925, 2.78829399],
        [4.92392025, 4.74424707, 2.56041791, 4.76935788, 1.43523334, 4.67811073],
        [2.43924518, 1.00523211, 6.09587506, 1.47285316, 6.69893956, 2.972341],
        [1.14431283, 4.55594834, 4.12473926, 5.80221944, 1.92147095, 4.85413307],
        [7.08401121, 1.66591657, 2.90546299, 2.62634248, 3.62934098, 4.30464879],
        [0.71623214, 3.11241519, 1.7018771, 7.50296641, 5.38823009, 1.25537605],
        [1.33651336, 4.76969307, 0.64008086, 6.48262472, 5.64538051, 1.07671362],
        [3.09497945, 1.2275849, 3.84351994, 7.19938601, 3.78799616, 2.82159852],
        [5.06781785, 3.12557557, 6.88555034, 1.21769126, 2.73086695, 2.86300362],
        [8.30192712, 0.40973443, 1.69099424, 4.54961192, 2.64473811, 0.59753994],
        [5.96294481, 6.46817991, 1.35988062, 2.83106174, 0.74946184, 3.48999411],
        [0.43320751, 1.24640954, 5.6313907, 1.62670791, 4.58871327, 6.54551489],
        [3.7064827, 7.60850058, 3.73003227, 2.71892257, 1.4363049, 2.23697394],
        [4.44128859, 1.8202686, 4.22272069, 2.30194565, 0.67272146, 7.30607281],
        [0.93689572, 0.77924846, 2.83896436, 1.98294555, 8.45958836, 3.86763124],
        [1.12281975, 2.73059913, 0.32294675, 2.84237021, 1.68312155, 8.95917647],
        [4.27687318, 2.83055698, 5.27541783, 5.03273808, 0.01475194, 4.53184284],
        [3.73578206, 6.07088863, 2.17391882, 4.89911933, 0.27124696, 4.51523815],
        [6.05671623, 0.7444296, 4.30057711, 3.09050824, 1.16194731, 5.77630391],
        [1.40468169, 5.19102545, 6.72110624, 4.75666122, 0.91486715, 1.56334486],
        [4.41604152, 0.86551038, 2.05709774, 4.70986355, 3.106477, 6.60944809],
        [5.95498781, 5.94146861, 4.17018388, 0.93397018, 0.89950814, 3.18829456],
        [9.59164585, 1.48925818, 0.72278285, 2.04850964, 1.0181982, 0.16402902],
        [4.4579775, 3.16479945, 1.00362159, 2.24428595, 7.91409455, 1.19729395],
        [2.12268361, 0.64607954, 6.43093367, 0.73854263, 6.94484318, 2.22341982],
        [3.08973572, 5.6223787, 0.9737901, 5.75218769, 3.94430958, 3.04119754],
        [2.5850297, 0.26144699, 2.28343938, 8.50777354, 3.93535625, 0.40734769],
        [4.72502594, 5.38532887, 5.40386645, 1.57883722, 0.24912224, 4.11288237],
    ]
)

# Exact HV of the first k nutrients of those leaves with the reference point at the origin.
FRUIT_TREE_DEPTH6_HV = {3: 262.878852, 4: 1168.798075, 5: 3459.622158, 6: 12575.873296841832}


def random_set(rng, n, d, ties):
    """Random points in [0, 1)^d; coarse rounding makes ties and duplicates."""
    p = rng.random((n, d))
    return np.round(p * 4) / 4 if ties else p


def simplex_front(rng, n, d):
    """A mutually non-dominated set: points on the simplex."""
    p = rng.exponential(size=(n, d))
    return p / p.sum(axis=1, keepdims=True)


def moocore_hv(points, ref):
    """moocore's HV of the maximization problem (it minimizes: negate)."""
    inside = np.all(points > ref, axis=1)
    if not inside.any():
        return 0.0
    return float(moocore.hypervolume(-points[inside], ref=-ref))


def pygmo_hv(points, ref):
    """pygmo's HV of the maximization problem (it minimizes: negate)."""
    inside = np.all(points > ref, axis=1)
    if not inside.any():
        return 0.0
    return float(pygmo.hypervolume(-points[inside]).compute(-ref))


def brute_non_dominated(points):
    """Indices of rows no row strictly dominates, first copy of repeated rows only."""
    keep = []
    for i, p in enumerate(points):
        dominated = np.any(np.all(points >= p, axis=1) & np.any(points > p, axis=1))
        repeated = np.any(np.all(points[:i] == p, axis=1))
        if not dominated and not repeated:
            keep.append(i)
    return np.array(keep, dtype=np.int64)


# ---- golden values and closed forms ----


def test_issue_example():
    assert pcrl_core.hypervolume(np.array([[1, 3], [2, 2], [3, 1]]), ref=np.zeros(2)) == 6.0


def test_three_d_boxes_by_hand():
    # Boxes 2x1x1, 1x2x1, 1x1x2 overlap pairwise in unit cubes: 6 - 3 + 1.
    p = np.array([[2.0, 1, 1], [1, 2, 1], [1, 1, 2]])
    assert pcrl_core.hypervolume(p, np.zeros(3)) == 4.0
    assert pcrl_core.hypervolume(p[:2], np.zeros(3)) == 3.0


@pytest.mark.parametrize("d", range(1, 9))
def test_single_point_is_its_box(d):
    rng = np.random.default_rng(d)
    ref = rng.normal(size=d)
    p = ref + rng.uniform(0.1, 2.0, size=d)
    assert pcrl_core.hypervolume(p[None, :], ref) == pytest.approx(np.prod(p - ref), rel=1e-14)


def test_one_objective_is_max_minus_ref():
    p = np.array([[0.5], [2.5], [-1.0]])
    assert pcrl_core.hypervolume(p, np.array([0.25])) == 2.25
    assert pcrl_core.hypervolume(np.array([[-1.0]]), np.array([0.0])) == 0.0


@pytest.mark.parametrize("seed", range(10))
def test_two_d_closed_form(seed):
    rng = np.random.default_rng(seed)
    n = 1 + seed * 3
    x = np.sort(rng.random(n))
    y = np.sort(rng.random(n))[::-1]
    expected = np.sum(np.diff(np.concatenate([[0.0], x])) * y)
    got = pcrl_core.hypervolume(np.column_stack([x, y]), np.zeros(2))
    assert got == pytest.approx(expected, rel=1e-13), f"seed={seed}"


def test_empty_and_outside_points():
    assert pcrl_core.hypervolume(np.zeros((0, 4)), np.zeros(4)) == 0.0
    # On the boundary of the reference box, or outside it: nothing.
    p = np.array([[1.0, 0.0, 2.0], [-1.0, 5.0, 5.0]])
    assert pcrl_core.hypervolume(p, np.zeros(3)) == 0.0


@pytest.mark.parametrize("k", [3, 4, 5, 6])
def test_fruit_tree_depth6(k):
    got = pcrl_core.hypervolume(FRUIT_TREE_DEPTH6[:, :k], np.zeros(k))
    tol = 1e-12 if k == 6 else 1e-6
    assert got == pytest.approx(FRUIT_TREE_DEPTH6_HV[k], rel=tol, abs=0)
    # Discounting by gamma^(d-1) scales the HV by its k-th power.
    factor = 0.99**5
    assert pcrl_core.hypervolume(FRUIT_TREE_DEPTH6[:, :k] * factor, np.zeros(k)) == pytest.approx(
        got * factor**k, rel=1e-12
    )


def test_fruit_tree_leaves_all_non_dominated_in_6d():
    assert np.array_equal(pcrl_core.non_dominated(FRUIT_TREE_DEPTH6), np.arange(64))


# ---- agreement with independent implementations ----


@pytest.mark.parametrize("d", [2, 3, 4, 5, 6])
def test_agrees_with_moocore_and_pygmo(d):
    for seed in range(12):
        rng = np.random.default_rng(100 * d + seed)
        n = int(rng.integers(1, 120 if d <= 4 else 60))
        if seed % 3 == 0:
            p = simplex_front(rng, n, d)
        else:
            p = random_set(rng, n, d, ties=seed % 3 == 1)
        ref = np.full(d, -0.05) if seed % 2 else np.full(d, 0.1)
        got = pcrl_core.hypervolume(p, ref)
        for name, oracle in (("moocore", moocore_hv), ("pygmo", pygmo_hv)):
            expected = oracle(p, ref)
            assert got == pytest.approx(expected, rel=1e-9, abs=1e-300), (
                f"d={d} seed={seed} n={n} vs {name}: {got} != {expected}"
            )


def bench_front(kind, rng, n, d):
    """The fronts of bench/hv_compare.py (maximization): linear, spherical or random."""
    if kind == "linear":
        x = rng.exponential(size=(n, d))
        return x / x.sum(axis=1, keepdims=True)
    if kind == "spherical":
        x = np.abs(rng.normal(size=(n, d)))
        return x / np.linalg.norm(x, axis=1, keepdims=True)
    w = rng.random(d - 1) + 0.1
    e = 0.3 + 2.7 * rng.random(d - 1)
    y = rng.random((n, d - 1))
    return np.column_stack([y, (w / w.sum() * y**e).sum(axis=1)])


@pytest.mark.parametrize(("d", "n"), [(5, 400), (5, 1500), (6, 250)])
@pytest.mark.parametrize("kind", ["linear", "spherical", "random"])
def test_large_fronts_agree_with_moocore(kind, d, n):
    # Sizes at which the d >= 5 recursion's face pass and the 4-D filter and sweep of large
    # limit sets all run (the agreement test above stays below 60 points); one and two
    # threads agree bit for bit.
    seed = 7000 + 10 * d + n
    p = bench_front(kind, np.random.default_rng(seed), n, d)
    ref = np.full(d, -0.1)
    got = pcrl_core.hypervolume(p, ref, threads=1)
    expected = moocore_hv(p, ref)
    assert got == pytest.approx(expected, rel=1e-9, abs=0), f"{kind} d={d} n={n} seed={seed}: {got} != {expected}"
    assert pcrl_core.hypervolume(p, ref, threads=2) == got


@pytest.mark.parametrize("d", [2, 3, 4, 5])
def test_contributions_agree_with_moocore(d):
    for seed in range(5):
        rng = np.random.default_rng(300 * d + seed)
        p = random_set(rng, 30, d, ties=seed % 2 == 1)
        ref = np.zeros(d)
        got = pcrl_core.hv_contributions(p, ref)
        expected = moocore.hv_contributions(-p, ref=-ref, ignore_dominated=False)
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-14, err_msg=f"d={d} seed={seed}")


# ---- properties over random seeds ----


@pytest.mark.parametrize("d", [2, 3, 4, 5, 6])
def test_dominated_points_order_and_duplicates_change_nothing(d):
    for seed in range(8):
        rng = np.random.default_rng(7 * d + seed)
        p = random_set(rng, 40, d, ties=seed % 2 == 0)
        ref = np.zeros(d)
        hv = pcrl_core.hypervolume(p, ref)
        nd = pcrl_core.non_dominated(p)
        assert pcrl_core.hypervolume(p[nd], ref) == pytest.approx(hv, rel=1e-12), f"seed={seed}"
        shuffled = np.concatenate([p, p])[rng.permutation(2 * len(p))]
        assert pcrl_core.hypervolume(shuffled, ref) == pytest.approx(hv, rel=1e-12), f"seed={seed}"


@pytest.mark.parametrize("d", [1, 2, 3, 4, 6])
def test_non_dominated_matches_definition(d):
    for seed in range(10):
        rng = np.random.default_rng(11 * d + seed)
        p = rng.integers(0, 4, size=(int(rng.integers(0, 60)), d)).astype(np.float64)
        got = pcrl_core.non_dominated(p)
        assert got.dtype == np.int64
        np.testing.assert_array_equal(got, brute_non_dominated(p), err_msg=f"d={d} seed={seed}")


def test_non_dominated_keeps_first_duplicate():
    p = np.array([[2.0, 2.0], [1.0, 3.0], [2.0, 2.0], [0.0, 0.0]])
    np.testing.assert_array_equal(pcrl_core.non_dominated(p), [0, 1])


def test_contributions_are_exclusive_volumes():
    p = np.array([[1.0, 3.0], [2.0, 2.0], [2.0, 2.0], [3.0, 1.0], [0.5, 0.5], [4.0, -1.0]])
    np.testing.assert_array_equal(pcrl_core.hv_contributions(p, np.zeros(2)), [1.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    for seed in range(4):
        rng = np.random.default_rng(seed)
        q = simplex_front(rng, 15, 5)
        ref = np.zeros(5)
        hv = pcrl_core.hypervolume(q, ref)
        want = [hv - pcrl_core.hypervolume(np.delete(q, i, axis=0), ref) for i in range(15)]
        np.testing.assert_allclose(
            pcrl_core.hv_contributions(q, ref), want, rtol=1e-9, atol=1e-15, err_msg=f"seed={seed}"
        )


@pytest.mark.parametrize("d", [3, 4, 5, 6, 7])
def test_threads_bitwise_equal(d):
    rng = np.random.default_rng(d)
    p = simplex_front(rng, 150, d)
    ref = np.full(d, -0.1)
    # hypervolume() splits its top level over threads from d = 5 on (d <= 4 sweeps serially).
    if d >= 5:
        assert len(pcrl_core.non_dominated(p)) == len(p)
        one = pcrl_core.hypervolume(p, ref, threads=1)
        assert pcrl_core.hypervolume(p, ref, threads=2) == one
        assert pcrl_core.hypervolume(p, ref, threads=3) == one
        assert pcrl_core.hypervolume(p, ref) == one
    # hv_contributions() splits its points over threads at every d.
    c1 = pcrl_core.hv_contributions(p[:40], ref, threads=1)
    c2 = pcrl_core.hv_contributions(p[:40], ref, threads=2)
    assert np.array_equal(c1, c2)


# ---- ONR (paper eq. 22) ----


def test_onr_by_hand():
    a = np.array([[3.0, 1.0], [1.0, 1.0], [2.0, 2.0]])
    b = np.array([[2.0, 2.0], [0.0, 3.0]])
    # a's (1, 1) is dominated; a's (2, 2) equals b's and counts for both.
    np.testing.assert_allclose(pcrl_core.onr([a, b]), [2.0 / 3.0, 1.0])
    # A single method: the share of its own non-dominated points (duplicates all count).
    np.testing.assert_allclose(pcrl_core.onr([np.array([[1.0, 1.0], [1.0, 1.0], [0.0, 0.0]])]), [2.0 / 3.0])


def test_onr_empty_front_is_nan_and_empty_list_is_empty():
    r = pcrl_core.onr([np.ones((2, 3)), np.zeros((0, 3))])
    assert r[0] == 1.0 and np.isnan(r[1])
    assert pcrl_core.onr([]).shape == (0,)


def test_onr_matches_definition():
    for seed in range(10):
        rng = np.random.default_rng(seed)
        fronts = [rng.integers(0, 5, size=(6 + j, 3)).astype(float) for j in range(3)]
        pool = np.concatenate(fronts)
        want = []
        for f in fronts:
            dominated = [np.any(np.all(pool >= p, axis=1) & np.any(pool > p, axis=1)) for p in f]
            want.append(1.0 - np.mean(dominated))
        np.testing.assert_allclose(pcrl_core.onr(fronts), want, err_msg=f"seed={seed}")


# ---- inputs: conversion, no mutation, bad input ----


def test_other_layouts_and_dtypes_are_converted():
    rng = np.random.default_rng(5)
    p = simplex_front(rng, 30, 4)
    ref = np.zeros(4)
    hv = pcrl_core.hypervolume(p, ref)
    assert pcrl_core.hypervolume(np.asfortranarray(p), ref) == hv
    assert pcrl_core.hypervolume(p.tolist(), ref.tolist()) == hv
    wide = np.zeros((30, 8))
    wide[:, ::2] = p
    assert pcrl_core.hypervolume(wide[:, ::2], ref) == hv
    p32 = p.astype(np.float32)
    assert pcrl_core.hypervolume(p32, ref) == pcrl_core.hypervolume(p32.astype(np.float64), ref)


def test_torch_cpu_tensor_accepted():
    p = torch.tensor([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]], dtype=torch.float64)
    assert pcrl_core.hypervolume(p, torch.zeros(2, dtype=torch.float64)) == 6.0


def test_inputs_are_not_mutated():
    rng = np.random.default_rng(9)
    p = random_set(rng, 50, 5, ties=True)
    ref = np.full(5, 0.1)
    p0, ref0 = p.copy(), ref.copy()
    pcrl_core.hypervolume(p, ref)
    pcrl_core.hv_contributions(p, ref)
    pcrl_core.non_dominated(p)
    pcrl_core.onr([p, p[:10]])
    assert np.array_equal(p, p0) and np.array_equal(ref, ref0)


@pytest.mark.parametrize("fn", ["hypervolume", "hv_contributions"])
def test_bad_input_raises_value_error(fn):
    f = getattr(pcrl_core, fn)
    good = np.array([[1.0, 2.0], [2.0, 1.0]])
    with pytest.raises(ValueError, match="points"):
        f(np.array([[1.0, np.nan]]), np.zeros(2))
    with pytest.raises(ValueError, match="points"):
        f(np.array([[1.0, np.inf]]), np.zeros(2))
    with pytest.raises(ValueError, match="ref"):
        f(good, np.array([0.0, -np.inf]))
    with pytest.raises(ValueError, match="ref"):
        f(good, np.zeros(3))
    with pytest.raises(ValueError, match="ref"):
        f(good, np.zeros((1, 2)))
    with pytest.raises(ValueError, match="points"):
        f(np.zeros((3, 0)), np.zeros(0))
    with pytest.raises(ValueError, match="points"):
        f(np.array([1.0, 2.0]), np.zeros(2))
    with pytest.raises(ValueError, match="threads"):
        f(good, np.zeros(2), threads=0)
    with pytest.raises(ValueError, match="threads"):
        f(good, np.zeros(2), threads=-2)


def test_pareto_bad_input_raises_value_error():
    with pytest.raises(ValueError, match="points"):
        pcrl_core.non_dominated(np.array([[np.nan, 1.0]]))
    with pytest.raises(ValueError, match="points"):
        pcrl_core.non_dominated(np.zeros((4, 0)))
    with pytest.raises(ValueError, match="fronts\\[1\\]"):
        pcrl_core.onr([np.ones((2, 2)), np.ones((2, 3))])
    with pytest.raises(ValueError, match="fronts\\[0\\]"):
        pcrl_core.onr([np.array([[np.inf, 1.0]])])
