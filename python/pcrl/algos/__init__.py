"""PCRL training algorithms; each module implements the run layer's trainer protocol (``pcrl.run``).

``ppo`` is PCRL-PPO (discrete actions). ``networks`` holds the preference-conditioned actor and
critic, ``buffers`` the rollout storage and the multi-objective returns, ``baselines`` the
reward augmentation of the capql-style baseline. The table of algorithms is ``pcrl.config.ALGOS``;
``algo_module(name)`` imports an algorithm's module (its ``Trainer`` and ``load_agent``) on demand.
"""

from __future__ import annotations

import importlib
from types import ModuleType


def algo_module(name: str) -> ModuleType:
    """The module of a training algorithm (``pcrl.config.ALGOS[name].module``), imported on first use."""
    from pcrl.config import ALGOS

    if name not in ALGOS:
        raise ValueError(f"algo: expected one of {', '.join(ALGOS)}, got {name!r}")
    return importlib.import_module(ALGOS[name].module)


__all__ = ["algo_module"]
