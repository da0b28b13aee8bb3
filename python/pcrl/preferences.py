"""Training and calibration preferences drawn on the simplex and on its faces.

The test grid of step ``resolution`` puts most of its points on the simplex's faces (some p_i = 0: 45 % of
the points for m = 3, 71 % for m = 4, 96 % for m = 6), while a uniform (Dirichlet(1)) draw almost never lands
there. ``sample_preferences(..., faces=True)`` draws as often on each face size as the grid has points there.
PCRL-PPO trains on it with ``preference_sampling="faces"``; ``pcrl calibrate`` rolls out on it.
"""

from __future__ import annotations

import math

import numpy as np

import pcrl_core


def sample_preferences(m: int, n: int, seed: int, resolution: float, *, faces: bool = False) -> np.ndarray:
    """n preferences of m objectives: uniform on the simplex and, with ``faces``, on its faces too.

    ``faces=False`` (the default): Dirichlet(1) on the open simplex (``pcrl_core.sample_preferences``),
    App. H's choice. ``faces=True``: a sample has k >= 2 non-zero entries as often as
    the test grid of step ``resolution`` has such points (C(m, k) C(K - 1, k - 1) of them, K =
    1 / resolution), its support is drawn uniformly among the C(m, k) faces and its weights are
    uniform on that face. The test grid puts most of its points on faces (96 % for m = 6, 45 %
    for m = 3), where an agent may reach outcomes that interior samples never show; eq. 42 can
    only steer towards outcomes the samples contain, and a policy trained on interior preferences only meets
    the faces first at its evaluation. Measured for calibration (bench/RESULTS.md), neither choice was better
    on every Fruit-Tree run: which outcomes a given sample happens to contain mattered more.
    """
    if not faces or m == 2:
        return np.asarray(pcrl_core.sample_preferences(n, m, seed))
    steps = int(round(1.0 / resolution))
    sizes = np.arange(2, m + 1)
    weights = np.array([math.comb(m, k) * math.comb(steps - 1, k - 1) for k in sizes], dtype=np.float64)
    rng = np.random.default_rng(seed)
    counts = rng.multinomial(n, weights / weights.sum())
    rows = []
    # Per support size: random faces, uniform weights on each.
    for k, count in zip(sizes, counts):
        if count == 0:
            continue
        weights_on_face = np.asarray(pcrl_core.sample_preferences(int(count), int(k), int(rng.integers(0, 2**31))))
        block = np.zeros((count, m))
        for row, w in zip(block, weights_on_face):
            row[np.sort(rng.choice(m, size=k, replace=False))] = w
        rows.append(block)
    return np.concatenate(rows)
