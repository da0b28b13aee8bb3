"""Calibration distilled into the actor: ``pcrl distill RUN`` writes one network that acts as the calibrated agent.

A calibrated agent (App. H, ``pcrl calibrate``) acts on eq. 42's p'(p) instead of p: it needs the fitted
GP, the observed candidates and a solve per new preference at run time. ``distill_run(run_dir)``
trains a copy of the run's actor to do the same from p alone, so the result is again a plain PCRL
agent pi(a | s, p) (no GP, no scikit-learn, one forward pass per step):

1. ``samples`` preferences (default 5000 m) are drawn on the simplex and its faces, as often as the test
   grid's step puts points there (``pcrl.preferences.sample_preferences(..., faces=True)``, the sampler
   calibration uses), from a random stream of their own (round key ``DISTILL_KEY``): no test-grid point
   is used unless a draw happens to equal one.
2. eq. 42 is solved for each (``CalibrationModel.solve``), giving the teacher's input p'.
3. The teacher (the run's own actor at p') is rolled out with its mode actions, ``eval_envs`` episodes
   at a time, from env seeds of the same stream; every visited state s gives a row (s, p, a*), a* the
   teacher's action there.
4. A copy of the actor (the student, initialized from the run's actor) is trained on the rows by
   cross-entropy to a*, with Adam (``lr``, decayed linearly to 0 over the ``epochs``), minibatches of
   ``batch_size`` in an order drawn from the stream. After each epoch the agreement (the share of rows
   where the student's mode is a*) is recorded.
5. The student is written as a new run directory ``out`` (default ``RUN-distilled``, or
   ``RUN-best-distilled`` for the best agent): the run's config.json, model.pt (the student actor with
   the run's critic, in the run's model format), distill.json (the source, the files' SHA-256, the
   settings, the per-epoch loss and agreement, the timings) and the greedy evaluation of the run's
   protocol (eval.json / eval.csv). The directory is built under a temporary name and renamed when
   complete; an existing ``out`` is refused.

For a deterministic env (Fruit-Tree) the student's episode at p equals the teacher's at p' wherever
it agrees with a* along the way, so with agreement near 1 its greedy evaluation matches the calibrated
one (bench/RESULTS.md). Scope: PCRL-PPO runs (discrete actions) calibrated on the policy's mode; other
runs get a ValueError saying so.
"""

from __future__ import annotations

import copy
import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pcrl import io as pio
from pcrl.calibration import calibration_file, file_sha256
from pcrl.evaluate import EvalResult, evaluate_agent, write_eval
from pcrl.preferences import sample_preferences
from pcrl.seeding import derive_seed

#: The round key of distillation's random streams (1: the preferences, 2: the envs, 3: the minibatch order).
DISTILL_KEY = 1 << 23

#: Sampled preferences per objective when ``samples`` is not given.
SAMPLES_PER_OBJECTIVE = 5000

#: The ``format`` field of distill.json, and its version.
DISTILL_FORMAT = "pcrl-distill"
DISTILL_VERSION = 1

#: The file beside the student's model that says how it was made.
DISTILL_FILE = "distill.json"

#: An episode longer than this many steps means the env never ends: an error, not a hang.
MAX_EPISODE_STEPS = 100_000


def default_samples(m: int) -> int:
    """The number of preferences ``pcrl distill`` samples for m objectives: 5000 m."""
    return SAMPLES_PER_OBJECTIVE * m


def default_out(run_dir: Path, which: str) -> Path:
    """``RUN-distilled`` beside the run (``RUN-best-distilled`` for the best agent)."""
    suffix = "-best-distilled" if which == "best" else "-distilled"
    return run_dir.parent / f"{run_dir.name}{suffix}"


@dataclass
class DistillResult:
    """What ``distill_run`` did."""

    out: Path
    """The student's run directory."""
    samples: int
    """Preferences sampled."""
    rows: int
    """Training rows (s, p, a*): every state the teacher visited."""
    epochs: list[dict[str, float]] = field(default_factory=list)
    """Per epoch: ``loss`` (the epoch's mean cross-entropy) and ``agreement`` after it."""
    seconds: dict[str, float] = field(default_factory=dict)
    """Time of each stage: solve, rollout, train, evaluate."""
    evaluation: EvalResult | None = None
    """The student's evaluation (the run's protocol), None with ``evaluate=False``."""

    @property
    def agreement(self) -> float:
        """The final share of rows on which the student's mode is the teacher's action."""
        return self.epochs[-1]["agreement"] if self.epochs else float("nan")


def _check_settings(samples: int | None, epochs: int, lr: float, batch_size: int, seed: int | None) -> None:
    # Every numeric setting, named in the error.
    for name, value, low in (("samples", samples, 1), ("epochs", epochs, 1), ("batch_size", batch_size, 1)):
        if value is not None and (not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < low):
            raise ValueError(f"{name}: expected an integer >= {low}, got {value!r}")
    if seed is not None and (not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0):
        raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
    if not isinstance(lr, (int, float)) or isinstance(lr, bool) or not math.isfinite(lr) or lr <= 0:
        raise ValueError(f"lr: expected a finite number > 0, got {lr!r}")


