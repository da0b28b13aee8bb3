"""The ``pcrl`` command: train, eval, plot, toy and bench.

Examples::

    pcrl train fruit-tree --preset quick                 # a few minutes; prints HV and CS
    pcrl train fruit-tree --reward-dim 6 --method preco --seed 0   # the paper's budget
    pcrl train --resume runs/fruit-tree-6d-preco-s0       # continue after a kill
    pcrl eval runs/fruit-tree-6d-preco-s0 [more runs...]  # HV, CS (+ ONR across runs)
    pcrl plot runs/fruit-tree-6d-preco-s0                 # Fig. 4-style figures
    pcrl train mo-reacher --method epo --seed 1

Every hyper-parameter of ``pcrl.config.TrainConfig`` is a ``--flag`` of ``pcrl train``; its
help text is the field's docstring.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from pcrl.config import ENV_IDS, PRESETS, TrainConfig, add_config_arguments, build_config


def _parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The top-level parser and the parser of each sub-command, by name."""
    parser = argparse.ArgumentParser(prog="pcrl", description="Preference-controllable multi-objective RL.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{train,eval,plot,toy,bench}")

    train = sub.add_parser("train", help="train one preference-conditioned agent",
                           description="Train one PCRL-PPO agent conditioned on a preference p.")
    train.add_argument("env_name", nargs="?", choices=sorted(ENV_IDS), metavar="ENV",
                       help=f"environment: {', '.join(sorted(ENV_IDS))}")
    train.add_argument("--preset", choices=sorted(PRESETS),
                       help="hyper-parameter preset (default: the env's paper table; 'quick': a small budget)")
    train.add_argument("--run-dir", help="run directory (default: RUNS_ROOT/<env>-<m>d-<method>-s<seed>)")
    train.add_argument("--runs-root", default="runs", help="parent of the default run directory (default: runs)")
    train.add_argument("--resume", metavar="RUN", help="continue the run in RUN from its last checkpoint")
    train.add_argument("--overwrite", action="store_true", help="delete an existing run directory first")
    train.add_argument("--no-eval", action="store_true", help="skip the final evaluation")
    train.add_argument("--no-plots", action="store_true", help="skip the figures")
    add_config_arguments(train, skip=("env",))

    ev = sub.add_parser("eval", help="evaluate runs on the test-preference grid",
                        description="HV, CS, distinct values (and ONR across runs) on the test grid.")
    ev.add_argument("runs", nargs="+", metavar="RUN", help="run directories")
    ev.add_argument("--episodes", type=_positive_int, help="episodes per test preference (default: the run's)")
    ev.add_argument("--stochastic", action="store_true", help="sample actions instead of the policy's mode")
    ev.add_argument("--resolution", type=float, help="grid step of the test preferences (default 0.1)")
    ev.add_argument("--agent", choices=("final", "best"), default="final",
                    help="the agent at the end of training (default) or the best one kept by --select-every; "
                         "the best agent's files are named best-eval*.json/csv")

    plot = sub.add_parser("plot", help="draw the figures of a run",
                          description="Pareto-front views (Fig. 4) and, for MO-Reacher, tip heatmaps (Fig. 6).")
    plot.add_argument("run", metavar="RUN", help="run directory")
    plot.add_argument("--out", help="output folder (default: RUN/figures)")

    toy = sub.add_parser("toy", help="the two-objective toy problem of App. G (pcrl.toy)", add_help=False)
    toy.add_argument("toy_args", nargs=argparse.REMAINDER)

    bench = sub.add_parser("bench", help="time the training loop (rollouts and updates) on a small budget")
    bench.add_argument("--method", default="preco", choices=("preco", "ls", "sdmgrad", "epo", "cagrad", "mgda"))
    bench.add_argument("--reward-dim", type=_positive_int, default=6)
    bench.add_argument("--rounds", type=_positive_int, default=10, help="rounds to time (default 10)")
    return parser, {"train": train, "eval": ev, "plot": plot, "toy": toy, "bench": bench}


