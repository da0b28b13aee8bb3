"""A short human summary of an evaluation: what HV, CS and distinct values mean, the ceilings, the paper.

``pcrl train`` and ``pcrl eval`` end with ``summary_text(config, metrics)``: the evaluation
protocol, then one line per metric (its value, what it is compared with, the key it has in
eval.json) and one line on what it means, and the paper's result for the same setting where
``pcrl.paper`` has one.

The ceilings (Fruit-Tree, greedy evaluation; ``pcrl.oracles``): on the test grid a greedy policy
ends in one leaf per preference, so two perfect policies are scored exactly from the leaves: a
perfectly aligned one (for each p the non-dominated leaf nearest p's ray, what PreCo aims at) and a
perfect LS one (for each p the leaf with the largest p . v).
"""

from __future__ import annotations

import textwrap
from typing import Any

import numpy as np

import pcrl_core

#: Width of the explanation lines.
WIDTH = 100


def ceilings(config: Any, resolution: float | None = None) -> dict[str, dict[str, Any]] | None:
    """Fruit-Tree's ceilings on a run's test grid (``pcrl.oracles.fruit_tree_ceilings``), else None.

    Keys: ``leaves`` (the HV of all non-dominated leaves and their number), ``aligned`` and ``ls``
    (each perfect policy's hypervolume, cosine_similarity, distinct_values, hv_fraction).
    """
    # Only an env whose profile knows its leaves (Fruit-Tree) has them.
    if not hasattr(config.profile, "leaves"):
        return None
    from pcrl.oracles import fruit_tree_ceilings

    return fruit_tree_ceilings(
        config.reward_dim, config.depth, float(config.eval_gamma), float(resolution or config.eval_resolution)
    )


def _num(x: float) -> str:
    """A value as people read it: 4 significant digits in exponent form for large ones, else up to 6."""
    return f"{x:.4g}" if abs(x) >= 1e6 else f"{x:.6g}"


def _explain(text: str) -> list[str]:
    """An explanation, wrapped and indented under its metric."""
    return textwrap.wrap(text, WIDTH, initial_indent="      ", subsequent_indent="      ")


def reference_words(config: Any) -> str:
    """The HV reference point in words (``the origin``, ``-100 in every objective``, or the point)."""
    ref = np.asarray(config.profile.reference_point(config), dtype=np.float64)
    if not np.any(ref):
        return "the origin"
    if np.all(ref == ref[0]):
        return f"{_num(ref[0])} in every objective (the lowest possible return)"
    text = "(" + ", ".join(_num(x) for x in ref) + ")"
    if getattr(config.profile, "energy_objective", False):
        text += ": 0 for the movement objectives, the energy's lowest possible return"
    return text


def protocol_words(config: Any, metrics: dict[str, Any], resolution: float | None = None) -> str:
    """How the values were measured: the action choice, the episodes and the test grid."""
    episodes = int(metrics.get("eval/episodes_per_preference", config.eval_episodes))
    k = int(metrics.get("eval/num_preferences", 0))
    how = "sampled actions" if metrics.get("eval/stochastic", config.eval_stochastic) else "the mode of the policy"
    mean = "the mean return of " if episodes > 1 else ""
    plural = "s" if episodes > 1 else ""
    step = resolution or config.eval_resolution
    return f"{how}, {mean}{episodes} episode{plural} on each of {k} test preferences (grid step {step:g})"


def paper_lines(config: Any) -> list[str]:
    """The paper's result for the run's env, number of objectives and method, with its caveat; [] if none.

    A run whose settings are not the paper's (its budget, say) gets one line saying which differ instead.
    """
    from pcrl.paper import paper_difference, paper_note, paper_result, paper_result_for

    found = paper_result_for(config)
    if found is None:
        other = paper_difference(config)
        if other is None:
            return []
        source = paper_result(config.env, config.reward_dim, config.method)["source"]
        return [f"  paper ({source}, {config.method}, {config.reward_dim} objectives): not comparable, {other}"]
    parts = []
    for key, label in (("hypervolume", "HV"), ("cosine_similarity", "CS")):
        if key in found:
            text = f"{label} {_num(found[key])}"
            if key + "_std" in found:
                text += f" ± {_num(found[key + '_std'])}"
            parts.append(text)
    lines = [
        f"  paper ({found['source']}, {config.method}, {config.reward_dim} objectives; mean ± std of 5 seeds' "
        f"best agents): " + ", ".join(parts)
    ]
    note = paper_note(config.env)
    if note:
        lines += _explain(note)
    return lines


