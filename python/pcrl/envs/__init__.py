"""pcrl's Gymnasium environments: native C++ envs with vector rewards, and a batched VectorEnv.

``gymnasium.make("pcrl/fruit-tree-v0", depth=6, reward_dim=3)`` builds the native Fruit-Tree
(MO-Gymnasium's ``fruit-tree-v0``, step for step); ``pcrl.envs.make_vec(id, num_envs, seed=0)``
builds N native copies stepped in one C++ call (``gymnasium.make_vec`` uses it too). The ids
are registered when this module is imported (``import pcrl`` imports it).
"""

from __future__ import annotations

import pcrl_core
from pcrl.envs.fruit_tree import FruitTreeEnv
from pcrl.envs.native import NativeEnv, native_id, spaces_from_spec
from pcrl.envs.registration import register_native
from pcrl.envs.vector import NativeVectorEnv, make_vec

__all__ = [
    "NativeEnv",
    "FruitTreeEnv",
    "NativeVectorEnv",
    "make_vec",
    "register_native",
    "native_id",
    "spaces_from_spec",
]


register_native("fruit-tree-v0", "pcrl.envs.fruit_tree:FruitTreeEnv")

if pcrl_core.WITH_MUJOCO:
    from pcrl.envs import mujoco as _mujoco

    _mujoco.register()
