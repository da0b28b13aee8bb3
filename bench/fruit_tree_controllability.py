"""Fruit-Tree greedy controllability of trained runs against the perfect-policy ceilings (issue 15).

Takes the run directories of ``pcrl train fruit-tree ...`` runs, groups them by setting (the
config less the seed: k, the method and every flag), and prints for each group the mean ± std
(over its runs, one per seed) of the greedy evaluation's HV, CS and distinct values (all, and the
non-dominated ones), first as trained (``eval.json``) and then calibrated (App. H: ``pcrl
calibrate RUN --faces`` and ``pcrl eval --calibrated RUN``, read from ``eval-calibrated.json``;
``--calibrate`` runs the two for runs that lack it). Beside them, the ceilings of
``pcrl.oracles`` on the same grid, and whether the group passes issue 15's targets:

- k = 3, 4, 5: mean HV above the perfect-LS policy's, mean CS above the perfect-LS CS, and the
  mean number of distinct values at least 80 % of the aligned policy's distinct leaves (checked
  twice: ``distinct`` counts every reached value as the evaluation does, ``distinct_nd`` only the
  non-dominated ones, as the aligned policy's leaves all are);
- k = 6: mean HV at least 97 % of the leaf HV and mean CS at least 0.92.

A calibrated agent maps each desired p to the input p' whose observed outcome is most similar
to p; a perfect LS policy calibrated the same way can reach only supported leaves, so its
calibrated ceiling is the ``supported`` row. The table prints it so that a calibrated result
is read against it, not only against the uncalibrated LS ceiling.

Usage:
    python bench/fruit_tree_controllability.py RUN [RUN ...] [--calibrate] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from pcrl.envs.profiles import get_profile
from pcrl.oracles import fruit_tree_ceilings

#: Issue 15's targets: share of the aligned policy's distinct leaves, and the k = 6 HV share and CS.
DISTINCT_SHARE = 0.8
K6_HV_SHARE = 0.97
K6_CS = 0.92

METRICS = ("eval/hypervolume", "eval/cosine_similarity", "eval/distinct_values")


def leaf_values(k: int, depth: int, gamma: float) -> np.ndarray:
    """The tree's leaf returns as the evaluation reaches them (``pcrl.envs.profiles``)."""
    settings = SimpleNamespace(depth=depth, reward_dim=k, eval_gamma=gamma)
    return np.asarray(get_profile("fruit-tree").leaves(settings), dtype=np.float64)


def read_eval(path: Path, leaves: np.ndarray) -> dict[str, float]:
    """HV, CS, distinct values and distinct non-dominated values of an evaluation file.

    A reached value counts as non-dominated when no leaf is at least as good in every objective and
    better in one by more than 1e-5 (the reached values are float32 sums); the aligned policy's
    distinct leaves are all non-dominated.
    """
    data = json.loads(path.read_text())
    missing = [name for name in (*METRICS, "values") if name not in data]
    if missing:
        raise ValueError(f"{path}: expected an evaluation file with {', '.join(missing)}, missing them")
    out = {name.split("/")[1]: float(data[name]) for name in METRICS}
    reached = np.unique(np.round(np.asarray(data["values"], dtype=np.float64), 6), axis=0)
    tol = 1e-5
    dominated = [bool(np.any(np.all(leaves >= v - tol, axis=1) & np.any(leaves > v + tol, axis=1))) for v in reached]
    out["nondominated_distinct"] = float(len(reached) - sum(dominated))
    return out


def run_setting(run: Path) -> dict[str, Any]:
    """The run's config, checked to be a greedy Fruit-Tree run on a test grid."""
    config = json.loads((run / "config.json").read_text())
    if config.get("env") != "fruit-tree":
        raise ValueError(f"{run}: expected a fruit-tree run, got env {config.get('env')!r}")
    return config


def ceilings(k: int, depth: int, gamma: float, resolution: float) -> dict[str, dict[str, float]]:
    """The perfect policies' scores (``pcrl.oracles.fruit_tree_ceilings``) and the leaf HV."""
    return fruit_tree_ceilings(k, depth=depth, gamma=gamma, resolution=resolution, kinds=("ls", "aligned", "supported"))


def verdict(k: int, mean: dict[str, float], ceil: dict[str, dict[str, float]]) -> dict[str, bool]:
    """Issue 15's targets for one group's means."""
    if k == 6:
        return {
            "hv": mean["hypervolume"] >= K6_HV_SHARE * ceil["leaves"]["hypervolume"],
            "cs": mean["cosine_similarity"] >= K6_CS,
        }
    return {
        "hv": mean["hypervolume"] > ceil["ls"]["hypervolume"],
        "cs": mean["cosine_similarity"] > ceil["ls"]["cosine_similarity"],
        "distinct": mean["distinct_values"] >= DISTINCT_SHARE * ceil["aligned"]["distinct_values"],
        "distinct_nd": mean["nondominated_distinct"] >= DISTINCT_SHARE * ceil["aligned"]["distinct_values"],
    }


def summarize(values: list[dict[str, float]]) -> tuple[dict[str, float], dict[str, float]]:
    """Mean and sample std (0 for one run) of each metric."""
    mean = {key: statistics.fmean(v[key] for v in values) for key in values[0]}
    std = {key: statistics.stdev([v[key] for v in values]) if len(values) > 1 else 0.0 for key in values[0]}
    return mean, std


