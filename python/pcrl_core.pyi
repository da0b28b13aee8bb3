"""Type stub of pcrl's compiled core module ``pcrl_core``.

Arrays are numpy float64 unless stated; 2-D inputs are C-contiguous (row-major).
Objectives are maximized everywhere.
"""

from __future__ import annotations

import enum as _enum
from collections.abc import Sequence as _Sequence
from typing import Any as _Any
from typing import TypedDict as _TypedDict

import numpy as np
import numpy.typing as npt

__version__: str

Array = npt.NDArray[np.float64]

# ---- simplex, similarity, gram, min-norm, directions (bind_moo.cpp) ----

# Preferences p are float64 vectors on the simplex (entries >= 0, |sum - 1| <= 1e-6, m >= 2).
# Array arguments accept numpy arrays, CPU torch tensors and anything with __array__;
# J is used without a copy when it is a C-contiguous float32/float64 array.
# Bad input raises ValueError naming the argument.

def project_simplex(x: npt.ArrayLike) -> Array:
    """Euclidean projection of x (m >= 2 finite entries) onto the simplex."""

def sample_preferences(n: int, m: int, seed: int) -> Array:
    """(n, m) preferences drawn uniformly on the simplex (Dirichlet(1)); deterministic in seed >= 0."""

def preference_grid(m: int, resolution: float = 0.1) -> Array:
    """(K, m) grid of preferences with entries in multiples of resolution = 1/k, zeros included,
    ascending lexicographic order: K = 66, 286, 1001, 3003 for m = 3..6 at 0.1 (App. D)."""

def psi(p: npt.ArrayLike, v: npt.ArrayLike) -> float:
    """Psi(p, v) = -1/2 ||max_i(v_i/p_i) p - v||^2 (eq. 8); the max runs over p_i > 0."""

def psi_grad(p: npt.ArrayLike, v: npt.ArrayLike) -> Array:
    """Eq. 44: max_i(v_i/p_i) p - v (>= 0 on the open simplex; -v_i where p_i = 0). Not the exact derivative."""

def psi_exact_grad(p: npt.ArrayLike, v: npt.ArrayLike) -> Array:
    """Exact derivative of eq. 8 in v: psi_grad minus (r.p/p_k) at the argmax component k."""

def psi_prime_grad(p: npt.ArrayLike, v: npt.ArrayLike, eta: float) -> Array:
    """App. F.2 (eq. 38 with the weight exp(-(1 - CS)/eta) on p): always on the simplex; eta > 0."""

def cosine_similarity(p: npt.ArrayLike, v: npt.ArrayLike) -> float:
    """p.v / (||p|| ||v||); 0 when v = 0."""

def cosine_similarity_grad(p: npt.ArrayLike, v: npt.ArrayLike) -> Array:
    """d/dv of cosine_similarity(p, v); zeros when v = 0."""

def gram(J: npt.ArrayLike) -> Array:
    """G = J J^T (m, m) float64 of J (m, B), float32 or float64, accumulated in float64."""

