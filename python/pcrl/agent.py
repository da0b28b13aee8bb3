"""A trained preference-conditioned agent: ``agent = pcrl.load(run_dir); agent.act(obs, p)``.

``Agent`` is a PCRL-PPO run's categorical policy (discrete actions); ``ContinuousAgent`` a
PCRL-TD3 run's deterministic policy mu(s, p), or the Gaussian policy of its SAC-based
capql-style baseline (continuous actions). Both take the same (obs, p) inputs and give
``policy_fn`` to ``pcrl.evaluate``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from pcrl.algos.networks import Actor, Critic, DeterministicActor, GaussianActor, ObsTransform, TwinCritic


def obs_features(config: Any) -> str:
    """The networks' observation transform of a run: its ``obs_features``, or the env profile's for auto."""
    return config.profile.obs_features if config.obs_features == "auto" else config.obs_features


def obs_transform_for(config: Any, obs_dim: int) -> ObsTransform:
    """The observation transform of a run (see ObsTransform and RunConfig.obs_features)."""
    return ObsTransform(obs_features(config), depth=config.depth, obs_dim=obs_dim)


def check_preferences(p: Any, m: int) -> np.ndarray:
    """p as a float64 (n, m) array; ValueError unless each row has m finite, non-negative entries summing to 1."""
    p_arr = np.atleast_2d(np.asarray(p, dtype=np.float64))
    if p_arr.ndim != 2 or p_arr.shape[-1] != m:
        raise ValueError(f"p: expected {m} entries per preference, got shape {np.shape(p)}")
    if not np.all(np.isfinite(p_arr)) or np.any(p_arr < 0):
        raise ValueError("p: expected finite, non-negative entries")
    sums = p_arr.sum(-1)
    if np.any(np.abs(sums - 1.0) > 1e-6):
        raise ValueError(f"p: expected entries summing to 1, got sums {sums.tolist()}")
    return p_arr


class Agent:
    """The actor (and critic) of a PCRL-PPO run, steered at run time by a preference p."""

    def __init__(self, config: Any, actor: Actor, critic: Critic | None = None):
        self.config = config
        self.actor = actor.eval()
        self.critic = critic.eval() if critic is not None else None
        self.reward_dim = config.reward_dim

    def _inputs(self, obs: Any, p: Any) -> tuple[torch.Tensor, torch.Tensor, bool]:
        """Validated (n, obs_dim) and (n, m) tensors, and whether the input was a single pair."""
        obs_arr = np.asarray(obs, dtype=np.float64)
        single = obs_arr.ndim == 1
        obs_arr = np.atleast_2d(obs_arr)
        p_arr = check_preferences(p, self.reward_dim)
        if p_arr.shape[0] == 1 and obs_arr.shape[0] > 1:
            p_arr = np.repeat(p_arr, obs_arr.shape[0], axis=0)
        if p_arr.shape[0] != obs_arr.shape[0]:
            raise ValueError(
                f"p: expected one preference or one per observation ({obs_arr.shape[0]}), got {p_arr.shape[0]}"
            )
        return torch.as_tensor(obs_arr, dtype=torch.float32), torch.as_tensor(p_arr, dtype=torch.float32), single

    def action_probs(self, obs: Any, p: Any) -> np.ndarray:
        """pi(. | s, p) for one observation (A,) or a batch (n, A)."""
        obs_t, p_t, single = self._inputs(obs, p)
        with torch.no_grad():
            probs = torch.softmax(self.actor(obs_t, p_t), dim=-1).numpy()
        return probs[0] if single else probs

    def act(self, obs: Any, p: Any, *, deterministic: bool = True, rng: np.random.Generator | None = None) -> Any:
        """The action for ``obs`` under preference ``p``: the policy's mode, or a sample.

        ``obs`` is one observation or a batch; ``p`` is one preference (broadcast over the
        batch) or one per observation. Returns an int for one observation, else an int64 array.
        """
        probs = np.atleast_2d(self.action_probs(obs, p))
        if deterministic:
            actions = probs.argmax(-1)
        else:
            rng = rng if rng is not None else np.random.default_rng()
            cumulative = probs.cumsum(-1)
            draws = rng.random(probs.shape[0])[:, None]
            actions = np.minimum((cumulative < draws).sum(-1), probs.shape[1] - 1)
        actions = actions.astype(np.int64)
        return int(actions[0]) if np.asarray(obs).ndim == 1 else actions

    def value(self, obs: Any, p: Any) -> np.ndarray:
        """The critic's value vector v(s, p) (m,) or (n, m)."""
        if self.critic is None:
            raise ValueError("value: this agent was loaded without its critic")
        obs_t, p_t, single = self._inputs(obs, p)
        with torch.no_grad():
            values = self.critic(obs_t, p_t).numpy()
        return values[0] if single else values

    def policy_fn(self, *, deterministic: bool = True, seed: int = 0) -> Any:
        """A batched (obs, p) -> actions function for pcrl.evaluate."""
        rng = np.random.default_rng(seed)
        return lambda obs, p: self.act(np.atleast_2d(obs), p, deterministic=deterministic, rng=rng)