def _positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _config_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The config fields the user set on the command line."""
    names = TrainConfig.__dataclass_fields__.keys()
    return {k: getattr(args, k) for k in names if k != "env" and getattr(args, k, None) is not None}


def _print_metrics(name: str, metrics: dict[str, Any]) -> None:
    """One readable line per metric."""
    print(f"{name}:")
    for key in sorted(metrics):
        value = metrics[key]
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"  {key} = {text}")


def _evaluate_run(run_dir: Path, *, episodes: int | None = None, stochastic: bool | None = None,
                  resolution: float | None = None, write: bool = True, which: str = "final") -> tuple[Any, str]:
    """Evaluates the agent of a run; returns the result and its file stem (``eval.eval_stem``).

    Writes <stem>.json / <stem>.csv when ``write``: eval.json for the run's own protocol, and
    best-<stem> for the best agent of a run trained with ``--select-every`` (``which="best"``).
    """
    from pcrl.agent import load
    from pcrl.evaluate import eval_stem, evaluate_agent, write_eval

    agent = load(run_dir, which=which)
    config = agent.config
    result = evaluate_agent(agent, config, stochastic=stochastic, episodes=episodes, resolution=resolution)
    stem = eval_stem(config, result.metrics["eval/stochastic"], int(result.metrics["eval/episodes_per_preference"]),
                     resolution)
    if which == "best":
        stem = "best-" + stem
    if write:
        write_eval(run_dir, result, stem)
    return result, stem


def cmd_train(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``pcrl train``: train (or resume), then evaluate and plot."""
    from pcrl import io as pio
    from pcrl.algos.ppo import PPOTrainer

    overrides = _config_overrides(args)
    if args.resume:
        run_dir = Path(args.resume)
        if overrides or args.env_name or args.preset:
            parser.error("train --resume RUN: the run's config.json is used; give no ENV, --preset or settings")
        if not (run_dir / pio.CONFIG_FILE).exists():
            parser.error(f"train --resume: {str(run_dir)!r} is not a pcrl run directory (no config.json)")
        config = TrainConfig.from_dict(pio.read_json(run_dir / pio.CONFIG_FILE))
    else:
        if not args.env_name:
            parser.error("train: give an ENV (fruit-tree or mo-reacher) or --resume RUN")
        try:
            config = build_config(args.env_name, args.preset, overrides)
        except ValueError as error:
            parser.error(f"train: {error}")
        run_dir = Path(args.run_dir) if args.run_dir else Path(args.runs_root) / config.default_run_name()
        if run_dir.exists() and any(run_dir.iterdir()):
            if not args.overwrite:
                parser.error(f"train: {str(run_dir)!r} already exists; use --resume {run_dir} to continue "
                             f"or --overwrite to start again")
            shutil.rmtree(run_dir)
    start = time.perf_counter()
    trainer = PPOTrainer(config, run_dir)
    try:
        if args.resume:
            trainer.resume()
        trainer.train()
    finally:
        trainer.close()
    train_s = time.perf_counter() - start
    print(f"trained {run_dir} in {train_s:.1f} s ({trainer.total_steps} env steps, {trainer.total_updates} updates)")
    if not args.no_eval:
        result, _ = _evaluate_run(run_dir)
        _print_metrics(f"evaluation of {run_dir}", result.metrics)
        log = pio.MetricsLog(run_dir, offset=(run_dir / pio.METRICS_FILE).stat().st_size)
        log.write({**result.metrics, "train_wall_s": train_s})
        log.close()
    if config.select_every and (run_dir / pio.BEST_JSON).exists():
        # The selection already evaluated the kept agent and wrote best-eval.json.
        best = pio.read_json(run_dir / pio.BEST_JSON)
        _print_metrics(f"evaluation of the best agent (round {best['round']}, by {best['metric']}) of {run_dir}",
                       best["metrics"])
    if not args.no_plots and not args.no_eval:
        from pcrl.plots import plot_run

        for path in plot_run(run_dir):
            print(f"wrote {path}")
    return 0


def cmd_eval(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``pcrl eval``: metrics of each run, and ONR across them."""
    from pcrl import io as pio
    from pcrl.evaluate import onr_across, write_eval

    for run in args.runs:
        if not (Path(run) / pio.CONFIG_FILE).exists():
            parser.error(f"eval: {run!r} is not a pcrl run directory (no config.json)")
    if args.resolution is not None and not 0.0 < args.resolution <= 1.0:
        parser.error(f"eval --resolution: expected a value in (0, 1], got {args.resolution}")
    if args.agent == "best":
        for run in args.runs:
            if not (Path(run) / pio.BEST_MODEL_FILE).exists():
                parser.error(f"eval --agent best: {run!r} has no {pio.BEST_MODEL_FILE} "
                             f"(train it with --select-every N to keep its best agent)")
    evaluated = [_evaluate_run(Path(run), episodes=args.episodes, stochastic=args.stochastic or None,
                               resolution=args.resolution, write=False, which=args.agent) for run in args.runs]
    results = [result for result, _ in evaluated]
    if len(results) > 1:
        for result, onr in zip(results, onr_across([r.values for r in results])):
            result.metrics["eval/onr"] = onr
    for run, (result, stem) in zip(args.runs, evaluated):
        # The run's own protocol rewrites eval.json; another one gets files of its own.
        write_eval(Path(run), result, stem)
        _print_metrics(run, result.metrics)
        print(f"wrote {Path(run) / (stem + '.json')}")
    return 0


def cmd_plot(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``pcrl plot``: the run's figures."""
    from pcrl import io as pio
    from pcrl.plots import plot_run

    run_dir = Path(args.run)
    if not (run_dir / pio.CONFIG_FILE).exists():
        parser.error(f"plot: {args.run!r} is not a pcrl run directory (no config.json)")
    for path in plot_run(run_dir, out_dir=args.out):
        print(f"wrote {path}")
    return 0


def cmd_bench(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``pcrl bench``: env steps per second of the training loop on Fruit-Tree."""
    import tempfile

    from pcrl.algos.ppo import PPOTrainer

    config = build_config("fruit-tree", None, {"method": args.method, "reward_dim": args.reward_dim,
                                                "num_preference_samples": 10 * args.rounds, "progress": False,
                                                "checkpoint_every": 10 ** 9})
    with tempfile.TemporaryDirectory() as tmp:
        trainer = PPOTrainer(config, tmp)
        start = time.perf_counter()
        trainer.train(progress=False)
        elapsed = time.perf_counter() - start
        trainer.close()
    print(json.dumps({"method": args.method, "reward_dim": args.reward_dim, "rounds": args.rounds,
                      "env_steps": trainer.total_steps, "updates": trainer.total_updates,
                      "seconds": round(elapsed, 3), "steps_per_s": round(trainer.total_steps / elapsed, 1),
                      "updates_per_s": round(trainer.total_updates / elapsed, 2)}))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pcrl`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "toy":
        from pcrl import toy

        return int(toy.main(argv[1:]) or 0)
    parser, subparsers = _parser()
    args = parser.parse_args(argv)
    handlers = {"train": cmd_train, "eval": cmd_eval, "plot": cmd_plot, "bench": cmd_bench}
    return handlers[args.command](args, subparsers[args.command])


__all__ = ["main"]
