"""The report of a sweep: ``write_report(sweep_dir)`` writes markdown, CSV tables and bar charts.

One row per (env, k, method), and per value of every other swept setting (a "variant"), for
each kind of agent the runs hold: the final agents (each run's ``eval.json``) and, where the runs
kept one (``select_every``), the best agents (``best-eval.json``). Each row has the mean ± sample
standard deviation over the seeds of

- HV (``eval/hypervolume``) and the fraction of the best reachable HV (``eval/hv_fraction``,
  where the env profile knows the best, as for Fruit-Tree: the HV of the non-dominated leaves);
- CS (``eval/cosine_similarity``) and the number of distinct values (also listed per seed);
- ONR (eq. 22): ``pcrl.evaluate.onr_across`` over the runs of the same seed (and the same env, k
  and variant) of every method in the sweep, so it needs at least two methods;

with the paper's number beside it where ``pcrl.paper`` has one, and, for Fruit-Tree, the ceilings
of the same test grid (``pcrl.oracles``: the leaf maximum, a perfect LS policy and a perfectly
aligned one). A second table pairs each method with LS seed by seed: the mean ± std of the
per-seed differences in HV and CS, on how many seeds the method is ahead, a paired t-test
(``scipy.stats.ttest_rel``, two-sided, from 2 seeds on) and the Wilcoxon signed-rank test
(``scipy.stats.wilcoxon``, two-sided, from 5 non-zero differences on: with fewer, no outcome can
reach p < 0.05). Runs that did not finish are listed with their state, error and log, and every
row says how many of its seeds are missing.

Files (under DIR/report): ``report.md``, ``summary.csv`` (the rows, numbers at full precision),
``paired.csv``, ``runs.csv`` (one row per task) and one ``bars-<env>-<k>d[-<variant>].png`` per
env, k and variant in the style of the paper's Fig. 5, 7 and 8 (HV and CS bars per method with
the seed spread, LS-based methods blue, similarity-based ones orange, the paper's values and
the ceilings marked).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pcrl import io as pio
from pcrl.envs.profiles import get_profile
from pcrl.run import RESULT_FILE
from pcrl.sweep_grid import REPORT_DIR, RUNS_DIR, Task, read_status, read_sweep

#: The kinds of agent a report covers: (kind, the run file holding its evaluation, a heading).
AGENT_FILES = (
    ("final", pio.EVAL_JSON, "final agents (eval.json)"),
    ("best", "best-eval.json", "best agents (best-eval.json, kept by select_every)"),
)

#: The method every other one is paired with.
BASELINE = "ls"

#: Methods drawn orange (they optimize the similarity to p); the others build on LS and are drawn blue (Fig. 8).
SIMILARITY_METHODS = ("preco", "epo", "pdmorl-style")

#: Env -> whether the paper's HV shares pcrl's reference point (Fruit-Tree: the origin); elsewhere only ratios
#: compare (pcrl.paper's notes), so the bar charts draw the paper's HV only where this says True.
PAPER_HV_COMPARABLE = {"fruit-tree": True}

#: The fewest non-zero paired differences for which the report runs the Wilcoxon test.
WILCOXON_MIN = 5

#: Metrics of a row: (eval/... key, short name).
METRICS = (
    ("eval/hypervolume", "hv"),
    ("eval/hv_fraction", "hv_fraction"),
    ("eval/cosine_similarity", "cs"),
    ("eval/distinct_values", "distinct"),
)


@dataclass
class RunRecord:
    """One task of the sweep as the report sees it."""

    task: Task
    """The task."""
    k: int
    """Its number of objectives."""
    method: str
    """Its method."""
    seed: int
    """Its seed."""
    variant: tuple[tuple[str, Any], ...]
    """Its values of the swept settings other than reward_dim, method and seed."""
    state: str
    """done, failed, pending or running (status.json; done whenever result.json exists)."""
    evals: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Agent kind -> its evaluation file's content (metrics, prefs, values)."""
    onr: dict[str, float] = field(default_factory=dict)
    """Agent kind -> the run's ONR across the methods of its seed."""