class MinNormResult:
    """Result of min_norm."""
    @property
    def w(self) -> Array: ...
    @property
    def iterations(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def objective(self) -> float: ...
    @property
    def gap(self) -> float: ...

def min_norm(
    G: npt.ArrayLike,
    u: npt.ArrayLike | None = None,
    lam: float = 0.0,
    *,
    tol: float = 1e-12,
    max_iter: int = 1000,
) -> MinNormResult:
    """argmin over the simplex of w^T G w + 2 lam w^T G u (u=None means lam is unused: MGDA)."""

# The method registry of the core: names and what each method reads besides J.
# params lists the scalar keywords of direction() a method reads, in the order lam, eps, c, eta:
# preco ("lam", "eta"), ls (), sdmgrad ("lam",), epo ("eps", "eta"), cagrad ("c", "eta"), mgda ().

class _MethodInfo(_TypedDict):
    """method_info's dict (a stub-only type): name, whether p and v are read, the scalar keywords read."""

    name: str
    uses_preference: bool
    uses_values: bool
    params: tuple[str, ...]

def methods() -> tuple[str, ...]:
    """The core's direction methods in registry order: ('preco', 'ls', 'sdmgrad', 'epo', 'cagrad', 'mgda')."""

def method_info(method: str) -> _MethodInfo:
    """What method reads besides J; an unknown name raises ValueError listing methods()."""

def direction(
    method: str,
    J: npt.ArrayLike,
    p: npt.ArrayLike | None,
    v: npt.ArrayLike | None = None,
    *,
    lam: float = 1.0,
    eps: float = 1e-4,
    c: float = 0.5,
    eta: float = 0.0,
    return_coeffs: bool = False,
) -> npt.NDArray[np.floating] | tuple[npt.NDArray[np.floating], Array]:
    """The direction of method (one of methods()) for one batch, bitwise that of its own function.

    p / v are required where method_info says the method reads them and may be None elsewhere;
    each method reads only its own scalars. A J of shape (B, m) raises ValueError "...; pass J.T".
    d has J's dtype (float32 or float64, J used without a copy); c is float64.
    """

def preco_direction(
    J: npt.ArrayLike, p: npt.ArrayLike, lam: float, v: npt.ArrayLike, *, eta: float = 0.0, return_coeffs: bool = False
) -> npt.NDArray[np.floating] | tuple[npt.NDArray[np.floating], Array]:
    """PreCo (eq. 6-7): d = J^T (w* + lam u), u = psi_grad(p, v), or psi_prime_grad(p, v, eta)
    (eq. 38) when eta > 0. d has J's dtype; c float64."""

def ls_direction(
    J: npt.ArrayLike, p: npt.ArrayLike, *, return_coeffs: bool = False
) -> npt.NDArray[np.floating] | tuple[npt.NDArray[np.floating], Array]:
    """Linear scalarisation: d = J^T p (c = p)."""

def mgda_direction(
    J: npt.ArrayLike, *, return_coeffs: bool = False
) -> npt.NDArray[np.floating] | tuple[npt.NDArray[np.floating], Array]:
    """MGDA: the min-norm point of the convex hull of the rows of J."""

def sdmgrad_direction(
    J: npt.ArrayLike, p: npt.ArrayLike, lam: float, *, return_coeffs: bool = False
) -> npt.NDArray[np.floating] | tuple[npt.NDArray[np.floating], Array]:
    """SDMGrad (eq. 14-15): d = J^T (w* + lam p), w* = argmin ||J^T w + lam J^T p||."""

def epo_direction(
    J: npt.ArrayLike, p: npt.ArrayLike, v: npt.ArrayLike, eps: float, *, eta: float = 0.0, return_coeffs: bool = False
) -> npt.NDArray[np.floating] | tuple[npt.NDArray[np.floating], Array]:
    """EPO-style (eq. 16-17): J^T psi_grad(p, v) while 1 - CS(p, v) > eps, else MGDA
    (psi_prime_grad(p, v, eta) when eta > 0)."""

def cagrad_direction(
    J: npt.ArrayLike, p: npt.ArrayLike, v: npt.ArrayLike, c: float, *, eta: float = 0.0, return_coeffs: bool = False
) -> npt.NDArray[np.floating] | tuple[npt.NDArray[np.floating], Array]:
    """CAGrad-style (eq. 19): max_d min_i g_i.d with ||d - g_s|| <= c ||g_s||, via its dual
    (g_s from psi_prime_grad(p, v, eta) when eta > 0)."""

def group_directions(
    method: str,
    J: npt.ArrayLike,
    groups: npt.ArrayLike,
    P: npt.ArrayLike,
    V: npt.ArrayLike | None,
    *,
    lam: float = 1.0,
    eps: float = 1e-4,
    c: float = 0.5,
    eta: float = 0.0,
) -> tuple[npt.NDArray[np.floating], Array]:
    """All directions of a batch mixing G preferences in two passes over J: (d (B,), C (G, m)).
    groups (B,) int in [0, G); P, V (G, m); V may be None for ls/mgda/sdmgrad. eta > 0: the
    eq. 38 similarity gradient psi_prime_grad for preco/epo/cagrad. A J of shape (B, m) raises
    ValueError "...; pass J.T"."""

# ---- hypervolume and Pareto utilities (bind_hypervolume.cpp) ----
# Objectives are maximized: a point counts only where it strictly dominates ref.
# points: (n, d) float64, C-contiguous for zero copy (other layouts/dtypes are converted).

def hypervolume(points: npt.ArrayLike, ref: npt.ArrayLike, *, threads: int | None = None) -> float:
    """Exact hypervolume of the rows of points (n, d) w.r.t. ref (d,); n = 0 gives 0.0.

    Bitwise the same for every thread count (threads=None: OpenMP's default).
    """

def hv_contributions(points: npt.ArrayLike, ref: npt.ArrayLike, *, threads: int | None = None) -> Array:
    """(n,) exclusive contribution HV(P) - HV(P without row i) of each row (0 for duplicates)."""

def non_dominated(points: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Ascending int64 indices of the non-dominated rows (of identical rows, the first)."""

def onr(fronts: list[npt.ArrayLike]) -> Array:
    """(k,) overall non-dominated ratio (paper eq. 22) of each method's (n_j, d) front.

    Identical points do not dominate each other; an empty front gives NaN.
    """

# ---- environments and the vector env (bind_envs.cpp) ----

class ActionKind(_enum.Enum):
    """Whether an env takes a discrete index or a continuous vector."""

    Discrete = 0
    Continuous = 1

class EnvSpec:
    """The static description of a native env (read-only)."""
    @property
    def id(self) -> str: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def obs_integer(self) -> bool: ...
    @property
    def obs_low(self) -> Array: ...
    @property
    def obs_high(self) -> Array: ...
    @property
    def action_kind(self) -> ActionKind: ...
    @property
    def is_discrete(self) -> bool: ...
    @property
    def num_actions(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def action_low(self) -> Array: ...
    @property
    def action_high(self) -> Array: ...
    @property
    def reward_dim(self) -> int: ...
    @property
    def reward_low(self) -> Array: ...
    @property
    def reward_high(self) -> Array: ...
    @property
    def max_episode_steps(self) -> int: ...
    @property
    def min_envs_per_thread(self) -> int: ...

class Env:
    """One native env; build it with make_env (returns the most-derived class)."""
    @property
    def spec(self) -> EnvSpec: ...
    def seed(self, seed: int) -> None: ...
    def reset(self) -> Array:
        """Starts an episode; returns the first observation (float64, obs_dim)."""
    def step(self, action: _Any) -> tuple[Array, npt.NDArray[np.float32], bool, bool]:
        """Returns (obs float64, reward float32 (reward_dim,), terminated, truncated)."""
    def clone(self) -> Env: ...
    @property
    def supports_snapshot(self) -> bool: ...
    def snapshot(self) -> list[float]: ...
    def restore(self, state: _Sequence[float]) -> None: ...

class FruitTreeEnv(Env):
    """MO-Gymnasium's fruit-tree-v0 (depth 5/6/7), keeping the first reward_dim nutrients."""
    def __init__(self, depth: int = 6, reward_dim: int = 6) -> None: ...
    @property
    def depth(self) -> int: ...
    @property
    def reward_dim(self) -> int: ...
    @property
    def row(self) -> int: ...
    @property
    def col(self) -> int: ...
    @property
    def terminated(self) -> bool: ...
    @staticmethod
    def leaves(depth: int) -> Array:
        """The (2^depth, 6) float64 leaf table, in leaf order."""
    def leaf_returns(self, gamma: float) -> Array:
        """(2^depth, reward_dim): every leaf times gamma^(depth-1)."""
    def pareto_front(self, gamma: float) -> Array:
        """The non-dominated rows of leaf_returns(gamma), in leaf order."""

def make_env(id: str, **options: _Any) -> Env:
    """Builds the native env registered under id (no 'pcrl/' prefix)."""

def registered_envs() -> list[str]: ...

class VectorEnv:
    """N native envs stepped in one call; SAME_STEP autoreset; env i seeded seed + i.

    The buffer properties are read-only views that the next step overwrites.
    """
    def __init__(self, id: str, num_envs: int, seed: int, *, threads: int | None = None, **options: _Any) -> None: ...
    @property
    def spec(self) -> EnvSpec: ...
    @property
    def id(self) -> str: ...
    @property
    def options(self) -> dict[str, _Any]: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def base_seed(self) -> int: ...
    threads: int
    def reset(self, seed: int | _Sequence[int] | None = None) -> None: ...
    def step(self, actions: _Any) -> None:
        """actions: (N,) for discrete envs or (N, action_dim); any numeric dtype."""
    @property
    def obs(self) -> Array: ...
    @property
    def rewards(self) -> npt.NDArray[np.float32]: ...
    @property
    def terminated(self) -> npt.NDArray[np.bool_]: ...
    @property
    def truncated(self) -> npt.NDArray[np.bool_]: ...
    @property
    def done(self) -> npt.NDArray[np.bool_]: ...
    @property
    def final_obs(self) -> Array: ...
    @property
    def episode_returns(self) -> Array: ...
    @property
    def episode_lengths(self) -> npt.NDArray[np.int64]: ...
    @property
    def final_returns(self) -> Array: ...
    @property
    def final_lengths(self) -> npt.NDArray[np.int64]: ...
    def env(self, i: int) -> Env: ...

# ---- MuJoCo environments (bind_mujoco.cpp) ----

WITH_MUJOCO: bool
"""Whether this build has the MuJoCo envs (the names below exist only when True)."""
MUJOCO_VERSION: int
"""The linked MuJoCo library's version number (e.g. 222 for 2.2.2)."""

class MujocoEnv(Env):
    """A native MuJoCo env (MO-Reacher, MO-Hopper, MO-Ant) on MuJoCo's C API."""
    def set_state(self, qpos: npt.ArrayLike, qvel: npt.ArrayLike) -> None:
        """Resets mjData, sets qpos (nq) and qvel (nv), runs mj_forward."""
    def state_vector(self) -> Array:
        """Returns [qpos, qvel] (nq + nv)."""
    def observe(self) -> Array:
        """Returns the observation of the current state."""
    @property
    def qpos(self) -> Array: ...
    @property
    def qvel(self) -> Array: ...
    @property
    def nq(self) -> int: ...
    @property
    def nv(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def frame_skip(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def elapsed_steps(self) -> int: ...
    @property
    def model_info(self) -> dict[str, _Any]:
        """Compiled-model facts: sizes, solver options, masses, inertias, ranges, gears."""
    def warning_counts(self) -> dict[str, int]:
        """MuJoCo warning counts by kind since the last reset / set_state."""

class MoReacherEnv(MujocoEnv):
    """MO-Reacher (mo-reacher-v5)."""

class MoHopperEnv(MujocoEnv):
    """MO-Hopper (mo-hopper-v5, mo-hopper-2obj-v5)."""

class MoAntEnv(MujocoEnv):
    """MO-Ant (mo-ant-v5, mo-ant-2obj-v5)."""

def set_mujoco_model_dir(directory: str) -> None:
    """Sets the directory of pcrl's own MJCF files."""

def mujoco_model_file(name: str) -> str:
    """Returns the full path pcrl uses for one of its MJCF files."""

def last_mujoco_warning() -> str:
    """The last MuJoCo warning seen in the calling thread ('' if none)."""

# ---- the App. G toy problem (bind_toy.cpp) ----

# The toy's losses L = (L1, L2) are minimized; pcrl's maximized values are v = -L.
# Points and preferences accept numpy arrays, lists and CPU torch tensors; bad input raises
# ValueError naming the argument.

def toy_losses(x: npt.ArrayLike) -> Array:
    """Losses (L1, L2) at x (2,) -> (2,), or at each row of x (n, 2) -> (n, 2)."""

def toy_loss_jacobian(x: npt.ArrayLike) -> Array:
    """(2, 2) Jacobian of the losses at x (2,); row i is the gradient of L_i."""

def toy_pareto_set(n: int = 1001, tol: float = 1e-10) -> tuple[Array, Array]:
    """n Pareto-optimal points, x1 from -7 to 7: (x (n, 2), losses (n, 2))."""

def toy_initial_points() -> Array:
    """(3, 2): App. G's initial points (-8.5, 7.5), (-8.5, 5), (9, 9)."""

def toy_methods() -> list[str]:
    """Methods toy_optimize accepts: preco, mgda, sdmgrad, cagrad, ls, epo."""

def toy_optimize(
    method: str,
    start: npt.ArrayLike,
    p: npt.ArrayLike,
    iterations: int = 70000,
    lr: float = 0.002,
    seed: int = 0,
    lam: float = 100.0,
    *,
    lam_start: float = 0.0,
    noise_std: float = 0.05,
    eps: float = 1e-4,
    c: float = 0.5,
    record_every: int = 100,
) -> dict[str, npt.NDArray[np.float64] | npt.NDArray[np.int64]]:
    """Adam (C++) on the toy from start along method's ascent direction of v = -L, with
    N(0, noise_std^2) noise on each Jacobian entry; lam rises linearly from lam_start.
    Returns {"steps": (K,) int64, "x": (K, 2), "losses": (K, 2)}."""
