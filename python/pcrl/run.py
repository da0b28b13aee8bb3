"""The run layer: ``pcrl.train(config, run_dir)`` trains one run of any trainer into a run directory.

It owns the run directory and everything in it, so that a trainer implements only its loop and
update:

- ``config.json`` (the resolved config), ``metrics.jsonl`` (one JSON record per round, per
  selection evaluation and the final evaluation; TensorBoard too with ``tensorboard=True``);
- ``checkpoint.pt``, written atomically every ``checkpoint_every`` rounds and after the last, with
  the trainer's state, the run's counters and the global RNG states (tensors and plain data only,
  loaded with ``weights_only=True``); a killed run resumed from it repeats the uninterrupted run.
  The checkpoint before it stays as ``checkpoint.prev.pt``: a resume falls back to it (with a
  ``CheckpointFallbackWarning``) when checkpoint.pt is truncated or corrupt, or when metrics.jsonl
  no longer holds the records checkpoint.pt continues (each checkpoint stores their length and
  SHA-256). A full disk during a write raises ``pcrl.io.RunWriteError`` and keeps the last
  checkpoint; temporary files of killed writers are removed when a run directory is opened;
- best-agent selection (``select_every``): ``best.pt``, ``best.json``, ``best-eval.json/.csv``;
- ``model.pt`` after the last round, the final evaluation (``eval.json/.csv``), the figures, and
  ``result.json``, whose presence marks a finished run (resuming one returns its result);
- ``.lock``: one process trains a run directory at a time (a second gets ``RunLockedError``).

A run can be extended to a larger budget (the algorithm's ``AlgoSpec.budget`` setting: ``total_steps``
for td3, ``num_preference_samples`` for ppo): ``train(config, run_dir, resume=True)`` with a config
that differs from the run's only in a larger budget continues from the last checkpoint to the new
budget. A finished run's final files (result.json, model.pt, eval.json/.csv, figures/, calibrations,
reports: everything but config.json, metrics.jsonl, the checkpoints, tensorboard/ and the lock) are
moved into ``budget-<old budget>/``, with copies of metrics.jsonl and of the best-agent files (which
the extended run keeps updating), so nothing is lost. Schedules over the budget (the lambda schedule)
are re-derived from the new budget: an extended run is not bit-identical to one started at the larger
budget.

The trainer protocol (``Trainer``): ``Trainer(config)`` builds envs and networks; the run layer
reads ``num_rounds``, ``total_steps`` and ``total_updates``, calls ``run_round(r)`` for each round
(it returns the round's metrics record), ``state_dict()`` / ``load_state_dict()`` at checkpoints,
``agent()`` for an evaluation between rounds, ``model_state()`` for model.pt and best.pt, and
``close()`` at the end. Trainers derive their random streams from (seed, round): see
``pcrl.seeding``.

Errors are exceptions with clear messages (``ValueError`` for bad settings, ``RunError``
subclasses for the run directory), never ``exit()``: a sweep can call ``train`` once per task in a
worker process, and the CLI turns them into messages and exit codes.
"""

from __future__ import annotations

import copy
import os
import random
import shutil
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from pcrl import io as pio
from pcrl.algos import algo_module
from pcrl.config import ALGOS, SELECT_METRICS, RunConfig
from pcrl.loading import CheckpointFallbackWarning, read_config

#: Checkpoint format version.
CHECKPOINT_VERSION = 2

#: The file that marks a finished run and holds its result.
RESULT_FILE = "result.json"

#: Config fields that may differ when a run is resumed: they change how it is shown, not what it computes.
RESUME_FREE_FIELDS = ("progress", "tensorboard")

#: The folder an extended finished run's final files are moved into (formatted with the old budget).
BUDGET_DIR = "budget-{}"

#: Files and folders an extended run continues: they stay in the run directory.
CONTINUED_FILES = (
    pio.CONFIG_FILE,
    pio.METRICS_FILE,
    pio.CHECKPOINT_FILE,
    pio.CHECKPOINT_PREV_FILE,
    "tensorboard",
    pio.RunLock.FILE,
)

