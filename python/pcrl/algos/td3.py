"""PCRL with TD3: one preference-conditioned agent for continuous actions (App. E.2.1, Tables 8 and 10).

The loop and the update, read top to bottom:

1. Collection. Each env runs episodes with a preference drawn uniformly from the simplex at
   every new episode; actions are mu(s, p) plus Gaussian noise N(0, 0.1^2) (in units of half
   the action range) clipped to the box, or uniform random for the first ``start_steps`` env
   steps. Transitions (s, a, r, s', terminated, p) go to a replay buffer; truncations (the
   500-step limit of the tables) bootstrap. Every episode-start observation also goes to a
   small ring of start states, read by the value estimate of eq. 4.
2. Preference groups of a batch. A batch of 256 transitions holds ~256 different episode
   preferences, but the direction of a preference needs several columns of J and one value
   estimate. The reward vector does not depend on p, and TD3's critic target
   r + gamma Q'(s', mu'(s', p), p) is valid for any p, so pcrl relabels (HER's idea): every
   update draws ``preference_groups`` K fresh uniform preferences and gives each a contiguous
   block of B / K sampled transitions, for the critics' and the actor's update alike.
   ``preference_groups=0`` keeps each transition's own episode preference instead (one group per
   episode in the batch). bench/RESULTS.md measures both.
   HER (``her`` K > 1, with ``preference_groups=0``: the two relabellings do not compose, the
   config says so) pairs each sampled transition with K preferences: its own, and K-1 fresh
   uniform ones drawn once per batch and shared by its transitions (``her_preferences``). The
   batch becomes K B rows (the B transitions once per preference), its groups the episode
   preferences plus one group of B rows per fresh preference, for the critics and the actor alike.
3. Critics. Twin critics Q_1, Q_2 (s, a, p), each with m outputs, learn the target
   r + gamma (1 - terminated) min_k Q'_k(s', a', p) with a' = mu'(s', p) plus clipped smoothing
   noise; the minimum is taken per objective. With a Q-buffer (``q_buffer`` K > 0) the
   trainer keeps the last K snapshots of the online critics (``pcrl.algos.buffers.QBuffer``, one
   taken every ``q_buffer_every`` critic updates) and the target's action value is, per sample,
   the vector min_k Q^c_k(s', a', p) of the candidate c (the target critics or a snapshot, all at
   the same a') with the largest p^T min_k Q^c_k(s', a', p) for the sample's own p (Q-Pensieve's
   optimistic target, ``buffers.best_by_preference``).
4. Actor, every ``policy_delay`` critic updates. The policy-level gradient of eq. 26 is
   J[i, (b, j)] = d Q_1i(s_b, a, p_b) / d a_j at a = mu(s_b, p_b): an m x (B |A|) float32,
   C-contiguous matrix (``TwinCritic.q1_with_action_jacobian``, one reverse pass, no autograd).
   The value of each group is v_g = mean over start states s_0 of Q_1(s_0, mu(s_0, p_g), p_g)
   (eq. 4). The MOO core turns J into d (one coefficient vector per group:
   ``pcrl.registry.direction``, any registered method), and the actor ascends the surrogate
   (mu(s, p) . d).sum() / B with d held fixed. That is eq. 25 with the one gradient step TD3
   takes per batch: the clip of eq. 25 keeps mu within eps of mu_old, and at mu = mu_old (where
   the single step's gradient is taken) it is inactive, so its gradient is the surrogate's. With
   LS, d = J^T p and the update is exactly TD3's -mean p^T Q_1(s, mu(s, p), p).
   Lambda of PreCo and SDMGrad increases linearly over the actor updates of the run (App. D).
   The target networks follow with rate tau after every actor update.
5. ``capql-style`` (``pcrl.algos.sac``): the actor is a tanh-Gaussian, the entropy joins every
   objective's target, the direction is LS; a SAC-based baseline, named for what it is.

A round is ``steps_per_round`` env steps (1000 by default: two full 500-step episodes). Every
round resets its envs with seeds derived from (seed, round), so a round starts fresh episodes
and no env state crosses a round boundary (an episode still running at a round's end is cut,
like a truncation, and its transitions bootstrap). The checkpoint holds the networks, the
optimizers, the replay buffer, the start states and the Q-buffer's snapshots as tensors; the
noise, the batch indices and the relabelled preferences of round r come from one generator seeded
by (seed, r, 3) and the episode preferences from (seed, r, 4, episode), so a run resumed from a round-end checkpoint
repeats the uninterrupted run bit for bit (single-threaded torch with deterministic algorithms,
as the run layer sets it). Every round runs with denormal floats flushed to zero
(``pcrl.algos.optim.flush_denormals``, the caller's setting restored after it).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import torch

from pcrl.agent import ContinuousAgent, obs_transform_for
from pcrl.algos.buffers import best_by_preference
from pcrl.algos.networks import DeterministicActor, GaussianActor, TwinCritic
from pcrl.algos.offpolicy import (
    START_STATE_CAPACITY,
    STATE_VERSION,
    OffPolicyTrainer,
    ReplayBuffer,
    StartStates,
    scale_by_group,
    scale_direction,
)
from pcrl.algos.optim import adam_step
from pcrl.algos.sac import soft_actor_objective, soft_target_values
from pcrl.config import RunConfig, TD3Config
from pcrl.registry import config_direction, get_method
from pcrl.seeding import derive_seed


def make_envs(config: RunConfig, num_envs: int, seed: int) -> Any:
    """The native vector env of the run's env (its profile's ``make_vec``)."""
    return config.profile.make_vec(config, num_envs, seed)


def lam_at_update(config: RunConfig, update: int, planned: int) -> float:
    """Lambda of PreCo / SDMGrad at actor update ``update`` of ``planned``: lam_start to lam_end linearly (App. D)."""
    if planned <= 1:
        return config.lam_start
    frac = min(1.0, update / (planned - 1))
    return config.lam_start + (config.lam_end - config.lam_start) * frac


def uniform_preferences(count: int, m: int, generator: torch.Generator) -> torch.Tensor:
    """``count`` float32 preferences uniform on the simplex: normalized exponential draws (Dirichlet(1))."""
    e = -torch.log1p(-torch.rand(count, m, generator=generator, dtype=torch.float64))
    return (e / e.sum(-1, keepdim=True)).to(torch.float32)


def relabel_groups(batch_size: int, groups: int) -> torch.Tensor:
    """The group of each of a batch's rows: K contiguous blocks of (nearly) equal size."""
    return torch.arange(batch_size) * groups // batch_size


