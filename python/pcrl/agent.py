"""A trained preference-conditioned agent: ``agent = pcrl.load(run_dir); agent.act(obs, p)``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pcrl import io as pio
from pcrl.algos.networks import Actor, Critic
from pcrl.algos.ppo import obs_transform_for
from pcrl.config import TrainConfig


class Agent:
    """The actor (and critic) of a PCRL-PPO run, steered at run time by a preference p."""

    def __init__(self, config: TrainConfig, actor: Actor, critic: Critic | None = None):
        self.config = config
        self.actor = actor.eval()
        self.critic = critic.eval() if critic is not None else None
        self.reward_dim = config.reward_dim

    def _inputs(self, obs: Any, p: Any) -> tuple[torch.Tensor, torch.Tensor, bool]:
        """Validated (n, obs_dim) and (n, m) tensors, and whether the input was a single pair."""
        obs_arr = np.asarray(obs, dtype=np.float64)
        p_arr = np.asarray(p, dtype=np.float64)
        single = obs_arr.ndim == 1
        obs_arr = np.atleast_2d(obs_arr)
        p_arr = np.atleast_2d(p_arr)
        if p_arr.shape[-1] != self.reward_dim:
            raise ValueError(f"p: expected {self.reward_dim} entries per preference, got shape {np.shape(p)}")
        if not np.all(np.isfinite(p_arr)) or np.any(p_arr < 0):
            raise ValueError("p: expected finite, non-negative entries")
        sums = p_arr.sum(-1)
        if np.any(np.abs(sums - 1.0) > 1e-6):
            raise ValueError(f"p: expected entries summing to 1, got sums {sums.tolist()}")
        if p_arr.shape[0] == 1 and obs_arr.shape[0] > 1:
            p_arr = np.repeat(p_arr, obs_arr.shape[0], axis=0)
        if p_arr.shape[0] != obs_arr.shape[0]:
            raise ValueError(f"p: expected one preference or one per observation ({obs_arr.shape[0]}), "
                             f"got {p_arr.shape[0]}")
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


def load(run_dir: str | os.PathLike, which: str = "final") -> Agent:
    """Loads the agent of a run directory.

    ``which="final"``: the agent at the end of training (model.pt, else the last checkpoint).
    ``which="best"``: the best agent a run trained with ``select_every`` kept (best.pt; its
    round and score are in best.json).
    """
    if which not in ("final", "best"):
        raise ValueError(f"which: expected 'final' or 'best', got {which!r}")
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"run_dir: expected a pcrl run directory, got {str(run_dir)!r} (not a directory)")
    config = TrainConfig.from_dict(pio.read_json(run_dir / pio.CONFIG_FILE))
    if which == "best":
        path = run_dir / pio.BEST_MODEL_FILE
        if not path.exists():
            raise FileNotFoundError(f"run_dir: {str(run_dir)!r} has no {pio.BEST_MODEL_FILE} "
                                    f"(train with --select-every N to keep the best agent)")
    else:
        model_path = run_dir / pio.MODEL_FILE
        path = model_path if model_path.exists() else run_dir / pio.CHECKPOINT_FILE
        if not path.exists():
            raise FileNotFoundError(f"run_dir: {str(run_dir)!r} has neither {pio.MODEL_FILE} "
                                    f"nor {pio.CHECKPOINT_FILE}")
    state = torch.load(path, weights_only=False)
    actor_state = state["actor"]
    # The action count comes from the saved last linear layer.
    last_key = sorted((k for k in actor_state if k.endswith(".weight")), key=lambda k: int(k.split(".")[1]))[-1]
    obs_dim = int(state["obs_dim"])
    num_actions = actor_state[last_key].shape[0]
    actor = Actor(obs_dim, config.reward_dim, num_actions, config.hidden_layers, config.hidden_units,
                  obs_transform_for(config, obs_dim))
    actor.load_state_dict(actor_state)
    critic = Critic(obs_dim, config.reward_dim, config.hidden_layers, config.hidden_units,
                    obs_transform_for(config, obs_dim))
    critic.load_state_dict(state["critic"])
    return Agent(config, actor, critic)


__all__ = ["Agent", "load"]
