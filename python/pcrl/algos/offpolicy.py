"""What PCRL's off-policy trainers share: the collection round and the replay part of the trainer state.

``OffPolicyTrainer`` is the base of PCRL-TD3 (``pcrl.algos.td3``) and PCRL-SAC-discrete
(``pcrl.algos.sac_discrete``). A round, read top to bottom:

1. The envs reset with seeds derived from (seed, round, 2); one generator seeded by (seed, round, 3)
   draws the round's exploration, batch indices and relabelled preferences; the episode
   preferences come from (seed, round, 4, episode). The reset observations go to the start states.
2. Every vector step takes the subclass's action (``_explore``), writes the transitions to the
   replay buffer (the action as ``_stored_actions`` gives it; truncations bootstrap from the final
   observation), and starts ended episodes with fresh preferences, their first observations going
   to the start states.
3. Once ``start_steps`` env steps are over and the buffer holds a batch, one update per
   ``_steps_per_update()`` env steps (summed over the envs).
4. The round record: the counters, the lambda of the schedule (``_record_lam``), the finished
   episodes' mean return (and mean length where ``records_lengths``), and the mean of every update
   statistic over the updates that reported it, the per-objective vector ``vector_stat`` last.

The subclass builds its envs, networks, optimizers, ``buffer``, ``starts`` and ``q_buffer`` and sets
``total_steps`` / ``total_updates``; ``state_dict`` writes the networks it names and the shared replay
parts, so a run resumed from a round-end checkpoint repeats the uninterrupted one bit for bit.
"""

from __future__ import annotations

import abc
import math
from typing import Any

import numpy as np
import torch

import pcrl_core
from pcrl.algos.buffers import QBuffer
from pcrl.algos.optim import flush_denormals
from pcrl.algos.ppo import final_observations
from pcrl.seeding import derive_seed

#: Trainer state format version (inside the run layer's checkpoint), the same for every off-policy trainer.
STATE_VERSION = 1

#: Episode-start observations kept for the value estimate (the most recent ones).
START_STATE_CAPACITY = 1000


def scale_by_group(d: torch.Tensor, row_groups: torch.Tensor, num_groups: int) -> torch.Tensor:
    """d (B, A) with each group's rows divided by their root mean square (every group then weighs the same)."""
    square = torch.zeros(num_groups).index_add_(0, row_groups, d.pow(2).sum(-1))
    count = torch.bincount(row_groups, minlength=num_groups).clamp(min=1).to(d.dtype) * d.shape[1]
    rms = (square / count).sqrt()
    return d / (rms[row_groups].unsqueeze(-1) + 1e-12)


def scale_to_ls(
    d: torch.Tensor, J: np.ndarray, prefs: torch.Tensor, row_groups: torch.Tensor, num_groups: int
) -> torch.Tensor:
    """d (R, A) with each group's part scaled to the norm of the group's LS direction J^T p (its direction kept).

    J is (m, R A), prefs (R, m) each row's preference; a group whose d is zero stays zero.
    """
    ls = (torch.from_numpy(J).T.reshape(d.shape[0], d.shape[1], -1) * prefs.unsqueeze(1)).sum(-1)
    ls_square = torch.zeros(num_groups).index_add_(0, row_groups, ls.pow(2).sum(-1))
    d_square = torch.zeros(num_groups).index_add_(0, row_groups, d.pow(2).sum(-1))
    factor = torch.where(d_square > 0, (ls_square / d_square.clamp(min=1e-30)).sqrt(), torch.zeros(()))
    return d * factor[row_groups].unsqueeze(-1)


def scale_direction(
    mode: str, d: torch.Tensor, J: np.ndarray, prefs: torch.Tensor, row_groups: torch.Tensor, num_groups: int
) -> torch.Tensor:
    """The off-policy trainers' ``direction_scale`` of d (R, A): none (d as the core gave it), group or ls."""
    if mode == "group":
        return scale_by_group(d, row_groups, num_groups)
    if mode == "ls":
        return scale_to_ls(d, J, prefs, row_groups, num_groups)
    if mode != "none":
        raise ValueError(f"direction_scale: expected none, group or ls, got {mode!r}")
    return d