def summary_lines(
    config: Any, metrics: dict[str, Any], *, label: str | None = None, resolution: float | None = None
) -> list[str]:
    """The summary of one evaluation (``eval/...`` metrics of ``config``'s run) as lines of text.

    ``resolution`` is the test grid's step when it differs from the run's own (``pcrl eval
    --resolution``); ``label`` replaces the run name in the first line.
    """
    hv = float(metrics["eval/hypervolume"])
    cs = float(metrics["eval/cosine_similarity"])
    k = int(metrics.get("eval/num_preferences", 0))
    distinct = int(metrics.get("eval/distinct_values", 0))
    stochastic = bool(metrics.get("eval/stochastic", config.eval_stochastic))
    best = metrics.get("eval/best_hypervolume")
    step = resolution or config.eval_resolution
    env_name = config.profile.description.split(" (")[0]
    lines = [
        f"{label or config.default_run_name()}: {env_name}, {config.reward_dim} objectives, method {config.method}",
        f"  measured with {protocol_words(config, metrics, resolution)}",
    ]
    # Fruit-Tree's leaves give the front's size and, for a greedy evaluation, the perfect policies' scores.
    front = _front_size(config) if hasattr(config.profile, "leaves") else None
    tops = ceilings(config, step) if front is not None and not stochastic else None
    # HV, against the best reachable where the profile knows it.
    text = f"  HV  {_num(hv)}"
    if best:
        text += f" = {100 * hv / best:.1f} % of the best reachable {_num(best)} [eval/hypervolume, eval/hv_fraction]"
    else:
        text += " [eval/hypervolume]; no best reachable HV is known for this env"
    lines.append(text)
    meaning = (
        f"the volume of objective space that the {k} reached values dominate, measured from "
        f"{reference_words(config)}; higher is better"
    )
    if best and front is not None:
        meaning += f"; the best reachable is the HV of all {front} Pareto-optimal leaves"
    if tops is not None:
        meaning += (
            f"; on this grid a perfectly aligned policy reaches {100 * tops['aligned']['hv_fraction']:.1f} % "
            f"of it and a perfect LS policy {100 * tops['ls']['hv_fraction']:.1f} %"
        )
    if best and stochastic:
        meaning += "; a sampling evaluation's mean returns mix leaves, so its HV can exceed the best (above 100 %)"
    lines += _explain(meaning)
    # CS, against the perfect policies.
    text = f"  CS  {cs:.3f} [eval/cosine_similarity]"
    if tops is not None:
        text += (
            f"; a perfectly aligned policy gets {tops['aligned']['cosine_similarity']:.3f}, "
            f"a perfect LS policy {tops['ls']['cosine_similarity']:.3f}"
        )
    lines.append(text)
    lines += _explain(
        "the mean over the test preferences p of cos(p, v(p)), the cosine between p and the value the "
        "agent reaches for it; 1 means every value lies on its preference's ray (p steers the agent "
        "exactly); higher is better"
    )
    # Distinct values, against the size of the front.
    text = f"  distinct values  {distinct} of {k} test preferences [eval/distinct_values]"
    if front is not None:
        text += f"; the Pareto front has {front} leaves"
    lines.append(text)
    lines += _explain(
        "how many different outcomes the preferences select; an agent that ignores p reaches 1 "
        "(the failure of linear scalarization the paper describes)"
    )
    # ONR, when several runs were evaluated together.
    if "eval/onr" in metrics:
        lines.append(f"  ONR  {float(metrics['eval/onr']):.3f} [eval/onr]")
        lines += _explain(
            "the share of this run's values that stay non-dominated among the values of all runs "
            "evaluated together (eq. 22); higher is better"
        )
    return lines + paper_lines(config)


def _front_size(config: Any) -> int:
    """The number of non-dominated leaves of a Fruit-Tree run."""
    leaves = np.ascontiguousarray(config.profile.leaves(config))
    return int(len(pcrl_core.non_dominated(leaves)))


def summary_text(
    config: Any, metrics: dict[str, Any], *, label: str | None = None, resolution: float | None = None
) -> str:
    """``summary_lines`` joined into one text."""
    return "\n".join(summary_lines(config, metrics, label=label, resolution=resolution))


def best_agent_line(best: dict[str, Any]) -> str:
    """One line on the best agent a run kept (best.json's record)."""
    m = best["metrics"]
    text = (
        f"  best agent (round {best['round']}, {best['steps']} env steps, kept by {best['metric']}): "
        f"HV {_num(float(m['eval/hypervolume']))}"
    )
    if "eval/hv_fraction" in m:
        text += f" ({100 * float(m['eval/hv_fraction']):.1f} %)"
    text += f", CS {float(m['eval/cosine_similarity']):.3f}, {m['eval/distinct_values']} distinct"
    return text + " [best-eval.json]"


__all__ = [
    "ceilings",
    "reference_words",
    "protocol_words",
    "paper_lines",
    "summary_lines",
    "summary_text",
    "best_agent_line",
]