class ContinuousAgent:
    """The actor (and twin critics) of a PCRL-TD3 run, steered at run time by a preference p.

    ``act`` returns float32 actions inside the env's action box: mu(s, p) (TD3) or the squashed
    mean (the SAC-based baseline) when deterministic; with ``deterministic=False`` TD3's
    exploration noise N(0, (noise * scale)^2), clipped to the box, or a sample of the Gaussian.
    """

    def __init__(
        self,
        config: Any,
        actor: DeterministicActor | GaussianActor,
        critic: TwinCritic | None = None,
        exploration_noise: float = 0.1,
    ):
        self.config = config
        self.actor = actor
        self.critic = critic
        self.reward_dim = config.reward_dim
        self.exploration_noise = float(exploration_noise)
        self.action_dim = actor.action_dim
        self.low = (actor.bounds.centre - actor.bounds.scale).numpy().astype(np.float32)
        self.high = (actor.bounds.centre + actor.bounds.scale).numpy().astype(np.float32)

    def _inputs(self, obs: Any, p: Any) -> tuple[torch.Tensor, torch.Tensor, bool]:
        """Validated (n, obs_dim) and (n, m) tensors, and whether the input was a single pair."""
        obs_arr = np.asarray(obs, dtype=np.float64)
        single = obs_arr.ndim == 1
        obs_arr = np.atleast_2d(obs_arr)
        if obs_arr.ndim != 2 or not np.all(np.isfinite(obs_arr)):
            raise ValueError(
                f"obs: expected finite observations of shape (obs_dim,) or (n, obs_dim), got shape {np.shape(obs)}"
            )
        p_arr = check_preferences(p, self.reward_dim)
        if p_arr.shape[0] == 1 and obs_arr.shape[0] > 1:
            p_arr = np.repeat(p_arr, obs_arr.shape[0], axis=0)
        if p_arr.shape[0] != obs_arr.shape[0]:
            raise ValueError(
                f"p: expected one preference or one per observation ({obs_arr.shape[0]}), got {p_arr.shape[0]}"
            )
        return torch.as_tensor(obs_arr, dtype=torch.float32), torch.as_tensor(p_arr, dtype=torch.float32), single

    def act(self, obs: Any, p: Any, *, deterministic: bool = True, rng: np.random.Generator | None = None) -> Any:
        """The float32 action for ``obs`` under ``p``: (action_dim,) for one observation, else (n, action_dim).

        ``obs`` is one observation or a batch; ``p`` is one preference (broadcast over the batch)
        or one per observation. ``rng`` draws the noise of a stochastic action.
        """
        obs_t, p_t, single = self._inputs(obs, p)
        with torch.no_grad():
            if deterministic:
                actions = self.actor(obs_t, p_t).numpy()
            else:
                rng = rng if rng is not None else np.random.default_rng()
                if isinstance(self.actor, GaussianActor):
                    # A Gaussian sample from numpy draws, squashed like GaussianActor.sample.
                    mean, log_std = self.actor.distribution(obs_t, p_t)
                    eps = torch.as_tensor(rng.standard_normal(mean.shape), dtype=torch.float32)
                    actions = self.actor.bounds(torch.tanh(mean + log_std.exp() * eps)).numpy()
                else:
                    scale = self.actor.bounds.scale.numpy()
                    noise = rng.standard_normal((obs_t.shape[0], self.action_dim)) * self.exploration_noise * scale
                    actions = self.actor(obs_t, p_t).numpy() + noise
        actions = np.clip(actions, self.low, self.high).astype(np.float32)
        return actions[0] if single else actions

    def value(self, obs: Any, p: Any) -> np.ndarray:
        """The first critic's value of the agent's own action, Q_1(s, mu(s, p), p): (m,) or (n, m)."""
        if self.critic is None:
            raise ValueError("value: this agent was loaded without its critic")
        obs_t, p_t, single = self._inputs(obs, p)
        with torch.no_grad():
            values = self.critic.q1(obs_t, self.actor(obs_t, p_t), p_t).numpy()
        return values[0] if single else values

    def policy_fn(self, *, deterministic: bool = True, seed: int = 0) -> Any:
        """A batched (obs, p) -> float32 actions function for pcrl.evaluate."""
        rng = np.random.default_rng(seed)
        return lambda obs, p: self.act(np.atleast_2d(obs), p, deterministic=deterministic, rng=rng)


__all__ = ["Agent", "ContinuousAgent", "check_preferences", "obs_features", "obs_transform_for"]
