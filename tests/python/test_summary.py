"""The human summary of pcrl train / pcrl eval: the numbers, what they mean, the ceilings, the paper; progress lines."""

from __future__ import annotations

import re

import numpy as np
import pytest

import pcrl_core
from pcrl import cli, summary
from pcrl.config import build_config, make_config
from pcrl.evaluate import compute_metrics
from pcrl.oracles import fruit_tree_ceilings, oracle_leaves
from pcrl.paper import paper_result
from pcrl.run import train

TINY = [
    "--reward-dim",
    "3",
    "--num-preference-samples",
    "2",
    "--episodes-per-preference",
    "1",
    "--num-envs",
    "2",
    "--timesteps-per-update",
    "4",
    "--hidden-units",
    "8",
    "--eval-resolution",
    "0.5",
]


def _metrics(config, kind: str = "ls") -> dict:
    """The eval/... metrics of one perfect greedy policy on the run's grid."""
    leaves = config.profile.leaves(config)
    prefs = np.asarray(pcrl_core.preference_grid(config.reward_dim, config.eval_resolution))
    values = leaves[oracle_leaves(leaves, prefs, (kind,))[kind]]
    metrics = compute_metrics(
        prefs, values, config.profile.reference_point(config), config.profile.best_hypervolume(config)
    )
    metrics.update({"eval/episodes_per_preference": 1, "eval/stochastic": False})
    return metrics


def test_fruit_tree_summary_states_values_meanings_ceilings_and_the_paper():
    config = make_config(reward_dim=3, method="preco")
    metrics = _metrics(config, "ls")
    text = summary.summary_text(config, metrics)
    tops = fruit_tree_ceilings(3, 6, 1.0, 0.1)
    # The values, each with its eval.json key.
    assert (
        f"HV  {metrics['eval/hypervolume']:.6g} = {100 * metrics['eval/hv_fraction']:.1f} % of the best "
        f"reachable {metrics['eval/best_hypervolume']:.6g} [eval/hypervolume, eval/hv_fraction]" in text
    )
    assert f"CS  {metrics['eval/cosine_similarity']:.3f} [eval/cosine_similarity]" in text
    assert (
        f"distinct values  {metrics['eval/distinct_values']} of 66 test preferences [eval/distinct_values]; "
        "the Pareto front has 24 leaves" in text
    )
    # What each means: the reference point, what is good.
    assert "measured from the origin; higher is better" in " ".join(text.split())
    assert "1 means every value lies on its preference's ray" in " ".join(text.split())
    assert "an agent that ignores p reaches 1" in " ".join(text.split())
    # The ceilings of this grid (this agent is the perfect LS policy, so its numbers are the LS ceiling's).
    flat = " ".join(text.split())
    assert f"a perfectly aligned policy gets {tops['aligned']['cosine_similarity']:.3f}" in flat
    assert f"a perfect LS policy {tops['ls']['cosine_similarity']:.3f}" in flat
    assert metrics["eval/cosine_similarity"] == pytest.approx(tops["ls"]["cosine_similarity"])
    assert f"a perfect LS policy {100 * tops['ls']['hv_fraction']:.1f} %" in flat
    # The paper's Table 1 entry for 3-objective PreCo.
    paper = paper_result("fruit-tree", 3, "preco")
    assert "paper (Table 1, preco, 3 objectives" in text
    assert (
        f"HV {paper['hypervolume']:.6g} ± {paper['hypervolume_std']:.6g}, CS {paper['cosine_similarity']:.6g}" in text
    )
    # Explanation lines are wrapped.
    assert max(len(line) for line in text.splitlines() if line.startswith("      ")) <= summary.WIDTH


