"""Figures of a run: the value set in objective space (Fig. 4) and tip heatmaps (Fig. 6).

``plot_run(run_dir)`` reads ``eval.json`` (written by ``pcrl eval`` / ``pcrl train``) and
draws, with matplotlib's non-interactive Agg backend:

- ``values_3d.png``: the values v(p) of the first three objectives in 3-D, coloured by
  the preference, with the rays of a few test preferences (Fig. 4a);
- ``values_pairs.png``: every pair of objectives in 2-D (Fig. 4b-d for three objectives);
- runs trained with ``--select-every`` only, ``selection.png``: the test-grid HV and CS of
  every selection evaluation against env steps, the kept (best) agent marked;
- envs whose profile has position heatmaps (MO-Reacher), ``tip_heatmaps.png``: the density
  of the position the profile reads from the observation (the fingertip) over 10 episodes for
  the profile's preferences (Fig. 6b), with its landmarks (the targets) marked.

Objective names, heatmap preferences and positions come from the env profile
(``pcrl.envs.profiles``).
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from pcrl import io as pio

def _pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def objective_names(env: str, m: int) -> list[str]:
    """Axis labels of the objectives (the env profile's names)."""
    from pcrl.envs.profiles import get_profile

    return get_profile(env).objective_names(m)


def reacher_tip_xy(obs: np.ndarray) -> np.ndarray:
    """Fingertip xy (n, 2) from MO-Reacher observations (n, 6) (the mo-reacher profile's position_xy)."""
    from pcrl.envs.profiles import get_profile

    return get_profile("mo-reacher").position_xy(obs)


def plot_values(prefs: np.ndarray, values: np.ndarray, names: list[str], out_dir: Path, title: str) -> list[Path]:
    """The 3-D view (first three objectives) and the pairwise 2-D views of a value set."""
    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    m = values.shape[1]
    colour = prefs[:, :3] / np.maximum(prefs[:, :3].sum(1, keepdims=True), 1e-12) if m >= 3 else None
    written: list[Path] = []
    # 3-D scatter with a few preference rays (Fig. 4a).
    if m >= 3:
        fig = plt.figure(figsize=(6, 5))
        ax = fig.add_subplot(projection="3d")
        ax.scatter(values[:, 0], values[:, 1], values[:, 2], c=colour, s=18, depthshade=False)
        reach = float(np.max(np.abs(values[:, :3]))) or 1.0
        corner = np.eye(3)
        for ray in list(corner) + [np.full(3, 1 / 3)]:
            end = ray / np.linalg.norm(ray) * reach
            ax.plot([0, end[0]], [0, end[1]], [0, end[2]], color="grey", lw=0.8, ls="--")
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.set_zlabel(names[2])
        ax.set_title(title)
        path = out_dir / "values_3d.png"
        _save(fig, path)
        written.append(path)
    # Every pair of objectives in 2-D (Fig. 4b-d).
    pairs = list(itertools.combinations(range(m), 2))
    cols = min(3, len(pairs))
    rows = int(np.ceil(len(pairs) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3.6 * rows), squeeze=False)
    for ax, (i, j) in zip(axes.flat, pairs):
        ax.scatter(values[:, i], values[:, j], c=colour, s=14)
        ax.set_xlabel(names[i])
        ax.set_ylabel(names[j])
    for ax in list(axes.flat)[len(pairs):]:
        ax.axis("off")
    fig.suptitle(title)
    path = out_dir / "values_pairs.png"
    _save(fig, path)
    written.append(path)
    return written


def plot_tip_heatmaps(agent: Any, config: Any, out_dir: Path, episodes: int = 10) -> Path:
    """Fig. 6b: density of the profile's position over ``episodes`` episodes for each heatmap preference."""
    from pcrl.seeding import PLOT_KEY, derive_seed

    plt = _pyplot()
    profile = config.profile
    prefs = np.asarray(profile.heatmap_prefs, dtype=np.float64)
    prefs = prefs / prefs.sum(1, keepdims=True)
    extent = profile.heatmap_extent
    fig, axes = plt.subplots(1, len(prefs), figsize=(4 * len(prefs), 4), squeeze=False)
    for ax, p in zip(axes.flat, prefs):
        envs = profile.make_vec(config, episodes, derive_seed(config.seed, PLOT_KEY, 6))
        obs, _ = envs.reset()
        tips = []
        alive = np.ones(episodes, dtype=bool)
        # Every env runs one episode; the position of every visited state is recorded.
        while alive.any():
            tips.append(profile.position_xy(obs)[alive])
            actions = agent.act(np.asarray(obs, dtype=np.float64), p)
            obs, _, term, trunc, _ = envs.step(actions)
            alive &= ~(np.asarray(term, dtype=bool) | np.asarray(trunc, dtype=bool))
        envs.close()
        xy = np.concatenate(tips)
        ax.hist2d(xy[:, 0], xy[:, 1], bins=40, range=[[-extent, extent], [-extent, extent]], cmap="jet")
        for tx, ty in profile.landmarks:
            ax.plot(tx, ty, marker="o", color="white", markeredgecolor="black")
        ax.set_aspect("equal")
        ax.set_title("p = [" + ", ".join(f"{x:.2f}" for x in p) + "]")
    fig.suptitle(f"fingertip coverage: {config.default_run_name()}")
    path = out_dir / "tip_heatmaps.png"
    _save(fig, path)
    return path


def plot_selection(records: list[dict[str, Any]], best_round: int | None, out_dir: Path, title: str) -> Path:
    """HV and CS of the selection evaluations (``select/...`` records) against env steps."""
    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    steps = np.array([r["select/steps"] for r in records], dtype=np.float64)
    chosen = [i for i, r in enumerate(records) if r["select/round"] == best_round]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, key, label in ((axes[0], "select/hypervolume", "hypervolume"),
                           (axes[1], "select/cosine_similarity", "cosine similarity")):
        y = np.array([r[key] for r in records], dtype=np.float64)
        ax.plot(steps, y, marker="o", markersize=3)
        if chosen:
            ax.plot(steps[chosen], y[chosen], marker="*", markersize=12, linestyle="none", color="C3",
                    label=f"kept (round {best_round})")
            ax.legend(loc="lower right")
        ax.set_xlabel("env steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    path = out_dir / "selection.png"
    _save(fig, path)
    return path


def _save(fig: Any, path: Path) -> None:
    """Saves a figure atomically as PNG and closes it."""
    import io

    buffer = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buffer, format="png", dpi=110)
    _pyplot().close(fig)
    pio.atomic_write_bytes(path, buffer.getvalue())


def plot_run(run_dir: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """Draws every figure of a run (evaluating it first when eval.json is missing)."""
    from pcrl.loading import load, read_config

    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir else run_dir / pio.FIGURES_DIR
    config = read_config(run_dir)
    eval_path = run_dir / pio.EVAL_JSON
    if not eval_path.exists():
        from pcrl.evaluate import evaluate_agent, write_eval

        write_eval(run_dir, evaluate_agent(load(run_dir), config))
    payload = pio.read_json(eval_path)
    prefs, values = np.asarray(payload["prefs"]), np.asarray(payload["values"])
    title = (f"{config.default_run_name()}: HV {payload['eval/hypervolume']:.4g}, "
             f"CS {payload['eval/cosine_similarity']:.3f}")
    written = plot_values(prefs, values, config.profile.objective_names(config.reward_dim), out, title)
    records = [r for r in pio.read_metrics(run_dir) if "select/round" in r]
    if records:
        best_path = run_dir / pio.BEST_JSON
        best_round = pio.read_json(best_path)["round"] if best_path.exists() else None
        written.append(plot_selection(records, best_round, out,
                                      f"{config.default_run_name()}: selection by {config.select_metric}"))
    if config.profile.heatmap_prefs:
        written.append(plot_tip_heatmaps(load(run_dir), config, out))
    return written


__all__ = ["objective_names", "reacher_tip_xy", "plot_values", "plot_selection", "plot_tip_heatmaps", "plot_run"]
