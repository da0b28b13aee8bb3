"""Loading a trained agent from a run directory: ``pcrl.load(run_dir)``.

The model file is read with ``torch.load(..., weights_only=True)``: a shared run directory holds
tensors and plain data only, and loading it runs no code from it.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

from pcrl import io as pio
from pcrl.algos import algo_module
from pcrl.config import RunConfig


def read_config(run_dir: str | os.PathLike) -> RunConfig:
    """The validated config of a run directory; clear errors for a missing directory or a bad file."""
    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise FileNotFoundError(f"run_dir: {str(run_dir)!r} does not exist")
    if not run_dir.is_dir():
        raise FileNotFoundError(f"run_dir: expected a pcrl run directory, got {str(run_dir)!r} (not a directory)")
    path = run_dir / pio.CONFIG_FILE
    if not path.exists():
        raise FileNotFoundError(f"run_dir: {str(run_dir)!r} is not a pcrl run directory (no {pio.CONFIG_FILE})")
    data = pio.read_json(path)
    try:
        return RunConfig.from_dict(data)
    except (TypeError, ValueError) as error:
        raise pio.RunFileError(f"{path}: not a valid pcrl config ({error})") from None


def model_path(run_dir: str | os.PathLike, which: str = "final") -> Path:
    """The model file: model.pt (else the last checkpoint, else the one before it) for "final", best.pt for "best"."""
    if which not in ("final", "best"):
        raise ValueError(f"which: expected 'final' or 'best', got {which!r}")
    run_dir = Path(run_dir)
    if which == "best":
        path = run_dir / pio.BEST_MODEL_FILE
        if not path.exists():
            raise FileNotFoundError(
                f"run_dir: {str(run_dir)!r} has no {pio.BEST_MODEL_FILE} "
                f"(train with --select-every N to keep the best agent)"
            )
        return path
    path = run_dir / pio.MODEL_FILE
    if path.exists():
        return path
    # An unfinished run: its last checkpoint (only checkpoint.prev.pt after a kill between the two renames).
    for name in (pio.CHECKPOINT_FILE, pio.CHECKPOINT_PREV_FILE):
        path = run_dir / name
        if path.exists():
            return path
    raise FileNotFoundError(f"run_dir: {str(run_dir)!r} has neither {pio.MODEL_FILE} nor {pio.CHECKPOINT_FILE}")


class CheckpointFallbackWarning(UserWarning):
    """A bad checkpoint.pt was skipped for checkpoint.prev.pt, by a resume or ``load`` (the message says why)."""


def _read_model(run_dir: Path, path: Path) -> tuple[Any, Path]:
    # The model file; an unfinished run's unreadable checkpoint.pt falls back to checkpoint.prev.pt.
    try:
        return pio.load_torch(path), path
    except pio.UnsafeRunFileError:
        raise
    except pio.RunFileError as error:
        prev = run_dir / pio.CHECKPOINT_PREV_FILE
        if path.name != pio.CHECKPOINT_FILE or not prev.exists():
            raise
        try:
            state = pio.load_torch(prev)
        except pio.UnsafeRunFileError:
            raise
        except pio.RunFileError as second:
            raise pio.RunFileError(f"no good model file: {error}; {second}") from None
        warnings.warn(f"{error}; loading {prev} instead (the checkpoint before it)", CheckpointFallbackWarning, 2)
        return state, prev


def read_model_state(run_dir: str | os.PathLike, which: str = "final") -> tuple[dict[str, Any], Path]:
    """The model state of a run's final or best agent (what the trainer's ``model_state`` wrote) and its file.

    The file is ``model_path``'s, with ``load``'s fallback from an unreadable checkpoint.pt to
    checkpoint.prev.pt; a checkpoint's model is the state under "trainer".
    """
    if which not in ("final", "best"):
        raise ValueError(f"which: expected 'final' or 'best', got {which!r}")
    state, path = _read_model(Path(run_dir), model_path(run_dir, which))
    # A checkpoint holds the model under "trainer"; model.pt and best.pt hold it at the top.
    checkpoint = path.name in (pio.CHECKPOINT_FILE, pio.CHECKPOINT_PREV_FILE)
    return (state["trainer"] if checkpoint and "trainer" in state else state), path


def load(run_dir: str | os.PathLike, which: str = "final", *, calibrated: bool = False) -> Any:
    """Loads the agent of a run directory.

    ``which="final"``: the agent at the end of training (model.pt, else the last checkpoint; a
    checkpoint.pt that cannot be read falls back to checkpoint.prev.pt with a
    CheckpointFallbackWarning).
    ``which="best"``: the best agent a run trained with ``select_every`` kept (best.pt; its
    round and score are in best.json).
    ``calibrated=True``: the agent wrapped in its App. H calibration (``pcrl calibrate RUN``
    writes it), a ``pcrl.calibration.CalibratedAgent`` whose ``act(obs, p)`` acts on eq. 42's
    p'(p); FileNotFoundError when the run has no calibration, ValueError when it was fitted for
    another model file.
    """
    config = read_config(run_dir)
    model, path = read_model_state(run_dir, which)
    agent = algo_module(config.algo).load_agent(config, model)
    if not calibrated:
        return agent
    from pcrl.calibration import CalibratedAgent, open_calibration

    return CalibratedAgent(agent, open_calibration(run_dir, which, path))


__all__ = ["CheckpointFallbackWarning", "read_config", "model_path", "read_model_state", "load"]
