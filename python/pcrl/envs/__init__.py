"""pcrl's Gymnasium environments: native C++ envs with vector rewards, and a batched VectorEnv.

``gymnasium.make("pcrl/fruit-tree-v0", depth=6, reward_dim=3)`` builds the native Fruit-Tree
(MO-Gymnasium's ``fruit-tree-v0``, step for step); ``pcrl.envs.make_vec(id, num_envs, seed=0)``
builds N native copies stepped in one C++ call (``gymnasium.make_vec`` uses it too). The ids
are registered when this module is imported (``import pcrl`` imports it).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

import pcrl_core
from pcrl.envs.fruit_tree import FruitTreeEnv
from pcrl.envs.native import NativeEnv, native_id, spaces_from_spec
from pcrl.envs.vector import NativeVectorEnv, make_vec

__all__ = ["NativeEnv", "FruitTreeEnv", "NativeVectorEnv", "make_vec", "register_native", "native_id",
           "spaces_from_spec"]


def _vector_entry_point(env_id: str):
    # gymnasium.make_vec calls this with num_envs and the env kwargs.
    def make(num_envs: int = 1, seed: int = 0, threads: int | None = None, **options: Any) -> NativeVectorEnv:
        return NativeVectorEnv(env_id, num_envs, seed, threads=threads, **options)

    return make


def register_native(env_id: str, entry_point: Any, *, max_episode_steps: int | None = None,
                    **kwargs: Any) -> None:
    """Registers ``pcrl/<env_id>`` with Gymnasium (once), with the native vector entry point.

    The env checker is disabled, as MO-Gymnasium does for its envs: its passive checker
    warns on any vector reward.
    """
    gym_id = f"pcrl/{native_id(env_id)}"
    if gym_id in gym.registry:
        return
    gym.register(id=gym_id, entry_point=entry_point, vector_entry_point=_vector_entry_point(gym_id),
                 max_episode_steps=max_episode_steps, disable_env_checker=True, kwargs=kwargs)


register_native("fruit-tree-v0", "pcrl.envs.fruit_tree:FruitTreeEnv")

if pcrl_core.WITH_MUJOCO:
    from pcrl.envs import mujoco as _mujoco

    _mujoco.register()
