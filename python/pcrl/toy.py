"""The two-objective MOO toy problem of the paper's App. G, run with every pcrl direction.

``python -m pcrl.toy`` (or ``pcrl toy``) runs PreCo, MGDA, SDMGrad, CAGrad and LS from the
three initial points of App. G, (-8.5, 7.5), (-8.5, 5) and (9, 9), for each preference p
(default: [0.4, 0.6], [0.9, 0.1] and [0.1, 0.9], those of Figs. 12-13), with Adam
(lr 0.002, 70 000 iterations) and zero-mean Gaussian noise on every objective gradient
(MGDA runs noise-free, as in App. G). It writes ``toy.png``, a figure like Figs. 11-13
(trajectories over the contours of the mean loss, and the Pareto front with the ray of p),
and ``toy.json`` with the final points (written atomically). The optimization loop, Adam
and the directions all run in the C++ core (``pcrl_core.toy_optimize``).

Losses and maximized values
---------------------------
App. G states the problem as two losses L1, L2 to be minimized; pcrl maximizes, so the
toy's objective values are **v = -L**. This is what App. G implies: Fig. 12 plots the
front in the (L1, L2) plane with the ray of p through the origin, and the point PreCo
reaches is where that ray meets the front. On the front L lies in about [-20, -0.4]^2, so
v = -L is positive there, the ray of p meets the front for every p in the open simplex
with p_1 / p_2 between about 0.02 and 50, and Psi(p, v) (eq. 8) is maximal (= 0) exactly at
that meeting point. An offset v = c - L would move the meeting point by an arbitrary c
that App. G never names.

Where pcrl departs from the printed App. G (see ``pcrl/toy_problem.hpp``): the
quadratic terms h1, h2 use 0.1 (-x2 - 8)^2 (as printed, with x1, the losses have no finite
Pareto set), and g2 uses "+tanh(-x2)", which makes the problem mirror-symmetric,
L1(x1, x2) = L2(-x1, x2); both follow the CAGrad / SDMGrad setting App. G says it reuses.

Every method gets the same preference p (the PCRL scheme); with p = [0.5, 0.5], LS and
SDMGrad optimize App. G's mean loss L0 = (L1 + L2) / 2. PreCo's lambda rises linearly from
``lam_start`` to ``lam`` over the run: it first reaches the front, then slides along it to
the ray of p (App. G, Fig. 13).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import pcrl_core
from pcrl.config import field_docs
from pcrl.io import atomic_write_bytes

#: The methods the command runs by default (the five of App. G's comparison).
DEFAULT_METHODS = ("preco", "mgda", "sdmgrad", "cagrad", "ls")

#: The preferences of Figs. 12a, 12b and 13.
DEFAULT_PREFERENCES = ((0.4, 0.6), (0.9, 0.1), (0.1, 0.9))

#: Display names of the methods in the figure.
METHOD_LABELS = {
    "preco": "PreCo",
    "mgda": "MGDA",
    "sdmgrad": "SDMGrad",
    "cagrad": "CAGrad",
    "ls": "LS",
    "epo": "EPO",
}


@dataclass
class ToyConfig:
    """Settings of one toy run (defaults: App. G where it gives them, else pcrl's own)."""

    iterations: int = 70000
    """Adam steps per run (App. G: 70 000)."""
    lr: float = 0.002
    """Adam learning rate (App. G: 0.002)."""
    noise_std: float = 0.05
    """Std of the Gaussian noise on each entry of each objective gradient (pcrl's choice; App. G gives none)."""
    noiseless_mgda: bool = True
    """Run MGDA without gradient noise, as App. G does."""
    lam: float = 100.0
    """PreCo / SDMGrad weight lambda at the last step (pcrl's choice)."""
    lam_start: float = 0.0
    """Lambda at the first step; it rises linearly to lam (App. G, Fig. 13: PreCo reaches the front first)."""
    eps: float = 1e-4
    """EPO's similarity threshold epsilon (only with --methods epo)."""
    c: float = 0.5
    """CAGrad's ball constant c in (0, 1)."""
    seed: int = 0
    """Seed of the gradient noise; every run of one command uses this seed."""
    record_every: int = 100
    """Keep every record_every-th iterate of each trajectory."""


def run(
    methods: Sequence[str] = DEFAULT_METHODS,
    preferences: Sequence[Sequence[float]] = DEFAULT_PREFERENCES,
    config: ToyConfig | None = None,
) -> list[dict[str, Any]]:
    """Runs every (preference, method, initial point) and returns one record per run.

    Each record holds ``method``, ``p``, ``start``, ``steps``, ``x`` and ``losses`` (the
    recorded trajectory from ``pcrl_core.toy_optimize``) and the final ``x``, ``losses``,
    ``v = -losses`` and ``psi = Psi(p, v)``.
    """
    config = config or ToyConfig()
    starts = pcrl_core.toy_initial_points()
    records = []
    for p in preferences:
        p_arr = np.asarray(p, dtype=np.float64)
        for method in methods:
            noise = 0.0 if (method == "mgda" and config.noiseless_mgda) else config.noise_std
            for start in starts:
                traj = pcrl_core.toy_optimize(
                    method,
                    start,
                    p_arr,
                    config.iterations,
                    config.lr,
                    config.seed,
                    config.lam,
                    lam_start=config.lam_start,
                    noise_std=noise,
                    eps=config.eps,
                    c=config.c,
                    record_every=config.record_every,
                )
                final_losses = traj["losses"][-1]
                v = -final_losses
                records.append(
                    {
                        "method": method,
                        "p": p_arr,
                        "start": np.array(start),
                        "steps": traj["steps"],
                        "x": traj["x"],
                        "losses": traj["losses"],
                        "final_x": traj["x"][-1],
                        "final_losses": final_losses,
                        "final_v": v,
                        "psi": float(pcrl_core.psi(p_arr, v)),
                    }
                )
    return records


def psi_optimal_point(p: Sequence[float], front_losses: np.ndarray) -> int:
    """Returns the row of ``front_losses`` (n, 2) whose v = -L maximizes Psi(p, v)."""
    p_arr = np.asarray(p, dtype=np.float64)
    scores = [pcrl_core.psi(p_arr, -row) for row in front_losses]
    return int(np.argmax(scores))


def summarize(
    records: list[dict[str, Any]], config: ToyConfig, front_x: np.ndarray, front_losses: np.ndarray
) -> dict[str, Any]:
    """Builds the JSON document: settings, the Psi-optimal front point of each p, final points."""
    preferences = []
    seen: set[tuple[float, ...]] = set()
    for rec in records:
        key = tuple(rec["p"].tolist())
        if key in seen:
            continue
        seen.add(key)
        k = psi_optimal_point(rec["p"], front_losses)
        preferences.append(
            {"p": list(key), "psi_optimal_x": front_x[k].tolist(), "psi_optimal_losses": front_losses[k].tolist()}
        )
    optimum = {tuple(item["p"]): np.asarray(item["psi_optimal_losses"]) for item in preferences}
    runs = []
    for rec in records:
        target = optimum[tuple(rec["p"].tolist())]
        runs.append(
            {
                "method": rec["method"],
                "p": rec["p"].tolist(),
                "start": rec["start"].tolist(),
                "final_x": rec["final_x"].tolist(),
                "final_losses": rec["final_losses"].tolist(),
                "final_v": rec["final_v"].tolist(),
                "psi": rec["psi"],
                "distance_to_psi_optimum": float(np.linalg.norm(rec["final_losses"] - target)),
            }
        )
    return {
        "problem": "App. G two-objective toy; losses L minimized, values v = -L maximized",
        "config": dataclasses.asdict(config),
        "preferences": preferences,
        "runs": runs,
    }


def plot(
    records: list[dict[str, Any]],
    path: Path,
    front_x: np.ndarray,
    front_losses: np.ndarray,
    dpi: int = 80,
) -> None:
    """Draws the figure: per preference, one contour panel per method and the front panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(dict.fromkeys(rec["method"] for rec in records))
    prefs = list(dict.fromkeys(tuple(rec["p"].tolist()) for rec in records))
    # Contours of the mean loss L0 = (L1 + L2) / 2 on [-10, 10]^2, as in Fig. 11.
    n = 241
    grid = np.linspace(-10.0, 10.0, n)
    gx, gy = np.meshgrid(grid, grid)
    mean_loss = pcrl_core.toy_losses(np.column_stack([gx.ravel(), gy.ravel()])).mean(axis=1).reshape(n, n)
    starts = pcrl_core.toy_initial_points()

    cols = len(methods) + 1
    fig, axes = plt.subplots(len(prefs), cols, figsize=(3.1 * cols, 3.1 * len(prefs)), squeeze=False)
    for row, p in enumerate(prefs):
        mine = [rec for rec in records if tuple(rec["p"].tolist()) == p]
        k_opt = psi_optimal_point(p, front_losses)
        for col, method in enumerate(methods):
            ax = axes[row][col]
            ax.contour(gx, gy, mean_loss, levels=18, cmap="viridis", linewidths=0.8)
            ax.plot(front_x[:, 0], front_x[:, 1], color="0.55", linewidth=4, zorder=1)
            ax.plot(*front_x[k_opt], marker="*", color="tab:blue", markersize=13, zorder=6)
            for rec in (r for r in mine if r["method"] == method):
                colors = plt.cm.autumn(np.linspace(0.0, 1.0, len(rec["x"])))
                ax.scatter(rec["x"][:, 0], rec["x"][:, 1], c=colors, s=2, zorder=4)
            ax.scatter(starts[:, 0], starts[:, 1], color="k", s=25, zorder=5)
            ax.set_xlim(-10, 10)
            ax.set_ylim(-10, 10)
            ax.set_aspect("equal")
            ax.set_title(f"{METHOD_LABELS.get(method, method)}, p = [{p[0]:g}, {p[1]:g}]", fontsize=9)
            ax.tick_params(labelsize=7)
        # The objective plane: the front, the ray L = -t p, every method's final points.
        ax = axes[row][-1]
        ax.plot(front_losses[:, 0], front_losses[:, 1], color="0.55", linewidth=4, label="Pareto front", zorder=1)
        t = np.linspace(0.0, 1.15 * np.abs(front_losses).max() / max(p), 2)
        ax.plot(-t * p[0], -t * p[1], color="tab:blue", linewidth=1.2, label="ray of p", zorder=2)
        for rec in (r for r in mine if r["method"] == "preco"):
            colors = plt.cm.autumn(np.linspace(0.0, 1.0, len(rec["losses"])))
            ax.scatter(rec["losses"][:, 0], rec["losses"][:, 1], c=colors, s=2, zorder=3)
        markers = ["o", "s", "^", "D", "v", "P"]
        for j, method in enumerate(methods):
            ends = np.array([r["final_losses"] for r in mine if r["method"] == method])
            ax.scatter(
                ends[:, 0],
                ends[:, 1],
                marker=markers[j % len(markers)],
                s=28,
                facecolors="none",
                edgecolors=f"C{j}",
                label=METHOD_LABELS.get(method, method),
                zorder=5,
            )
        # Wide enough for runs stuck above the axis (L > 0) to show too.
        top = max(2.0, max(float(np.max(r["final_losses"])) for r in mine) + 1.0)
        ax.set_xlim(-21, top)
        ax.set_ylim(-21, top)
        ax.set_aspect("equal")
        ax.set_xlabel("$L_1$", fontsize=8)
        ax.set_ylabel("$L_2$", fontsize=8)
        ax.set_title(f"objective plane, p = [{p[0]:g}, {p[1]:g}]", fontsize=9)
        ax.tick_params(labelsize=7)
    fig.suptitle(
        "App. G toy: trajectories (red to yellow) over the mean-loss contours; gray: Pareto set/front;"
        " blue star: where the ray of p meets the front",
        fontsize=10,
    )
    # One legend for the objective-plane panels, below the grid.
    handles, labels = axes[0][-1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.03, 1, 0.97))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    os.replace(tmp, path)


def _parse_preference(text: str) -> tuple[float, float]:
    """Parses "0.4,0.6" into a preference pair."""
    try:
        parts = tuple(float(s) for s in text.split(","))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected two numbers like 0.4,0.6, got {text!r}") from err
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected two numbers like 0.4,0.6, got {text!r}")
    return parts  # type: ignore[return-value]


def build_parser() -> argparse.ArgumentParser:
    """Returns the command's parser; one flag per ToyConfig field, help from its docstring."""
    parser = argparse.ArgumentParser(
        prog="python -m pcrl.toy",
        description="Run PreCo, MGDA, SDMGrad, CAGrad and LS on the two-objective toy problem of App. G "
        "and write toy.png and toy.json.",
    )
    parser.add_argument("--out", default="runs/toy", help="output folder (default: runs/toy)")
    parser.add_argument(
        "--methods",
        default=",".join(DEFAULT_METHODS),
        help=f"comma-separated methods among {', '.join(pcrl_core.toy_methods())} (default: %(default)s)",
    )
    parser.add_argument(
        "--p",
        action="append",
        type=_parse_preference,
        metavar="P1,P2",
        help="a preference (repeat for several; default: 0.4,0.6 0.9,0.1 0.1,0.9)",
    )
    parser.add_argument("--no-plot", action="store_true", help="write toy.json only")
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")
    docs = field_docs(ToyConfig)
    for field in dataclasses.fields(ToyConfig):
        flag = "--" + field.name.replace("_", "-")
        if field.type in (bool, "bool"):
            parser.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=field.default, help=docs[field.name]
            )
        else:
            kind = {"int": int, "float": float}[field.type if isinstance(field.type, str) else field.type.__name__]
            parser.add_argument(
                flag, type=kind, default=field.default, help=f"{docs[field.name]} (default: {field.default})"
            )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the toy comparison from command-line arguments and returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in methods if m not in pcrl_core.toy_methods()]
    if unknown or not methods:
        parser.error(f"--methods: expected names among {', '.join(pcrl_core.toy_methods())}, got {args.methods!r}")
    preferences = args.p or list(DEFAULT_PREFERENCES)
    config = ToyConfig(**{f.name: getattr(args, f.name) for f in dataclasses.fields(ToyConfig)})
    out = Path(args.out)

    start = time.perf_counter()
    try:
        records = run(methods, preferences, config)
    except ValueError as err:
        parser.error(str(err))
    elapsed = time.perf_counter() - start
    front_x, front_losses = pcrl_core.toy_pareto_set(4001)
    document = summarize(records, config, front_x, front_losses)
    document["optimize_seconds"] = elapsed
    atomic_write_bytes(out / "toy.json", (json.dumps(document, indent=2) + "\n").encode("utf-8"))
    if not args.no_plot:
        plot(records, out / "toy.png", front_x, front_losses)

    if not args.quiet:
        print(f"{len(records)} runs of {config.iterations} Adam steps in {elapsed:.2f} s")
        for pref in document["preferences"]:
            p = pref["p"]
            print(f"p = [{p[0]:g}, {p[1]:g}]: Psi-optimal front point L = {np.round(pref['psi_optimal_losses'], 3)}")
            for method in methods:
                runs = [r for r in document["runs"] if r["method"] == method and r["p"] == p]
                dist = ", ".join(f"{r['distance_to_psi_optimum']:.3f}" for r in runs)
                print(f"  {METHOD_LABELS.get(method, method):8s} distance of the 3 final L to it: {dist}")
        written = [out / "toy.json"] + ([] if args.no_plot else [out / "toy.png"])
        print("wrote " + ", ".join(str(p) for p in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
