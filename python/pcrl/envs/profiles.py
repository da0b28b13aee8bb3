"""Env profiles: everything the trainers, the evaluation and the figures need to know about an env.

One profile per environment, and the only place that knows its facts: the objective names, the
reward_dim choices, the HV reference point and the best HV where it is known, the observation
transform of the networks, the action-space family (which picks the training algorithm), how its
vector env is made and its time limit (read from the C++ spec, never repeated here). Adding an env
to pcrl's trainers is adding one profile to ``PROFILES``.

A profile reads a run config duck-typed: ``reward_dim``, ``depth``, ``max_episode_steps``,
``eval_gamma`` and ``env_threads`` (``pcrl.config.RunConfig`` has them all).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

import pcrl_core
from pcrl.envs.native import native_spec
from pcrl.envs.vector import make_vec

#: Action-space families and the training algorithm each one gets by default.
ALGO_FOR_FAMILY = {"discrete": "ppo", "continuous": "td3"}


@dataclass(frozen=True)
class EnvProfile:
    """The facts of one environment that pcrl's run layer, trainers, evaluation and plots read."""

    name: str
    """Short name used by ``pcrl train NAME`` and in run names (``fruit-tree``)."""
    env_id: str
    """The Gymnasium id of pcrl's native env (``pcrl/fruit-tree-v0``)."""
    description: str
    """One line for help texts."""
    objectives: tuple[str, ...]
    """Names of the objectives in reward order (the first reward_dim are used)."""
    reward_dims: tuple[int, ...]
    """The numbers of objectives the env offers."""
    default_reward_dim: int
    """reward_dim when a config leaves it at 0."""
    action_family: str
    """``discrete`` or ``continuous``: picks the training algorithm (``ALGO_FOR_FAMILY``)."""
    obs_features: str = "identity"
    """The networks' observation transform when a config says ``obs_features="auto"``."""
    paper_preset: str | None = None
    """The preset holding the paper's hyper-parameter table for this env (used when none is named)."""
    stochastic_eval_episodes: int | None = None
    """Episodes per test preference of a sampling evaluation when none are given (None: the config's)."""

    # ---- facts read from the native spec -------------------------------------------------------

    @property
    def native_id(self) -> str:
        """The native registry id (``fruit-tree-v0``)."""
        return self.env_id.split("/", 1)[1]

    @property
    def default_algo(self) -> str:
        """The training algorithm that fits the action space."""
        return ALGO_FOR_FAMILY[self.action_family]

    def env_options(self, config: Any) -> dict[str, Any]:
        """Constructor options of the native env for a run config."""
        options: dict[str, Any] = {}
        if config.max_episode_steps:
            options["max_episode_steps"] = config.max_episode_steps
        return options

    def spec(self, config: Any) -> pcrl_core.EnvSpec:
        """The native spec of the env a run config builds."""
        return native_spec(self.native_id, **self.env_options(config))

    def time_limit(self, config: Any) -> int:
        """Episode step limit of a run (the config's, else the C++ spec's default; 0: none)."""
        return int(self.spec(config).max_episode_steps)

    def reward_dim(self, config: Any) -> int:
        """The run's number of objectives (the profile's default when the config says 0)."""
        return int(config.reward_dim or self.default_reward_dim)

    def objective_names(self, m: int) -> list[str]:
        """Axis labels of the first m objectives."""
        return [self.objectives[i] if i < len(self.objectives) else f"objective {i + 1}" for i in range(m)]

    def validate(self, config: Any) -> None:
        """Raises ValueError naming the first setting this env cannot take."""
        if config.reward_dim not in self.reward_dims:
            choices = ", ".join(str(k) for k in self.reward_dims)
            raise ValueError(f"reward_dim: expected {choices} for {self.name}, got {config.reward_dim!r}")

    def make_vec(self, config: Any, num_envs: int, seed: int) -> Any:
        """The native vector env of a run (env i seeded ``seed + i``)."""
        return make_vec(self.env_id, num_envs, seed=seed, threads=config.env_threads, **self.env_options(config))

    # ---- evaluation -------------------------------------------------------------------------

    def reference_point(self, config: Any) -> np.ndarray:
        """The HV reference point of a run's evaluation (maximization)."""
        return np.zeros(self.reward_dim(config))

    def best_hypervolume(self, config: Any) -> float | None:
        """The largest HV any deterministic policy set can reach, where known."""
        return None

    # ---- figures ----------------------------------------------------------------------------

    #: Preferences of the position heatmaps (Fig. 6b), empty where the env has none.
    heatmap_prefs: tuple[tuple[float, ...], ...] = ()
    #: Points the heatmaps mark (world xy), in reward order.
    landmarks: tuple[tuple[float, float], ...] = ()
    #: The heatmaps' square extent (metres from the centre).
    heatmap_extent: float = 0.0

    def position_xy(self, obs: np.ndarray) -> np.ndarray:
        """The xy position (n, 2) the heatmaps draw, from observations (n, obs_dim)."""
        raise ValueError(f"position_xy: the {self.name} profile has no position heatmaps")