@dataclass
class Row:
    """One (env, k, variant, method) row of one agent kind."""

    env: str
    k: int
    variant: tuple[tuple[str, Any], ...]
    method: str
    agent: str
    seeds: list[int]
    """The seeds of the finished runs with this agent kind."""
    expected: int
    """The seeds the sweep holds for this row."""
    values: dict[str, list[float]]
    """Short metric name -> one value per seed in ``seeds`` (onr: None where it could not be computed)."""


def _variant_text(variant: tuple[tuple[str, Any], ...]) -> str:
    # "entropy_coef=0.3, lr=0.001", or "" without variants.
    return ", ".join(f"{k}={v}" for k, v in variant)


def _stats(values: list[float | None]) -> tuple[float | None, float | None, int]:
    # Mean and sample std (ddof 1, None for fewer than 2) of the values that are not None, and their count.
    xs = [float(v) for v in values if v is not None]
    if not xs:
        return None, None, 0
    mean = float(np.mean(xs))
    std = float(np.std(xs, ddof=1)) if len(xs) > 1 else None
    return mean, std, len(xs)


def _fmt(x: float | None, like: float | None = None, kind: str = "hv") -> str:
    # A number for the markdown tables: HV-like values by magnitude, ratios with 3 decimals.
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if kind in ("cs", "onr", "hv_fraction", "p"):
        return f"{x:.3f}"
    if kind == "distinct":
        return f"{x:.1f}"
    scale = abs(like if like is not None else x)
    if scale >= 1e5:
        return f"{x:.4e}"
    if scale >= 100:
        return f"{x:.1f}"
    return f"{x:.3g}" if scale >= 1 else f"{x:.4g}"


def _mean_std(values: list[float | None], kind: str) -> str:
    # "mean ± std" (or the mean alone for one seed).
    mean, std, n = _stats(values)
    if n == 0:
        return "—"
    if kind == "hv_fraction":
        text = f"{100 * mean:.1f}" + (f" ± {100 * std:.1f}" if std is not None else "") + " %"
        return text
    return _fmt(mean, kind=kind) + (f" ± {_fmt(std, like=mean, kind=kind)}" if std is not None else "")


def load_records(sweep_dir: str | os.PathLike) -> tuple[Any, list[RunRecord], dict[str, dict[str, Any]]]:
    """The sweep's grid, one record per task (with its evaluations and ONR) and status.json's states."""
    sweep_dir = Path(sweep_dir)
    grid, tasks = read_sweep(sweep_dir)
    status = read_status(sweep_dir)
    axes = [a for a in grid.axes if a not in ("reward_dim", "method", "seed")]
    records = []
    for task in tasks:
        settings = task.settings
        k = (
            int(task.config["reward_dim"])
            if task.config
            else int(settings.get("reward_dim") or get_profile(task.env).default_reward_dim)
        )
        method = task.config["method"] if task.config else settings.get("method", "preco")
        seed = int(task.config["seed"]) if task.config else int(settings.get("seed", 0))
        run_dir = sweep_dir / RUNS_DIR / task.name
        done = (run_dir / RESULT_FILE).exists()
        state = "done" if done else status.get(task.name, {}).get("status", "pending")
        record = RunRecord(
            task=task, k=k, method=method, seed=seed, variant=tuple((a, settings[a]) for a in axes), state=state
        )
        if done:
            for kind, filename, _ in AGENT_FILES:
                if (run_dir / filename).exists():
                    record.evals[kind] = pio.read_json(run_dir / filename)
        records.append(record)
    _add_onr(records)
    return grid, records, status


