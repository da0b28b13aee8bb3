"""The ``pcrl`` command: train, eval, plot, report, presets, toy and bench.

Examples::

    pcrl train fruit-tree --preset quick                 # about a minute; prints HV and CS
    pcrl train fruit-tree --reward-dim 6 --method preco --seed 0   # the paper's budget
    pcrl train --resume runs/fruit-tree-6d-preco-s0       # continue after a kill
    pcrl eval runs/fruit-tree-6d-preco-s0 [more runs...]  # HV, CS (+ ONR across runs)
    pcrl plot runs/fruit-tree-6d-preco-s0                 # Fig. 4-style figures
    pcrl report runs/fruit-tree-6d-preco-s0               # one self-contained HTML page
    pcrl calibrate runs/fruit-tree-6d-preco-s0            # App. H: fit the GP p -> v, store it
    pcrl eval --calibrated runs/fruit-tree-6d-preco-s0    # CS and HV before and after calibration
    pcrl presets                                         # what each preset sets
    pcrl train mo-reacher --method epo --seed 1

Every setting of ``pcrl.config`` (the run config and each algorithm's) is a ``--flag`` of
``pcrl train``; its help text is the field's docstring. The commands only parse arguments and
print: the work is ``pcrl.train`` (``pcrl.run``), ``pcrl.evaluate`` and ``pcrl.plots``, whose
exceptions become one-line messages and exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pcrl.config import build_config, setting_fields
from pcrl.envs.profiles import PROFILES
from pcrl.presets import PRESETS, describe_presets
from pcrl.registry import METHOD_NAMES


class CommandError(Exception):
    """A command cannot run as asked; the message says why (printed without the usage text)."""


def _parser() -> argparse.ArgumentParser:
    """The top-level parser with one sub-parser per command."""
    parser = argparse.ArgumentParser(prog="pcrl", description="Preference-controllable multi-objective RL.")
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="{train,eval,calibrate,plot,report,presets,toy,bench,sweep,reproduce}"
    )

    envs = ", ".join(f"{name} ({profile.description})" for name, profile in PROFILES.items())
    train = sub.add_parser(
        "train",
        help="train one preference-conditioned agent",
        description=f"Train one agent conditioned on a preference p. Environments: {envs}.",
        epilog="presets (--preset NAME; without it an env gets its paper preset):\n" + describe_presets(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    train.add_argument(
        "env_name", nargs="?", choices=list(PROFILES), metavar="ENV", help=f"environment: {', '.join(PROFILES)}"
    )
    train.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        help="hyper-parameter preset (default: the env's paper table; 'quick': a small budget); "
        "`pcrl presets` lists what each sets",
    )
    train.add_argument("--run-dir", help="run directory (default: RUNS_ROOT/<env>-<m>d-<method>-s<seed>)")
    train.add_argument("--runs-root", default="runs", help="parent of the default run directory (default: runs)")
    train.add_argument(
        "--resume",
        metavar="RUN",
        help="continue the run in RUN from its last checkpoint; with a larger budget (--total-steps N for td3, "
        "--num-preference-samples N for ppo) it extends a killed or finished run, whose final files move into "
        "RUN/budget-<old budget>/; the lambda schedule is re-derived from the new budget, so the result is not "
        "bit-identical to a run started at N",
    )
    train.add_argument("--overwrite", action="store_true", help="delete an existing run directory first")
    train.add_argument("--no-eval", action="store_true", help="skip the final evaluation")
    train.add_argument("--no-plots", action="store_true", help="skip the figures")
    from pcrl.config import add_config_arguments

    add_config_arguments(train, skip=("env",))

    ev = sub.add_parser(
        "eval",
        help="evaluate runs on the test-preference grid",
        description="HV, CS, distinct values (and ONR across runs) on the test grid.",
    )
    ev.add_argument("runs", nargs="+", metavar="RUN", help="run directories")
    ev.add_argument("--episodes", type=_positive_int, help="episodes per test preference (default: the run's)")
    how = ev.add_mutually_exclusive_group()
    how.add_argument("--stochastic", action="store_true", help="sample actions instead of the policy's mode")
    how.add_argument(
        "--mode",
        action="store_true",
        help="take the policy's mode (argmax action), also for a run that evaluates sampled actions (eval_stochastic)",
    )
    ev.add_argument("--resolution", type=float, help="grid step of the test preferences (default 0.1)")
    ev.add_argument(
        "--agent",
        choices=("final", "best"),
        default="final",
        help="the agent at the end of training (default) or the best one kept by --select-every; "
        "the best agent's files are named best-eval*.json/csv",
    )
    ev.add_argument(
        "--calibrated",
        action="store_true",
        help="act on the calibrated preferences of `pcrl calibrate RUN` (App. H); writes "
        "eval-calibrated*.json/csv and figures/calibration_front.png, and prints CS and HV before "
        "and after",
    )

    cal = sub.add_parser(
        "calibrate",
        help="learn which preferences the agent reaches and steer it there (App. H)",
        description="Roll the agent out on the simplex corners and N preferences uniform on the simplex, fit a "
        "Gaussian process p -> v (scikit-learn; pip install 'pcrl[calibrate]') and store "
        "it with the run (calibration.json). pcrl.load(RUN, calibrated=True) and "
        "`pcrl eval --calibrated RUN` then give the agent, for a desired p, the input p' "
        "that maximizes the expected similarity of eq. 42.",
    )
    cal.add_argument("run", metavar="RUN", help="run directory")
    cal.add_argument("--samples", type=_positive_int, help="sampled preferences besides the m corners (default 50 m)")
    cal.add_argument(
        "--faces",
        action="store_true",
        help="sample the simplex's faces too, as often as the test grid's preferences lie on them (default: the "
        "open simplex, App. H's choice)",
    )
    cal.add_argument("--episodes", type=_positive_int, help="episodes per preference (default: the run's evaluation's)")
    cal.add_argument(
        "--seed",
        type=_nonnegative_int,
        help="seed of the preferences, envs, GP restarts and Monte Carlo draws (default: the run's seed)",
    )
    cal.add_argument(
        "--agent",
        choices=("final", "best"),
        default="final",
        help="calibrate the final agent (default) or the best one (best-calibration.json)",
    )
    cal.add_argument("--stochastic", action="store_true", help="calibrate the sampling policy instead of its mode")
    cal.add_argument(
        "--similarity",
        choices=("cosine", "psi"),
        default="cosine",
        help="what eq. 42 maximizes in expectation: cos(p, v), the CS metric's (default), or Psi (eq. 8)",
    )
    cal.add_argument(
        "--candidates",
        choices=("auto", "grid", "samples"),
        default="auto",
        help="inputs p' searched: a fine grid refined by pattern search, the sampled preferences only, "
        "or auto (samples when the sampled values are few discrete outcomes, else grid)",
    )
    cal.add_argument(
        "--nondominated",
        action="store_true",
        help="steer only to observed outcomes that no other observed outcome dominates (discrete-outcome agents; "
        "default: any observed outcome)",
    )
    cal.add_argument(
        "--candidate-samples",
        type=_nonnegative_int,
        help="observed candidates rolled out besides the samples when the agent's outcomes are discrete "
        "(default 4000 m, on the simplex and its faces; 0 for none)",
    )
    cal.add_argument("--no-plots", action="store_true", help="skip the GP-fit figure")

    distill = sub.add_parser(
        "distill",
        help="train one network that acts as the calibrated agent (no GP at run time)",
        description="Sample preferences on the simplex and its faces, roll the run's agent out at the calibrated "
        "input p'(p) of eq. 42 (pcrl calibrate RUN first), and train a copy of its actor to take those "
        "actions from p itself. Writes a new run directory (config.json, model.pt, distill.json, eval.json) "
        "that pcrl eval and pcrl.load read like any run. PCRL-PPO runs calibrated on the policy's mode.",
    )
    distill.add_argument("run", metavar="RUN", help="run directory (calibrated)")
    distill.add_argument("--out", help="the new run directory (default RUN-distilled; must not exist)")
    distill.add_argument(
        "--agent", choices=("final", "best"), default="final", help="distill the final (default) or the best agent"
    )
    distill.add_argument("--samples", type=_positive_int, help="sampled preferences (default 5000 m)")
    distill.add_argument("--epochs", type=_positive_int, default=20, help="training epochs (default 20)")
    distill.add_argument("--lr", type=float, default=1e-3, help="Adam's initial learning rate, decayed to 0 (1e-3)")
    distill.add_argument("--batch-size", type=_positive_int, default=256, help="minibatch rows (default 256)")
    distill.add_argument(
        "--seed", type=_nonnegative_int, help="seed of the preferences, envs and row order (default: the run's)"
    )

    plot = sub.add_parser(
        "plot",
        help="draw the figures of a run",
        description="Pareto-front views (Fig. 4) and, where the env has them, position heatmaps (Fig. 6).",
    )
    plot.add_argument("run", metavar="RUN", help="run directory")
    plot.add_argument("--out", help="output folder (default: RUN/figures)")

    report = sub.add_parser(
        "report",
        help="write one self-contained HTML page about a run (or a sweep)",
        description="One HTML page that opens offline: the summary, an interactive front, a "
        "preference slider, the figures, the metrics and the config. Given a sweep "
        "directory (one with sweep.json), writes the sweep's report instead.",
    )
    report.add_argument("path", metavar="RUN", help="run directory (or sweep directory)")
    report.add_argument("--out", help="the page's path (default: RUN/report.html; runs only)")

    sub.add_parser("presets", help="list the presets and what each one sets")

    sub.add_parser("toy", help="the two-objective toy problem of App. G (pcrl.toy)", add_help=False)

    bench = sub.add_parser("bench", help="time the training loop (rollouts and updates) on a small budget")
    bench.add_argument("--method", default="preco", choices=METHOD_NAMES)
    bench.add_argument("--reward-dim", type=_positive_int, default=6)
    bench.add_argument("--rounds", type=_positive_int, default=10, help="rounds to time (default 10)")

    _add_sweep_parsers(sub)
    return parser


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
    """The settings the user set on the command line."""
    return {k: getattr(args, k) for k in setting_fields() if k != "env" and getattr(args, k, None) is not None}


def _print_metrics(name: str, metrics: dict[str, Any]) -> None:
    """One readable line per metric."""
    print(f"{name}:")
    for key in sorted(metrics):
        value = metrics[key]
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"  {key} = {text}")


def cmd_train(args: argparse.Namespace) -> int:
    """``pcrl train``: train (or resume), then evaluate and plot."""
    from pcrl.config import ALGOS
    from pcrl.loading import read_config
    from pcrl.run import RESUME_FREE_FIELDS, extended_config, train

    overrides = _config_overrides(args)
    if args.resume:
        # How the run is shown (--progress, --tensorboard) may change on resume; of the settings, only a
        # budget (one algorithm's, the run's) may come with --resume: it extends the run.
        shown = {name: overrides.pop(name) for name in RESUME_FREE_FIELDS if name in overrides}
        budgets = {spec.budget for spec in ALGOS.values()}
        if set(overrides) - budgets or len(overrides) > 1 or args.env_name or args.preset:
            raise CommandError("train --resume RUN: the run's config.json is used; give no ENV, --preset or settings")
        run_dir = Path(args.resume)
        try:
            config = read_config(run_dir)
        except FileNotFoundError as error:
            raise CommandError(f"train --resume: {error}") from None
        if overrides:
            (name, budget), own = next(iter(overrides.items())), ALGOS[config.algo].budget
            if name != own:
                raise CommandError(
                    f"train --resume RUN --{name.replace('_', '-')}: expected --{own.replace('_', '-')} "
                    f"(the budget of {config.algo}, the run's algorithm), got --{name.replace('_', '-')}"
                )
            config = extended_config(run_dir, budget)
        if shown:
            config = dataclasses.replace(config, **shown)
    else:
        if not args.env_name:
            raise CommandError(f"train: give an ENV ({', '.join(PROFILES)}) or --resume RUN")
        config = build_config(args.env_name, args.preset, overrides)
        run_dir = Path(args.run_dir) if args.run_dir else Path(args.runs_root) / config.default_run_name()
    result = train(
        config,
        run_dir,
        resume=bool(args.resume),
        overwrite=args.overwrite,
        evaluate=not args.no_eval,
        plots=not args.no_plots and not args.no_eval,
    )
    if result.resumed and not result.extra.get("continued", True):
        print(f"{run_dir} had already finished; its stored result:")
    print(
        f"trained {run_dir} in {result.train_seconds:.1f} s ({result.total_steps} env steps, "
        f"{result.total_updates} updates)"
    )
    if result.metrics is not None:
        from pcrl.summary import best_agent_line, summary_text

        print(summary_text(result.config, result.metrics, label=f"evaluation of {run_dir}"))
        if result.best is not None:
            print(best_agent_line(result.best))
    figures = [Path(path) for path in result.extra.get("figures", [])]
    if figures:
        print(
            f"figures in {figures[0].parent}: {', '.join(path.name for path in figures)} "
            f"(pcrl report {run_dir} writes one HTML page with all of it)"
        )
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    """``pcrl eval``: metrics of each run, and ONR across them."""
    from pcrl.evaluate import evaluate_run, onr_across, write_eval
    from pcrl.loading import model_path, read_config

    if args.resolution is not None and not 0.0 < args.resolution <= 1.0:
        raise CommandError(f"eval --resolution: expected a value in (0, 1], got {args.resolution}")
    from pcrl.summary import summary_text

    configs = [read_config(run) for run in args.runs]
    for run in args.runs:
        model_path(run, args.agent)
    evaluate = evaluate_run
    if args.calibrated:
        from pcrl.calibrate import evaluate_calibrated as evaluate
        from pcrl.calibration import calibration_file

        # Every run needs its calibration before any is evaluated.
        for run in args.runs:
            if not (Path(run) / calibration_file(args.agent)).exists():
                agent = " --agent best" if args.agent == "best" else ""
                raise CommandError(
                    f"eval --calibrated: {run} has no {calibration_file(args.agent)} "
                    f"(run pcrl calibrate{agent} {run} first)"
                )
    evaluated = []
    for run in args.runs:
        # One progress line per run (the evaluation takes seconds to minutes).
        start = time.perf_counter()
        print(f"evaluating {run} ...", end="", file=sys.stderr, flush=True)
        try:
            evaluated.append(
                evaluate(
                    Path(run),
                    episodes=args.episodes,
                    stochastic=_stochastic(args),
                    resolution=args.resolution,
                    which=args.agent,
                )
            )
        except ImportError as error:
            raise CommandError(str(error)) from None
        print(f" {time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)
    results = [result for result, _ in evaluated]
    if len(results) > 1:
        for result, onr in zip(results, onr_across([r.values for r in results])):
            result.metrics["eval/onr"] = onr
    for run, config, (result, stem) in zip(args.runs, configs, evaluated):
        # The run's own protocol rewrites eval.json; another one gets files of its own.
        write_eval(Path(run), result, stem)
        agent = " (the best agent)" if args.agent == "best" else ""
        calibrated = " with calibration" if args.calibrated else ""
        print(summary_text(config, result.metrics, label=f"{run}{agent}{calibrated}", resolution=args.resolution))
        print(f"wrote {Path(run) / (stem + '.json')}")
        if args.calibrated:
            _calibration_comparison(run, result, stem, config, args.agent)
    return 0


def _stochastic(args: argparse.Namespace) -> bool | None:
    # --stochastic: sampled actions; --mode: the mode; neither: the run's own protocol (None).
    return True if args.stochastic else False if getattr(args, "mode", False) else None


def cmd_distill(args: argparse.Namespace) -> int:
    """``pcrl distill``: train one network that acts as a run's calibrated agent (pcrl.distill)."""
    from pcrl.distill import distill_run, summary_lines

    print(f"distilling {args.run} ...", file=sys.stderr, flush=True)
    result = distill_run(
        Path(args.run),
        out=args.out,
        which=args.agent,
        samples=args.samples,
        epochs=args.epochs,
        lr=args.lr,
        batch_size=args.batch_size,
        seed=args.seed,
    )
    print("\n".join(summary_lines(result, Path(args.run))))
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """``pcrl calibrate``: fit App. H's calibration of a run and store it with the run (pcrl.calibrate)."""
    from pcrl.calibrate import calibrate_run, summary_lines
    from pcrl.loading import model_path, read_config

    config = read_config(args.run)
    model_path(args.run, args.agent)
    print(f"calibrating {args.run} ...", file=sys.stderr, flush=True)
    try:
        result = calibrate_run(
            Path(args.run),
            samples=args.samples,
            episodes=args.episodes,
            seed=args.seed,
            which=args.agent,
            stochastic=args.stochastic or None,
            faces=args.faces,
            similarity=args.similarity,
            candidates=args.candidates,
            nondominated=args.nondominated,
            candidate_samples=args.candidate_samples,
            plots=not args.no_plots,
        )
    except ImportError as error:
        raise CommandError(str(error)) from None
    print("\n".join(summary_lines(result, config)))
    return 0