def calibrate(run: Path) -> None:
    """``pcrl calibrate RUN --faces`` and ``pcrl eval --calibrated RUN``, as the CLI runs them."""
    from pcrl.calibrate import calibrate_run, evaluate_calibrated
    from pcrl.evaluate import write_eval

    calibrate_run(run, faces=True, plots=False)
    result, stem = evaluate_calibrated(run)
    write_eval(run, result, stem)


#: Config fields that do not make another setting: the seed and what only reports or logs.
NOT_SETTINGS = ("seed", "select_every", "progress", "tensorboard")


def flat_settings(config: dict[str, Any]) -> dict[str, Any]:
    """The config's fields with the algorithm's nested ones as ``algo.field``, less ``NOT_SETTINGS``."""
    out = {}
    for name, value in config.items():
        if isinstance(value, dict):
            out.update({f"{name}.{inner}": v for inner, v in value.items()})
        elif name not in NOT_SETTINGS:
            out[name] = value
    return out


def table(runs: list[Path], *, do_calibrate: bool = False) -> list[dict[str, Any]]:
    """One row per (setting, protocol): the runs' mean ± std, the ceilings and the verdict.

    Runs whose configs differ only in the seed (and ``NOT_SETTINGS``) form one setting; a row's
    ``setting`` holds the fields in which the settings of these runs differ.
    """
    groups: dict[str, list[Path]] = {}
    configs: dict[str, dict[str, Any]] = {}
    for run in runs:
        config = run_setting(run)
        if config.get("eval_stochastic"):
            raise ValueError(f"{run}: expected a greedy evaluation (eval_stochastic false), got a stochastic one")
        key = json.dumps(flat_settings(config), sort_keys=True)
        groups.setdefault(key, []).append(run)
        configs[key] = flat_settings(config)
    varying = sorted(
        {name for c in configs.values() for name in c if len({str(o.get(name)) for o in configs.values()}) > 1}
    )
    order = sorted(groups, key=lambda key: (configs[key]["reward_dim"], configs[key]["method"], key))
    rows = []
    for key in order:
        members, config = groups[key], configs[key]
        k, method = int(config["reward_dim"]), str(config["method"])
        depth, gamma, resolution = int(config["depth"]), float(config["eval_gamma"]), float(config["eval_resolution"])
        ceil = ceilings(k, depth, gamma, resolution)
        leaves = leaf_values(k, depth, gamma)
        for protocol, name in (("greedy", "eval.json"), ("calibrated", "eval-calibrated.json")):
            found = []
            for run in members:
                if protocol == "calibrated" and not (run / name).exists() and do_calibrate:
                    calibrate(run)
                if (run / name).exists():
                    found.append((run, read_eval(run / name, leaves)))
            if not found:
                continue
            mean, std = summarize([v for _, v in found])
            rows.append(
                {
                    "k": k,
                    "method": method,
                    "setting": {name: config.get(name) for name in varying},
                    "protocol": protocol,
                    "runs": [str(run) for run, _ in found],
                    "mean": mean,
                    "std": std,
                    "per_run": [v for _, v in found],
                    "ceilings": ceil,
                    "targets": verdict(k, mean, ceil),
                }
            )
    return rows


def print_table(rows: list[dict[str, Any]]) -> None:
    mark = {True: "yes", False: "no"}
    settings = list(dict.fromkeys(json.dumps(row["setting"], sort_keys=True) for row in rows))
    print(
        f"{'k':>2} {'method':>7} {'set':>3} {'protocol':>10} {'n':>2} {'HV':>18} {'CS':>16} {'distinct':>8} "
        f"{'(nd)':>6}  targets"
    )
    for row in rows:
        mean, std = row["mean"], row["std"]
        targets = ", ".join(f"{name} {mark[ok]}" for name, ok in row["targets"].items())
        index = settings.index(json.dumps(row["setting"], sort_keys=True))
        print(
            f"{row['k']:>2} {row['method']:>7} {chr(ord('A') + index % 26):>3} {row['protocol']:>10} "
            f"{len(row['runs']):>2} "
            f"{mean['hypervolume']:>9.1f} ± {std['hypervolume']:>6.1f} "
            f"{mean['cosine_similarity']:>7.4f} ± {std['cosine_similarity']:.4f} "
            f"{mean['distinct_values']:>8.1f} {mean['nondominated_distinct']:>6.1f}  {targets}"
        )
    if len(settings) > 1:
        print("\nsettings (the fields in which they differ):")
        for index, setting in enumerate(settings):
            print(f"  {chr(ord('A') + index % 26)}: " + ", ".join(f"{k}={v}" for k, v in json.loads(setting).items()))
    shown = sorted({row["k"] for row in rows})
    print("\nceilings (perfect greedy policies, pcrl.oracles): HV / CS / distinct")
    for k in shown:
        ceil = next(row["ceilings"] for row in rows if row["k"] == k)
        parts = [
            f"{kind} {ceil[kind]['hypervolume']:.1f} / {ceil[kind]['cosine_similarity']:.3f} / "
            f"{int(ceil[kind]['distinct_values'])}"
            for kind in ("ls", "aligned", "supported")
        ]
        print(f"  k = {k}: leaf HV {ceil['leaves']['hypervolume']:.1f}; " + "; ".join(parts))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run directories of pcrl train fruit-tree")
    parser.add_argument("--calibrate", action="store_true", help="calibrate (App. H, faces) runs that lack it first")
    parser.add_argument("--json", type=Path, help="also write the rows to this JSON file")
    args = parser.parse_args(argv)
    for run in args.runs:
        if not (run / "eval.json").exists():
            parser.error(f"runs: expected finished run directories (with eval.json), got {run}")
    rows = table(args.runs, do_calibrate=args.calibrate)
    print_table(rows)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