def _add_onr(records: list[RunRecord]) -> None:
    # ONR of each run across the methods of its (env, k, variant, seed), per agent kind.
    from pcrl.evaluate import onr_across

    groups: dict[tuple[Any, ...], list[RunRecord]] = {}
    for r in records:
        groups.setdefault((r.task.env, r.k, r.variant, r.seed), []).append(r)
    for members in groups.values():
        for kind, _, _ in AGENT_FILES:
            with_kind = [r for r in members if kind in r.evals]
            if len({r.method for r in with_kind}) < 2:
                continue
            fronts = [np.asarray(r.evals[kind]["values"], dtype=np.float64) for r in with_kind]
            for r, value in zip(with_kind, onr_across(fronts)):
                r.onr[kind] = value


def build_rows(records: list[RunRecord]) -> list[Row]:
    """The report's rows, in sweep order: (env, k, variant) blocks, methods in the order they appear."""
    keys: list[tuple[Any, ...]] = []
    for r in records:
        key = (r.task.env, r.k, r.variant, r.method)
        if key not in keys:
            keys.append(key)
    rows = []
    for env, k, variant, method in keys:
        members = [r for r in records if (r.task.env, r.k, r.variant, r.method) == (env, k, variant, method)]
        for kind, _, _ in AGENT_FILES:
            have = [r for r in members if kind in r.evals]
            if not have and kind != "final":
                continue
            values: dict[str, list[Any]] = {name: [r.evals[kind].get(key) for r in have] for key, name in METRICS}
            values["onr"] = [r.onr.get(kind) for r in have]
            rows.append(
                Row(
                    env=env,
                    k=k,
                    variant=variant,
                    method=method,
                    agent=kind,
                    seeds=[r.seed for r in have],
                    expected=len(members),
                    values=values,
                )
            )
    return rows


def paired_tests(a: list[float], b: list[float]) -> dict[str, Any]:
    """Paired differences a - b (one pair per seed): n, mean, std, wins, t-test and Wilcoxon (None: n too small).

    The t-test (``scipy.stats.ttest_rel``, two-sided) needs 2 pairs whose differences are not all
    equal; the Wilcoxon signed-rank test (``scipy.stats.wilcoxon``, two-sided) runs from
    ``WILCOXON_MIN`` non-zero differences on.
    """
    from scipy import stats

    diff = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    n = int(diff.size)
    out: dict[str, Any] = {
        "n": n,
        "mean_diff": float(diff.mean()) if n else None,
        "std_diff": float(diff.std(ddof=1)) if n > 1 else None,
        "ahead": int(np.sum(diff > 0)),
        "t_statistic": None,
        "t_p": None,
        "wilcoxon_statistic": None,
        "wilcoxon_p": None,
    }
    with warnings.catch_warnings():
        # Small samples make scipy warn about its approximations; the report states the sample sizes.
        warnings.simplefilter("ignore")
        if n >= 2 and np.ptp(diff) > 0:
            t = stats.ttest_rel(a, b)
            out["t_statistic"], out["t_p"] = float(t.statistic), float(t.pvalue)
        if int(np.count_nonzero(diff)) >= WILCOXON_MIN:
            w = stats.wilcoxon(diff)
            out["wilcoxon_statistic"], out["wilcoxon_p"] = float(w.statistic), float(w.pvalue)
    return out


def build_paired(records: list[RunRecord]) -> list[dict[str, Any]]:
    """Each method against LS, seed by seed, for HV and CS, per (env, k, variant) and agent kind."""
    out = []
    blocks: list[tuple[Any, ...]] = []
    for r in records:
        if (r.task.env, r.k, r.variant) not in blocks:
            blocks.append((r.task.env, r.k, r.variant))
    for env, k, variant in blocks:
        members = [r for r in records if (r.task.env, r.k, r.variant) == (env, k, variant)]
        methods = list(dict.fromkeys(r.method for r in members))
        if BASELINE not in methods:
            continue
        for kind, _, _ in AGENT_FILES:
            base = {r.seed: r for r in members if r.method == BASELINE and kind in r.evals}
            for method in methods:
                if method == BASELINE:
                    continue
                mine = {r.seed: r for r in members if r.method == method and kind in r.evals}
                seeds = sorted(set(base) & set(mine))
                if not seeds:
                    continue
                for key, metric in (
                    ("eval/hypervolume", "hypervolume"),
                    ("eval/cosine_similarity", "cosine_similarity"),
                ):
                    a = [float(mine[s].evals[kind][key]) for s in seeds]
                    b = [float(base[s].evals[kind][key]) for s in seeds]
                    out.append(
                        {
                            "env": env,
                            "reward_dim": k,
                            "variant": _variant_text(variant),
                            "agent": kind,
                            "method": method,
                            "baseline": BASELINE,
                            "metric": metric,
                            "seeds": "/".join(map(str, seeds)),
                            **paired_tests(a, b),
                        }
                    )
    return out


