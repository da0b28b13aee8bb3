"""Rollout storage of PCRL-PPO, the multi-objective returns / advantages (eq. 27), and the Q-buffer.

The buffer holds up to ``steps`` steps of ``num_envs`` parallel envs. Every transition keeps
the observation it was chosen in, the observation that followed (the real final one when the
episode ended there), the env's preference, the action with its probability under the
policy that chose it, the reward vector, and the flags that say how the step ended. A
``valid`` mask drops steps of envs that have already run their E episodes in this round.

``QBuffer`` is the off-policy trainers' Q-buffer (Q-Pensieve's idea, Hung et al. 2023): the last K
snapshots of the online critics' parameters, taken every N critic updates; a critic target reads
``best_by_preference`` over the target critics' value and every snapshot's value.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch.func import functional_call

from pcrl.algos.networks import mlp_forward, mlp_layers


def compute_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    next_values: torch.Tensor,
    terminated: torch.Tensor,
    ended: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Vector-valued generalized advantage estimation over a (T, N, m) rollout.

    ``values[t]`` is v(s_t, p) and ``next_values[t]`` is v(s_{t+1}, p) for the state that
    followed step t (the true final state when the episode ended at t). ``terminated[t]``
    zeroes the bootstrap at an MDP end; ``ended[t]`` (terminated or truncated) stops the
    recursion at an episode boundary. With ``lam = 1`` the advantage is R - v(s, p) with R the
    discounted return bootstrapped only at truncations and at the end of the rollout (eq. 27).
    Returns ``(advantages, returns)``, both (T, N, m), with returns = advantages + values.
    """
    if not (rewards.shape == values.shape == next_values.shape and rewards.dim() == 3):
        raise ValueError(
            f"rewards/values/next_values: expected equal (T, N, m) shapes, got "
            f"{tuple(rewards.shape)}, {tuple(values.shape)}, {tuple(next_values.shape)}"
        )
    if terminated.shape != rewards.shape[:2] or ended.shape != rewards.shape[:2]:
        raise ValueError(
            f"terminated/ended: expected shape {tuple(rewards.shape[:2])}, got "
            f"{tuple(terminated.shape)}, {tuple(ended.shape)}"
        )
    keep = (1.0 - terminated.to(rewards.dtype)).unsqueeze(-1)
    carry = (1.0 - ended.to(rewards.dtype)).unsqueeze(-1)
    deltas = rewards + gamma * keep * next_values - values
    advantages = torch.zeros_like(rewards)
    running = torch.zeros_like(rewards[0])
    # Backwards through time; the running sum restarts at every episode boundary.
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = deltas[t] + gamma * lam * carry[t] * running
        advantages[t] = running
    return advantages, advantages + values


@dataclass
class Batch:
    """The valid transitions of one rollout, flattened to B rows (time-major order)."""

    obs: torch.Tensor
    """(B, obs_dim) observations the actions were chosen in."""
    prefs: torch.Tensor
    """(B, m) preference of each transition."""
    actions: torch.Tensor
    """(B,) int64 actions."""
    probs_old: torch.Tensor
    """(B,) probability of each action under the policy that chose it."""
    J: torch.Tensor
    """(m, B) float32, C-contiguous: the policy-level gradient of eq. 37, row i the advantages of objective i."""
    returns: torch.Tensor
    """(B, m) critic targets."""
    env_index: torch.Tensor
    """(B,) int64 index of the env (and so of the preference) each transition came from."""

    @property
    def advantages(self) -> torch.Tensor:
        """(B, m) multi-objective advantages (a view of J)."""
        return self.J.T


