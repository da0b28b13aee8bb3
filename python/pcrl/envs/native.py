"""Gymnasium wrapper over any native pcrl env (``pcrl_core.Env``).

The spaces come from the env's ``pcrl_core.EnvSpec``: integer observations are int32
(Fruit-Tree's ``[row, col]``), real ones float64; discrete actions are ``Discrete(n)``,
continuous ones a float32 ``Box``; the reward is a float32 vector with ``reward_space``
and ``reward_dim``, the MO-Gymnasium contract.
"""

from __future__ import annotations

import functools
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import pcrl_core

__all__ = ["NativeEnv", "spaces_from_spec", "native_id", "native_spec"]


def native_id(env_id: str) -> str:
    """Returns the native registry id: ``"pcrl/fruit-tree-v0"`` -> ``"fruit-tree-v0"``."""
    if not isinstance(env_id, str):
        raise TypeError(f"env_id: expected a str, got {type(env_id).__name__}")
    return env_id[len("pcrl/") :] if env_id.startswith("pcrl/") else env_id


@functools.cache
def _spec_of(env_id: str, options: tuple[tuple[str, Any], ...]) -> pcrl_core.EnvSpec:
    # Builds the env once to read its static spec (its defaults, bounds and time limit).
    return pcrl_core.make_env(env_id, **dict(options)).spec


def native_spec(env_id: str, **options: Any) -> pcrl_core.EnvSpec:
    """The static spec of a native env built with ``options`` (read once, then cached)."""
    return _spec_of(native_id(env_id), tuple(sorted(options.items())))


def spaces_from_spec(spec: pcrl_core.EnvSpec) -> tuple[spaces.Box, spaces.Space, spaces.Box]:
    """Builds (observation_space, action_space, reward_space) from a native spec."""
    # Observation: int32 when the env says its observations are integers.
    if spec.obs_integer:
        observation_space = spaces.Box(
            low=spec.obs_low.astype(np.int32),
            high=spec.obs_high.astype(np.int32),
            shape=(spec.obs_dim,),
            dtype=np.int32,
        )
    else:
        observation_space = spaces.Box(low=spec.obs_low, high=spec.obs_high, shape=(spec.obs_dim,), dtype=np.float64)
    # Action: Discrete(n), or a float32 box for continuous envs.
    if spec.is_discrete:
        action_space: spaces.Space = spaces.Discrete(spec.num_actions)
    else:
        action_space = spaces.Box(
            low=spec.action_low.astype(np.float32),
            high=spec.action_high.astype(np.float32),
            shape=(spec.action_dim,),
            dtype=np.float32,
        )
    # Reward: the vector bounds the reference's reward_space states.
    reward_space = spaces.Box(
        low=spec.reward_low.astype(np.float32),
        high=spec.reward_high.astype(np.float32),
        shape=(spec.reward_dim,),
        dtype=np.float32,
    )
    return observation_space, action_space, reward_space


class NativeEnv(gym.Env):
    """A Gymnasium env over a native pcrl env, with a vector reward.

    ``NativeEnv("pcrl/fruit-tree-v0", depth=6)`` builds the native env registered under the id
    (the ``pcrl/`` prefix is optional) with the given options. ``step`` returns a float32
    reward vector of length ``reward_dim``; ``info`` is always ``{}``.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, env_id: str, *, render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode: expected None (pcrl's native envs do not render), got {render_mode!r}")
        self.render_mode = render_mode
        self._native_id = native_id(env_id)
        self._options = dict(options)
        self._core = pcrl_core.make_env(self._native_id, **self._options)
        native_spec = self._core.spec
        self._obs_integer = bool(native_spec.obs_integer)
        self.observation_space, self.action_space, self.reward_space = spaces_from_spec(native_spec)
        self.reward_dim = int(native_spec.reward_dim)

    # ---- the Gymnasium API ----

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Starts an episode; a seed re-seeds the native env's reset stream too."""
        super().reset(seed=seed)
        if options:
            raise ValueError(f"options: {type(self).__name__}.reset takes no options, got {sorted(options)}")
        if seed is not None:
            self._core.seed(int(seed))
        return self._cast_obs(self._core.reset()), {}

    def step(self, action):
        """Applies one action; returns (obs, reward float32 vector, terminated, truncated, {})."""
        obs, reward, terminated, truncated = self._core.step(action)
        return self._cast_obs(obs), reward, terminated, truncated, {}

    # ---- native access ----

    @property
    def core(self) -> pcrl_core.Env:
        """The wrapped native env (``pcrl_core.Env`` or a subclass)."""
        return self._core

    @property
    def native_spec(self) -> pcrl_core.EnvSpec:
        """The native env's static spec."""
        return self._core.spec

    @property
    def native_id(self) -> str:
        """The registry id without the ``pcrl/`` prefix."""
        return self._native_id

    @property
    def options(self) -> dict[str, Any]:
        """The options the env was built with (a copy)."""
        return dict(self._options)

    def _cast_obs(self, obs: np.ndarray) -> np.ndarray:
        return obs.astype(np.int32) if self._obs_integer else obs

    # ---- pickling: rebuild with the same arguments, then restore the episode state ----

    def _init_arguments(self) -> tuple[tuple[Any, ...], dict[str, Any]]:
        """The (args, kwargs) with which ``type(self)(*args, **kwargs)`` rebuilds this env.

        Subclasses whose constructor differs from ``NativeEnv``'s override this.
        """
        return (self._native_id,), {"render_mode": self.render_mode, **self._options}

    def __getstate__(self) -> dict[str, Any]:
        snapshot = self._core.snapshot() if self._core.supports_snapshot else None
        return {"init": self._init_arguments(), "snapshot": snapshot, "np_random": self._np_random}

    def __setstate__(self, state: dict[str, Any]) -> None:
        args, kwargs = state["init"]
        type(self).__init__(self, *args, **kwargs)
        if state["snapshot"] is not None:
            self._core.restore(state["snapshot"])
        self._np_random = state["np_random"]