def _calibration_comparison(run: str, result: Any, stem: str, config: Any, which: str) -> None:
    """Prints CS and HV before and after calibration and draws the Fig. 16-style figure (``pcrl eval --calibrated``)."""
    from pcrl.calibrate import comparison_lines, plot_comparison, uncalibrated_counterpart

    before, evaluated = uncalibrated_counterpart(run, result, stem, which=which)
    if evaluated:
        plain = stem.replace("eval-calibrated", "eval", 1)
        print(f"wrote {Path(run) / (plain + '.json')} (the evaluation without calibration, for the comparison)")
    print("\n".join(comparison_lines(before, result)))
    print(f"wrote {plot_comparison(run, before, result, stem, config)}")


def cmd_plot(args: argparse.Namespace) -> int:
    """``pcrl plot``: the run's figures."""
    from pcrl.loading import read_config
    from pcrl.plots import plot_run

    read_config(args.run)
    for path in plot_run(Path(args.run), out_dir=args.out, progress=_print_step):
        print(f"wrote {path}")
    return 0


def _print_step(name: str) -> None:
    """One progress line on stderr for a step of ``pcrl report`` / ``pcrl plot`` (a file about to be written)."""
    from pcrl import io as pio

    verb = "evaluating the agent for" if name == pio.EVAL_JSON else "writing" if name.endswith(".html") else "drawing"
    print(f"{verb} {name} ...", file=sys.stderr, flush=True)