class RolloutBuffer:
    """Preallocated (steps, num_envs) storage for one update's rollout."""

    def __init__(self, steps: int, num_envs: int, obs_dim: int, reward_dim: int):
        self.steps, self.num_envs = steps, num_envs
        shape = (steps, num_envs)
        self.obs = torch.zeros(shape + (obs_dim,))
        self.next_obs = torch.zeros(shape + (obs_dim,))
        self.prefs = torch.zeros(shape + (reward_dim,))
        self.actions = torch.zeros(shape, dtype=torch.int64)
        self.probs = torch.zeros(shape)
        self.rewards = torch.zeros(shape + (reward_dim,))
        self.terminated = torch.zeros(shape, dtype=torch.bool)
        self.ended = torch.zeros(shape, dtype=torch.bool)
        self.valid = torch.zeros(shape, dtype=torch.bool)
        # numpy views of the same storage, in add()'s argument order: a step is written with numpy's cheaper copies.
        self._arrays = [
            t.numpy()
            for t in (
                self.obs,
                self.prefs,
                self.actions,
                self.probs,
                self.rewards,
                self.next_obs,
                self.terminated,
                self.ended,
                self.valid,
            )
        ]
        self.size = 0

    def clear(self) -> None:
        """Empties the buffer (keeps the storage)."""
        self.size = 0

    def add(
        self,
        obs: torch.Tensor,
        prefs: torch.Tensor,
        actions: torch.Tensor,
        probs: torch.Tensor,
        rewards: torch.Tensor,
        next_obs: torch.Tensor,
        terminated: torch.Tensor,
        ended: torch.Tensor,
        valid: torch.Tensor,
    ) -> None:
        """Stores one step of every env (CPU tensors or numpy arrays, converted to the buffer's dtypes)."""
        if self.size >= self.steps:
            raise RuntimeError(f"RolloutBuffer.add: the buffer holds {self.steps} steps and is full")
        t = self.size
        values = (obs, prefs, actions, probs, rewards, next_obs, terminated, ended, valid)
        for array, value in zip(self._arrays, values):
            array[t] = value.numpy() if isinstance(value, torch.Tensor) else value
        self.size += 1

    def batch(self, critic: torch.nn.Module, gamma: float, lam: float) -> Batch:
        """Computes advantages and returns with ``critic`` and flattens the valid steps.

        The last stored step is treated as a cut: its bootstrap is v(next_obs) unless it
        terminated, so a rollout that stops mid-episode still gets honest targets.
        """
        n = self.size
        obs, prefs = self.obs[:n], self.prefs[:n]
        with torch.no_grad():
            if hasattr(critic, "body") and hasattr(critic, "inputs"):
                # A pcrl Critic (body(inputs(s, p))), run without module calls: the same values bit for bit.
                layers = mlp_layers(critic.body)
                values, next_values = (
                    mlp_forward(layers, x.reshape(-1, x.shape[-1]))[0].reshape(n, self.num_envs, -1)
                    for x in (critic.inputs(obs, prefs), critic.inputs(self.next_obs[:n], prefs))
                )
            else:
                values = critic(obs, prefs)
                next_values = critic(self.next_obs[:n], prefs)
        ended = self.ended[:n].clone()
        advantages, returns = compute_gae(self.rewards[:n], values, next_values, self.terminated[:n], ended, gamma, lam)
        mask = self.valid[:n]
        env_index = torch.arange(self.num_envs).expand(n, self.num_envs)
        # Selecting the valid steps of the objective-major view gives J (m, B) in the one copy it needs.
        J = advantages.permute(2, 0, 1)[:, mask]
        return Batch(
            obs=obs[mask],
            prefs=prefs[mask],
            actions=self.actions[:n][mask],
            probs_old=self.probs[:n][mask],
            J=J,
            returns=returns[mask],
            env_index=env_index[mask],
        )


def best_by_preference(values: torch.Tensor, prefs: torch.Tensor) -> torch.Tensor:
    """The candidate with the largest p^T Q, per entry: values (C, B, ..., m), prefs (B, m) -> (B, ..., m).

    For each sample b (and each further index, e.g. a next action) the C candidate value vectors are
    compared by their scalarization with the sample's own preference p_b, and the whole vector of the
    best one is kept (ties: the lowest candidate index, so candidate 0 wins a tie).
    """
    if values.dim() < 3 or values.shape[1] != prefs.shape[0] or values.shape[-1] != prefs.shape[-1]:
        raise ValueError(f"values: expected (C, B, ..., m) with B, m = {tuple(prefs.shape)}, got {tuple(values.shape)}")
    view = prefs.reshape(prefs.shape[0], *([1] * (values.dim() - 3)), prefs.shape[-1])
    best = (values * view).sum(-1).argmax(0)
    return values.gather(0, best.unsqueeze(0).unsqueeze(-1).expand(1, *values.shape[1:])).squeeze(0)


class QBuffer:
    """The last ``capacity`` snapshots of a critic's parameters (a ring, oldest replaced first).

    A snapshot is a detached copy of every parameter, by name; ``values(critic, *inputs)`` runs the
    critic module with each snapshot's parameters in place of its own (``torch.func.functional_call``).
    Memory: ``capacity`` times the critic's parameter bytes (``nbytes``).
    """

    def __init__(self, capacity: int):
        if capacity < 1:
            raise ValueError(f"capacity: expected >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.snapshots: list[dict[str, torch.Tensor]] = []
        self.pos = 0

    def __len__(self) -> int:
        return len(self.snapshots)

    def take(self, critic: torch.nn.Module) -> None:
        """Stores a copy of the critic's current parameters, replacing the oldest once full."""
        snapshot = {name: p.detach().clone() for name, p in critic.named_parameters()}
        if len(self.snapshots) < self.capacity:
            self.snapshots.append(snapshot)
        else:
            self.snapshots[self.pos] = snapshot
        self.pos = (self.pos + 1) % self.capacity

    def values(self, critic: torch.nn.Module, *inputs: torch.Tensor) -> list[torch.Tensor]:
        """``critic(*inputs)`` under each stored snapshot's parameters (oldest slot first), without autograd."""
        with torch.no_grad():
            return [functional_call(critic, snapshot, inputs) for snapshot in self.snapshots]

    def nbytes(self) -> int:
        """Bytes held by the stored snapshots."""
        return sum(t.numel() * t.element_size() for s in self.snapshots for t in s.values())

    def state_dict(self) -> dict[str, Any]:
        """The snapshots (tensors by name) and the ring position."""
        return {"capacity": self.capacity, "pos": self.pos, "snapshots": [dict(s) for s in self.snapshots]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores a state written by state_dict() into a buffer of the same capacity."""
        if int(state["capacity"]) != self.capacity:
            raise ValueError(f"q buffer: expected a capacity of {self.capacity}, got {state['capacity']}")
        self.snapshots = [{name: t.clone() for name, t in s.items()} for s in state["snapshots"]]
        self.pos = int(state["pos"])


__all__ = ["compute_gae", "Batch", "RolloutBuffer", "best_by_preference", "QBuffer"]