#: Files an extended run continues that are also copied into the budget folder (as they were at its end).
COPIED_FILES = (pio.METRICS_FILE, pio.BEST_MODEL_FILE, pio.BEST_JSON, "best-eval.json", "best-eval.csv")


class RunError(RuntimeError):
    """A run directory cannot be used as asked (it exists, differs, or is in use)."""


class RunExistsError(RunError):
    """The run directory already holds a run and neither resume nor overwrite was asked for."""


class ConfigMismatchError(RunError):
    """A run is resumed with a config that differs from the one it was started with."""


#: Another process holds the run directory's lock.
RunLockedError = pio.RunLockedError


class Trainer(Protocol):
    """What a training algorithm implements for the run layer (``pcrl.algos.<algo>.Trainer``)."""

    num_rounds: int
    """Rounds of the whole run."""
    total_steps: int
    """Env steps taken so far."""
    total_updates: int
    """Updates made so far."""

    def run_round(self, r: int) -> dict[str, Any]:
        """Runs round r and returns its metrics record (JSON-ready; ``round`` and ``steps`` at least)."""

    def state_dict(self) -> dict[str, Any]:
        """Everything the trainer needs to continue after round r (tensors and plain data only)."""

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores a state written by state_dict()."""

    def agent(self) -> Any:
        """The current agent (``act``, ``policy_fn``) over the live networks."""

    def model_state(self) -> dict[str, Any]:
        """What model.pt and best.pt hold (read back by the algorithm's ``load_agent``)."""

    def close(self) -> None:
        """Releases envs and threads."""


@dataclass
class TrainResult:
    """What ``pcrl.train`` returns: where the run is, what it reached and how long it took."""

    run_dir: Path
    """The run directory."""
    config: RunConfig
    """The run's config."""
    metrics: dict[str, Any] | None
    """The final evaluation's eval/... metrics (None when the run was trained without evaluation)."""
    best: dict[str, Any] | None
    """best.json's record (round, steps, metric, score, metrics) when the run kept a best agent."""
    total_steps: int
    """Env steps of the whole run."""
    total_updates: int
    """Updates of the whole run."""
    train_seconds: float
    """Wall time of the training rounds, summed over every process that trained the run."""
    resumed: bool = False
    """Whether this call continued a run from its checkpoint (or found it finished)."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Anything else result.json holds."""

    def agent(self, which: str = "final") -> Any:
        """Loads the run's final agent, or its best one (``which="best"``)."""
        from pcrl.loading import load

        return load(self.run_dir, which)

    def to_dict(self) -> dict[str, Any]:
        """result.json's content."""
        return {
            "run_dir": str(self.run_dir),
            "metrics": self.metrics,
            "best": self.best,
            "total_steps": self.total_steps,
            "total_updates": self.total_updates,
            "train_seconds": self.train_seconds,
            **self.extra,
        }


def read_result(run_dir: str | os.PathLike) -> TrainResult | None:
    """The result of a finished run (result.json), or None when the run has not finished."""
    run_dir = Path(run_dir)
    path = run_dir / RESULT_FILE
    if not path.exists():
        return None
    data = pio.read_json(path)
    known = {"run_dir", "metrics", "best", "total_steps", "total_updates", "train_seconds"}
    extra = {k: v for k, v in data.items() if k not in known}
    # Read back from result.json: nothing was trained by this call.
    extra["continued"] = False
    return TrainResult(
        run_dir=run_dir,
        config=read_config(run_dir),
        metrics=data.get("metrics"),
        best=data.get("best"),
        total_steps=int(data["total_steps"]),
        total_updates=int(data["total_updates"]),
        train_seconds=float(data["train_seconds"]),
        resumed=True,
        extra=extra,
    )


def _rng_state() -> dict[str, Any]:
    # The global generators as tensors and plain data (weights_only-loadable).
    import torch

    name, keys, pos, has_gauss, cached = np.random.get_state()
    version, internal, gauss = random.getstate()
    return {
        "torch": torch.get_rng_state(),
        "numpy": {
            "name": str(name),
            "keys": [int(k) for k in keys],
            "pos": int(pos),
            "has_gauss": int(has_gauss),
            "cached_gaussian": float(cached),
        },
        "python": {"version": int(version), "state": [int(x) for x in internal], "gauss": gauss},
    }


def _set_rng_state(state: dict[str, Any]) -> None:
    import torch

    torch.set_rng_state(state["torch"])
    npst = state["numpy"]
    np.random.set_state(
        (
            npst["name"],
            np.asarray(npst["keys"], dtype=np.uint32),
            npst["pos"],
            npst["has_gauss"],
            npst["cached_gaussian"],
        )
    )
    py = state["python"]
    random.setstate((py["version"], tuple(py["state"]), py["gauss"]))


def _differences(
    a: dict[str, Any], b: dict[str, Any], prefix: str = "", where: tuple[str, str] = ("in the run", "given")
) -> list[str]:
    # Names of the settings whose values differ between two to_dict() outputs.
    out = []
    for key in sorted(set(a) | set(b)):
        if key in RESUME_FREE_FIELDS and not prefix:
            continue
        va, vb = a.get(key), b.get(key)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _differences(va, vb, f"{prefix}{key}.", where)
        elif va != vb:
            out.append(f"{prefix}{key} ({va!r} {where[0]}, {vb!r} {where[1]})")
    return out


def _budget_values(a: dict[str, Any], b: dict[str, Any]) -> tuple[str | None, Any, Any]:
    # The budget setting's name ("td3.total_steps") and its values in two to_dict() outputs of one algorithm.
    algo = a.get("algo")
    if algo != b.get("algo") or algo not in ALGOS:
        return None, None, None
    name = ALGOS[algo].budget
    return f"{algo}.{name}", (a.get(algo) or {}).get(name), (b.get(algo) or {}).get(name)


def _differences_but_budget(
    a: dict[str, Any], b: dict[str, Any], where: tuple[str, str] = ("in the run", "given")
) -> tuple[list[str], str | None, Any, Any]:
    # The differences other than the budget's, and the budget's name and values (a's, b's).
    key, old, new = _budget_values(a, b)
    if key is not None and old != new:
        algo, name = key.split(".")
        b = {**b, algo: {**(b.get(algo) or {}), name: old}}
    return _differences(a, b, where=where), key, old, new


def _with_defaults(saved: Any) -> Any:
    # A checkpoint's config as this pcrl reads it: settings added since it was written take their defaults
    # (each new setting's default is the behaviour before it existed). Left as it is when it does not parse.
    try:
        return RunConfig.from_dict(copy.deepcopy(saved)).to_dict()
    except (TypeError, ValueError, AttributeError, KeyError):
        return saved


def _grows(old: Any, new: Any) -> bool:
    # Whether a budget goes from old to a larger new (both whole numbers).
    return isinstance(old, int) and isinstance(new, int) and new > old


def check_extension(key: str, old: Any, new: Any, run_dir: str | os.PathLike) -> None:
    """Raises ConfigMismatchError unless ``new`` is a larger budget than the run's ``old`` one.

    ``key`` names the budget setting (``td3.total_steps``); ``run_dir`` is named in the message.
    """
    if not _grows(old, new):
        raise ConfigMismatchError(
            f"config: {key}: expected a value larger than {old!r} (the budget of the run in "
            f"{str(run_dir)!r}) to extend it, got {new!r}"
        )


def extended_config(run_dir: str | os.PathLike, budget: int) -> RunConfig:
    """The run's own config (config.json) with its algorithm's budget raised to ``budget``.

    Raises ConfigMismatchError when ``budget`` is not larger than the run's budget; ``train(...,
    resume=True)`` with the result extends the run.
    """
    config = read_config(run_dir)
    name = ALGOS[config.algo].budget
    old = getattr(config.algo_config, name)
    check_extension(f"{config.algo}.{name}", old, budget, run_dir)
    data = config.to_dict()
    data[config.algo] = {**data[config.algo], name: budget}
    return RunConfig.from_dict(data)


def _move_final_files(run_dir: Path, old_budget: Any) -> Path:
    # Moves a finished run's final files into budget-<old>/ (copies of the continued ones); result.json last.
    base = run_dir / BUDGET_DIR.format(old_budget)
    moved = sorted(
        entry.name
        for entry in run_dir.iterdir()
        if entry.name not in (*CONTINUED_FILES, *COPIED_FILES, RESULT_FILE)
        and not entry.name.startswith(BUDGET_DIR.format(""))
    )
    copied = [name for name in COPIED_FILES if (run_dir / name).is_file()]
    # A folder that already holds one of these names (left by an earlier extension) gets a fresh name.
    target, n = base, 1
    while target.exists() and any((target / name).exists() for name in [*moved, *copied, RESULT_FILE]):
        n += 1
        target = base.with_name(f"{base.name}-{n}")
    target.mkdir(exist_ok=True)
    for name in copied:
        shutil.copy2(run_dir / name, target / name)
    for name in moved:
        os.replace(run_dir / name, target / name)
    # result.json marks a finished run: moved last, a kill before it leaves the extension to be redone.
    os.replace(run_dir / RESULT_FILE, target / RESULT_FILE)
    return target


class Run:
    """One run directory driven through a trainer: files, checkpoints, selection, evaluation."""

    def __init__(self, config: RunConfig, run_dir: str | os.PathLike):
        self.config = config
        self.run_dir = Path(run_dir)
        self.next_round = 0
        self.metrics_offset: int | None = None
        #: SHA-256 of metrics.jsonl up to metrics_offset (what a resume checks it continues).
        self.metrics_digest: str | None = None
        self.train_seconds = 0.0
        #: The best agent so far when ``select_every`` > 0: round, steps, score and metrics.
        self.best: dict[str, Any] | None = None
        self.trainer: Any = None

    # ---- checkpoints -------------------------------------------------------------------

    def checkpoint_state(self) -> dict[str, Any]:
        """The checkpoint: the config, the run's counters, the RNG states and the trainer's state."""
        return {
            "version": CHECKPOINT_VERSION,
            "config": self.config.to_dict(),
            "run": {
                "next_round": self.next_round,
                "metrics_offset": self.metrics_offset,
                "metrics_sha256": self.metrics_digest,
                "best": self.best,
                "train_seconds": self.train_seconds,
            },
            "rng": _rng_state(),
            "trainer": self.trainer.state_dict(),
        }

    def save_checkpoint(self) -> None:
        """Writes checkpoint.pt atomically; the checkpoint it replaces becomes checkpoint.prev.pt."""
        try:
            pio.atomic_torch_save(
                self.run_dir / pio.CHECKPOINT_FILE,
                self.checkpoint_state(),
                previous=self.run_dir / pio.CHECKPOINT_PREV_FILE,
            )
        except pio.RunWriteError as error:
            error.args = (
                f"{error.args[0]}; resume the run with `pcrl train --resume {self.run_dir}` once there is room",
            )
            raise

    def load_checkpoint(self) -> bool:
        """Restores the last good checkpoint; returns whether there was one.

        checkpoint.pt is tried first, then checkpoint.prev.pt. A good checkpoint reads back (every
        part matches its checksum), has this version, was written with this run's config (or with
        a smaller budget, before the run was extended), and metrics.jsonl still holds the records
        it continues. Falling back to checkpoint.prev.pt
        warns (CheckpointFallbackWarning); the rounds after it are repeated and give the same
        result. With no checkpoint the run starts at round 0; with none good, RunFileError names
        each file and what is wrong with it. A file that holds more than tensors and plain data
        (UnsafeRunFileError) and a config that differs (ConfigMismatchError) stop the resume at once.
        """
        problems: list[str] = []
        for name in (pio.CHECKPOINT_FILE, pio.CHECKPOINT_PREV_FILE):
            path = self.run_dir / name
            if not path.exists():
                continue
            try:
                state = self._read_checkpoint(path)
            except pio.UnsafeRunFileError:
                raise
            except pio.RunFileError as error:
                problems.append(str(error))
                continue
            if problems:
                round_ = state["run"]["next_round"]
                warnings.warn(
                    f"{'; '.join(problems)}; resuming from {path} instead (round {round_})",
                    CheckpointFallbackWarning,
                    stacklevel=2,
                )
            self._restore(state)
            return True
        if problems:
            raise pio.RunFileError(
                "no good checkpoint to resume from: " + "; ".join(problems) + " (--overwrite starts the run again)"
            )
        return False

    def _read_checkpoint(self, path: Path) -> dict[str, Any]:
        # One checkpoint, read and checked against the run's config and metrics.jsonl.
        state = pio.load_torch(path)
        if not isinstance(state, dict) or state.get("version") != CHECKPOINT_VERSION:
            version = state.get("version") if isinstance(state, dict) else None
            raise pio.RunFileError(f"{path}: expected a checkpoint of version {CHECKPOINT_VERSION}, got {version!r}")
        # The config the resume was given (config.json for `pcrl train --resume`) must be the one it was written with.
        # Only the budget may differ, and only upward (the run was extended after the checkpoint was written).
        state["config"] = _with_defaults(state["config"])
        diff, key, old, new = _differences_but_budget(
            state["config"], self.config.to_dict(), where=(f"in {path.name}", "in config.json")
        )
        if key is not None and old != new and not _grows(old, new):
            diff.append(f"{key} ({old!r} in {path.name}, {new!r} in config.json: a budget may only grow)")
        if diff:
            raise ConfigMismatchError(
                f"{self.run_dir / pio.CONFIG_FILE}: differs from the settings {path.name} was "
                f"written with (edited or corrupt): " + "; ".join(diff)
            )
        # The metrics records it continues must still be there, byte for byte.
        run, metrics = state["run"], self.run_dir / pio.METRICS_FILE
        offset, want = run["metrics_offset"], run.get("metrics_sha256")
        if offset is not None:
            got = pio.metrics_digest(self.run_dir, offset)
            if got is None:
                raise pio.RunFileError(
                    f"{metrics}: truncated or missing, {path.name} continues its first {offset} bytes"
                )
            if want is not None and got != want:
                raise pio.RunFileError(
                    f"{metrics}: its first {offset} bytes differ from the records {path.name} "
                    f"continues (edited or corrupt)"
                )
        return state

    def _restore(self, state: dict[str, Any]) -> None:
        # Puts a checked checkpoint's state into the trainer, the run's counters and the RNGs.
        run = state["run"]
        key, old, new = _budget_values(state["config"], self.config.to_dict())
        try:
            self.trainer.load_state_dict(state["trainer"])
        except ValueError as error:
            if key is None or old == new:
                raise
            # The trainer could not take a checkpoint written at the smaller budget.
            raise ConfigMismatchError(
                f"config: {key}: the trainer cannot continue the checkpoint written at {old!r} with {new!r}: {error}"
            ) from error
        self.next_round = int(run["next_round"])
        self.metrics_offset = run["metrics_offset"]
        self.metrics_digest = run.get("metrics_sha256")
        self.best = run["best"]
        self.train_seconds = float(run["train_seconds"])
        _set_rng_state(state["rng"])

    # ---- best-agent selection ----------------------------------------------------------

    def select(self, log: pio.MetricsLog) -> None:
        """Evaluates the current agent on the test grid; keeps it as best.pt if it beats the best so far.

        The paper tests each run's best-performing agent (App. D); this is that selection, on
        the run's own evaluation protocol and test grid, so the best agent's score is a
        selected maximum, not an independent estimate. Ties keep the earlier agent. The
        evaluation draws from its own seeded generators, so training continues exactly as
        it would without it.
        """
        from pcrl.evaluate import evaluate_agent, write_eval

        cfg, trainer = self.config, self.trainer
        result = evaluate_agent(trainer.agent(), cfg)
        score = float(result.metrics[SELECT_METRICS[cfg.select_metric]])
        improved = self.best is None or score > self.best["score"]
        record: dict[str, Any] = {
            "select/round": self.next_round - 1,
            "select/steps": trainer.total_steps,
            "select/score": score,
            "select/improved": improved,
        }
        record.update({"select/" + k.split("/", 1)[1]: v for k, v in result.metrics.items()})
        log.write(record, step=trainer.total_steps)
        if improved:
            self.best = {
                "round": self.next_round - 1,
                "steps": trainer.total_steps,
                "updates": trainer.total_updates,
                "metric": cfg.select_metric,
                "score": score,
                "metrics": dict(result.metrics),
            }
            pio.atomic_torch_save(self.run_dir / pio.BEST_MODEL_FILE, self.model_state())
            pio.atomic_write_json(self.run_dir / pio.BEST_JSON, self.best)
            # The kept agent's values on the grid, as `pcrl eval --agent best` would write them.
            write_eval(self.run_dir, result, "best-eval")

    def model_state(self) -> dict[str, Any]:
        """What model.pt and best.pt hold: the config and the trainer's model."""
        return {"config": self.config.to_dict(), **self.trainer.model_state()}

    # ---- the loop ----------------------------------------------------------------------

    def train_rounds(self, *, progress: bool) -> None:
        """Runs (or continues) the rounds, checkpointing at round ends; writes model.pt at the end."""
        cfg, trainer = self.config, self.trainer
        pio.atomic_write_text(self.run_dir / pio.CONFIG_FILE, cfg.to_json() + "\n")
        log = pio.MetricsLog(self.run_dir, offset=self.metrics_offset, tensorboard=cfg.tensorboard)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(
                total=trainer.num_rounds,
                initial=self.next_round,
                desc=f"train {cfg.default_run_name()}",
                unit="round",
                dynamic_ncols=True,
            )
        try:
            start = time.perf_counter()
            seconds_before = self.train_seconds
            while self.next_round < trainer.num_rounds:
                r = self.next_round
                record = trainer.run_round(r)
                record["wall_s"] = time.perf_counter() - start
                log.write(record, step=trainer.total_steps)
                self.next_round = r + 1
                self.train_seconds = seconds_before + time.perf_counter() - start
                if cfg.select_every and (
                    self.next_round % cfg.select_every == 0 or self.next_round == trainer.num_rounds
                ):
                    self.select(log)
                self.metrics_offset, self.metrics_digest = log.offset, log.digest
                if self.next_round % cfg.checkpoint_every == 0 or self.next_round == trainer.num_rounds:
                    self.save_checkpoint()
                if bar is not None:
                    bar.update(1)
                    postfix = {"steps": trainer.total_steps}
                    if "lam" in record:
                        postfix["lam"] = f"{record['lam']:.2f}"
                    bar.set_postfix(postfix)
        finally:
            if bar is not None:
                bar.close()
            log.close()
        pio.atomic_torch_save(self.run_dir / pio.MODEL_FILE, self.model_state())

    def finish(self, *, evaluate: bool, plots: bool, progress: bool = False) -> TrainResult:
        """The final evaluation (eval.json and a metrics record), the figures, and result.json.

        ``progress`` prints one line per step (the evaluation, each figure) with its time on stderr.
        """
        stages = _Stages(progress)
        metrics = None
        if evaluate:
            from pcrl.evaluate import evaluate_agent, write_eval

            cfg = self.config
            stages.start(
                f"evaluating the final agent on {_grid_size(cfg)} test preferences "
                f"x {cfg.eval_episodes} episode{'s' if cfg.eval_episodes > 1 else ''}"
            )
            result = evaluate_agent(self.trainer.agent(), cfg)
            write_eval(self.run_dir, result)
            metrics = dict(result.metrics)
            log = pio.MetricsLog(self.run_dir, offset=(self.run_dir / pio.METRICS_FILE).stat().st_size)
            log.write({**metrics, "train_wall_s": self.train_seconds})
            log.close()
        figures: list[str] = []
        if plots and evaluate:
            from pcrl.plots import plot_run

            figures = [
                str(path) for path in plot_run(self.run_dir, progress=lambda name: stages.start(f"drawing {name}"))
            ]
        stages.finish()
        out = TrainResult(
            run_dir=self.run_dir,
            config=self.config,
            metrics=metrics,
            best=self.best,
            total_steps=self.trainer.total_steps,
            total_updates=self.trainer.total_updates,
            train_seconds=self.train_seconds,
            extra={"figures": figures, "budget": self._budget(), "earlier_budgets": self._earlier_budgets()},
        )
        pio.atomic_write_json(self.run_dir / RESULT_FILE, out.to_dict())
        return out

    def _budget(self) -> dict[str, Any]:
        # The algorithm's budget setting and its value (what result.json reports the run was trained to).
        cfg = self.config
        if cfg.algo not in ALGOS or cfg.algo_config is None:
            return {}
        name = ALGOS[cfg.algo].budget
        return {name: getattr(cfg.algo_config, name)}

    def _earlier_budgets(self) -> list[str]:
        # The budget folders of earlier ends of an extended run (relative to the run directory).
        prefix = BUDGET_DIR.format("")
        return sorted(e.name for e in self.run_dir.iterdir() if e.is_dir() and e.name.startswith(prefix))


class _Stages:
    """Progress of the steps after training: one line per step on stderr, ended with the step's time."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.started: float | None = None

    def start(self, text: str) -> None:
        """Ends the running step's line and starts one for ``text``."""
        self.finish()
        if self.enabled:
            print(f"{text} ...", end="", file=sys.stderr, flush=True)
            self.started = time.perf_counter()

    def finish(self) -> None:
        """Ends the running step's line with its time."""
        if self.started is not None:
            print(f" {time.perf_counter() - self.started:.1f} s", file=sys.stderr, flush=True)
            self.started = None


def _grid_size(config: RunConfig) -> int:
    # The number of test preferences of the run's grid.
    import pcrl_core

    return len(pcrl_core.preference_grid(config.reward_dim, config.eval_resolution))


def _prepare_torch(config: RunConfig) -> None:
    # Single-process determinism: the run's thread count and deterministic kernels.
    import torch

    torch.set_num_threads(config.torch_threads)
    torch.use_deterministic_algorithms(True)


def _clear_dir(run_dir: Path) -> None:
    # Removes everything in a run directory but its lock file.
    for entry in run_dir.iterdir():
        if entry.name == pio.RunLock.FILE:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


def _has_run(run_dir: Path) -> bool:
    return run_dir.is_dir() and any(entry.name != pio.RunLock.FILE for entry in run_dir.iterdir())


def train(
    config: RunConfig | dict[str, Any],
    run_dir: str | os.PathLike | None = None,
    *,
    resume: bool = False,
    overwrite: bool = False,
    evaluate: bool = True,
    plots: bool = True,
    progress: bool | None = None,
    runs_root: str | os.PathLike = "runs",
    trainer: Callable[[RunConfig], Trainer] | None = None,
) -> TrainResult:
    """Trains one run into ``run_dir`` and returns its result; the in-process API of ``pcrl train``.

    Args:
        config: a ``RunConfig`` (``pcrl.config.make_config(...)`` or ``build_config(...)``) or its
            ``to_dict()`` form.
        run_dir: the run directory (default: ``runs_root/<env>-<m>d-<method>-s<seed>``).
        resume: continue the run in ``run_dir`` from its last checkpoint. The config must equal the
            run's own (``progress`` and ``tensorboard`` may differ); a finished run is not trained
            again: its stored result is returned. An empty or missing ``run_dir`` starts a new run.
            A config whose only other difference is a larger budget (``AlgoSpec.budget``: td3's
            ``total_steps``, ppo's ``num_preference_samples``; see ``extended_config``) extends the
            run: config.json gets the new budget, a finished run's final files are moved into
            ``run_dir/budget-<old budget>/`` (metrics.jsonl and the best-agent files are copied
            there), and training continues from the last checkpoint to the new budget. Schedules
            over the budget (the lambda schedule) are re-derived from the new budget, so an
            extended run is not bit-identical to one started at the larger budget.
        overwrite: delete an existing run in ``run_dir`` first.
        evaluate: evaluate the final agent on the test grid (eval.json) at the end.
        plots: draw the figures at the end (needs ``evaluate``).
        progress: show a progress bar (default: the config's ``progress``).
        trainer: builds the trainer from the config instead of the algorithm's own ``Trainer``
            (a custom trainer of the protocol; the run's files are the same).

    Raises:
        ValueError: a setting is out of range (the message names it).
        RunExistsError: ``run_dir`` holds a run and neither ``resume`` nor ``overwrite`` is set.
        ConfigMismatchError: ``resume`` with a config that differs from the run's (or from the
            one its checkpoint was written with) in more than a larger budget, with a budget that is
            not larger, or a trainer that cannot continue its checkpoint at the larger budget.
        RunLockedError: another process is training into ``run_dir``.
        pcrl.io.RunFileError: a file of the run is truncated, corrupt or unsafe to load
            (``pcrl.io.UnsafeRunFileError``), or none of its checkpoints is good.
        pcrl.io.RunWriteError: the disk is full (the message names the file; the last checkpoint is kept).
    """
    if isinstance(config, dict):
        config = RunConfig.from_dict(config)
    if not isinstance(config, RunConfig):
        raise ValueError(f"config: expected a pcrl.config.RunConfig or its dict, got {type(config).__name__}")
    config.resolve()
    if resume and overwrite:
        raise ValueError("resume, overwrite: expected at most one of them, got both")
    run_dir = Path(run_dir) if run_dir is not None else Path(runs_root) / config.default_run_name()
    if run_dir.exists() and not run_dir.is_dir():
        raise RunExistsError(f"run_dir: {str(run_dir)!r} exists and is not a directory")
    lock = pio.RunLock(run_dir)
    lock.acquire()
    try:
        # Holding the lock, no other writer is in the directory: a killed one's temporary files can go.
        pio.remove_stale_temporaries(run_dir)
        resuming = False
        # The old budget of a finished run that this call extends (None: nothing to move aside).
        extend_finished: Any = None
        if _has_run(run_dir):
            if overwrite:
                _clear_dir(run_dir)
            elif resume:
                stored = read_config(run_dir)
                diff, key, old, new = _differences_but_budget(stored.to_dict(), config.to_dict())
                if diff:
                    raise ConfigMismatchError(
                        f"config: the run in {str(run_dir)!r} was started with other settings: " + "; ".join(diff)
                    )
                if key is not None and old != new:
                    check_extension(key, old, new, run_dir)
                finished = read_result(run_dir)
                if finished is not None:
                    if key is None or old == new:
                        return finished
                    extend_finished = old
                resuming = True
            else:
                raise RunExistsError(f"run_dir: {str(run_dir)!r} already holds a run; resume it or overwrite it")
        _prepare_torch(config)
        run = Run(config, run_dir)
        run.trainer = (trainer or algo_module(config.algo).Trainer)(config)
        try:
            if resuming:
                found = run.load_checkpoint()
                if extend_finished is not None:
                    if not found:
                        raise pio.RunFileError(
                            f"{run_dir}: no checkpoint to extend the finished run from (--overwrite starts it again)"
                        )
                    # Checked and loaded: the old end's files go aside; train_rounds writes the new config.json.
                    _move_final_files(run_dir, extend_finished)
            show = config.progress if progress is None else progress
            run.train_rounds(progress=show)
            result = run.finish(evaluate=evaluate, plots=plots, progress=show)
        finally:
            run.trainer.close()
        result.resumed = resuming
        return result
    finally:
        lock.release()


def resume(run_dir: str | os.PathLike, **kwargs: Any) -> TrainResult:
    """Continues the run in ``run_dir`` with its own config (``train(..., resume=True)``)."""
    return train(read_config(run_dir), run_dir, resume=True, **kwargs)


__all__ = [
    "CHECKPOINT_VERSION",
    "RESULT_FILE",
    "RunError",
    "RunExistsError",
    "ConfigMismatchError",
    "RunLockedError",
    "CheckpointFallbackWarning",
    "Trainer",
    "TrainResult",
    "Run",
    "read_result",
    "check_extension",
    "extended_config",
    "train",
    "resume",
]
