"""pcrl's native MuJoCo envs behind Gymnasium: MO-Reacher, MO-Hopper and MO-Ant.

They match MO-Gymnasium 1.3.2's ``mo-reacher-v5``, ``mo-hopper-v5``, ``mo-hopper-2obj-v5``,
``mo-ant-v5`` and ``mo-ant-2obj-v5`` bit for bit (same observations, float32 reward vectors
and episode ends from the same state and actions), stepping MuJoCo's C API from C++.

``gymnasium.make("pcrl/mo-reacher-v5")`` works like ``mo_gymnasium.make("mo-reacher-v5")``:
the time limit is Gymnasium's ``TimeLimit`` (50 steps for the reacher, 1000 for hopper and
ant; ``gymnasium.make(..., max_episode_steps=250)`` changes it) over a native env without a
limit of its own. Built directly (``MOReacherEnv(max_episode_steps=250)``) or batched
(``pcrl.envs.make_vec("pcrl/mo-hopper-v5", num_envs=16, max_episode_steps=...)``), the
native env truncates itself. ``model_path=`` loads another MJCF file of the same robot.

The physics is Debian's MuJoCo 2.2.2, which steps these models bit-identically to the
mujoco 2.3.1-2.3.3 Python wheels; against mujoco 4.x the reference itself drifts (the
reacher still matches, hopper and ant only statistically).

Gymnasium's semantics, bit for bit (tests/python/test_mujoco_envs.py):

- ``set_state(qpos, qvel)`` writes qpos and qvel and runs ``mj_forward``, nothing else, as
  Gymnasium's ``MujocoEnv.set_state`` does: the solver's warm start, time, ctrl and the last
  step's contact forces (which MO-Ant observes) stay as they were. A call sequence of steps
  and set_state calls from the same mjData gives the same bits as MO-Gymnasium's.
- An action's dtype sets the precision of the control cost, as numpy's arithmetic does in
  MO-Gymnasium: a float32 array or tensor is squared and summed in float32, a float64 array
  (what ``np.array([...])`` gives) or a list in float64. Other dtypes (integers, float16) are
  converted to float64 first (exact for integers; float16's own rounding is not reproduced).

The reset noise comes from pcrl's own random stream (``std::mt19937_64`` seeded by
``reset(seed=...)``), not numpy's; its distributions are MO-Gymnasium's (a Kolmogorov-Smirnov
comparison per state coordinate). To reproduce a reference trajectory, set the state with
``env.unwrapped.set_state(qpos, qvel)`` after ``reset``. One difference remains there, by
design: ``mj_forward`` writes the solver's warm start, so after a reset it carries the reset
noise, and set_state keeps it. A reference trajectory that starts with ``reset(seed)`` +
``set_state`` therefore matches pcrl's to the solver's tolerance (differences of ~1e-14 in
MO-Ant's observations), not bit for bit, unless the warm start is made equal too
(``core.qacc_warmstart`` exposes pcrl's; the parity tests copy it into the reference).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any

import numpy as np

import pcrl_core
from pcrl.envs.native import NativeEnv

__all__ = ["MujocoNativeEnv", "MOReacherEnv", "MOHopperEnv", "MOAntEnv", "register", "MODEL_DIR"]

MODEL_DIR = Path(__file__).resolve().parents[1] / "models"
"""Where pcrl's own MJCF files (mo_reacher.xml, mo_hopper.xml, mo_ant.xml) live."""


