"""Tests of the App. G toy problem: losses, Jacobian, the C++ Adam loop and the command.

The Pareto front and its Psi-maximizing point are computed here independently of the core:
the losses by a numpy re-implementation of App. G's formulas, the front as the
non-dominated subset of a dense grid of points, and Psi by eq. 8 written out in numpy.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import pcrl_core
from pcrl import toy

PREFERENCES = [(0.4, 0.6), (0.9, 0.1), (0.1, 0.9)]


def np_losses(x: np.ndarray) -> np.ndarray:
    """App. G's losses for rows of x (n, 2), with x2 in h and +tanh(-x2) in g2 (toy.py docs)."""
    x1, x2 = x[:, 0], x[:, 1]
    f1 = np.maximum(np.tanh(0.5 * x2), 0.0)
    f2 = np.maximum(np.tanh(-0.5 * x2), 0.0)
    g1 = np.log(np.maximum(np.abs(0.5 * (-x1 - 7) - np.tanh(-x2)), 5e-6)) + 6
    g2 = np.log(np.maximum(np.abs(0.5 * (-x1 + 3) + np.tanh(-x2) + 2), 5e-6)) + 6
    h1 = ((-x1 + 7) ** 2 + 0.1 * (-x2 - 8) ** 2) / 10 - 20
    h2 = ((-x1 - 7) ** 2 + 0.1 * (-x2 - 8) ** 2) / 10 - 20
    return np.column_stack([f1 * g1 + f2 * h1, f1 * g2 + f2 * h2])


