"""pcrl: preference-controllable multi-objective reinforcement learning.

Train one agent pi(a | s, p) and steer it at run time with a preference p on the simplex.
The numerics and the environments live in the C++ core, exposed as the compiled module
``pcrl_core``; this package re-exports every public name of it and adds the PyTorch layer
(``pcrl.algos``), the Gymnasium environments (``pcrl.envs``), evaluation and the CLI.
"""

import os as _os

# libgomp reads its wait policy once, when pcrl_core loads it. Its default lets idle worker
# threads spin, which on a machine shared with other work costs far more than it saves
# (2 threads ran 3-14x slower than 1 on a loaded 2-core VM; bench/RESULTS.md). A value the
# user set wins.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import pcrl_core as _core  # noqa: E402
from pcrl_core import *  # noqa: E402,F401,F403  (the core's public API, listed in pcrl_core.pyi)

__version__ = _core.__version__

__all__ = sorted(name for name in dir(_core) if not name.startswith("_"))
from pcrl import envs  # noqa: E402  (registers the pcrl/... Gymnasium ids)


def load(run_dir):
    """Loads the trained agent of a run directory; ``agent.act(obs, p)`` picks actions (imports torch)."""
    from pcrl.agent import load as _l

    return _l(run_dir)


__all__ = sorted([*__all__, "load"])