class MujocoNativeEnv(NativeEnv):
    """A Gymnasium env over one of pcrl's native MuJoCo envs (``pcrl_core.MujocoEnv``).

    Args:
        env_id: ``mo-reacher-v5``, ``mo-hopper-v5``, ``mo-hopper-2obj-v5``, ``mo-ant-v5`` or
            ``mo-ant-2obj-v5`` (the ``pcrl/`` prefix is optional).
        max_episode_steps: the native time limit; ``None`` keeps the env's default, 0 means
            no limit.
        model_path: an MJCF file to load instead of pcrl's own model of the robot.
        render_mode: must be None (the native envs do not render).
    """

    def __init__(
        self,
        env_id: str,
        *,
        max_episode_steps: int | None = None,
        model_path: str | os.PathLike | None = None,
        render_mode: str | None = None,
    ) -> None:
        options: dict[str, Any] = {}
        if max_episode_steps is not None:
            options["max_episode_steps"] = max_episode_steps
        if model_path is not None:
            options["model_path"] = os.fspath(model_path)
        super().__init__(env_id, render_mode=render_mode, **options)

    # ---- the names Gymnasium's MuJoCo envs use ----

    def set_state(self, qpos, qvel) -> None:
        """Sets qpos (nq) and qvel (nv), then runs mj_forward, as Gymnasium's set_state does: the
        rest of mjData (solver warm start, time, ctrl, the last step's contact forces) is kept."""
        self.core.set_state(np.asarray(qpos, dtype=np.float64), np.asarray(qvel, dtype=np.float64))

    def state_vector(self) -> np.ndarray:
        """Returns [qpos, qvel] as one float64 array."""
        return self.core.state_vector()

    @property
    def dt(self) -> float:
        """The env step duration: timestep * frame_skip."""
        return self.core.dt

    @property
    def frame_skip(self) -> int:
        """Physics steps per env step."""
        return self.core.frame_skip

    @property
    def init_qpos(self) -> np.ndarray:
        """The model's rest pose qpos0 (Gymnasium's init_qpos)."""
        return self.core.model_info["qpos0"]

    @property
    def model_info(self) -> dict[str, Any]:
        """Compiled-model facts: sizes, solver options, masses, inertias, ranges, gears."""
        return self.core.model_info

    def warning_counts(self) -> dict[str, int]:
        """How often each MuJoCo warning fired since the last reset."""
        return self.core.warning_counts()

    def _init_arguments(self) -> tuple[tuple[Any, ...], dict[str, Any]]:
        opts = self.options
        return (self.native_id,), {
            "max_episode_steps": opts.get("max_episode_steps"),
            "model_path": opts.get("model_path"),
            "render_mode": self.render_mode,
        }