def episode_groups(prefs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """One group per distinct stored preference of a batch: (group preferences (G, m), group of each row (B,))."""
    unique, inverse = torch.unique(prefs, dim=0, return_inverse=True)
    return unique, inverse


def her_preferences(
    prefs: torch.Tensor, k: int, gen: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """HER's K preferences per transition for a batch with stored preferences (B, m).

    Row block 0 is the transitions with their own p, block j (1..K-1) the same transitions with the
    j-th of K-1 fresh uniform preferences (drawn once per batch). Returns the rows' preferences
    (K B, m), the groups' preferences (G, m: the distinct stored ones, then the fresh ones) and each
    row's group (K B,). With K = 1 nothing is drawn (the episode groups of ``episode_groups``).
    """
    own_prefs, own_groups = episode_groups(prefs)
    if k == 1:
        return prefs, own_prefs, own_groups
    batch = prefs.shape[0]
    fresh = uniform_preferences(k - 1, prefs.shape[1], gen)
    rows = torch.cat((prefs, fresh.repeat_interleave(batch, dim=0)))
    groups = torch.cat((own_groups, own_prefs.shape[0] + torch.arange(k - 1).repeat_interleave(batch)))
    return rows, torch.cat((own_prefs, fresh)), groups


def action_jacobian(
    critic: TwinCritic, obs: torch.Tensor, actions: torch.Tensor, prefs: torch.Tensor
) -> tuple[torch.Tensor, np.ndarray]:
    """Q_1 (B, m) and eq. 26's J = grad_a Q_1 as an (m, B * |A|) float32 C-contiguous array (column b * |A| + j)."""
    q1, jac = critic.q1_with_action_jacobian(obs, actions, prefs)
    m, batch, action_dim = jac.shape
    return q1, jac.reshape(m, batch * action_dim).numpy()


def group_values(
    actor: torch.nn.Module, critic: TwinCritic, starts: torch.Tensor, group_prefs: torch.Tensor
) -> np.ndarray:
    """v_g = mean over the start states of Q_1(s_0, mu(s_0, p_g), p_g) for each group (G, m) float64 (eq. 4)."""
    count, groups = starts.shape[0], group_prefs.shape[0]
    obs = starts.repeat(groups, 1)
    prefs = group_prefs.repeat_interleave(count, dim=0)
    with torch.no_grad():
        values = critic.q1(obs, actor(obs, prefs), prefs)
    return values.reshape(groups, count, -1).mean(1).double().numpy()


class Trainer(OffPolicyTrainer):
    """PCRL-TD3's loop and update, driven round by round by the run layer (``pcrl.run``)."""

    #: The round record's per-objective statistic (the actor updates' Q_1 mean).
    vector_stat = "q1_mean"
    #: The record reports lambda itself, at the round's end.
    skipped_stats = ("lam",)
    #: The record holds the finished episodes' mean length.
    records_lengths = True

    def __init__(self, config: RunConfig):
        config.validate()
        self.config = config
        self.hp: TD3Config = config.algo_config
        self.method = get_method(config.method)
        #: capql-style trains the SAC-based baseline (pcrl.algos.sac) in this loop.
        self.soft = self.method.augments_reward
        hp = self.hp
        self.envs = make_envs(config, hp.num_envs, derive_seed(config.seed, 0, 1))
        action_space = self.envs.single_action_space
        if not hasattr(action_space, "low"):
            raise ValueError(f"env: td3 needs a continuous (Box) action space, got {action_space}")
        self.obs_dim = int(np.prod(self.envs.single_observation_space.shape))
        self.action_dim = int(np.prod(action_space.shape))
        self.action_low = torch.as_tensor(np.asarray(action_space.low, dtype=np.float32))
        self.action_high = torch.as_tensor(np.asarray(action_space.high, dtype=np.float32))
        self.action_scale = (self.action_high - self.action_low) / 2.0
        self.actor, self.critic = build_networks(config, self.obs_dim, self.action_low, self.action_high)
        self.target_actor = None if self.soft else copy.deepcopy(self.actor)
        self.target_critic = copy.deepcopy(self.critic)
        for net in (self.target_actor, self.target_critic):
            if net is not None:
                net.requires_grad_(False)
        # Fused Adam: one kernel per parameter for the whole step (a third of foreach's time here).
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=hp.lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=hp.lr, fused=True)
        self._init_replay(self.action_dim)
        #: Actor updates the whole run will make (the lambda schedule's length).
        self.planned_actor_updates = max(1, (hp.total_steps - hp.start_steps) // hp.policy_delay)
        self.actor_updates = 0

    # ---- the protocol ------------------------------------------------------------------

    def _extra_targets(self) -> dict[str, torch.nn.Module | None]:
        """The target actor (None for capql-style, whose Gaussian actor has none)."""
        return {"target_actor": self.target_actor}

    def _counter_state(self) -> dict[str, Any]:
        """The actor updates (the lambda schedule's position)."""
        return {"actor_updates": self.actor_updates}

    def _load_counter_state(self, state: dict[str, Any]) -> None:
        """Restores the actor updates."""
        self.actor_updates = int(state["actor_updates"])

    def model_state(self) -> dict[str, Any]:
        """What model.pt and best.pt hold: the algorithm, the sizes, the action box and both networks."""
        return {
            "algo": "td3",
            "actor_kind": "gaussian" if self.soft else "deterministic",
            "obs_dim": self.obs_dim,
            "action_dim": self.action_dim,
            "action_low": [float(x) for x in self.action_low],
            "action_high": [float(x) for x in self.action_high],
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
        }

    def agent(self) -> ContinuousAgent:
        """The current agent over the live networks (for evaluation between rounds)."""
        return ContinuousAgent(self.config, self.actor, self.critic, self.hp.exploration_noise)

    # ---- the update --------------------------------------------------------------------

    def _batch_preferences(
        self, prefs: torch.Tensor, gen: torch.Generator
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The batch's row preferences (K B, m; K = her), its groups' preferences (G, m) and each row's group."""
        k = self.hp.preference_groups
        if k == 0:
            return her_preferences(prefs, self.hp.her, gen)
        group_prefs = uniform_preferences(k, self.config.reward_dim, gen)
        row_groups = relabel_groups(prefs.shape[0], k)
        return group_prefs[row_groups], group_prefs, row_groups

    def _critic_update(
        self,
        obs: torch.Tensor,
        actions: torch.Tensor,
        rewards: torch.Tensor,
        next_obs: torch.Tensor,
        terminated: torch.Tensor,
        prefs: torch.Tensor,
        gen: torch.Generator,
    ) -> float:
        """One step on both critics' squared TD errors (summed over critics and objectives, mean over the batch)."""
        hp = self.hp
        q_fn = self._q_buffer_values if self.q_buffer is not None and len(self.q_buffer) else None
        with torch.no_grad():
            if self.soft:
                q_next = soft_target_values(
                    self.actor, self.target_critic, next_obs, prefs, self.config.entropy_alpha, gen, q_fn
                )
            else:
                noise = torch.randn(actions.shape, generator=gen).mul_(hp.policy_noise)
                noise = noise.clamp_(-hp.noise_clip, hp.noise_clip) * self.action_scale
                next_actions = torch.maximum(
                    torch.minimum(self.target_actor.act(next_obs, prefs) + noise, self.action_high), self.action_low
                )
                if q_fn is None:
                    q_next = self.target_critic(next_obs, next_actions, prefs).amin(0)
                else:
                    q_next = q_fn(next_obs, next_actions, prefs)
            target = rewards + hp.gamma * (1.0 - terminated).unsqueeze(-1) * q_next
        # The twin critics' squared TD errors and their gradients in one hand-written pass.
        loss = self.critic.squared_error_backward(obs, actions, prefs, target)
        adam_step(self.critic_opt)
        return float(loss.detach())

    def _q_buffer_values(self, next_obs: torch.Tensor, next_actions: torch.Tensor, prefs: torch.Tensor) -> torch.Tensor:
        """The Q-buffer target value (B, m): of the target critics and the snapshots, the best by p^T min_k Q_k."""
        candidates = [self.target_critic(next_obs, next_actions, prefs).amin(0)]
        candidates += [q.amin(0) for q in self.q_buffer.values(self.critic, next_obs, next_actions, prefs)]
        return best_by_preference(torch.stack(candidates), prefs)

    def _actor_update(
        self,
        obs: torch.Tensor,
        prefs: torch.Tensor,
        group_prefs: torch.Tensor,
        row_groups: torch.Tensor,
        gen: torch.Generator,
    ) -> dict[str, float]:
        """One actor step along the MOO direction of eq. 26's J, then the target networks' Polyak step."""
        cfg, hp = self.config, self.hp
        batch = obs.shape[0]
        if self.soft:
            actions, log_prob = self.actor.sample(obs, prefs, gen)
        else:
            # The deterministic actor's pass is written out (no autograd graph), kept for its backward.
            actions, kept, squashed = self.actor.act_kept(obs, prefs)
            log_prob = None
        q1, J = action_jacobian(self.critic, obs, actions.detach(), prefs)
        # The value of each group's preference from the start states (eq. 4), for the methods that read it.
        num_groups = group_prefs.shape[0]
        if self.method.uses_values:
            starts = self.starts.sample(hp.value_states, gen)
            V = group_values(self.actor, self.critic, starts, group_prefs)
        else:
            V = np.zeros((num_groups, cfg.reward_dim))
        lam = lam_at_update(cfg, self.actor_updates, self.planned_actor_updates)
        column_groups = row_groups.repeat_interleave(self.action_dim).numpy()
        P = group_prefs.double().numpy()
        d = config_direction(cfg, J, column_groups, P, V, lam)
        d = torch.as_tensor(d, dtype=torch.float32).reshape(batch, self.action_dim)
        d = scale_direction(hp.direction_scale, d, J, prefs, row_groups, num_groups)
        # Ascent along d with d held fixed (eq. 25 with one step per batch); SAC adds its entropy term.
        if self.soft:
            loss = soft_actor_objective(actions, log_prob, d, cfg.entropy_alpha)
            self.actor_opt.zero_grad(set_to_none=True)
            loss.backward()
        else:
            loss = -(actions * d).sum() / batch
            self.actor.backward_actions(kept, squashed, d * (-1.0 / batch))
        adam_step(self.actor_opt)
        self.actor_updates += 1
        # Polyak averaging of the targets: one fused lerp over all target parameters.
        with torch.no_grad():
            targets, onlines = self._polyak_lists()
            torch._foreach_lerp_(targets, onlines, hp.tau)
        return {
            "actor_loss": float(loss.detach()),
            "lam": lam,
            "direction_norm": float(d.norm()),
            "q1_mean": q1.mean(0).tolist(),
        }

    def _polyak_lists(self) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        """The target networks' parameters and the online ones they follow, in matching order (made once).

        The parameters are updated in place (Adam, Polyak, ``load_state_dict``), so the lists stay valid.
        """
        if getattr(self, "_polyak", None) is None:
            pairs = [(self.target_critic, self.critic)]
            if self.target_actor is not None:
                pairs.append((self.target_actor, self.actor))
            self._polyak = (
                [p for target, _ in pairs for p in target.parameters()],
                [p for _, online in pairs for p in online.parameters()],
            )
        return self._polyak

    def update(self, gen: torch.Generator) -> dict[str, Any]:
        """One TD3 update from a replay batch: the critics, and every policy_delay-th time the actor."""
        hp = self.hp
        obs, actions, rewards, next_obs, terminated, stored_prefs = self.buffer.sample(hp.batch_size, gen)
        prefs, group_prefs, row_groups = self._batch_preferences(stored_prefs, gen)
        if hp.her > 1:
            # HER: the batch's transitions once per preference (K row blocks).
            obs, actions, rewards, next_obs = (t.repeat(hp.her, 1) for t in (obs, actions, rewards, next_obs))
            terminated = terminated.repeat(hp.her)
        stats: dict[str, Any] = {
            "critic_loss": self._critic_update(obs, actions, rewards, next_obs, terminated, prefs, gen)
        }
        self.total_updates += 1
        if self.q_buffer is not None and self.total_updates % hp.q_buffer_every == 0:
            self.q_buffer.take(self.critic)
        if self.total_updates % hp.policy_delay == 0:
            stats.update(self._actor_update(obs, prefs, group_prefs, row_groups, gen))
        return stats

    # ---- the loop ----------------------------------------------------------------------

    def _explore(self, obs: torch.Tensor, prefs: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
        """The collection actions: uniform before start_steps, then mu + N(0, sigma^2) clipped (or a SAC sample)."""
        n = obs.shape[0]
        if self.total_steps < self.hp.start_steps:
            return self.action_low + (self.action_high - self.action_low) * torch.rand(
                n, self.action_dim, generator=gen
            )
        with torch.no_grad():
            if self.soft:
                actions, _ = self.actor.sample(obs, prefs, gen)
                return actions
            noise = torch.randn(n, self.action_dim, generator=gen) * (self.hp.exploration_noise * self.action_scale)
            # act: forward's values without module calls.
            return torch.maximum(torch.minimum(self.actor.act(obs, prefs) + noise, self.action_high), self.action_low)

    def _steps_per_update(self) -> int:
        """One update per env step."""
        return 1

    def _record_lam(self) -> float:
        """Lambda at the current actor update."""
        return lam_at_update(self.config, self.actor_updates, self.planned_actor_updates)


def build_networks(
    config: RunConfig, obs_dim: int, low: torch.Tensor, high: torch.Tensor
) -> tuple[torch.nn.Module, TwinCritic]:
    """The actor (deterministic, or Gaussian for capql-style) and the twin critics, initialized from the run seed."""
    hp: TD3Config = config.algo_config
    torch.manual_seed(config.seed)
    actor_cls = GaussianActor if get_method(config.method).augments_reward else DeterministicActor
    actor = actor_cls(
        obs_dim, config.reward_dim, low, high, hp.hidden_layers, hp.hidden_units, obs_transform_for(config, obs_dim)
    )
    critic = TwinCritic(
        obs_dim,
        config.reward_dim,
        int(low.numel()),
        hp.hidden_layers,
        hp.hidden_units,
        obs_transform_for(config, obs_dim),
    )
    return actor, critic


def load_agent(config: RunConfig, state: dict[str, Any]) -> ContinuousAgent:
    """The agent of a model file (model.pt, best.pt) or a checkpoint's trainer state."""
    hp: TD3Config = config.algo_config
    obs_dim = int(state["obs_dim"])
    low = torch.tensor(state["action_low"], dtype=torch.float32)
    high = torch.tensor(state["action_high"], dtype=torch.float32)
    kinds = {"deterministic": DeterministicActor, "gaussian": GaussianActor}
    if state.get("actor_kind") not in kinds:
        raise ValueError(f"model: expected actor_kind deterministic or gaussian, got {state.get('actor_kind')!r}")
    actor = kinds[state["actor_kind"]](
        obs_dim, config.reward_dim, low, high, hp.hidden_layers, hp.hidden_units, obs_transform_for(config, obs_dim)
    )
    actor.load_state_dict(state["actor"])
    critic = TwinCritic(
        obs_dim,
        config.reward_dim,
        int(state["action_dim"]),
        hp.hidden_layers,
        hp.hidden_units,
        obs_transform_for(config, obs_dim),
    )
    critic.load_state_dict(state["critic"])
    return ContinuousAgent(config, actor.eval(), critic.eval(), hp.exploration_noise)


#: The run layer's name for this module's trainer (``pcrl.algos.algo_module("td3").Trainer``).
TD3Trainer = Trainer

__all__ = [
    "STATE_VERSION",
    "START_STATE_CAPACITY",
    "ReplayBuffer",
    "StartStates",
    "make_envs",
    "lam_at_update",
    "uniform_preferences",
    "relabel_groups",
    "episode_groups",
    "her_preferences",
    "action_jacobian",
    "group_values",
    "scale_by_group",
    "Trainer",
    "TD3Trainer",
    "build_networks",
    "load_agent",
]