def teacher_rows(
    teacher: Any, config: Any, prefs: np.ndarray, inputs: np.ndarray, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The states the teacher visits at p' = ``inputs`` with its mode actions, as rows (obs, p, a*).

    ``prefs[i]`` is the student's preference for episode i and ``inputs[i]`` the teacher's. Episodes run
    ``config.eval_envs`` at a time; each env is seeded from ``seed`` and its batch. Only the steps of an
    episode up to its end count (the vector env's autoreset is ignored).
    """
    n, width = prefs.shape[0], max(1, int(config.eval_envs))
    obs_rows, pref_rows, actions = [], [], []
    for start in range(0, n, width):
        stop = min(n, start + width)
        envs = config.profile.make_vec(config, stop - start, derive_seed(seed, start))
        try:
            obs = np.asarray(envs.reset()[0], dtype=np.float64)
            alive = np.ones(stop - start, dtype=bool)
            for _ in range(MAX_EPISODE_STEPS):
                chosen = np.asarray(teacher.act(obs, inputs[start:stop], deterministic=True), dtype=np.int64)
                obs_rows.append(obs[alive])
                pref_rows.append(prefs[start:stop][alive])
                actions.append(chosen[alive])
                obs, _, term, trunc, _ = envs.step(chosen)
                obs = np.asarray(obs, dtype=np.float64)
                alive &= ~(np.asarray(term, dtype=bool) | np.asarray(trunc, dtype=bool))
                if not alive.any():
                    break
            else:
                raise ValueError(f"env: expected episodes to end within {MAX_EPISODE_STEPS} steps, got longer ones")
        finally:
            envs.close()
    return np.concatenate(obs_rows), np.concatenate(pref_rows), np.concatenate(actions)


def train_student(
    actor: Any,
    obs: np.ndarray,
    prefs: np.ndarray,
    actions: np.ndarray,
    *,
    epochs: int,
    lr: float,
    batch_size: int,
    seed: int,
) -> tuple[Any, list[dict[str, float]]]:
    """A copy of ``actor`` trained by cross-entropy to ``actions``; returns it (eval mode) and the epoch records.

    Adam with ``lr`` decayed linearly to 0 over all minibatch steps; the order of the rows in each epoch
    comes from a generator seeded with ``seed``. The agreement after an epoch is the share of rows whose
    mode under the student is the row's action.
    """
    import torch

    student = copy.deepcopy(actor).train()
    for param in student.parameters():
        param.requires_grad_(True)
    obs_t = torch.as_tensor(obs, dtype=torch.float32)
    pref_t = torch.as_tensor(prefs, dtype=torch.float32)
    act_t = torch.as_tensor(actions, dtype=torch.int64)
    rows = obs_t.shape[0]
    steps_per_epoch = (rows + batch_size - 1) // batch_size
    total = epochs * steps_per_epoch
    optimizer = torch.optim.Adam(student.parameters(), lr=lr)
    generator = torch.Generator().manual_seed(int(seed))
    records: list[dict[str, float]] = []
    step = 0
    for epoch in range(epochs):
        order = torch.randperm(rows, generator=generator)
        loss_sum = 0.0
        for begin in range(0, rows, batch_size):
            idx = order[begin : begin + batch_size]
            for group in optimizer.param_groups:
                group["lr"] = lr * (1.0 - step / total)
            logits = student(obs_t[idx], pref_t[idx])
            loss = torch.nn.functional.cross_entropy(logits, act_t[idx])
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            loss_sum += float(loss.detach()) * idx.numel()
            step += 1
        with torch.no_grad():
            same = sum(
                int((student(obs_t[i : i + 65536], pref_t[i : i + 65536]).argmax(-1) == act_t[i : i + 65536]).sum())
                for i in range(0, rows, 65536)
            )
        agree = same / rows
        records.append({"epoch": epoch + 1, "loss": loss_sum / rows, "agreement": agree})
    return student.eval(), records


def distill_run(
    run_dir: str | os.PathLike,
    *,
    out: str | os.PathLike | None = None,
    which: str = "final",
    samples: int | None = None,
    epochs: int = 20,
    lr: float = 1e-3,
    batch_size: int = 256,
    seed: int | None = None,
    evaluate: bool = True,
) -> DistillResult:
    """Distills the run's calibrated agent into a copy of its actor and writes it as a new run (module doc).

    ``which``: the final agent's calibration (calibration.json) or the best one's. ``samples``: the
    sampled preferences (default 5000 m). ``epochs``, ``lr``, ``batch_size``: the student's training.
    ``seed``: of the preferences, envs and minibatch order (default: the run's seed). ``evaluate``: also
    evaluate the student (the run's protocol) into ``out``'s eval.json. FileNotFoundError without a
    calibration, FileExistsError when ``out`` exists, ValueError for bad settings or an unsupported run.
    """
    from pcrl.loading import load, read_model_state
    from pcrl.run import _prepare_torch

    _check_settings(samples, epochs, lr, batch_size, seed)
    if which not in ("final", "best"):
        raise ValueError(f"which: expected 'final' or 'best', got {which!r}")
    run_dir = Path(run_dir)
    target = Path(out) if out is not None else default_out(run_dir, which)
    if target.exists():
        raise FileExistsError(f"out: expected a directory that does not exist yet, got {str(target)!r}")
    calibrated = load(run_dir, which=which, calibrated=True)
    config = calibrated.config
    if config.algo != "ppo":
        raise ValueError(f"run_dir: expected a ppo run (discrete actions), got algo {config.algo!r}")
    if bool(calibrated.model.meta.get("stochastic", config.eval_stochastic)):
        raise ValueError(
            "calibration: expected one fitted on the policy's mode, got one fitted with sampled actions "
            "(distillation copies the mode; rerun pcrl calibrate without --stochastic)"
        )
    _prepare_torch(config)
    m = config.reward_dim
    seed = config.seed if seed is None else int(seed)
    n = default_samples(m) if samples is None else int(samples)
    result = DistillResult(out=target, samples=n, rows=0)

    start = time.perf_counter()
    prefs = sample_preferences(m, n, derive_seed(seed, DISTILL_KEY, 1), config.eval_resolution, faces=True)
    inputs = calibrated.model.solve(prefs).inputs
    result.seconds["solve"] = time.perf_counter() - start

    start = time.perf_counter()
    teacher = calibrated.base
    obs, row_prefs, actions = teacher_rows(teacher, config, prefs, inputs, derive_seed(seed, DISTILL_KEY, 2))
    result.rows = int(obs.shape[0])
    result.seconds["rollout"] = time.perf_counter() - start

    start = time.perf_counter()
    student, result.epochs = train_student(
        teacher.actor,
        obs,
        row_prefs,
        actions,
        epochs=epochs,
        lr=lr,
        batch_size=batch_size,
        seed=derive_seed(seed, DISTILL_KEY, 3),
    )
    result.seconds["train"] = time.perf_counter() - start

    state, source_model = read_model_state(run_dir, which)
    model = dict(state)
    model["actor"] = {k: v.detach().clone() for k, v in student.state_dict().items()}

    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        shutil.copyfile(run_dir / "config.json", staging / "config.json")
        pio.atomic_torch_save(staging / "model.pt", model)
        record = {
            "format": DISTILL_FORMAT,
            "version": DISTILL_VERSION,
            "source_run": str(run_dir.resolve()),
            "agent": which,
            "model_file": source_model.name,
            "model_sha256": file_sha256(source_model),
            "calibration_sha256": file_sha256(run_dir / calibration_file(which)),
            "settings": {"samples": n, "epochs": epochs, "lr": lr, "batch_size": batch_size, "seed": seed},
            "rows": result.rows,
            "epochs": result.epochs,
            "agreement": result.agreement,
            "seconds": result.seconds,
        }
        if evaluate:
            start = time.perf_counter()
            result.evaluation = evaluate_agent(load(staging), config)
            write_eval(staging, result.evaluation)
            result.seconds["evaluate"] = time.perf_counter() - start
        pio.atomic_write_json(staging / DISTILL_FILE, record)
        try:
            os.rename(staging, target)
        except OSError as error:
            raise FileExistsError(
                f"out: expected a directory that does not exist yet, got {str(target)!r} ({error.strerror})"
            ) from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return result


def summary_lines(result: DistillResult, run_dir: Path) -> list[str]:
    """What ``pcrl distill`` prints: the training, then the student beside the run's greedy and calibrated agents."""
    lines = [
        f"distilled {run_dir} into {result.out}",
        f"  {result.samples} preferences (simplex and faces), {result.rows} teacher states; "
        f"agreement {result.agreement:.4f} after {len(result.epochs)} epochs "
        f"(solve {result.seconds.get('solve', 0):.1f} s, rollout {result.seconds.get('rollout', 0):.1f} s, "
        f"train {result.seconds.get('train', 0):.1f} s)",
    ]
    if result.evaluation is None:
        return lines
    names = (("HV", "eval/hypervolume", ".6g"), ("CS", "eval/cosine_similarity", ".4f"))
    rows = [("distilled (one network)", result.evaluation.metrics)]
    for label, name in (("the run's agent", pio.EVAL_JSON), ("calibrated", "eval-calibrated.json")):
        path = run_dir / name
        if path.exists():
            rows.append((label, pio.read_json(path)))
    for label, metrics in rows:
        parts = [f"{short} {format(float(metrics[key]), fmt)}" for short, key, fmt in names if key in metrics]
        if "eval/distinct_values" in metrics:
            parts.append(f"distinct values {int(metrics['eval/distinct_values'])}")
        lines.append(f"  {label}: {', '.join(parts)}")
    lines.append(f"next: pcrl eval {result.out}  (or pcrl.load({str(result.out)!r}))")
    return lines


__all__ = [
    "DISTILL_KEY",
    "DISTILL_FORMAT",
    "DISTILL_VERSION",
    "DISTILL_FILE",
    "SAMPLES_PER_OBJECTIVE",
    "DistillResult",
    "default_samples",
    "default_out",
    "teacher_rows",
    "train_student",
    "distill_run",
    "summary_lines",
]