@dataclass(frozen=True)
class FruitTreeProfile(EnvProfile):
    """Fruit-Tree: a depth option, HV against the origin, and the exact best HV from the leaves."""

    depths: tuple[int, ...] = (5, 6, 7)
    """The tree depths the env has leaf tables for."""

    def env_options(self, config: Any) -> dict[str, Any]:
        """Fruit-Tree takes its depth and the number of nutrients."""
        return {"depth": config.depth, "reward_dim": config.reward_dim}

    def validate(self, config: Any) -> None:
        """reward_dim 3..6 and a depth with a leaf table."""
        super().validate(config)
        if config.depth not in self.depths:
            raise ValueError(f"depth: expected {', '.join(map(str, self.depths))}, got {config.depth!r}")

    def leaves(self, config: Any) -> np.ndarray:
        """Every leaf's return vector (first k nutrients, evaluation discount), read from the env."""
        return _fruit_tree_leaves(self.env_id, config.depth, config.reward_dim, config.eval_gamma)

    def best_hypervolume(self, config: Any) -> float | None:
        """The HV of the non-dominated leaves: the most a greedy (mode) evaluation can reach."""
        leaves = self.leaves(config)
        front = leaves[np.asarray(pcrl_core.non_dominated(leaves))]
        return float(pcrl_core.hypervolume(np.ascontiguousarray(front), self.reference_point(config)))


@functools.lru_cache(maxsize=32)
def _fruit_tree_leaves(env_id: str, depth: int, reward_dim: int, gamma: float) -> np.ndarray:
    # Leaf i is reached by the binary digits of i, most significant first (0 = left).
    n = 2**depth
    envs = make_vec(env_id, n, seed=0, threads=1, depth=depth, reward_dim=reward_dim)
    try:
        envs.reset()
        leaves = np.zeros((n, reward_dim))
        bits = np.arange(n)
        for t in range(depth):
            actions = (bits >> (depth - 1 - t)) & 1
            _, rewards, _, _, _ = envs.step(actions.astype(np.int64))
            leaves += gamma**t * np.asarray(rewards, dtype=np.float64)
    finally:
        envs.close()
    leaves.setflags(write=False)
    return leaves


#: MO-Reacher's lowest possible per-step reward: 1 - 4 * (0.21 m reach + 0.14 m target offset).
REACHER_MIN_STEP_REWARD = 1.0 - 4.0 * (0.21 + 0.14)


@dataclass(frozen=True)
class ReacherProfile(EnvProfile):
    """MO-Reacher: HV against the lowest possible return, and fingertip heatmaps."""

    heatmap_prefs: tuple[tuple[float, ...], ...] = (
        (0.0, 1.0, 0.0, 0.0),
        (0.0, 0.67, 0.33, 0.0),
        (0.0, 0.33, 0.67, 0.0),
        (0.0, 0.0, 1.0, 0.0),
    )
    landmarks: tuple[tuple[float, float], ...] = ((0.14, 0.0), (-0.14, 0.0), (0.0, 0.14), (0.0, -0.14))
    heatmap_extent: float = 0.22

    def reference_point(self, config: Any) -> np.ndarray:
        """Every objective's lowest possible return: -0.4 per step, discounted over the time limit.

        -0.4 = 1 - 4 * 0.35 is the reward with the tip 0.21 m from the centre on the far side of
        a target 0.14 m out: a lower bound every return attains or exceeds.
        """
        horizon = sum(config.eval_gamma**t for t in range(self.time_limit(config)))
        return np.full(self.reward_dim(config), REACHER_MIN_STEP_REWARD * horizon)

    def position_xy(self, obs: np.ndarray) -> np.ndarray:
        """Fingertip xy (n, 2) from observations [cos q0, cos q1, sin q0, sin q1, ...].

        The first link is 0.1 m long and the fingertip sits 0.11 m along the second (its 0.1 m
        link plus the 0.01 m tip offset): tip = 0.1 (cos q0, sin q0) + 0.11 (cos(q0+q1), sin(q0+q1)).
        """
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        c0, c1, s0, s1 = obs[:, 0], obs[:, 1], obs[:, 2], obs[:, 3]
        c01 = c0 * c1 - s0 * s1
        s01 = s0 * c1 + c0 * s1
        return np.stack((0.1 * c0 + 0.11 * c01, 0.1 * s0 + 0.11 * s01), axis=-1)