class ReplayBuffer:
    """A ring buffer of transitions (s, a, r, s', terminated, p) as preallocated float32 tensors."""

    FIELDS = ("obs", "actions", "rewards", "next_obs", "terminated", "prefs")

    def __init__(self, capacity: int, obs_dim: int, action_dim: int, reward_dim: int):
        self.capacity = int(capacity)
        self.obs = torch.zeros(self.capacity, obs_dim)
        self.actions = torch.zeros(self.capacity, action_dim)
        self.rewards = torch.zeros(self.capacity, reward_dim)
        self.next_obs = torch.zeros(self.capacity, obs_dim)
        self.terminated = torch.zeros(self.capacity)
        self.prefs = torch.zeros(self.capacity, reward_dim)
        self.pos = 0
        self.size = 0

    def add(
        self,
        obs: torch.Tensor,
        actions: torch.Tensor,
        rewards: torch.Tensor,
        next_obs: torch.Tensor,
        terminated: torch.Tensor,
        prefs: torch.Tensor,
    ) -> None:
        """Appends n transitions (one row each), overwriting the oldest once full."""
        n = obs.shape[0]
        idx = (self.pos + torch.arange(n)) % self.capacity
        for name, value in zip(self.FIELDS, (obs, actions, rewards, next_obs, terminated, prefs)):
            getattr(self, name)[idx] = value.to(torch.float32)
        self.pos = (self.pos + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int, generator: torch.Generator) -> tuple[torch.Tensor, ...]:
        """A uniform batch (with replacement): obs, actions, rewards, next_obs, terminated, prefs."""
        idx = torch.randint(self.size, (batch_size,), generator=generator)
        return tuple(getattr(self, name)[idx] for name in self.FIELDS)

    def state_dict(self) -> dict[str, Any]:
        """The filled rows and the write position (tensors and plain data)."""
        state: dict[str, Any] = {"capacity": self.capacity, "pos": self.pos, "size": self.size}
        state.update({name: getattr(self, name)[: self.size].clone() for name in self.FIELDS})
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores a state written by state_dict() into a buffer of the same shapes and at least its capacity.

        The same capacity restores the ring as it was (a resume continues bit for bit). A larger one (a run
        extended to a larger budget, whose buffer grows with it) takes the rows oldest first, so that the
        next writes append after the newest and overwrite the oldest only once the larger ring is full.
        """
        stored = int(state["capacity"])
        if stored > self.capacity:
            raise ValueError(f"replay buffer: expected a capacity of at most {self.capacity}, got {stored}")
        size, pos = int(state["size"]), int(state["pos"])
        order = None
        if stored < self.capacity and size == stored and pos != 0:
            # A full ring: its oldest row sits at pos.
            order = torch.cat([torch.arange(pos, size), torch.arange(0, pos)])
        self.size = size
        self.pos = pos if stored == self.capacity else size % self.capacity
        for name in self.FIELDS:
            target = getattr(self, name)
            target.zero_()
            target[: self.size] = state[name] if order is None else state[name][order]


class StartStates:
    """The most recent episode-start observations (a ring), sampled by the value estimate of eq. 4."""

    def __init__(self, capacity: int, obs_dim: int):
        self.obs = torch.zeros(capacity, obs_dim)
        self.pos = 0
        self.size = 0

    def add(self, obs: torch.Tensor) -> None:
        """Appends observations (n, obs_dim)."""
        capacity = self.obs.shape[0]
        idx = (self.pos + torch.arange(obs.shape[0])) % capacity
        self.obs[idx] = obs.to(torch.float32)
        self.pos = (self.pos + obs.shape[0]) % capacity
        self.size = min(self.size + obs.shape[0], capacity)

    def sample(self, count: int, generator: torch.Generator) -> torch.Tensor:
        """``count`` start states drawn uniformly (with replacement)."""
        return self.obs[torch.randint(self.size, (count,), generator=generator)]

    def state_dict(self) -> dict[str, Any]:
        """The stored rows and the write position."""
        return {"obs": self.obs[: self.size].clone(), "pos": self.pos, "size": self.size}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores a state written by state_dict()."""
        self.size = int(state["size"])
        self.pos = int(state["pos"])
        self.obs.zero_()
        self.obs[: self.size] = state["obs"]


