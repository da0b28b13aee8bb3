"""Registration of pcrl's native envs with Gymnasium (``pcrl/<id>``), single and vectorized."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from pcrl.envs.native import native_id
from pcrl.envs.vector import NativeVectorEnv


def _vector_entry_point(env_id: str):
    # gymnasium.make_vec calls this with num_envs and the env kwargs.
    def make(num_envs: int = 1, seed: int = 0, threads: int | None = None, **options: Any) -> NativeVectorEnv:
        return NativeVectorEnv(env_id, num_envs, seed, threads=threads, **options)

    return make


def register_native(env_id: str, entry_point: Any, *, max_episode_steps: int | None = None, **kwargs: Any) -> None:
    """Registers ``pcrl/<env_id>`` with Gymnasium (once), with the native vector entry point.

    The env checker is disabled, as MO-Gymnasium does for its envs: its passive checker
    warns on any vector reward.
    """
    gym_id = f"pcrl/{native_id(env_id)}"
    if gym_id in gym.registry:
        return
    gym.register(
        id=gym_id,
        entry_point=entry_point,
        vector_entry_point=_vector_entry_point(gym_id),
        max_episode_steps=max_episode_steps,
        disable_env_checker=True,
        kwargs=kwargs,
    )


__all__ = ["register_native"]