def cmd_report(args: argparse.Namespace) -> int:
    """``pcrl report``: a run's HTML page, or a sweep's report (``pcrl.sweep.write_report``)."""
    path = Path(args.path)
    if not path.is_dir():
        raise FileNotFoundError(f"report: {str(path)!r} does not exist")
    if (path / "sweep.json").exists():
        from pcrl.sweep import write_report as write_sweep_report

        if args.out:
            raise CommandError("report --out: a sweep's report goes to its own directory; give no --out")
        for written in write_sweep_report(path):
            print(f"wrote {written}")
        return 0
    from pcrl.loading import read_config
    from pcrl.report import write_report

    read_config(path)
    written = write_report(path, args.out, progress=_print_step)
    print(f"wrote {written} (open it in a browser; it needs no network)")
    return 0


def cmd_presets(args: argparse.Namespace) -> int:
    """``pcrl presets``: every preset with what it sets."""
    print(describe_presets())
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """``pcrl bench``: env steps per second of the training loop on Fruit-Tree."""
    import tempfile

    from pcrl.run import train

    config = build_config(
        "fruit-tree",
        None,
        {
            "method": args.method,
            "reward_dim": args.reward_dim,
            "num_preference_samples": 10 * args.rounds,
            "progress": False,
            "checkpoint_every": 10**9,
        },
    )
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        result = train(config, tmp, evaluate=False, plots=False)
        elapsed = time.perf_counter() - start
    print(
        json.dumps(
            {
                "method": args.method,
                "reward_dim": args.reward_dim,
                "rounds": args.rounds,
                "env_steps": result.total_steps,
                "updates": result.total_updates,
                "seconds": round(elapsed, 3),
                "steps_per_s": round(result.total_steps / elapsed, 1),
                "updates_per_s": round(result.total_updates / elapsed, 2),
            }
        )
    )
    return 0


