"""Type stub of pcrl's compiled core module ``pcrl_core``.

Arrays are numpy float64 unless stated; 2-D inputs are C-contiguous (row-major).
Objectives are maximized everywhere.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__version__: str

Array = npt.NDArray[np.float64]

# ---- simplex, similarity, gram, min-norm, directions (bind_moo.cpp) ----

# ---- hypervolume and Pareto utilities (bind_hypervolume.cpp) ----

# ---- environments and the vector env (bind_envs.cpp) ----

# ---- MuJoCo environments (bind_mujoco.cpp) ----

# ---- the App. G toy problem (bind_toy.cpp) ----
