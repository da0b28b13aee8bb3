"""pcrl: preference-controllable multi-objective reinforcement learning.

Train one agent pi(a | s, p) and steer it at run time with a preference p on the simplex.
The numerics and the environments live in the C++ core, exposed as the compiled module
``pcrl_core``; this package re-exports every public name of it and adds the PyTorch layer
(``pcrl.algos``), the Gymnasium environments (``pcrl.envs``), evaluation and the CLI.
"""

import pcrl_core as _core
from pcrl_core import *  # noqa: F401,F403  (the core's public API, listed in pcrl_core.pyi)

__version__ = _core.__version__

__all__ = sorted(name for name in dir(_core) if not name.startswith("_"))
from pcrl import envs  # noqa: E402,F401  (registers the pcrl/... Gymnasium ids)


def load(run_dir, which="final", *, calibrated=False):
    """Loads the trained agent of a run directory; ``agent.act(obs, p)`` picks actions (imports torch).

    ``which="best"`` loads the best agent of a run trained with ``--select-every``.
    ``calibrated=True`` loads it with its App. H calibration (``pcrl calibrate RUN``): ``act(obs, p)``
    then acts on the input p' that eq. 42 finds for p (solved once per distinct p and cached).
    """
    from pcrl.loading import load as _load

    return _load(run_dir, which, calibrated=calibrated)


def train(config, run_dir=None, **kwargs):
    """Trains one run into a run directory and returns its ``pcrl.run.TrainResult`` (imports torch).

    ``config`` is a ``pcrl.config.RunConfig`` (``pcrl.config.make_config(env="fruit-tree", ...)``);
    see ``pcrl.run.train`` for the keyword arguments and the errors it raises.
    """
    from pcrl.run import train as _train

    return _train(config, run_dir, **kwargs)


__all__ = sorted([*__all__, "load", "train"])
