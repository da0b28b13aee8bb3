"""Loading a trained agent from a run directory: ``pcrl.load(run_dir)``.

The model file is read with ``torch.load(..., weights_only=True)``: a shared run directory holds
tensors and plain data only, and loading it runs no code from it.
"""

from __future__ import annotations

import os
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
    """The model file of a run: model.pt (else the last checkpoint) for "final", best.pt for "best"."""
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
    path = run_dir / pio.CHECKPOINT_FILE
    if not path.exists():
        raise FileNotFoundError(f"run_dir: {str(run_dir)!r} has neither {pio.MODEL_FILE} nor {pio.CHECKPOINT_FILE}")
    return path


def load(run_dir: str | os.PathLike, which: str = "final", *, calibrated: bool = False) -> Any:
    """Loads the agent of a run directory.

    ``which="final"``: the agent at the end of training (model.pt, else the last checkpoint).
    ``which="best"``: the best agent a run trained with ``select_every`` kept (best.pt; its
    round and score are in best.json).
    ``calibrated=True``: the agent wrapped in its App. H calibration (``pcrl calibrate RUN``
    writes it), a ``pcrl.calibration.CalibratedAgent`` whose ``act(obs, p)`` acts on eq. 42's
    p'(p); FileNotFoundError when the run has no calibration, ValueError when it was fitted for
    another model file.
    """
    if which not in ("final", "best"):
        raise ValueError(f"which: expected 'final' or 'best', got {which!r}")
    config = read_config(run_dir)
    path = model_path(run_dir, which)
    state = pio.load_torch(path)
    # A checkpoint holds the model under "trainer"; model.pt and best.pt hold it at the top.
    model = state["trainer"] if path.name == pio.CHECKPOINT_FILE and "trainer" in state else state
    agent = algo_module(config.algo).load_agent(config, model)
    if not calibrated:
        return agent
    from pcrl.calibration import CalibratedAgent, open_calibration

    return CalibratedAgent(agent, open_calibration(run_dir, which, path))


__all__ = ["read_config", "model_path", "load"]