def _ceilings(records: list[RunRecord], env: str, k: int, variant: tuple) -> dict[str, dict[str, Any]] | None:
    # Fruit-Tree's ceilings for the test grid of the block's runs (their depth, discount and grid step).
    if not hasattr(get_profile(env), "leaves"):
        return None
    from pcrl.oracles import fruit_tree_ceilings

    config = _block_config(records, env, k, variant)
    if config is None:
        return None
    return fruit_tree_ceilings(
        k, depth=int(config["depth"]), gamma=float(config["eval_gamma"]), resolution=float(config["eval_resolution"])
    )


def _paper(env: str, k: int, method: str, config: dict[str, Any] | None = None) -> dict[str, Any] | None:
    # The paper's entry for the setting, None when the runs' settings are not the paper's (pcrl.paper).
    from types import SimpleNamespace

    from pcrl.paper import paper_result, paper_result_for

    if config is None:
        return paper_result(env, k, method)
    return paper_result_for(SimpleNamespace(**{**config, "env": env, "reward_dim": k, "method": method}))


def _block_config(records: list[RunRecord], env: str, k: int, variant: tuple) -> dict[str, Any] | None:
    # A valid config of the block's runs (they share everything the report reads from it).
    return next(
        (r.task.config for r in records if (r.task.env, r.k, r.variant) == (env, k, variant) and r.task.config), None
    )


def _paper_text(paper: dict[str, Any] | None, key: str, kind: str) -> str:
    # "15610.0 ± 750.0" from the paper's entry, or "—".
    if not paper or key not in paper:
        return "—"
    std = paper.get(key + "_std")
    return _fmt(paper[key], kind=kind) + (f" ± {_fmt(std, like=paper[key], kind=kind)}" if std is not None else "")


def _summary_rows(rows: list[Row], records: list[RunRecord]) -> list[dict[str, Any]]:
    # The CSV form of the rows, numbers at full precision.
    out = []
    for row in rows:
        item: dict[str, Any] = {
            "env": row.env,
            "reward_dim": row.k,
            "variant": _variant_text(row.variant),
            "method": row.method,
            "agent": row.agent,
            "seeds": len(row.seeds),
            "seeds_expected": row.expected,
            "seed_list": "/".join(map(str, row.seeds)),
        }
        for name in ("hv", "hv_fraction", "cs", "onr", "distinct"):
            mean, std, n = _stats(row.values[name])
            item[f"{name}_mean"], item[f"{name}_std"] = mean, std
        item["distinct_per_seed"] = "/".join(str(int(v)) for v in row.values["distinct"] if v is not None)
        paper = _paper(row.env, row.k, row.method, _block_config(records, row.env, row.k, row.variant))
        for key in ("hypervolume", "hypervolume_std", "cosine_similarity", "cosine_similarity_std"):
            item[f"paper_{key}"] = paper.get(key) if paper else None
        item["paper_source"] = paper.get("source") if paper else None
        ceilings = _ceilings(records, row.env, row.k, row.variant)
        item["leaf_max_hv"] = ceilings["leaves"]["hypervolume"] if ceilings else None
        for kind in ("ls", "aligned"):
            for key, short in (("hypervolume", "hv"), ("cosine_similarity", "cs")):
                item[f"perfect_{kind}_{short}"] = ceilings[kind][key] if ceilings else None
        out.append(item)
    return out