def _add_sweep_parsers(sub: Any) -> None:
    """The parsers of ``pcrl sweep`` and ``pcrl reproduce`` (pcrl.sweep, pcrl.sweep_studies)."""
    from pcrl.sweep import add_sweep_arguments
    from pcrl.sweep_studies import STUDIES, describe_studies

    engine_help = (
        "--workers N: tasks at a time (default: the CPUs here, or the Ray cluster's); --ray local starts "
        "a local Ray with N CPUs, --ray ADDRESS or auto joins a Ray cluster (pip install 'pcrl[ray]'; "
        "the sweep directory must be on storage every node shares). Each worker is single-threaded."
    )
    sweep = sub.add_parser(
        "sweep",
        help="train a grid of runs on a process pool or Ray (finished runs are skipped)",
        description="Expand a grid (envs x every setting given as a comma list) to runs, each `pcrl train` in "
        "DIR/runs/<name> (log: DIR/logs/<name>.log), and write the report (DIR/report). Starting the "
        "same sweep again skips finished runs and resumes killed ones from their checkpoints; a "
        "failed run is retried, then recorded as failed (exit code 1).",
        epilog="example: pcrl sweep fruit-tree --methods preco,ls --seeds 0-1 --preset quick "
        "--num-preference-samples 20 --out sweeps/quick\n" + engine_help,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sweep.add_argument("env_name", nargs="?", metavar="ENV", help=f"env(s), a comma list: {', '.join(PROFILES)}")
    sweep.add_argument(
        "--file",
        help="a sweep TOML file (env, preset, methods, seeds, reward_dims, [settings]; "
        "see pcrl.sweep.read_toml); flags given here override it",
    )
    sweep.add_argument("--resume", metavar="DIR", help="continue the sweep stored in DIR as it is")
    sweep.add_argument("--out", metavar="DIR", help="the sweep directory")
    sweep.add_argument(
        "--preset", choices=sorted(PRESETS), help="preset of every run (default: each env's paper preset)"
    )
    _add_engine_arguments(sweep)
    sweep.add_argument("--plots", action="store_true", help="draw each run's figures (the report draws the sweep's)")
    sweep.add_argument("--no-report", action="store_true", help="skip the report at the end")
    add_sweep_arguments(sweep)

    reproduce = sub.add_parser(
        "reproduce",
        help="run one of the paper's studies as a sweep, then its report",
        description="Run a study of the paper with its settings (5 seeds, the env's paper preset) and write the "
        "report. --budget F scales each run's training budget (PPO: the preference samples, rounded "
        "to whole rounds of num_envs preferences; at least one round).",
        epilog="studies:\n" + describe_studies() + "\n" + engine_help,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    reproduce.add_argument("name", choices=list(STUDIES), metavar="NAME", help=f"the study: {', '.join(STUDIES)}")
    reproduce.add_argument(
        "--budget",
        type=float,
        default=1.0,
        help="fraction of the paper's training budget (default 1; 0.1 for a small machine)",
    )
    reproduce.add_argument(
        "--out", metavar="DIR", help="the sweep directory (default: sweeps/NAME, or sweeps/NAME-bF with --budget F)"
    )
    _add_engine_arguments(reproduce)


def _add_engine_arguments(parser: argparse.ArgumentParser) -> None:
    """--workers, --retries and --ray of the sweep commands."""
    parser.add_argument(
        "--workers", type=_positive_int, help="tasks at a time (default: the CPUs here or the Ray cluster's)"
    )
    parser.add_argument(
        "--retries", type=_nonnegative_int, help="attempts after the first for a failed task (default 2)"
    )
    parser.add_argument(
        "--ray",
        metavar="local|ADDRESS|auto",
        help="run on Ray: local starts one here (num_cpus = --workers), ADDRESS or auto joins a cluster",
    )


def _nonnegative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return value


def _run_sweep_and_report(
    out: str, grid: Any, args: argparse.Namespace, options: dict[str, Any], report: bool = True, plots: bool = False
) -> int:
    """Runs a sweep, writes its report and returns the exit code (1 when a task failed, 130 when stopped)."""
    from pcrl.sweep import run_sweep, write_report

    retries = args.retries if args.retries is not None else int(options.get("retries", 2))
    try:
        result = run_sweep(
            out,
            grid,
            workers=args.workers or options.get("workers"),
            retries=retries,
            ray=args.ray or options.get("ray"),
            plots=plots,
        )
    except KeyboardInterrupt:
        return 130
    if report:
        for path in write_report(out):
            print(f"wrote {path}")
    for name in result.failed:
        state = result.status[name]
        print(
            f"failed: {name} after {state['attempts']} attempt(s): {state['error']} (log: {Path(out) / state['log']})"
        )
    return 0 if result.ok else 1


def cmd_sweep(args: argparse.Namespace) -> int:
    """``pcrl sweep``: a grid of runs on a process pool or Ray, then the report."""
    from pcrl.sweep import Grid, read_toml, settings_from_args

    file_grid, options = read_toml(args.file) if args.file else (None, {})
    settings = settings_from_args(args)
    if args.resume:
        if args.env_name or args.file or args.preset or settings:
            raise CommandError(
                "sweep --resume DIR: the sweep's sweep.json is used; give no ENV, --file, --preset or settings"
            )
        return _run_sweep_and_report(args.resume, None, args, options, not args.no_report, args.plots)
    envs = args.env_name.split(",") if args.env_name else (file_grid.envs if file_grid else None)
    if not envs:
        raise CommandError(f"sweep: give an ENV ({', '.join(PROFILES)}), --file FILE or --resume DIR")
    merged = {**(file_grid.settings if file_grid else {}), **settings}
    grid = Grid(
        envs=[env.strip() for env in envs],
        preset=args.preset or (file_grid.preset if file_grid else None),
        settings=merged,
    )
    out = args.out or options.get("out")
    if not out:
        raise CommandError("sweep: give --out DIR, the sweep directory")
    return _run_sweep_and_report(str(out), grid, args, options, not args.no_report, args.plots)


def cmd_reproduce(args: argparse.Namespace) -> int:
    """``pcrl reproduce``: one of the paper's studies as a sweep, then its report."""
    from pcrl.sweep_studies import study_grid

    out = args.out or f"sweeps/{args.name}" + ("" if args.budget == 1.0 else f"-b{args.budget:g}")
    if args.name == "table2":
        # Table 2 trains morl-baselines' algorithms through its adapter (the extra pcrl[external]), one run at a time.
        from pcrl.external.morl_baselines import MissingExtraError, run_table2

        try:
            paths = run_table2(out, args.budget)
        except MissingExtraError as error:
            raise CommandError(f"reproduce table2: {error}") from None
        for path in paths:
            print(f"wrote {path}")
        return 0
    grid = study_grid(args.name, args.budget)
    return _run_sweep_and_report(out, grid, args, {})


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pcrl`` console script; returns the exit code (2 for a bad request)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "toy":
        from pcrl import toy

        return int(toy.main(argv[1:]) or 0)
    args = _parser().parse_args(argv)
    handlers = {
        "train": cmd_train,
        "eval": cmd_eval,
        "calibrate": cmd_calibrate,
        "distill": cmd_distill,
        "plot": cmd_plot,
        "report": cmd_report,
        "presets": cmd_presets,
        "bench": cmd_bench,
        "sweep": cmd_sweep,
        "reproduce": cmd_reproduce,
    }
    from pcrl import io as pio
    from pcrl.run import RunError, RunExistsError

    try:
        return handlers[args.command](args)
    except (CommandError, ValueError, FileNotFoundError, FileExistsError, RunError, pio.RunLockedError) as error:
        # One line naming the command; no usage text (the message says what to change).
        message = str(error)
        if isinstance(error, RunExistsError):
            message += " (pcrl train --resume RUN continues it, --overwrite starts again)"
        print(f"pcrl {args.command}: error: {message}", file=sys.stderr)
        return 2


__all__ = ["main", "CommandError"]