class MOReacherEnv(MujocoNativeEnv):
    """Planar two-link arm reaching for four targets; one objective per target.

    ## Description
    A two-joint arm (links of 0.1 m, fingertip 0.11 m past the elbow) moves in the plane;
    the targets sit at (0.14, 0), (-0.14, 0), (0, 0.14) and (0, -0.14). This is MO-Gymnasium's
    ``mo-reacher-v5``, the paper's MO-Reacher (continuous state, 9 actions, 4 objectives).

    ## Observation Space
    ``Box(-inf, inf, (6,), float64)``: [cos q0, cos q1, sin q0, sin q1, 0.1 qdot0, 0.1 qdot1].

    ## Action Space
    ``Discrete(9)``: index k applies the controls (v[k // 3], v[k % 3]), v = (-1, 0, +1).

    ## Reward Space
    ``Box(-1, 1, (4,), float32)``: r_i = 1 - 4 ||tip_xy - T_i|| (Euclidean, not squared),
    taken before the physics step, from the state the action was chosen in.

    ## Starting State
    Arm at (0, 3.1415 / 2), arm velocities U(-0.005, 0.005), targets fixed.

    ## Episode Termination
    Never terminates; truncated after 50 steps (the paper uses 250: ``max_episode_steps``).

    ## Version History
    - v5: pcrl's native port of MO-Gymnasium 1.3.2's ``mo-reacher-v5`` on MuJoCo 2.2.
    """

    def __init__(
        self,
        max_episode_steps: int | None = None,
        model_path: str | os.PathLike | None = None,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(
            "mo-reacher-v5", max_episode_steps=max_episode_steps, model_path=model_path, render_mode=render_mode
        )

    def _init_arguments(self) -> tuple[tuple[Any, ...], dict[str, Any]]:
        _, kwargs = super()._init_arguments()
        return (), kwargs


class MOHopperEnv(MujocoNativeEnv):
    """Planar one-legged hopper; objectives forward speed, jump height (and energy).

    ## Description
    MO-Gymnasium's ``mo-hopper-v5`` (3 objectives) or, with ``cost_objective=False``,
    ``mo-hopper-2obj-v5`` (2 objectives, the energy cost added to both).

    ## Observation Space
    ``Box(-inf, inf, (11,), float64)``: qpos[1:6] (height, pitch, thigh, leg, foot angles),
    then qvel clipped to [-10, 10].

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: thigh, leg and foot torques.

    ## Reward Space
    float32 [v_x, 10 (z - 1.25), -sum a^2] + h, or [v_x, 10 (z - 1.25)] - 1e-3 sum a^2 + h;
    h = 1 while healthy after the step.

    ## Starting State
    qpos = (0, 1.25, 0, 0, 0, 0) + U(+-5e-3), qvel = U(+-5e-3).

    ## Episode Termination
    Terminates when unhealthy (height <= 0.7, |pitch| >= 0.2, or a state entry outside
    (-100, 100)); truncated after 1000 steps.

    ## Version History
    - v5: pcrl's native port of MO-Gymnasium 1.3.2's ``mo-hopper-v5`` / ``mo-hopper-2obj-v5``.
    """

    def __init__(
        self,
        cost_objective: bool = True,
        max_episode_steps: int | None = None,
        model_path: str | os.PathLike | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.cost_objective = bool(cost_objective)
        super().__init__(
            "mo-hopper-v5" if self.cost_objective else "mo-hopper-2obj-v5",
            max_episode_steps=max_episode_steps,
            model_path=model_path,
            render_mode=render_mode,
        )

    def _init_arguments(self) -> tuple[tuple[Any, ...], dict[str, Any]]:
        _, kwargs = super()._init_arguments()
        return (), {"cost_objective": self.cost_objective, **kwargs}


class MOAntEnv(MujocoNativeEnv):
    """Quadruped on a plane; objectives the torso's x and y speeds (and energy).

    ## Description
    MO-Gymnasium's ``mo-ant-v5`` (3 objectives) or, with ``cost_objective=False``,
    ``mo-ant-2obj-v5`` (2 objectives, the energy cost added to both).

    ## Observation Space
    ``Box(-inf, inf, (105,), float64)``: qpos[2:] (13), qvel (14), clipped contact forces
    of bodies 1..13 (78).

    ## Action Space
    ``Box(-1, 1, (8,), float32)``: hip_4, ankle_4, hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3.

    ## Reward Space
    float32 [v_x, v_y, -sum a^2] + h + c, or [v_x, v_y] - 0.5 sum a^2 + h + c; h = 1 while
    healthy, c = -5e-4 sum clip(cfrc_ext, -1, 1)^2. The speeds come from the torso's xpos,
    which lags qpos by one physics substep, as in the reference.

    ## Starting State
    qpos = (0, 0, 0.75, 1, 0, ...) + U(+-0.1), qvel = 0.1 N(0, 1).

    ## Episode Termination
    Terminates when unhealthy (non-finite state, or torso height outside [0.2, 1.0]);
    truncated after 1000 steps.

    ## Version History
    - v5: pcrl's native port of MO-Gymnasium 1.3.2's ``mo-ant-v5`` / ``mo-ant-2obj-v5``.
    """

    def __init__(
        self,
        cost_objective: bool = True,
        max_episode_steps: int | None = None,
        model_path: str | os.PathLike | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.cost_objective = bool(cost_objective)
        super().__init__(
            "mo-ant-v5" if self.cost_objective else "mo-ant-2obj-v5",
            max_episode_steps=max_episode_steps,
            model_path=model_path,
            render_mode=render_mode,
        )

    def _init_arguments(self) -> tuple[tuple[Any, ...], dict[str, Any]]:
        _, kwargs = super()._init_arguments()
        return (), {"cost_objective": self.cost_objective, **kwargs}


# id -> (class, constructor arguments); the Gymnasium time limit is the native spec's.
_ENVS: dict[str, tuple[type, dict[str, Any]]] = {
    "mo-reacher-v5": (MOReacherEnv, {}),
    "mo-hopper-v5": (MOHopperEnv, {"cost_objective": True}),
    "mo-hopper-2obj-v5": (MOHopperEnv, {"cost_objective": False}),
    "mo-ant-v5": (MOAntEnv, {"cost_objective": True}),
    "mo-ant-2obj-v5": (MOAntEnv, {"cost_objective": False}),
}


def register() -> None:
    """Points the core at the package's model files and registers the ``pcrl/mo-...`` ids.

    The single-env entry point builds the native env without a time limit (Gymnasium's
    TimeLimit, from the registered ``max_episode_steps``, truncates instead); the vector
    entry point passes the limit to the native batch.
    """
    if MODEL_DIR.is_dir():
        pcrl_core.set_mujoco_model_dir(str(MODEL_DIR))
    from pcrl.envs.native import native_spec
    from pcrl.envs.registration import register_native

    for env_id, (cls, arguments) in _ENVS.items():
        entry_point = functools.partial(cls, max_episode_steps=0, **arguments)
        register_native(env_id, entry_point, max_episode_steps=native_spec(env_id).max_episode_steps)