def np_psi(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Eq. 8 for rows of v (n, 2): -1/2 ||max_i(v_i / p_i) p - v||^2."""
    d = np.max(v / p, axis=1, keepdims=True)
    return -0.5 * np.sum((d * p - v) ** 2, axis=1)


@pytest.fixture(scope="module")
def dense_front() -> tuple[np.ndarray, np.ndarray]:
    """Non-dominated (minimization) subset of a dense grid: returns (x (k, 2), L (k, 2))."""
    coarse = np.linspace(-10.0, 10.0, 401)
    band_x1 = np.linspace(-7.5, 7.5, 3001)
    band_x2 = np.linspace(-9.5, -7.5, 201)
    grids = [np.meshgrid(coarse, coarse), np.meshgrid(band_x1, band_x2)]
    x = np.concatenate([np.column_stack([a.ravel(), b.ravel()]) for a, b in grids])
    losses = np_losses(x)
    order = np.lexsort((losses[:, 1], losses[:, 0]))
    l_sorted = losses[order]
    best_l2 = np.minimum.accumulate(l_sorted[:, 1])
    keep = np.ones(len(order), dtype=bool)
    keep[1:] = l_sorted[1:, 1] < best_l2[:-1]
    return x[order][keep], l_sorted[keep]


def psi_optimum(p: tuple[float, float], front_losses: np.ndarray) -> np.ndarray:
    """The front point whose v = -L maximizes Psi(p, v), by a scan of the dense front."""
    scores = np_psi(np.asarray(p), -front_losses)
    return front_losses[int(np.argmax(scores))]


def distance_to_curve(point: np.ndarray, curve: np.ndarray) -> float:
    """Euclidean distance from a point to a polyline given by its vertices (n, 2)."""
    a, b = curve[:-1], curve[1:]
    ab = b - a
    t = np.clip(np.sum((point - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-300), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - point, axis=1)))


# ---- losses and Jacobian ----


def test_losses_match_numpy_reimplementation() -> None:
    for seed in range(5):
        rng = np.random.default_rng(seed)
        x = rng.uniform(-11.0, 11.0, size=(500, 2))
        got = pcrl_core.toy_losses(x)
        np.testing.assert_allclose(got, np_losses(x), rtol=1e-12, atol=1e-12, err_msg=f"seed {seed}")
        single = pcrl_core.toy_losses(x[3])
        np.testing.assert_allclose(single, np_losses(x[3:4])[0], rtol=1e-12, atol=1e-12, err_msg=f"seed {seed}")


def test_losses_hand_values() -> None:
    # At (7, -8) the bowls are gated by tanh(4): h1 = -20, h2 = 19.6 - 20.
    np.testing.assert_allclose(pcrl_core.toy_losses([7.0, -8.0]), np.tanh(4.0) * np.array([-20.0, -0.4]), rtol=1e-13)
    # On the axis both gates are closed.
    np.testing.assert_array_equal(pcrl_core.toy_losses([2.0, 0.0]), [0.0, 0.0])


def test_jacobian_matches_finite_differences() -> None:
    checked = 0
    for seed in range(400):
        rng = np.random.default_rng(1000 + seed)
        x = rng.uniform(-11.0, 11.0, size=2)
        s1 = 0.5 * (-x[0] - 7) - np.tanh(-x[1])
        s2 = 0.5 * (-x[0] + 3) + np.tanh(-x[1]) + 2
        if abs(x[1]) < 1e-3 or abs(s1) < 1e-2 or abs(s2) < 1e-2:
            continue
        checked += 1
        jac = pcrl_core.toy_loss_jacobian(x)
        h = 1e-6
        fd = np.empty((2, 2))
        for j in range(2):
            e = np.zeros(2)
            e[j] = h
            fd[:, j] = (pcrl_core.toy_losses(x + e) - pcrl_core.toy_losses(x - e)) / (2 * h)
        np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-6, err_msg=f"seed {seed}, x = {x}")
    assert checked > 300


def test_accepts_lists_and_torch_tensors_without_mutating() -> None:
    x = np.array([[1.0, -3.0], [-2.0, 4.0]])
    before = x.copy()
    expected = pcrl_core.toy_losses(x)
    np.testing.assert_array_equal(x, before)
    np.testing.assert_array_equal(pcrl_core.toy_losses(torch.tensor(x)), expected)
    np.testing.assert_array_equal(pcrl_core.toy_losses(x.tolist()), expected)
    np.testing.assert_array_equal(pcrl_core.toy_losses(np.asfortranarray(x)), expected)
    np.testing.assert_array_equal(
        pcrl_core.toy_loss_jacobian(torch.tensor([1.0, -3.0])), pcrl_core.toy_loss_jacobian(x[0])
    )


@pytest.mark.parametrize(
    ("func", "arg", "match"),
    [
        (pcrl_core.toy_losses, np.zeros(3), r"x: expected shape \(2,\) or \(n, 2\), got \(3,\)"),
        (pcrl_core.toy_losses, np.zeros((4, 3)), r"x: expected shape \(2,\) or \(n, 2\), got \(4, 3\)"),
        (pcrl_core.toy_losses, [np.nan, 1.0], r"x: expected finite"),
        (pcrl_core.toy_losses, [[0.0, 1.0], [np.inf, 1.0]], r"x: expected finite"),
        (pcrl_core.toy_loss_jacobian, np.zeros((2, 2)), r"x: expected shape \(2,\), got \(2, 2\)"),
        (pcrl_core.toy_loss_jacobian, [0.0, np.nan], r"x: expected finite"),
    ],
)
def test_bad_points_raise(func, arg, match) -> None:
    with pytest.raises(ValueError, match=match):
        func(arg)


# ---- the Pareto front ----


def test_core_pareto_set_lies_on_the_dense_front(dense_front) -> None:
    _, front_l = dense_front
    x, losses = pcrl_core.toy_pareto_set(201)
    assert x.shape == (201, 2) and losses.shape == (201, 2)
    np.testing.assert_allclose(losses, np_losses(x), rtol=1e-12, atol=1e-12)
    for k in range(0, 201, 10):
        assert distance_to_curve(losses[k], front_l) < 2e-3, f"row {k}: {losses[k]}"
    # The dense front spans the same range of L1.
    assert abs(front_l[:, 0].min() - losses[:, 0].min()) < 1e-2
    assert abs(front_l[:, 0].max() - losses[:, 0].max()) < 5e-2


# ---- the optimization loop ----


@pytest.mark.parametrize("p", PREFERENCES)
def test_preco_reaches_the_psi_optimal_front_point(p, dense_front) -> None:
    _, front_l = dense_front
    target = psi_optimum(p, front_l)
    # The ray of p meets the front there: L2 / L1 = p2 / p1.
    assert target[1] / target[0] == pytest.approx(p[1] / p[0], rel=2e-2)
    # Every initial point of App. G, several noise seeds, the default (App. G) settings.
    for start in pcrl_core.toy_initial_points():
        for seed in range(4):
            traj = pcrl_core.toy_optimize("preco", start, np.array(p), seed=seed)
            final = traj["losses"][-1]
            msg = f"seed {seed}, p = {p}, start = {start}, final L = {final}, target L = {target}"
            assert distance_to_curve(final, front_l) < 0.05, msg
            assert np.linalg.norm(final - target) < 0.25, msg
            assert np_psi(np.asarray(p), -final[None, :])[0] > -0.05, msg


def test_ls_does_not_follow_the_ray(dense_front) -> None:
    # LS with p = [0.9, 0.1] maximizes p.v on the front, far from the ray of p: the PreCo
    # test above could fail.
    _, front_l = dense_front
    p = (0.9, 0.1)
    target = psi_optimum(p, front_l)
    ls_best = front_l[int(np.argmin(front_l @ np.asarray(p)))]
    assert np.linalg.norm(ls_best - target) > 1.0
    traj = pcrl_core.toy_optimize("ls", [-8.5, 5.0], np.array(p), seed=0)
    assert np.linalg.norm(traj["losses"][-1] - target) > 1.0


def test_trajectory_layout() -> None:
    traj = pcrl_core.toy_optimize("mgda", [-8.5, 5.0], [0.5, 0.5], 1050, record_every=100, noise_std=0.0)
    np.testing.assert_array_equal(traj["steps"], list(range(0, 1001, 100)) + [1050])
    assert traj["steps"].dtype == np.int64
    assert traj["x"].shape == (12, 2) and traj["losses"].shape == (12, 2)
    np.testing.assert_array_equal(traj["x"][0], [-8.5, 5.0])
    np.testing.assert_allclose(traj["losses"], np_losses(traj["x"]), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("method", ["preco", "mgda", "sdmgrad", "cagrad", "ls", "epo"])
def test_deterministic_by_seed(method) -> None:
    kwargs = dict(iterations=3000, record_every=500)
    a = pcrl_core.toy_optimize(method, [9.0, 9.0], [0.4, 0.6], seed=3, **kwargs)
    b = pcrl_core.toy_optimize(method, [9.0, 9.0], [0.4, 0.6], seed=3, **kwargs)
    c = pcrl_core.toy_optimize(method, [9.0, 9.0], [0.4, 0.6], seed=4, **kwargs)
    np.testing.assert_array_equal(a["x"], b["x"], err_msg=method)
    assert not np.array_equal(a["x"], c["x"]), method
    # Without noise the seed does not matter.
    d = pcrl_core.toy_optimize(method, [9.0, 9.0], [0.4, 0.6], seed=3, noise_std=0.0, **kwargs)
    e = pcrl_core.toy_optimize(method, [9.0, 9.0], [0.4, 0.6], seed=4, noise_std=0.0, **kwargs)
    np.testing.assert_array_equal(d["x"], e["x"], err_msg=method)


def test_optimize_does_not_mutate_inputs() -> None:
    start = np.array([-8.5, 7.5])
    p = np.array([0.4, 0.6])
    start0, p0 = start.copy(), p.copy()
    pcrl_core.toy_optimize("preco", start, p, 500)
    np.testing.assert_array_equal(start, start0)
    np.testing.assert_array_equal(p, p0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(method="adam"), r"method: expected one of .*got 'adam'"),
        (dict(p=[0.5, 0.6]), r"p: "),
        (dict(p=[-0.1, 1.1]), r"p: "),
        (dict(p=[0.2, 0.3, 0.5]), r"p: expected shape \(2,\), got \(3,\)"),
        (dict(p=[np.nan, 0.5]), r"p: "),
        (dict(start=[0.0, np.inf]), r"start: expected finite"),
        (dict(start=[0.0, 1.0, 2.0]), r"start: expected shape \(2,\)"),
        (dict(iterations=0), r"iterations: expected a positive count, got 0"),
        (dict(iterations=-5), r"iterations: expected a positive count, got -5"),
        (dict(lr=0.0), r"lr: expected a positive"),
        (dict(lam=-1.0), r"lam: expected a finite number >= 0"),
        (dict(lam_start=np.nan), r"lam_start: expected a finite number >= 0"),
        (dict(c=-0.5), r"c: expected a finite number >= 0"),
        (dict(noise_std=-0.1), r"noise_std: expected a finite number >= 0"),
        (dict(record_every=0), r"record_every: expected a positive count"),
    ],
)
def test_bad_arguments_raise(kwargs, match) -> None:
    args = dict(method="preco", start=[-8.5, 5.0], p=[0.4, 0.6], iterations=100)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        pcrl_core.toy_optimize(**args)


# ---- the command ----


def test_main_writes_json_and_figure(tmp_path: Path) -> None:
    out = tmp_path / "toy"
    status = toy.main(["--out", str(out), "--iterations", "3000", "--p", "0.4,0.6", "--methods", "preco,ls", "--quiet"])
    assert status == 0
    doc = json.loads((out / "toy.json").read_text())
    assert doc["config"]["iterations"] == 3000
    assert len(doc["runs"]) == 2 * 3
    assert {r["method"] for r in doc["runs"]} == {"preco", "ls"}
    run0 = doc["runs"][0]
    np.testing.assert_allclose(run0["final_v"], -np.asarray(run0["final_losses"]))
    np.testing.assert_allclose(run0["final_losses"], np_losses(np.asarray([run0["final_x"]]))[0], rtol=1e-12)
    assert (out / "toy.png").stat().st_size > 10_000
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]


def test_main_rejects_bad_arguments(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit):
        toy.main(["--out", str(tmp_path), "--methods", "preco,adam"])
    assert "--methods" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        toy.main(["--out", str(tmp_path), "--p", "0.4"])
    with pytest.raises(SystemExit):
        toy.main(["--out", str(tmp_path), "--p", "0.7,0.7", "--iterations", "10"])
    assert "p: " in capsys.readouterr().err
    with pytest.raises(SystemExit):
        toy.main(["--out", str(tmp_path), "--iterations", "0"])
    assert not (tmp_path / "toy.json").exists()


def test_module_entry_point_runs(tmp_path: Path) -> None:
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "pcrl.toy", "--out", str(tmp_path), "--iterations", "500", "--no-plot"]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "wrote" in done.stdout
    assert (tmp_path / "toy.json").exists() and not (tmp_path / "toy.png").exists()