class OffPolicyTrainer(abc.ABC):
    """The round loop and the shared trainer state of an off-policy PCRL trainer (abstract: subclasses give hooks)."""

    #: The update statistic that is a per-objective vector, averaged element-wise into ``train/<name>``.
    vector_stat = "q_mean"
    #: Update statistics left out of the round record (the record has its own entry for them).
    skipped_stats: tuple[str, ...] = ()
    #: Whether the record holds the finished episodes' mean length (``train/mean_episode_length``).
    records_lengths = False

    # ---- hooks -------------------------------------------------------------------------

    @abc.abstractmethod
    def _explore(self, obs: torch.Tensor, prefs: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
        """The collection actions for a batch of observations and episode preferences."""

    def _stored_actions(self, actions: torch.Tensor) -> torch.Tensor:
        """The actions as the replay buffer stores them (n, action width); as they are by default."""
        return actions

    @abc.abstractmethod
    def _steps_per_update(self) -> int:
        """Env steps (summed over the envs) per update."""

    @abc.abstractmethod
    def _record_lam(self) -> float:
        """The lambda of the schedule the round record reports."""

    @abc.abstractmethod
    def update(self, gen: torch.Generator) -> dict[str, Any]:
        """One update from a replay batch; returns its statistics (floats, and ``vector_stat`` a list)."""

    @abc.abstractmethod
    def model_state(self) -> dict[str, Any]:
        """What model.pt and best.pt hold: the algorithm, the sizes and both networks (``actor``, ``critic``)."""

    def _extra_targets(self) -> dict[str, Any]:
        """Target networks beyond the target critics, by state key (a None one is stored as None; none by default)."""
        return {}

    def _counter_state(self) -> dict[str, Any]:
        """The trainer's own counters beyond total_steps and total_updates (none by default)."""
        return {}

    def _load_counter_state(self, state: dict[str, Any]) -> None:
        """Restores what ``_counter_state`` wrote (nothing by default)."""
        del state

    # ---- construction ------------------------------------------------------------------

    def _init_replay(self, action_width: int) -> None:
        """Sets num_rounds, the replay buffer (actions ``action_width`` wide), the start states, the Q-buffer and
        the step and update counters (called by the subclass's constructor once obs_dim is known)."""
        hp = self.hp
        #: Rounds of the whole run (the last one may be shorter).
        self.num_rounds = math.ceil(hp.total_steps / hp.steps_per_round)
        self.buffer = ReplayBuffer(
            min(hp.buffer_size, hp.total_steps + hp.num_envs), self.obs_dim, action_width, self.config.reward_dim
        )
        self.starts = StartStates(START_STATE_CAPACITY, self.obs_dim)
        #: The Q-buffer's critic snapshots (None when q_buffer is 0).
        self.q_buffer = QBuffer(hp.q_buffer) if hp.q_buffer > 0 else None
        self.total_steps = 0
        self.total_updates = 0

    # ---- the protocol ------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Networks, targets, optimizers, the replay buffer, the start states, the Q-buffer and the counters."""
        targets = {name: None if net is None else net.state_dict() for name, net in self._extra_targets().items()}
        return {
            "version": STATE_VERSION,
            **self.model_state(),
            **targets,
            "target_critic": self.target_critic.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "buffer": self.buffer.state_dict(),
            "starts": self.starts.state_dict(),
            "q_buffer": None if self.q_buffer is None else self.q_buffer.state_dict(),
            "total_steps": self.total_steps,
            "total_updates": self.total_updates,
            **self._counter_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores a state written by state_dict()."""
        if state.get("version") != STATE_VERSION:
            raise ValueError(f"trainer state: expected version {STATE_VERSION}, got {state.get('version')!r}")
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        for name, net in self._extra_targets().items():
            if net is not None:
                net.load_state_dict(state[name])
        self.target_critic.load_state_dict(state["target_critic"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.buffer.load_state_dict(state["buffer"])
        self.starts.load_state_dict(state["starts"])
        if self.q_buffer is not None:
            if state.get("q_buffer") is None:
                raise ValueError("trainer state: expected the Q-buffer's snapshots (q_buffer > 0), got none")
            self.q_buffer.load_state_dict(state["q_buffer"])
        self.total_steps = int(state["total_steps"])
        self.total_updates = int(state["total_updates"])
        self._load_counter_state(state)

    def close(self) -> None:
        """Closes the envs."""
        self.envs.close()

    # ---- the loop ----------------------------------------------------------------------

    def _episode_preferences(self, r: int, episode: int, count: int) -> torch.Tensor:
        """``count`` preferences uniform on the simplex for the round's next episodes, rounded to float32."""
        sampled = np.asarray(
            pcrl_core.sample_preferences(count, self.config.reward_dim, derive_seed(self.config.seed, r, 4, episode))
        )
        return torch.as_tensor(sampled, dtype=torch.float32)

    def run_round(self, r: int) -> dict[str, Any]:
        """Round r: fresh episodes for steps_per_round env steps, updates along the way; returns its record.

        The round runs with denormal floats flushed to zero (``pcrl.algos.optim.flush_denormals``),
        the caller's setting restored after it.
        """
        with flush_denormals():
            return self._run_round(r)

    def _run_round(self, r: int) -> dict[str, Any]:
        # The round itself (run_round's body).
        cfg, hp = self.config, self.hp
        n = hp.num_envs
        gen = torch.Generator().manual_seed(derive_seed(cfg.seed, r, 3))
        obs_np, _ = self.envs.reset(seed=derive_seed(cfg.seed, r, 2))
        obs = torch.as_tensor(obs_np, dtype=torch.float32)
        self.starts.add(obs)
        prefs = self._episode_preferences(r, 0, n)
        episodes_started = n
        steps = min(hp.steps_per_round, hp.total_steps - self.total_steps)
        steps_per_update = self._steps_per_update()
        finished_returns: list[np.ndarray] = []
        finished_lengths: list[int] = []
        stats_sum = _StatsSum(self.vector_stat, self.skipped_stats, cfg.reward_dim)
        pending = 0
        for _ in range(math.ceil(steps / n)):
            actions = self._explore(obs, prefs, gen)
            next_np, rewards_np, term_np, trunc_np, infos = self.envs.step(actions.numpy())
            term_np = np.asarray(term_np, dtype=bool)
            ended_np = term_np | np.asarray(trunc_np, dtype=bool)
            final = torch.as_tensor(final_observations(next_np, infos, ended_np), dtype=torch.float32)
            self.buffer.add(
                obs,
                self._stored_actions(actions),
                torch.as_tensor(np.asarray(rewards_np, dtype=np.float32)),
                final,
                torch.as_tensor(term_np, dtype=torch.float32),
                prefs,
            )
            self.total_steps += n
            obs = torch.as_tensor(next_np, dtype=torch.float32)
            # Ended episodes: record their returns, start new ones with fresh preferences.
            if ended_np.any():
                ended = np.flatnonzero(ended_np)
                returns = self.envs.final_returns
                finished_returns.extend(returns[i] for i in ended)
                if self.records_lengths:
                    lengths = self.envs.final_lengths
                    finished_lengths.extend(int(lengths[i]) for i in ended)
                prefs = prefs.clone()
                prefs[torch.as_tensor(ended)] = self._episode_preferences(r, episodes_started, len(ended))
                episodes_started += len(ended)
                self.starts.add(obs[torch.as_tensor(ended)])
            # One update per steps_per_update env steps once the random start steps are over.
            if self.total_steps >= hp.start_steps and self.buffer.size >= hp.batch_size:
                pending += n
                while pending >= steps_per_update:
                    pending -= steps_per_update
                    stats_sum.add(self.update(gen))
        record: dict[str, Any] = {
            "round": r,
            "steps": self.total_steps,
            "updates": self.total_updates,
            "lam": self._record_lam(),
            "train/episodes": len(finished_returns),
        }
        if finished_returns:
            record["train/mean_return"] = [float(x) for x in np.mean(finished_returns, axis=0)]
            if self.records_lengths:
                record["train/mean_episode_length"] = float(np.mean(finished_lengths))
        record.update(stats_sum.means())
        return record


class _StatsSum:
    """Sums of a round's update statistics, each counted over the updates that reported it."""

    def __init__(self, vector_stat: str, skipped: tuple[str, ...], reward_dim: int):
        self.vector_stat = vector_stat
        self.skipped = skipped
        self.sums: dict[str, float] = {}
        self.counts: dict[str, int] = {}
        self.vector_sum = np.zeros(reward_dim)

    def add(self, stats: dict[str, Any]) -> None:
        """Adds one update's statistics."""
        for key, value in stats.items():
            if key == self.vector_stat:
                self.vector_sum += np.asarray(value)
                self.counts[key] = self.counts.get(key, 0) + 1
            elif key not in self.skipped:
                self.sums[key] = self.sums.get(key, 0.0) + value
                self.counts[key] = self.counts.get(key, 0) + 1

    def means(self) -> dict[str, Any]:
        """``train/<key>`` means of the scalar statistics, then the vector statistic's element-wise mean."""
        out: dict[str, Any] = {f"train/{k}": v / self.counts[k] for k, v in self.sums.items()}
        if self.counts.get(self.vector_stat):
            out[f"train/{self.vector_stat}"] = [float(x) for x in self.vector_sum / self.counts[self.vector_stat]]
        return out


__all__ = [
    "STATE_VERSION",
    "START_STATE_CAPACITY",
    "scale_by_group",
    "scale_to_ls",
    "scale_direction",
    "ReplayBuffer",
    "StartStates",
    "OffPolicyTrainer",
]
