"""Figures of a run: reached values against the Pareto front, controllability, training curves, heatmaps.

``plot_run(run_dir)`` reads ``eval.json`` (written by ``pcrl eval`` / ``pcrl train``) and
``metrics.jsonl`` and draws, with matplotlib's non-interactive Agg backend, into ``RUN/figures``:

- ``values_3d.png`` (3 or more objectives): the reached values v(p) of the first three
  objectives against the Pareto front (Fruit-Tree: its non-dominated leaves; other envs: the
  non-dominated reached values, the best front found), with the rays of up to seven test
  preferences that weight only those three objectives and where the agent landed for each
  (Fig. 4a);
- ``values_pairs.png``: every pair of objectives in 2-D (Fig. 4b-d), each with the front, all
  reached values, and the rays of the test preferences that weight only that pair, coloured by
  the weight on the vertical axis' objective (one colour key), with the value reached for each;
- ``controllability.png``: for each test preference the cosine between p and the value reached
  for it; a heat map over the preference simplex for 3 objectives, a histogram otherwise (with
  the perfectly aligned policy's histogram for a greedy Fruit-Tree evaluation);
- ``training.png``: HV and CS of the selection evaluations (runs trained with ``--select-every``;
  otherwise the final evaluation only), the policy entropy, lambda, the mean training returns per
  objective and the critic loss, against env steps;
- runs trained with ``--select-every`` only, ``selection.png``: the test-grid HV and CS of every
  selection evaluation against env steps, the kept (best) agent marked;
- envs whose profile has position heatmaps (MO-Reacher), ``tip_heatmaps.png``: the density
  of the position the profile reads from the observation (the fingertip) over 10 episodes for
  the profile's preferences (Fig. 6b), with its landmarks (the targets) marked.

Objective names, heatmap preferences and positions come from the env profile
(``pcrl.envs.profiles``).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import pcrl_core
from pcrl import io as pio

#: Colour of the Pareto front's markers and of all reached values.
FRONT_COLOUR = "0.35"
VALUES_COLOUR = "tab:blue"

#: Preferences over the first three objectives whose rays the 3-D view draws (nearest grid points).
RAY_TARGETS_3D = (
    (1.0, 0.0, 0.0),
    (0.0, 1.0, 0.0),
    (0.0, 0.0, 1.0),
    (0.5, 0.5, 0.0),
    (0.5, 0.0, 0.5),
    (0.0, 0.5, 0.5),
    (0.3, 0.3, 0.4),
)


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


def pareto_front(config: Any, values: np.ndarray) -> tuple[np.ndarray, str]:
    """The front the figures draw and its legend label.

    Fruit-Tree: its non-dominated leaves (the true front, first k nutrients, the evaluation's
    discount). Other envs: the non-dominated subset of the reached values (the best front found).
    """
    profile = config.profile
    if hasattr(profile, "leaves"):
        leaves = np.ascontiguousarray(profile.leaves(config))
        front = leaves[np.asarray(pcrl_core.non_dominated(leaves))]
        return front, f"Pareto front ({len(front)} non-dominated leaves)"
    values = np.ascontiguousarray(values, dtype=np.float64)
    front = values[np.asarray(pcrl_core.non_dominated(values))]
    return front, f"best front found ({len(front)} non-dominated reached values)"


def cosines(prefs: np.ndarray, values: np.ndarray) -> np.ndarray:
    """cos(p, v(p)) per test preference, as pcrl_core.cosine_similarity (0 for a zero value)."""
    return np.array([pcrl_core.cosine_similarity(p, v) for p, v in zip(prefs, values)])


def _short_pref(p: np.ndarray, shown: int) -> str:
    """A preference as ``[0.5, 0.5, 0]`` (only its first ``shown`` entries, the rest being zero)."""
    text = ", ".join(f"{x:.2g}" for x in p[:shown])
    return f"p = [{text}{', 0…' if len(p) > shown else ''}]"


def _ray_end(p: np.ndarray, length: float) -> np.ndarray:
    """The end of the ray along p (unit direction times ``length``)."""
    norm = float(np.linalg.norm(p))
    return p / norm * length if norm > 0 else p


def _face_preferences(prefs: np.ndarray, axes: tuple[int, ...]) -> np.ndarray:
    """Indices of the test preferences whose weight lies on ``axes`` only."""
    others = [i for i in range(prefs.shape[1]) if i not in axes]
    mask = np.all(prefs[:, others] == 0.0, axis=1) if others else np.ones(len(prefs), dtype=bool)
    return np.flatnonzero(mask)


def _ray_preferences_3d(prefs: np.ndarray) -> list[int]:
    """Up to seven test preferences on the first three objectives, nearest to ``RAY_TARGETS_3D``."""
    face = _face_preferences(prefs, (0, 1, 2))
    chosen: list[int] = []
    for target in RAY_TARGETS_3D:
        distance = np.linalg.norm(prefs[face, :3] - np.asarray(target), axis=1)
        index = int(face[int(np.argmin(distance))])
        if index not in chosen:
            chosen.append(index)
    return chosen


def plot_values(
    prefs: np.ndarray,
    values: np.ndarray,
    names: list[str],
    out_dir: Path,
    title: str,
    front: np.ndarray | None = None,
    front_label: str = "Pareto front",
) -> list[Path]:
    """The 3-D view (first three objectives) and the pairwise 2-D views of a value set.

    ``front`` (n, m) is drawn as hollow markers (default: the non-dominated subset of ``values``).
    """
    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    prefs = np.asarray(prefs, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if front is None:
        front = values[np.asarray(pcrl_core.non_dominated(np.ascontiguousarray(values)))]
        front_label = f"best front found ({len(front)} non-dominated reached values)"
    m = values.shape[1]
    k = len(values)
    written: list[Path] = []
    # 3-D view: front, all values, and a few preferences' rays with where the agent landed (Fig. 4a).
    if m >= 3:
        fig = plt.figure(figsize=(10.5, 6.4))
        ax = fig.add_axes((0.0, 0.0, 0.64, 0.9), projection="3d")
        # Draw in the order given (front, values, rays, stars), not sorted by depth.
        ax.computed_zorder = False
        ax.scatter(
            front[:, 0],
            front[:, 1],
            front[:, 2],
            s=34,
            facecolors="none",
            edgecolors=FRONT_COLOUR,
            linewidths=0.9,
            depthshade=False,
            label=front_label,
            zorder=1,
        )
        ax.scatter(
            values[:, 0],
            values[:, 1],
            values[:, 2],
            s=10,
            color=VALUES_COLOUR,
            alpha=0.5,
            depthshade=False,
            label=f"reached values v(p), all {k} test preferences",
            zorder=2,
        )
        reach = float(np.max(np.linalg.norm(np.concatenate([front[:, :3], values[:, :3]]), axis=1))) or 1.0
        colours = plt.get_cmap("tab10")
        for n, index in enumerate(_ray_preferences_3d(prefs)):
            p, v = prefs[index], values[index]
            end = _ray_end(p[:3], reach)
            colour = colours(n + 1)
            ax.plot([0, end[0]], [0, end[1]], [0, end[2]], color=colour, lw=1.2, ls="--", zorder=3)
            ax.scatter(
                [v[0]],
                [v[1]],
                [v[2]],
                s=130,
                marker="*",
                color=colour,
                edgecolors="black",
                linewidths=0.6,
                depthshade=False,
                label=_short_pref(p, 3),
                zorder=4,
            )
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.set_zlabel(names[2])
        shown = "" if m == 3 else f" (the first 3 of {m} objectives)"
        fig.text(0.32, 0.9, f"reached values against the front{shown}", ha="center", fontsize=9)
        fig.legend(
            *ax.get_legend_handles_labels(),
            loc="center left",
            bbox_to_anchor=(0.64, 0.5),
            fontsize=8,
            frameon=False,
            title="stars: the value reached for a test preference p,\ndashed: the ray along that p (same colour)",
            title_fontsize=8,
        )
        fig.suptitle(title)
        path = out_dir / "values_3d.png"
        _save(fig, path, tight=False)
        written.append(path)
    # Every pair of objectives in 2-D (Fig. 4b-d), the pair's own preference rays coloured by weight.
    pairs = list(itertools.combinations(range(m), 2))
    cols = min(3, len(pairs))
    rows = int(np.ceil(len(pairs) / cols))
    # At least 9 inches wide, so that the colour key and the legend fit under a single panel (m = 2).
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(max(4.3 * cols, 9.0), 3.9 * rows + 0.9 + (cols == 1) * 1.5),
        squeeze=False,
        layout="constrained",
    )
    cmap = plt.get_cmap("plasma")
    for ax, (i, j) in zip(axes.flat, pairs):
        ax.scatter(front[:, i], front[:, j], s=30, facecolors="none", edgecolors=FRONT_COLOUR, linewidths=0.9)
        ax.scatter(values[:, i], values[:, j], s=8, color=VALUES_COLOUR, alpha=0.35)
        reach = float(np.max(np.hypot(np.r_[front[:, i], values[:, i]], np.r_[front[:, j], values[:, j]]))) or 1.0
        for index in _face_preferences(prefs, (i, j)):
            p, v = prefs[index], values[index]
            share = p[j] / max(p[i] + p[j], 1e-12)
            end = _ray_end(np.array([p[i], p[j]]), reach)
            ax.plot([0, end[0]], [0, end[1]], color=cmap(share), lw=0.8, alpha=0.8)
            ax.scatter([v[i]], [v[j]], s=46, color=cmap(share), edgecolors="black", linewidths=0.6, zorder=3)
        ax.set_xlabel(names[i])
        ax.set_ylabel(names[j])
        ax.grid(alpha=0.25)
    for ax in list(axes.flat)[len(pairs) :]:
        ax.axis("off")
    # One legend and one colour key for every panel.
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], ls="none", marker="o", mfc="none", mec=FRONT_COLOUR, label=front_label),
        Line2D(
            [],
            [],
            ls="none",
            marker="o",
            color=VALUES_COLOUR,
            alpha=0.5,
            ms=4,
            label=f"reached values v(p), all {k} test preferences",
        ),
        Line2D([], [], color=cmap(0.5), label="ray along a test preference that weights only this pair"),
        Line2D(
            [], [], ls="none", marker="o", color=cmap(0.5), mec="black", label="the value reached for that preference"
        ),
    ]
    mappable = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0.0, 1.0))
    bar = fig.colorbar(mappable, ax=axes, location="bottom", shrink=0.5, aspect=40, pad=0.01)
    bar.set_label("colour: weight of the vertical axis' objective, $p_y / (p_x + p_y)$, of a ray and its value")
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=8, frameon=False)
    fig.suptitle(title)
    path = out_dir / "values_pairs.png"
    _save(fig, path, tight=False)
    written.append(path)
    return written


def _simplex_xy(prefs: np.ndarray) -> np.ndarray:
    """2-D positions of 3-objective preferences in an equilateral triangle (corner i = objective i)."""
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, np.sqrt(3.0) / 2.0]])
    return prefs @ corners


def plot_controllability(
    prefs: np.ndarray,
    values: np.ndarray,
    names: list[str],
    out_dir: Path,
    title: str,
    reference: np.ndarray | None = None,
    reference_label: str = "",
) -> Path:
    """Per test preference the cosine between p and the value reached: simplex heat map (m = 3) or histogram.

    ``reference`` (K,) are another policy's cosines on the same preferences, drawn as an outline
    in the histogram (e.g. the perfectly aligned policy's).
    """
    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    prefs = np.asarray(prefs, dtype=np.float64)
    cos = cosines(prefs, np.asarray(values, dtype=np.float64))
    m = prefs.shape[1]
    low = 0.0 if cos.min() >= 0.0 else -1.0
    if m == 3:
        import matplotlib.tri as mtri

        # Heat map over the simplex: colour = cos(p, v(p)), interpolated between the grid points.
        fig, ax = plt.subplots(figsize=(6.4, 5.6), layout="constrained")
        xy = _simplex_xy(prefs)
        tri = mtri.Triangulation(xy[:, 0], xy[:, 1])
        mesh = ax.tripcolor(tri, cos, shading="gouraud", cmap="viridis", vmin=low, vmax=1.0)
        ax.scatter(xy[:, 0], xy[:, 1], s=6, color="white", edgecolors="black", linewidths=0.3)
        ax.plot([0, 1, 0.5, 0], [0, 0, np.sqrt(3) / 2, 0], color="black", lw=0.8)
        for (x, y), name, (dx, dy, ha) in zip(
            _simplex_xy(np.eye(3)), names, ((-0.02, -0.05, "left"), (0.02, -0.05, "right"), (0, 0.03, "center"))
        ):
            ax.text(x + dx, y + dy, f"all weight on {name}", ha=ha, va="center", fontsize=9)
        ax.set_aspect("equal")
        ax.axis("off")
        bar = fig.colorbar(mesh, ax=ax, shrink=0.8)
        bar.set_label("cos(p, v(p)) (1: the value lies on the ray along p)")
        ax.set_title(
            f"controllability over the preference simplex\n(dots: the {len(prefs)} test preferences; "
            f"mean {cos.mean():.3f})",
            fontsize=9,
        )
    else:
        # Histogram of the cosines (and the reference policy's as an outline).
        fig, ax = plt.subplots(figsize=(7.0, 4.2), layout="constrained")
        bins = np.linspace(low, 1.0, 41)
        ax.hist(cos, bins=bins, color=VALUES_COLOUR, alpha=0.75, label=f"this agent (mean {cos.mean():.3f})")
        if reference is not None:
            ax.hist(
                reference,
                bins=bins,
                histtype="step",
                color="black",
                lw=1.2,
                label=f"{reference_label} (mean {np.mean(reference):.3f})",
            )
        ax.axvline(cos.mean(), color=VALUES_COLOUR, ls="--", lw=1)
        ax.set_xlabel("cos(p, v(p)) per test preference (1: the value lies on the ray along p)")
        ax.set_ylabel(f"test preferences (of {len(prefs)})")
        ax.legend(loc="upper left", fontsize=8)
        ax.grid(alpha=0.25)
        ax.set_title(
            f"controllability: how closely each of the {len(prefs)} test preferences steers the value", fontsize=9
        )
    fig.suptitle(title)
    path = out_dir / "controllability.png"
    _save(fig, path, tight=False)
    return path


#: Training curves: (record key, panel title, y label); a key that no record has gets no panel.
TRAIN_CURVES = (
    ("train/entropy", "policy entropy", "mean entropy of the visited states"),
    ("lam", "lambda (weight of the similarity term)", "lambda"),
    ("returns", "training returns per objective", "mean return of the round's episodes"),
    ("train/critic_loss", "critic loss", "loss (log scale)"),
)


def plot_training(
    records: list[dict[str, Any]],
    names: list[str],
    out_dir: Path,
    title: str,
    final: dict[str, Any] | None = None,
    best_hv: float | None = None,
) -> Path:
    """HV / CS of the selection evaluations (or the final one), entropy, lambda, returns, critic loss vs env steps.

    ``records`` are metrics.jsonl's records; ``final`` the final evaluation's metrics.
    """
    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    rounds = [r for r in records if "round" in r and "steps" in r]
    selections = [r for r in records if "select/steps" in r]
    return_key = next(
        (key for key in ("train/mean_discounted_return", "train/mean_return") if any(key in r for r in rounds)), None
    )
    curves = [c for c in TRAIN_CURVES if (c[0] == "returns" and return_key) or any(c[0] in r for r in rounds)]
    panels = 2 + len(curves)
    cols = 3
    rows = int(np.ceil(panels / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 3.3 * rows), squeeze=False, layout="constrained")
    flat = list(axes.flat)
    last_step = float(rounds[-1]["steps"]) if rounds else 0.0
    # HV and CS on the test grid: the selection evaluations, the final one, the best reachable HV.
    for ax, key, label in (
        (flat[0], "hypervolume", "hypervolume (test grid)"),
        (flat[1], "cosine_similarity", "cosine similarity (test grid)"),
    ):
        top = 1.0 if key == "cosine_similarity" else 0.0
        if selections:
            steps = [r["select/steps"] for r in selections]
            y = [r[f"select/{key}"] for r in selections]
            ax.plot(steps, y, marker="o", ms=3, label="selection evaluations")
            top = max(top, max(y))
        if final is not None and f"eval/{key}" in final:
            ax.plot(
                [last_step], [final[f"eval/{key}"]], marker="*", ms=13, ls="none", color="C3", label="final evaluation"
            )
            top = max(top, final[f"eval/{key}"])
        if key == "hypervolume" and best_hv:
            ax.axhline(best_hv, color="black", ls=":", lw=1, label="best reachable")
            top = max(top, best_hv)
        if not selections:
            ax.text(
                0.04,
                0.45,
                "measured at the end only\n(pcrl train --select-every N for a curve)",
                transform=ax.transAxes,
                ha="left",
                va="center",
                fontsize=8,
                color="0.4",
            )
        # From zero, so that a gap to the best reads as its true size (HV and CS are non-negative here).
        if top > 0 and ax.get_ylim()[0] >= 0:
            ax.set_ylim(0.0, 1.12 * top)
        ax.set_xlim(0.0, 1.03 * max(last_step, 1.0))
        ax.set_title(label, fontsize=10)
        ax.legend(loc="lower right", fontsize=7)
    # The training records' curves; the returns as a moving mean (they vary with each round's preferences).
    steps = np.array([r["steps"] for r in rounds], dtype=np.float64)
    window = max(1, len(rounds) // 20)
    for ax, (key, label, ylabel) in zip(flat[2:], curves):
        if key == "returns":
            series = np.array([r.get(return_key, [np.nan] * len(names)) for r in rounds], dtype=np.float64)
            kernel = np.ones(window) / window
            for i in range(series.shape[1]):
                smooth = np.convolve(series[:, i], kernel, mode="valid")
                ax.plot(steps[window - 1 :], smooth, lw=1.2, label=names[i] if i < len(names) else f"objective {i + 1}")
            ax.legend(loc="best", fontsize=7, ncols=2)
            label += f" (mean of {window} rounds)" if window > 1 else ""
        else:
            y = np.array([r.get(key, np.nan) for r in rounds], dtype=np.float64)
            ax.plot(steps, y, lw=1.2)
            if key == "train/critic_loss" and np.nanmin(y) > 0:
                ax.set_yscale("log")
        ax.set_title(label, fontsize=10)
        ax.set_ylabel(ylabel, fontsize=8)
    from matplotlib.ticker import EngFormatter

    for ax in flat[:panels]:
        ax.set_xlabel("env steps", fontsize=8)
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))
        ax.grid(alpha=0.25)
    for ax in flat[panels:]:
        ax.axis("off")
    fig.suptitle(title)
    path = out_dir / "training.png"
    _save(fig, path, tight=False)
    return path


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
    for ax, key, label in (
        (axes[0], "select/hypervolume", "hypervolume"),
        (axes[1], "select/cosine_similarity", "cosine similarity"),
    ):
        y = np.array([r[key] for r in records], dtype=np.float64)
        ax.plot(steps, y, marker="o", markersize=3)
        if chosen:
            ax.plot(
                steps[chosen],
                y[chosen],
                marker="*",
                markersize=12,
                linestyle="none",
                color="C3",
                label=f"kept (round {best_round})",
            )
            ax.legend(loc="lower right")
        ax.set_xlabel("env steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    path = out_dir / "selection.png"
    _save(fig, path)
    return path


def figure_bytes(fig: Any, fmt: str = "png") -> bytes:
    """A figure rendered to bytes (PNG or SVG) and closed."""
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=110)
    _pyplot().close(fig)
    return buffer.getvalue()


def _save(fig: Any, path: Path, tight: bool = True) -> None:
    """Saves a figure atomically as PNG and closes it (``tight``: tight_layout first)."""
    if tight:
        fig.tight_layout()
    pio.atomic_write_bytes(path, figure_bytes(fig))


def plot_run(
    run_dir: str | Path, out_dir: str | Path | None = None, *, progress: Callable[[str], None] | None = None
) -> list[Path]:
    """Draws every figure of a run (evaluating it first when eval.json is missing).

    ``progress`` is called with each figure's file name before it is drawn.
    """
    from pcrl.loading import load, read_config

    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir else run_dir / pio.FIGURES_DIR
    step = progress or (lambda name: None)
    config = read_config(run_dir)
    eval_path = run_dir / pio.EVAL_JSON
    if not eval_path.exists():
        from pcrl.evaluate import evaluate_agent, write_eval

        step(pio.EVAL_JSON)
        write_eval(run_dir, evaluate_agent(load(run_dir), config))
    payload = pio.read_json(eval_path)
    prefs, values = np.asarray(payload["prefs"]), np.asarray(payload["values"])
    name = config.default_run_name()
    title = f"{name}: HV {payload['eval/hypervolume']:.4g}, CS {payload['eval/cosine_similarity']:.3f}"
    names = config.profile.objective_names(config.reward_dim)
    front, front_label = pareto_front(config, values)
    step("values_3d.png, values_pairs.png" if values.shape[1] >= 3 else "values_pairs.png")
    written = plot_values(prefs, values, names, out, title, front=front, front_label=front_label)
    # The perfectly aligned policy's cosines are the reference of a greedy Fruit-Tree evaluation.
    reference, reference_label = _aligned_cosines(config, prefs, payload)
    step("controllability.png")
    written.append(plot_controllability(prefs, values, names, out, title, reference, reference_label))
    records = pio.read_metrics(run_dir)
    step("training.png")
    written.append(
        plot_training(
            records, names, out, f"{name}: training", final=payload, best_hv=payload.get("eval/best_hypervolume")
        )
    )
    selections = [r for r in records if "select/round" in r]
    if selections:
        best_path = run_dir / pio.BEST_JSON
        best_round = pio.read_json(best_path)["round"] if best_path.exists() else None
        step("selection.png")
        written.append(plot_selection(selections, best_round, out, f"{name}: selection by {config.select_metric}"))
    if config.profile.heatmap_prefs:
        step("tip_heatmaps.png")
        written.append(plot_tip_heatmaps(load(run_dir), config, out))
    return written


def _aligned_cosines(config: Any, prefs: np.ndarray, payload: dict[str, Any]) -> tuple[np.ndarray | None, str]:
    """The perfectly aligned policy's cos(p, v(p)) on the grid (greedy Fruit-Tree evaluations), else None."""
    if not hasattr(config.profile, "leaves") or payload.get("eval/stochastic"):
        return None, ""
    from pcrl.oracles import oracle_leaves

    leaves = np.asarray(config.profile.leaves(config))
    chosen = leaves[oracle_leaves(leaves, prefs, ("aligned",))["aligned"]]
    return cosines(prefs, chosen), "perfectly aligned policy, a ceiling"


__all__ = [
    "objective_names",
    "reacher_tip_xy",
    "pareto_front",
    "cosines",
    "plot_values",
    "plot_controllability",
    "plot_training",
    "plot_selection",
    "plot_tip_heatmaps",
    "figure_bytes",
    "plot_run",
]
