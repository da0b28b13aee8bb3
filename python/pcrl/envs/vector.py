"""Gymnasium VectorEnv over pcrl's native batch (``pcrl_core.VectorEnv``).

All N envs step inside one C++ call (pcrl's thread pool across envs when that pays), so a training
loop pays the Python overhead once per batch, not once per env step. Autoreset is
Gymnasium's ``AutoresetMode.SAME_STEP``: an env whose episode ends is reset within the
same step; the returned observation is the reset one, and ``info["final_obs"]`` (an
object array, ``None`` where the env did not end) with the mask ``info["_final_obs"]``
holds the observation the episode ended in. ``info`` is ``{}`` on steps where no env
ended. Env i is seeded ``seed + i``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

import pcrl_core
from pcrl.envs.native import native_id, spaces_from_spec

__all__ = ["NativeVectorEnv", "make_vec"]


class NativeVectorEnv(VectorEnv):
    """N copies of a native pcrl env behind the Gymnasium VectorEnv API.

    Args:
        env_id: a registered id, with or without the ``pcrl/`` prefix.
        num_envs: N, the number of copies.
        seed: env i is seeded ``seed + i``.
        threads: threads per step (pcrl's pool, no environment variable needed on a busy machine);
            ``None`` picks a count that pays for the env.
        copy: return fresh arrays from ``reset``/``step`` (default). With ``copy=False`` the
            observations, rewards and flags are read-only views of the native buffers that
            the next step overwrites.
        final_obs: ``"object"`` (default) gives Gymnasium's ``info["final_obs"]``, an object
            array holding one observation per ended env and ``None`` elsewhere. ``"array"``
            gives one (N, obs_dim) array instead, whose rows are valid where
            ``info["_final_obs"]`` is true: the same indexing, without building N small arrays
            (the cheaper choice for large batches).
        **options: the native env's options (``depth``, ``reward_dim``, ...).

    Rewards are float32 arrays of shape (N, reward_dim); ``reward_space`` is the single
    env's reward space, as in MO-Gymnasium's vector wrappers.
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        env_id: str,
        num_envs: int,
        seed: int = 0,
        *,
        threads: int | None = None,
        copy: bool = True,
        final_obs: str = "object",
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode: expected None (pcrl's native envs do not render), got {render_mode!r}")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs: expected an integer >= 1, got {num_envs!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
        self._native_id = native_id(env_id)
        self._options = dict(options)
        self._copy = bool(copy)
        if final_obs not in ("object", "array"):
            raise ValueError(f"final_obs: expected 'object' or 'array', got {final_obs!r}")
        self._final_obs_format = final_obs
        self._core = pcrl_core.VectorEnv(self._native_id, int(num_envs), int(seed), threads=threads, **options)
        self._setup()

    def _setup(self) -> None:
        # Spaces from the native spec, batched the Gymnasium way.
        spec = self._core.spec
        self.num_envs = int(self._core.num_envs)
        self.single_observation_space, self.single_action_space, self.reward_space = spaces_from_spec(spec)
        self.single_reward_space = self.reward_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.reward_dim = int(spec.reward_dim)
        self.render_mode = None
        self._obs_dtype = np.int32 if spec.obs_integer else np.float64
        # Views of the native buffers, made once: the buffers never move.
        self._obs = self._core.obs
        self._rewards = self._core.rewards
        self._terminated = self._core.terminated
        self._truncated = self._core.truncated
        self._done = self._core.done
        self._final_obs = self._core.final_obs

    # ---- the Gymnasium VectorEnv API ----

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None):
        """Resets every env; an int seed gives env i ``seed + i``, a sequence one seed per env."""
        if options:
            raise ValueError(f"options: NativeVectorEnv.reset takes no options, got {sorted(options)}")
        if seed is not None and not isinstance(seed, (int, np.integer)):
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: expected {self.num_envs} seeds, got {len(seeds)}")
            super().reset(seed=int(seeds[0]))
        else:
            super().reset(seed=None if seed is None else int(seed))
            seeds = seed
        self._core.reset(seeds)
        return self._observations(), {}

    def step(self, actions):
        """Steps all envs; returns (obs, rewards (N, k) float32, terminated, truncated, info)."""
        self._core.step(actions)
        obs = self._observations()
        if self._copy:
            rewards, terminated, truncated = self._rewards.copy(), self._terminated.copy(), self._truncated.copy()
        else:
            rewards, terminated, truncated = self._rewards, self._terminated, self._truncated
        return obs, rewards, terminated, truncated, self._step_info()

    def _observations(self) -> np.ndarray:
        if self._obs_dtype is np.int32:
            return self._obs.astype(np.int32)
        return self._obs.copy() if self._copy else self._obs

    def _step_info(self) -> dict[str, Any]:
        # Gymnasium's SAME_STEP keys: final_obs (object array) and its mask, final_info.
        done = self._done
        if not done.any():
            return {}
        mask = done.copy()
        if self._final_obs_format == "array":
            final_obs = self._final_obs.astype(self._obs_dtype)
        elif mask.all():
            # Every env ended (Fruit-Tree's lock-step episodes): one row view per env.
            final_obs = np.fromiter(self._final_obs.astype(self._obs_dtype), dtype=object, count=self.num_envs)
        else:
            ended = np.flatnonzero(mask)
            rows = self._final_obs[ended].astype(self._obs_dtype)
            final_obs = np.full(self.num_envs, None, dtype=object)
            # One row view per ended env, built without a Python-level loop.
            final_obs[ended] = np.fromiter(rows, dtype=object, count=len(ended))
        return {"final_obs": final_obs, "_final_obs": mask, "final_info": {}, "_final_info": mask.copy()}

    # ---- native access ----

    @property
    def core(self) -> pcrl_core.VectorEnv:
        """The wrapped native batch."""
        return self._core

    @property
    def threads(self) -> int:
        """Threads per step (assign None for automatic)."""
        return int(self._core.threads)

    @threads.setter
    def threads(self, value: int | None) -> None:
        self._core.threads = value

    @property
    def episode_returns(self) -> np.ndarray:
        """Undiscounted return of each env's running episode, (N, k) float64 (a copy)."""
        return self._core.episode_returns.copy()

    @property
    def episode_lengths(self) -> np.ndarray:
        """Steps of each env's running episode, (N,) int64 (a copy)."""
        return self._core.episode_lengths.copy()

    @property
    def final_returns(self) -> np.ndarray:
        """Return of the episode each env ended in the last step, valid where it ended (a copy)."""
        return self._core.final_returns.copy()

    @property
    def final_lengths(self) -> np.ndarray:
        """Length of the episode each env ended in the last step, valid where it ended (a copy)."""
        return self._core.final_lengths.copy()

    # ---- pickling: the native batch pickles itself; the views are rebuilt ----

    def __getstate__(self) -> dict[str, Any]:
        return {
            "core": self._core,
            "id": self._native_id,
            "options": self._options,
            "copy": self._copy,
            "final_obs": self._final_obs_format,
            "np_random": getattr(self, "_np_random", None),
            "np_random_seed": getattr(self, "_np_random_seed", None),
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._core = state["core"]
        self._native_id = state["id"]
        self._options = state["options"]
        self._copy = state["copy"]
        self._final_obs_format = state.get("final_obs", "object")
        self._setup()
        if state["np_random"] is not None:
            self._np_random = state["np_random"]
            self._np_random_seed = state["np_random_seed"]

    def __repr__(self) -> str:
        return f"NativeVectorEnv(pcrl/{self._native_id}, num_envs={self.num_envs}, threads={self.threads})"


def make_vec(env_id: str, num_envs: int, seed: int = 0, threads: int | None = None, **options: Any) -> NativeVectorEnv:
    """Builds ``num_envs`` native copies of ``env_id`` as one Gymnasium VectorEnv (env i seeded seed + i)."""
    return NativeVectorEnv(env_id, num_envs, seed, threads=threads, **options)
