"""What a perfect greedy policy of each kind scores on Fruit-Tree's test grid: the ceilings of a report.

For every test preference p of the grid a greedy (mode) policy on deterministic Fruit-Tree ends
in one leaf. A perfect policy of each kind picks, for each p:

- ``ls``: the leaf maximizing p . v (what linear scalarization converges to at its optimum);
- ``cs``: the leaf maximizing cos(p, v) over all leaves;
- ``aligned``: the non-dominated leaf maximizing cos(p, v), the Pareto leaf nearest the ray along
  p (what PreCo's Pareto-improving, similarity-seeking update aims at);
- ``psi``: the non-dominated leaf maximizing Psi(p, v) of eq. 8;
- ``supported``: the supported leaf maximizing cos(p, v). A leaf is supported when some
  non-negative weight w makes it a maximizer of w . v over all leaves (``supported_leaves``).
  This kind is the greedy ceiling of the core's methods: for p in the open simplex their
  coefficients c are >= 0 (PreCo's w* + lambda u with eq. 44's u >= 0, LS's p, MGDA's and SDMGrad's
  weights), so a policy at which the update stops maximizes c . E[R] and its mode is a maximizer of
  c . R, a supported leaf. Seen from the values: a sampling policy's value is a mixture of leaves,
  and by LP duality a leaf is unsupported exactly when some mixture is better in every objective
  (``hull_ray_factor`` > 1 where that mixture lies on the leaf's own ray).

The set of chosen leaves is scored as ``pcrl eval`` scores an agent: HV against the origin, the
mean cosine similarity over the grid and the number of distinct values. ``leaves`` is the HV of
all non-dominated leaves, the most any greedy policy set can reach (the profile's best HV, from
the same leaf returns the evaluation reaches: the env's rewards, stepped).
``bench/fruit_tree_oracles.py`` prints the same numbers as a table.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

import pcrl_core

#: The kinds of perfect policy, in the order reports list them.
ORACLE_KINDS = ("ls", "cs", "aligned", "psi", "supported")


def oracle_leaves(
    values: np.ndarray, prefs: np.ndarray, kinds: tuple[str, ...] = ORACLE_KINDS
) -> dict[str, np.ndarray]:
    """Index of the leaf (row of ``values``) each kind of perfect policy picks for every row of ``prefs``."""
    unknown = [kind for kind in kinds if kind not in ORACLE_KINDS]
    if unknown:
        raise ValueError(f"kinds: expected names among {', '.join(ORACLE_KINDS)}, got {unknown}")
    values = np.ascontiguousarray(values, dtype=np.float64)
    prefs = np.ascontiguousarray(prefs, dtype=np.float64)
    if values.ndim != 2 or prefs.ndim != 2 or values.shape[1] != prefs.shape[1]:
        raise ValueError(f"values, prefs: expected (n, m) and (K, m) arrays, got {values.shape} and {prefs.shape}")
    # Cosines of every (preference, leaf) pair; a zero leaf has cosine 0, as pcrl_core.cosine_similarity says.
    unit_p = prefs / np.linalg.norm(prefs, axis=1, keepdims=True)
    norms = np.linalg.norm(values, axis=1, keepdims=True)
    unit_v = np.divide(values, norms, out=np.zeros_like(values), where=norms > 0)
    cos = unit_p @ unit_v.T
    nd = np.zeros(len(values), dtype=bool)
    nd[np.asarray(pcrl_core.non_dominated(values))] = True
    out: dict[str, np.ndarray] = {}
    for kind in kinds:
        if kind == "ls":
            out[kind] = np.argmax(prefs @ values.T, axis=1)
        elif kind == "cs":
            out[kind] = np.argmax(cos, axis=1)
        elif kind == "aligned":
            out[kind] = np.argmax(np.where(nd, cos, -np.inf), axis=1)
        elif kind == "supported":
            out[kind] = np.argmax(np.where(supported_leaves(values), cos, -np.inf), axis=1)
        else:
            # Psi of every preference against the non-dominated leaves only.
            front = np.flatnonzero(nd)
            psi = np.array([[pcrl_core.psi(p, values[j]) for j in front] for p in prefs])
            out[kind] = front[np.argmax(psi, axis=1)]
    return out


def supported_leaves(values: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """(n,) bool: whether each row of ``values`` maximizes w . v over all rows for some weight w on the simplex.

    One linear programme per row (scipy's HiGHS): maximize t subject to w . (v_j - v_l) >= t for every
    other row l, w >= 0, sum w = 1; row j is supported when the optimum is >= -tol (ties count as
    supported). Duplicated rows are supported together or not at all.
    """
    from scipy.optimize import linprog

    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2 or values.shape[0] < 1:
        raise ValueError(f"values: expected an (n, m) array with n >= 1, got shape {values.shape}")
    n, m = values.shape
    out = np.ones(n, dtype=bool)
    if n == 1:
        return out
    cost = np.r_[np.zeros(m), -1.0]
    a_eq, b_eq = np.r_[np.ones(m), 0.0][None, :], [1.0]
    bounds = [(0.0, None)] * m + [(None, None)]
    for j in range(n):
        diff = values[j] - np.delete(values, j, axis=0)
        a_ub = np.hstack([-diff, np.ones((n - 1, 1))])
        res = linprog(cost, A_ub=a_ub, b_ub=np.zeros(n - 1), A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs")
        if res.status != 0:
            raise RuntimeError(f"supported_leaves: the linear programme of row {j} failed: {res.message}")
        out[j] = -res.fun >= -tol
    return out


def hull_ray_factor(values: np.ndarray, index: int) -> float:
    """The largest t such that t * values[index] is a convex combination of the rows of ``values``.

    1 for a row on the hull's boundary along its own ray, > 1 where a mixture of rows lies beyond it
    on the same ray (an unsupported Pareto row with positive entries). One linear programme: maximize t
    subject to t v = sum_l lambda_l v_l, lambda >= 0, sum lambda = 1.
    """
    from scipy.optimize import linprog

    values = np.asarray(values, dtype=np.float64)
    n, m = values.shape
    if not 0 <= index < n:
        raise ValueError(f"index: expected 0 <= index < {n}, got {index}")
    v = values[index]
    # Variables (lambda_1..n, t): t v - V^T lambda = 0, sum lambda = 1.
    a_eq = np.vstack([np.hstack([-values.T, v[:, None]]), np.r_[np.ones(n), 0.0][None, :]])
    b_eq = np.r_[np.zeros(m), 1.0]
    res = linprog(np.r_[np.zeros(n), -1.0], A_eq=a_eq, b_eq=b_eq, bounds=[(0.0, None)] * (n + 1), method="highs")
    if res.status != 0:
        raise RuntimeError(f"hull_ray_factor: the linear programme of row {index} failed: {res.message}")
    return float(-res.fun)


def score_choice(values: np.ndarray, prefs: np.ndarray, chosen: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    """HV, mean CS and distinct values of the leaves ``chosen`` (one index per preference), as pcrl eval scores."""
    picked = np.ascontiguousarray(np.asarray(values, dtype=np.float64)[chosen])
    hv = float(pcrl_core.hypervolume(np.unique(picked, axis=0), np.ascontiguousarray(ref, dtype=np.float64)))
    cs = float(np.mean([pcrl_core.cosine_similarity(p, v) for p, v in zip(prefs, picked)]))
    return {"hypervolume": hv, "cosine_similarity": cs, "distinct_values": int(np.unique(chosen).size)}


@functools.lru_cache(maxsize=64)
def fruit_tree_ceilings(
    reward_dim: int,
    depth: int = 6,
    gamma: float = 1.0,
    resolution: float = 0.1,
    kinds: tuple[str, ...] = ("ls", "aligned"),
) -> dict[str, dict[str, Any]]:
    """The ceilings of Fruit-Tree's test grid: the leaf maximum and each kind's perfect greedy policy.

    Returns ``{"leaves": {"hypervolume", "distinct_values"}, kind: {"hypervolume",
    "cosine_similarity", "distinct_values", "hv_fraction"}, ...}`` for the first ``reward_dim``
    nutrients of a depth-``depth`` tree, leaf returns discounted with ``gamma`` (1.0: undiscounted,
    the evaluation's default), on the grid of step ``resolution``, HV against the origin.
    """
    from types import SimpleNamespace

    from pcrl.envs.profiles import get_profile

    # The leaves as the evaluation reaches them (the env's float32 rewards, summed like rollout_values).
    settings = SimpleNamespace(depth=depth, reward_dim=reward_dim, eval_gamma=gamma)
    values = np.ascontiguousarray(get_profile("fruit-tree").leaves(settings), dtype=np.float64)
    prefs = np.asarray(pcrl_core.preference_grid(reward_dim, resolution))
    ref = np.zeros(reward_dim)
    front = values[np.asarray(pcrl_core.non_dominated(values))]
    best = float(pcrl_core.hypervolume(np.ascontiguousarray(front), ref))
    out: dict[str, dict[str, Any]] = {"leaves": {"hypervolume": best, "distinct_values": int(len(front))}}
    for kind, chosen in oracle_leaves(values, prefs, kinds).items():
        scores = score_choice(values, prefs, chosen, ref)
        scores["hv_fraction"] = scores["hypervolume"] / best
        out[kind] = scores
    return out


__all__ = [
    "ORACLE_KINDS",
    "oracle_leaves",
    "supported_leaves",
    "hull_ray_factor",
    "score_choice",
    "fruit_tree_ceilings",
]