@dataclass(frozen=True)
class LocomotionProfile(EnvProfile):
    """MO-Hopper and MO-Ant: continuous actions; HV against a documented lower corner.

    The paper states no reference point. pcrl uses 0 for the speed and height objectives (whose
    returns a moving agent keeps positive, and which the paper's HV magnitudes fit) and, for the
    energy objective of the 3-objective variants, its lowest possible return: -action_dim per step
    (every actuator at its bound of 1) over the time limit, discounted like the evaluation.
    """

    energy_objective: bool = False
    """Whether the last objective is the control cost -sum(a^2)."""

    def reference_point(self, config: Any) -> np.ndarray:
        """Zeros, and the energy objective's lowest possible return where it has one."""
        ref = np.zeros(self.reward_dim(config))
        if self.energy_objective:
            spec = self.spec(config)
            horizon = sum(config.eval_gamma**t for t in range(self.time_limit(config)))
            bound = float(np.sum(np.maximum(spec.action_low**2, spec.action_high**2)))
            ref[-1] = -bound * horizon
        return ref


#: Every env profile, by short name.
PROFILES: dict[str, EnvProfile] = {
    "fruit-tree": FruitTreeProfile(
        name="fruit-tree",
        env_id="pcrl/fruit-tree-v0",
        description="Fruit-Tree (discrete, 3-6 nutrients, depth 5-7)",
        objectives=("Protein", "Carbs", "Fats", "Vitamins", "Minerals", "Water"),
        reward_dims=(3, 4, 5, 6),
        default_reward_dim=6,
        action_family="discrete",
        obs_features="fruit-tree-path",
        paper_preset="fruit-tree",
        stochastic_eval_episodes=10,
    ),
    "mo-reacher": ReacherProfile(
        name="mo-reacher",
        env_id="pcrl/mo-reacher-v5",
        description="MO-Reacher (MuJoCo, Discrete(9), 4 targets)",
        objectives=("target 1 (0.14, 0.0)", "target 2 (-0.14, 0.0)", "target 3 (0.0, 0.14)", "target 4 (0.0, -0.14)"),
        reward_dims=(4,),
        default_reward_dim=4,
        action_family="discrete",
        paper_preset="mo-reacher",
    ),
    "mo-hopper": LocomotionProfile(
        name="mo-hopper",
        env_id="pcrl/mo-hopper-v5",
        description="MO-Hopper (MuJoCo, continuous, forward / jump / energy)",
        objectives=("forward velocity", "jump height", "energy"),
        reward_dims=(3,),
        default_reward_dim=3,
        action_family="continuous",
        paper_preset="mo-hopper",
        energy_objective=True,
    ),
    "mo-hopper-2obj": LocomotionProfile(
        name="mo-hopper-2obj",
        env_id="pcrl/mo-hopper-2obj-v5",
        description="MO-Hopper, 2 objectives (MuJoCo, continuous, forward / jump)",
        objectives=("forward velocity", "jump height"),
        reward_dims=(2,),
        default_reward_dim=2,
        action_family="continuous",
        paper_preset="mo-hopper",
    ),
    "mo-ant": LocomotionProfile(
        name="mo-ant",
        env_id="pcrl/mo-ant-v5",
        description="MO-Ant (MuJoCo, continuous, x velocity / y velocity / energy)",
        objectives=("x velocity", "y velocity", "energy"),
        reward_dims=(3,),
        default_reward_dim=3,
        action_family="continuous",
        paper_preset="mo-ant",
        energy_objective=True,
    ),
    "mo-ant-2obj": LocomotionProfile(
        name="mo-ant-2obj",
        env_id="pcrl/mo-ant-2obj-v5",
        description="MO-Ant, 2 objectives (MuJoCo, continuous, x velocity / y velocity)",
        objectives=("x velocity", "y velocity"),
        reward_dims=(2,),
        default_reward_dim=2,
        action_family="continuous",
        paper_preset="mo-ant",
    ),
}


def get_profile(name: str) -> EnvProfile:
    """The profile of an env by short name; ValueError listing the names otherwise."""
    if name not in PROFILES:
        raise ValueError(f"env: expected one of {', '.join(PROFILES)}, got {name!r}")
    profile = PROFILES[name]
    if not pcrl_core.WITH_MUJOCO and profile.env_id != "pcrl/fruit-tree-v0":
        raise ValueError(f"env: {name!r} needs MuJoCo, and this pcrl_core was built without it")
    return profile


__all__ = [
    "ALGO_FOR_FAMILY",
    "EnvProfile",
    "FruitTreeProfile",
    "ReacherProfile",
    "LocomotionProfile",
    "REACHER_MIN_STEP_REWARD",
    "PROFILES",
    "get_profile",
]
