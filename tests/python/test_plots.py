"""Figures: the front, rays, legends and colour keys are there, titles clear the panels, every figure is written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import pcrl_core
from pcrl import io as pio
from pcrl import plots
from pcrl.config import make_config
from pcrl.evaluate import EvalResult, compute_metrics, write_eval
from pcrl.loading import read_config
from pcrl.oracles import oracle_leaves


def synthetic_run(
    run: Path, reward_dim: int = 3, resolution: float = 0.1, select: bool = False, kind: str = "aligned"
) -> tuple[np.ndarray, np.ndarray]:
    """A run directory without training: config.json, an eval.json whose values are one perfect policy's leaves,
    and metrics.jsonl with ten round records (and selection records with ``select``)."""
    config = make_config(reward_dim=reward_dim, eval_resolution=resolution, select_every=5 if select else 0)
    run.mkdir(parents=True, exist_ok=True)
    pio.atomic_write_text(run / pio.CONFIG_FILE, config.to_json() + "\n")
    leaves = config.profile.leaves(config)
    prefs = np.asarray(pcrl_core.preference_grid(reward_dim, resolution))
    values = leaves[oracle_leaves(leaves, prefs, (kind,))[kind]]
    metrics = compute_metrics(
        prefs, values, config.profile.reference_point(config), config.profile.best_hypervolume(config)
    )
    metrics.update({"eval/episodes_per_preference": 1, "eval/stochastic": False})
    write_eval(run, EvalResult(prefs=prefs, values=values, metrics=metrics))
    lines = []
    for r in range(10):
        lines.append(
            {
                "round": r,
                "steps": 1200 * (r + 1),
                "updates": 12 * (r + 1),
                "lam": 1.0 + 0.4 * r,
                "train/entropy": 0.69 - 0.01 * r,
                "train/critic_loss": 60.0 / (r + 1),
                "train/mean_discounted_return": [3.0 + 0.1 * r + 0.2 * i for i in range(reward_dim)],
            }
        )
        if select and r % 5 == 4:
            lines.append(
                {
                    "select/round": r,
                    "select/steps": 1200 * (r + 1),
                    "select/score": 100.0 + r,
                    "select/improved": True,
                    "select/hypervolume": 100.0 + r,
                    "select/cosine_similarity": 0.8 + 0.01 * r,
                }
            )
    lines.append(dict(metrics))
    (run / pio.METRICS_FILE).write_text("".join(json.dumps(line) + "\n" for line in lines))
    if select:
        pio.atomic_write_json(
            run / pio.BEST_JSON,
            {"round": 9, "steps": 12000, "updates": 120, "metric": "hv", "score": 109.0, "metrics": metrics},
        )
    return prefs, values


@pytest.fixture
def captured(monkeypatch):
    """The figures plots saves, by file name, kept open for inspection (drawn once so that layouts are final)."""
    figures = {}

    def keep(fig, path, tight=True):
        if tight:
            fig.tight_layout()
        fig.canvas.draw()
        figures[Path(path).name] = fig

    monkeypatch.setattr(plots, "_save", keep)
    yield figures
    plots._pyplot().close("all")


def _legend_texts(fig) -> list[str]:
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return [t.get_text() for legend in legends for t in legend.get_texts()]


def test_plot_run_writes_every_figure_as_png(tmp_path):
    run = tmp_path / "run"
    synthetic_run(run, select=True)
    names = [p.name for p in plots.plot_run(run)]
    assert names == ["values_3d.png", "values_pairs.png", "controllability.png", "training.png", "selection.png"]
    for name in names:
        assert (run / "figures" / name).read_bytes()[:4] == b"\x89PNG"


def test_values_3d_has_front_rays_and_a_legend_for_every_colour(tmp_path, captured):
    run = tmp_path / "run"
    prefs, values = synthetic_run(run)
    seen = []
    plots.plot_run(run, progress=seen.append)
    assert seen == ["values_3d.png, values_pairs.png", "controllability.png", "training.png"]
    fig = captured["values_3d.png"]
    texts = _legend_texts(fig)
    # The front is the 24 non-dominated depth-6 leaves; every reached value and every ray preference is named.
    assert any(t.startswith("Pareto front (24 non-dominated leaves") for t in texts)
    assert f"reached values v(p), all {len(prefs)} test preferences" in texts
    rays = [t for t in texts if t.startswith("p = [")]
    assert rays == [
        "p = [1, 0, 0]",
        "p = [0, 1, 0]",
        "p = [0, 0, 1]",
        "p = [0.5, 0.5, 0]",
        "p = [0.5, 0, 0.5]",
        "p = [0, 0.5, 0.5]",
        "p = [0.3, 0.3, 0.4]",
    ]
    # Each ray is a dashed line from the origin along its p; its star is the value reached for that p.
    ax = fig.axes[0]
    dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    assert len(dashed) == 7
    x, y, z = dashed[0].get_data_3d()
    assert (x[0], y[0], z[0]) == (0, 0, 0) and y[1] == pytest.approx(0) and z[1] == pytest.approx(0) and x[1] > 0


def test_values_pairs_title_clears_the_panels_and_has_one_colour_key(tmp_path, captured):
    run = tmp_path / "run"
    # Six objectives: the tall 5 x 3 grid whose title issue 12 saw drawn across a panel.
    synthetic_run(run, reward_dim=6, resolution=0.5)
    plots.plot_run(run)
    fig = captured["values_pairs.png"]
    renderer = fig.canvas.get_renderer()
    title = fig._suptitle.get_window_extent(renderer)
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>" and ax.axison]
    assert len(panels) == 15  # every pair of 6 objectives
    for ax in panels:
        assert not title.overlaps(ax.get_tightbbox(renderer)), "the title is drawn across a panel"
    colourbars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(colourbars) == 1 and "weight of the vertical axis' objective" in colourbars[0].get_xlabel()
    assert len(_legend_texts(fig)) == 4
    # Each panel draws the rays of its own edge preferences: 1 / 0.5 + 1 = 3 per pair.
    for ax in panels:
        solid = [line for line in ax.get_lines() if line.get_linestyle() == "-"]
        assert len(solid) == 3


def test_face_preferences_and_ray_choice():
    prefs = np.asarray(pcrl_core.preference_grid(6, 0.1))
    face = plots._face_preferences(prefs, (1, 4))
    assert len(face) == 11 and np.allclose(prefs[face][:, [1, 4]].sum(1), 1.0)
    chosen = plots._ray_preferences_3d(prefs)
    assert len(chosen) == 7 and np.all(prefs[chosen][:, 3:] == 0)
    # A coarse grid has fewer distinct nearest points: no preference is drawn twice.
    coarse = np.asarray(pcrl_core.preference_grid(3, 1.0))
    assert sorted(plots._ray_preferences_3d(coarse)) == [0, 1, 2]


def test_pareto_front_is_the_leaves_for_fruit_tree_and_the_best_found_elsewhere():
    config = make_config(reward_dim=3)
    values = np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [3.0, 0.0, 0.0]])
    front, label = plots.pareto_front(config, values)
    leaves = config.profile.leaves(config)
    assert len(front) == len(pcrl_core.non_dominated(np.ascontiguousarray(leaves))) == 24
    assert "leaves" in label

    # Without leaves: the non-dominated reached values.
    class NoLeaves:
        pass

    other = type("Config", (), {"profile": NoLeaves()})()
    front, label = plots.pareto_front(other, values)
    np.testing.assert_array_equal(front, values[[1, 2]])
    assert label.startswith("best front found (2 ")


def test_controllability_is_a_simplex_map_for_three_objectives_and_a_histogram_otherwise(tmp_path, captured):
    for m, resolution in ((3, 0.1), (5, 0.25)):
        run = tmp_path / f"run{m}"
        prefs, values = synthetic_run(run, reward_dim=m, resolution=resolution, kind="ls")
        config = read_config(run)
        reference, label = plots._aligned_cosines(config, prefs, {"eval/stochastic": False})
        plots.plot_controllability(prefs, values, config.profile.objective_names(m), run, "t", reference, label)
        fig = captured["controllability.png"]
        cos = plots.cosines(prefs, values)
        if m == 3:
            ax = fig.axes[0]
            mesh = [c for c in ax.collections if c.__class__.__name__ == "TriMesh"]
            assert len(mesh) == 1
            np.testing.assert_allclose(mesh[0].get_array(), cos)
            assert any(ax.get_label() == "<colorbar>" for ax in fig.axes)
            assert {t.get_text() for t in ax.texts} == {
                "all weight on Protein",
                "all weight on Carbs",
                "all weight on Fats",
            }
        else:
            ax = fig.axes[0]
            counts = [p.get_height() for p in ax.patches if p.get_fill()]
            assert sum(counts) == len(prefs)
            texts = _legend_texts(fig)
            assert f"this agent (mean {cos.mean():.3f})" in texts
            assert any(t.startswith("perfectly aligned policy") for t in texts)


def test_training_curves_show_selection_entropy_lambda_returns(tmp_path, captured):
    run = tmp_path / "run"
    synthetic_run(run, select=True)
    final = json.loads((run / "eval.json").read_text())
    plots.plot_training(
        pio.read_metrics(run),
        ["Protein", "Carbs", "Fats"],
        run,
        "t",
        final=final,
        best_hv=final["eval/best_hypervolume"],
    )
    fig = captured["training.png"]
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[:6] == [
        "hypervolume (test grid)",
        "cosine similarity (test grid)",
        "policy entropy",
        "lambda (weight of the similarity term)",
        "training returns per objective",
        "critic loss",
    ]
    hv = fig.axes[0].get_lines()[0]
    np.testing.assert_array_equal(hv.get_xdata(), [6000, 12000])
    np.testing.assert_array_equal(hv.get_ydata(), [104.0, 109.0])
    lam = fig.axes[3].get_lines()[0]
    np.testing.assert_allclose(lam.get_ydata(), 1.0 + 0.4 * np.arange(10))
    assert [line.get_label() for line in fig.axes[4].get_lines()] == ["Protein", "Carbs", "Fats"]