def _csv(path: Path, items: list[dict[str, Any]]) -> None:
    # One row per dict, the first dict's keys as the header; None is an empty cell, floats at full precision.
    if not items:
        pio.atomic_write_csv(path, ["empty"], [])
        return
    header = list(items[0])
    rows = [
        ["" if item.get(h) is None else repr(item[h]) if isinstance(item[h], float) else str(item[h]) for h in header]
        for item in items
    ]
    pio.atomic_write_csv(path, header, rows)


def _bar_chart(
    path: Path, env: str, k: int, variant: tuple, rows: list[Row], ceilings: dict | None, config: dict[str, Any] | None
) -> Path:
    # HV and CS bars per method (mean, std, the seeds as dots), the paper's values and the ceilings marked.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(max(6.0, 1.5 + 1.1 * len(rows)) * 1.6, 4.2))
    xs = np.arange(len(rows))
    labels = [row.method for row in rows]
    for ax, (name, key, title) in zip(axes, (("hv", "hypervolume", "HV"), ("cs", "cosine_similarity", "CS"))):
        for x, row in zip(xs, rows):
            values = [v for v in row.values[name] if v is not None]
            colour = "#DD8452" if row.method in SIMILARITY_METHODS else "#4C72B0"
            if values:
                std = float(np.std(values, ddof=1)) if len(values) > 1 else 0.0
                ax.bar(
                    x,
                    float(np.mean(values)),
                    width=0.6,
                    color=colour,
                    yerr=std,
                    capsize=4,
                    label=None,
                    edgecolor="black",
                    linewidth=0.5,
                )
                ax.scatter(
                    np.full(len(values), x) + np.linspace(-0.15, 0.15, len(values)),
                    values,
                    s=10,
                    color="black",
                    zorder=3,
                )
            paper = _paper(env, k, row.method, config)
            if paper and key in paper and (name == "cs" or PAPER_HV_COMPARABLE.get(env, False)):
                # The paper's mean and std beside the bar; one legend entry for all of them.
                labelled = "paper" in ax.get_legend_handles_labels()[1]
                ax.errorbar(
                    x + 0.38,
                    paper[key],
                    yerr=paper.get(key + "_std"),
                    fmt="D",
                    color="black",
                    markersize=5,
                    capsize=3,
                    label=None if labelled else "paper",
                )
        if ceilings:
            lines = (
                (
                    (ceilings["leaves"]["hypervolume"], "leaf maximum", "-"),
                    (ceilings["ls"]["hypervolume"], "perfect LS policy", "--"),
                )
                if name == "hv"
                else (
                    (ceilings["aligned"]["cosine_similarity"], "perfect aligned policy", "-"),
                    (ceilings["ls"]["cosine_similarity"], "perfect LS policy", "--"),
                )
            )
            for value, label, style in lines:
                ax.axhline(value, color="grey", linestyle=style, linewidth=1, label=label)
        ax.set_xticks(xs)
        ax.set_xticklabels(labels, rotation=20)
        ax.set_title(f"{title} ({'mean ± std over seeds' if name == 'hv' else 'mean cos(p, v) over the test grid'})")
        if name == "cs":
            ax.set_ylim(max(0.0, min([0.5] + [v for r in rows for v in r.values["cs"] if v is not None]) - 0.05), 1.0)
        # Room above the highest bar, marker or line; the legend goes under the panel, clear of the data.
        low, high = ax.get_ylim()
        ax.set_ylim(low, high + 0.04 * (high - low))
        handles, _ = ax.get_legend_handles_labels()
        if handles:
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=len(handles), frameon=False)
    suffix = f", {_variant_text(variant)}" if variant else ""
    fig.suptitle(f"{env}, {k} objectives{suffix}: {rows[0].agent} agents (blue: LS-based, orange: similarity-based)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _front_chart(path: Path, env: str, variant: tuple, records: list[RunRecord], kind: str) -> Path:
    # Two objectives: every finished run's reached values on the test grid, one colour per method, one marker
    # per seed, joined in preference order, with the test preferences' rays (the Fig. 7d / 8d view).
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    members = [r for r in records if (r.task.env, r.k, r.variant) == (env, 2, variant) and kind in r.evals]
    methods = list(dict.fromkeys(r.method for r in members))
    seeds = sorted({r.seed for r in members})
    markers = "osD^v<>pxh*"
    colours = plt.get_cmap("tab10")
    fig, ax = plt.subplots(figsize=(7.0, 5.6))
    reach = 0.0
    for r in members:
        values = np.asarray(r.evals[kind]["values"], dtype=np.float64)
        prefs = np.asarray(r.evals[kind]["prefs"], dtype=np.float64)
        order = np.argsort(prefs[:, 1])
        colour = colours(methods.index(r.method) % 10)
        marker = markers[seeds.index(r.seed) % len(markers)]
        label = r.method if r.seed == min(s.seed for s in members if s.method == r.method) else None
        ax.plot(values[order, 0], values[order, 1], "-", color=colour, linewidth=0.6, alpha=0.6)
        ax.scatter(
            values[:, 0],
            values[:, 1],
            s=22,
            marker=marker,
            color=colour,
            edgecolor="black",
            linewidth=0.3,
            label=label,
            zorder=3,
        )
        reach = max(reach, float(np.nanmax(np.linalg.norm(values, axis=1))) if len(values) else 0.0)
    if members:
        # The rays of the first run's test preferences, as long as the farthest reached value.
        prefs = np.asarray(members[0].evals[kind]["prefs"], dtype=np.float64)
        for p in prefs:
            u = p / max(np.linalg.norm(p), 1e-12)
            ax.plot([0.0, reach * u[0]], [0.0, reach * u[1]], color="grey", linewidth=0.4, alpha=0.5, zorder=1)
    names = get_profile(env).objectives
    ax.set_xlabel(names[0] if len(names) > 0 else "objective 1")
    ax.set_ylabel(names[1] if len(names) > 1 else "objective 2")
    seed_text = ", ".join(f"{markers[i % len(markers)]}: seed {s}" for i, s in enumerate(seeds))
    suffix = f", {_variant_text(variant)}" if variant else ""
    ax.set_title(f"{env}{suffix}: reached values on the test grid ({kind} agents)\nmarkers {seed_text}", fontsize=9)
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _file_part(text: str) -> str:
    # A variant as part of a file name.
    import re

    return re.sub(r"[^A-Za-z0-9.+=-]", "_", text.replace(", ", "-"))


def write_report(sweep_dir: str | os.PathLike) -> list[Path]:
    """Writes the report of the sweep in ``sweep_dir`` under ``sweep_dir/report`` and returns the files written.

    Raises FileNotFoundError when ``sweep_dir`` holds no sweep.json.
    """
    from pcrl.paper import paper_note

    sweep_dir = Path(sweep_dir)
    grid, records, status = load_records(sweep_dir)
    out_dir = sweep_dir / REPORT_DIR
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = build_rows(records)
    paired = build_paired(records)
    written: list[Path] = []
    # The CSV tables.
    for name, items in (("summary.csv", _summary_rows(rows, records)), ("paired.csv", paired)):
        _csv(out_dir / name, items)
        written.append(out_dir / name)
    runs = []
    for r in records:
        final = r.evals.get("final", {})
        runs.append(
            {
                "task": r.task.name,
                "env": r.task.env,
                "reward_dim": r.k,
                "method": r.method,
                "seed": r.seed,
                "variant": _variant_text(r.variant),
                "state": r.state,
                "hypervolume": final.get("eval/hypervolume"),
                "cosine_similarity": final.get("eval/cosine_similarity"),
                "onr": r.onr.get("final"),
                "distinct_values": final.get("eval/distinct_values"),
                "error": status.get(r.task.name, {}).get("error") if r.state != "done" else None,
            }
        )
    _csv(out_dir / "runs.csv", runs)
    written.append(out_dir / "runs.csv")
    # The markdown report, one section per (env, k, variant).
    counts = {s: sum(1 for r in records if r.state == s) for s in ("done", "failed", "pending", "running")}
    swept = ", ".join(f"{a} ({', '.join(map(str, grid.settings[a]))})" for a in grid.axes) or "nothing"
    fixed = ", ".join(f"{a}={v[0]}" for a, v in grid.settings.items() if len(v) == 1) or "none"
    lines = [
        f"# Sweep report: {sweep_dir.name}",
        "",
        f"{len(records)} runs: {counts['done']} finished, {counts['failed']} failed, "
        f"{counts['pending'] + counts['running']} not finished. Envs: {', '.join(grid.envs)}; preset: "
        f"{grid.preset or 'each env paper preset'}; swept: {swept}; fixed: {fixed}.",
        "",
        'Each row: mean ± sample std over the seeds of the finished runs ("seeds": finished of the sweep\'s). '
        'HV against the env profile\'s reference point; "% of best": HV over the best reachable HV where the '
        "env knows it (Fruit-Tree: the non-dominated leaves); CS: mean cos(p, v) over the test grid; ONR "
        "(eq. 22): across the sweep's methods of the same seed; distinct: distinct values per seed. The "
        "paper's numbers (pcrl.paper; shown only where the runs' settings are the paper's) are its mean ± std "
        "over 5 seeds of each run's best agent.",
        "",
        f"Paired tests: each method minus {BASELINE.upper()} on the same seeds; the p-values of a paired t-test "
        f"(scipy.stats.ttest_rel, two-sided, from 2 seeds) and of the Wilcoxon signed-rank test "
        f"(scipy.stats.wilcoxon, two-sided, from {WILCOXON_MIN} non-zero differences); — where n does not "
        "allow the test.",
        "",
    ]
    blocks: list[tuple[Any, ...]] = []
    for row in rows:
        if (row.env, row.k, row.variant) not in blocks:
            blocks.append((row.env, row.k, row.variant))
    for env, k, variant in blocks:
        title = f"## {env}, k = {k}" + (f" ({_variant_text(variant)})" if variant else "")
        lines += [title, ""]
        config = _block_config(records, env, k, variant)
        note = paper_note(env) if _paper(env, k, BASELINE, config) is not None or config is None else None
        ceilings = _ceilings(records, env, k, variant)
        for kind, _, heading in AGENT_FILES:
            block = [row for row in rows if (row.env, row.k, row.variant, row.agent) == (env, k, variant, kind)]
            if not block:
                continue
            lines += [
                f"### {heading[0].upper() + heading[1:]}",
                "",
                "| method | seeds | HV | % of best | CS | ONR | distinct | paper HV | paper CS |",
                "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
            ]
            for row in block:
                paper = _paper(env, k, row.method, config)
                source = f" ({paper['source']})" if paper else ""
                distinct = "/".join(str(int(v)) for v in row.values["distinct"] if v is not None) or "—"
                cells = [
                    row.method,
                    f"{len(row.seeds)} of {row.expected}",
                    _mean_std(row.values["hv"], "hv"),
                    _mean_std(row.values["hv_fraction"], "hv_fraction"),
                    _mean_std(row.values["cs"], "cs"),
                    _mean_std(row.values["onr"], "onr"),
                    distinct,
                    _paper_text(paper, "hypervolume", "hv") + source,
                    _paper_text(paper, "cosine_similarity", "cs"),
                ]
                lines.append("| " + " | ".join(cells) + " |")
            lines.append("")
            pairs = [
                p
                for p in paired
                if (p["env"], p["reward_dim"], p["variant"], p["agent"]) == (env, k, _variant_text(variant), kind)
            ]
            if pairs:
                lines += [
                    f"Paired against {BASELINE.upper()} ({kind} agents):",
                    "",
                    "| method | metric | seeds | mean ± std of the differences | ahead on | t-test p | Wilcoxon p |",
                    "| --- | --- | --- | --- | --- | --- | --- |",
                ]
                for p in pairs:
                    kind_fmt = "hv" if p["metric"] == "hypervolume" else "cs"
                    diff = _fmt(p["mean_diff"], kind=kind_fmt) + (
                        f" ± {_fmt(p['std_diff'], like=p['mean_diff'], kind=kind_fmt)}"
                        if p["std_diff"] is not None
                        else ""
                    )
                    lines.append(
                        f"| {p['method']} | {'HV' if kind_fmt == 'hv' else 'CS'} | {p['n']} | {diff} | "
                        f"{p['ahead']} of {p['n']} | {_fmt(p['t_p'], kind='p')} | "
                        f"{_fmt(p['wilcoxon_p'], kind='p')} |"
                    )
                lines.append("")
            if any(row.seeds for row in block):
                chart = out_dir / (
                    f"bars-{env}-{k}d"
                    + (f"-{_file_part(_variant_text(variant))}" if variant else "")
                    + ("" if kind == "final" else f"-{kind}")
                    + ".png"
                )
                written.append(_bar_chart(chart, env, k, variant, block, ceilings, config))
                lines += [f"![{env} k={k} {kind}]({chart.name})", ""]
                if k == 2:
                    front = chart.with_name(chart.name.replace("bars-", "fronts-", 1))
                    written.append(_front_chart(front, env, variant, records, kind))
                    lines += [f"![{env} k={k} {kind} fronts]({front.name})", ""]
        if ceilings:
            leaves = ceilings["leaves"]
            lines += [
                "Ceilings on the same test grid (greedy policies, HV against the origin): "
                f"leaf maximum HV {_fmt(leaves['hypervolume'])} ({leaves['distinct_values']} non-dominated "
                f"leaves); a perfect LS policy HV {_fmt(ceilings['ls']['hypervolume'])} "
                f"({100 * ceilings['ls']['hv_fraction']:.1f} %), CS {ceilings['ls']['cosine_similarity']:.3f}, "
                f"{ceilings['ls']['distinct_values']} values; a perfectly aligned policy (the non-dominated "
                f"leaf nearest each ray) HV {_fmt(ceilings['aligned']['hypervolume'])} "
                f"({100 * ceilings['aligned']['hv_fraction']:.1f} %), CS "
                f"{ceilings['aligned']['cosine_similarity']:.3f}, {ceilings['aligned']['distinct_values']} "
                "values. A sampling evaluation's mean returns can exceed them.",
                "",
            ]
        if note:
            lines += [f"Paper: {note.rstrip('.')}.", ""]
    missing = [r for r in records if r.state != "done"]
    lines += ["## Missing runs", ""]
    if missing:
        lines += ["| run | state | attempts | error | log |", "| --- | --- | --- | --- | --- |"]
        for r in missing:
            st = status.get(r.task.name, {})
            error = (st.get("error") or r.task.error or "").replace("|", "\\|")
            lines.append(
                f"| {r.task.name} | {r.state} | {st.get('attempts', 0)} | {error} | "
                f"{st.get('log', 'logs/' + r.task.name + '.log')} |"
            )
    else:
        lines.append("None: every run finished.")
    lines.append("")
    pio.atomic_write_text(out_dir / "report.md", "\n".join(lines))
    written.insert(0, out_dir / "report.md")
    return written


__all__ = [
    "AGENT_FILES",
    "BASELINE",
    "SIMILARITY_METHODS",
    "PAPER_HV_COMPARABLE",
    "WILCOXON_MIN",
    "RunRecord",
    "Row",
    "load_records",
    "build_rows",
    "paired_tests",
    "build_paired",
    "write_report",
]