def test_summary_leaves_out_what_does_not_apply():
    # Depth 5: no paper number, a line saying why (the paper's Fruit-Tree is depth 6). Sampled evaluation: no
    # greedy ceilings.
    config = make_config(reward_dim=4, depth=5, method="ls")
    metrics = _metrics(config, "aligned")
    metrics["eval/stochastic"] = True
    metrics["eval/episodes_per_preference"] = 10
    text = summary.summary_text(config, metrics, label="my run")
    assert text.startswith("my run: Fruit-Tree, 4 objectives, method ls")
    assert "sampled actions, the mean return of 10 episodes on each of 286 test preferences" in text
    paper_lines = [line for line in text.splitlines() if line.strip().startswith("paper")]
    assert paper_lines == ["  paper (Table 1, ls, 4 objectives): not comparable, measured at depth 6 (this run: 5)"]
    assert "perfect LS policy" not in text and "can exceed the best" in " ".join(text.split())
    # A method the paper has no number for.
    assert summary.paper_lines(make_config(reward_dim=6, method="mgda")) == []
    # ONR appears when several runs were evaluated together.
    metrics["eval/onr"] = 0.5
    assert "ONR  0.500 [eval/onr]" in summary.summary_text(config, metrics)


def test_reacher_summary_names_its_reference_point_and_the_papers_caveat():
    # The paper preset (its Table 12 budget): the paper's Table 11 number is shown beside it.
    config = build_config("mo-reacher", None, {"eval_resolution": 1.0})
    ref = config.profile.reference_point(config)
    words = summary.reference_words(config)
    assert words == f"{ref[0]:.6g} in every objective (the lowest possible return)"
    metrics = {
        "eval/hypervolume": 4.5e9,
        "eval/cosine_similarity": 0.85,
        "eval/distinct_values": 4,
        "eval/num_preferences": 4,
        "eval/episodes_per_preference": 10,
        "eval/stochastic": False,
    }
    text = summary.summary_text(config, metrics)
    assert "HV  4.5e+09 [eval/hypervolume]; no best reachable HV is known for this env" in text
    assert "Pareto front" not in text and "perfect" not in text
    assert "paper (Table 11, preco, 4 objectives" in text and "reference point" in text
    # At a tenth of that budget the paper's full-budget number is not put beside the run's.
    short = build_config("mo-reacher", None, {"eval_resolution": 1.0, "num_preference_samples": 60})
    assert (
        "paper (Table 11, preco, 4 objectives): not comparable, trained with ppo.num_preference_samples 600 "
        "(this run: 60)" in summary.summary_text(short, metrics)
    )
    assert "33.1" not in summary.summary_text(short, metrics).split("paper (")[1]


def test_train_and_eval_print_the_summary_and_progress(tmp_path, capsys):
    run = tmp_path / "run"
    assert cli.main(["train", "fruit-tree", *TINY, "--run-dir", str(run), "--no-plots"]) == 0
    captured = capsys.readouterr()
    assert f"evaluation of {run}: Fruit-Tree, 3 objectives, method preco" in captured.out
    for key in (
        "[eval/hypervolume",
        "[eval/cosine_similarity]",
        "[eval/distinct_values]",
        "paper (Table 1, preco, 3 objectives): not comparable, trained with ppo.num_preference_samples 3000",
    ):
        assert key in captured.out
    # Progress of the final evaluation on stderr, one line ended by its time.
    assert re.search(r"evaluating the final agent on 6 test preferences x 1 episode \.\.\. \d+\.\d s", captured.err)
    assert cli.main(["eval", str(run)]) == 0
    captured = capsys.readouterr()
    assert f"{run}: Fruit-Tree, 3 objectives, method preco" in captured.out
    assert re.search(rf"evaluating {re.escape(str(run))} \.\.\. \d+\.\d s", captured.err)


def test_train_shows_one_progress_line_per_figure(tmp_path, capsys):
    config = make_config(
        **{k.lstrip("-").replace("-", "_"): float(v) if "." in v else int(v) for k, v in zip(TINY[::2], TINY[1::2])}
    )
    result = train(config, tmp_path / "run", progress=True)
    err = capsys.readouterr().err
    for name in ("values_3d.png, values_pairs.png", "controllability.png", "training.png"):
        assert re.search(rf"drawing {re.escape(name)} \.\.\. \d+\.\d s", err), name
    assert [p.split("/")[-1] for p in result.extra["figures"]] == [
        "values_3d.png",
        "values_pairs.png",
        "controllability.png",
        "training.png",
    ]
    # Without progress the end of a run is silent.
    train(config, tmp_path / "quiet", progress=False)
    assert "drawing" not in capsys.readouterr().err
