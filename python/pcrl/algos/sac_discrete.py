"""PCRL with a discrete soft actor-critic: one preference-conditioned agent for discrete actions, off-policy.

This is the off-policy PCRL trainer of App. C.2 (Table 6: Fruit-Tree and MO-Reacher, both
discrete-action envs in pcrl), read top to bottom:

1. Collection, as PCRL-TD3's (``pcrl.algos.td3``): each of ``num_envs`` envs runs episodes with a
   preference drawn uniformly from the simplex at every new episode; actions are sampled from
   pi(. | s, p) (uniformly at random for the first ``start_steps`` env steps); transitions
   (s, a, r, s', terminated, p) go to a replay buffer, episode-start observations to a small ring
   read by the value estimate. One update per ``steps_per_update`` env steps once the random steps
   are over.
2. Preferences of a batch: each transition's own episode preference, one group per distinct one;
   with HER (``her`` K > 1) each transition is also paired with K-1 fresh uniform preferences drawn
   once per batch (``td3.her_preferences``: K row blocks, one more group per fresh preference), for
   the critics and the actor alike. The vector reward does not depend on p, so every pairing is a
   valid sample of the p-conditioned Bellman equation.
3. Critics: twin critics Q_1, Q_2 (s, ., p) with |A| x m outputs (``DiscreteTwinCritic``) regress
   y = r + gamma (1 - terminated) sum_a' pi(a' | s', p) (Qbar(s', a', p) - alpha log pi(a' | s', p))
   per objective (alpha times the entropy joins every objective), Qbar the target critics' minimum
   per objective and action. With a Q-buffer (``q_buffer`` K > 0: the last K snapshots of the online
   critics, one every ``q_buffer_every`` critic updates, ``buffers.QBuffer``) Qbar(s', a', p) is, for
   each sample and each next action a', the vector min_k Q^c_k(s', a', p) of the candidate c (the
   target critics or a snapshot) with the largest p^T min_k Q^c_k(s', a', p) for the sample's own p
   (``buffers.best_by_preference``); the expectation over pi(. | s', p) is taken after the choice.
4. Actor: the policy-level gradient at the logits (eq. 35-37) of the soft actor objective
   E_s[sum_a pi(a | s, p) Q_i(s, a, p)], with Q the online twins' minimum, is exact for a
   categorical policy:
   J[i, (b, j)] = pi(j | s_b, p_b) (Q_i(s_b, j, p_b) - sum_a pi(a | s_b, p_b) Q_i(s_b, a, p_b)),
   an m x (B |A|) matrix (eq. 36 with the expectation over a taken over all actions, and pi = pi_old
   at the single step taken per batch). The value of each group is
   v_g = mean over start states s_0 of sum_a pi(a | s_0, p_g) Q(s_0, a, p_g) (eq. 4). The MOO core
   turns J into d (``pcrl.registry.direction``: every registered method, so ``--method preco|ls|...``
   all train), and the actor ascends (logits . d).sum() / B plus alpha times the mean entropy, d held
   fixed. With LS, d = J^T p and the update is discrete SAC's on p^T Q. By default
   (``direction_scale="ls"``, pcrl's choice) each group's part of d is scaled to the norm of
   that group's LS direction J^T p: its direction is the method's, its size SAC's own, so the
   entropy term weighs the same against every method (unscaled, PreCo's d was ~2000 times LS's
   norm early on Fruit-Tree, where the values are near zero, and its entropy collapsed). Lambda of PreCo and SDMGrad
   rises linearly over the run's updates (App. D). The target critics follow with rate tau.
5. ``capql-style`` here is LS with the run's ``entropy_alpha`` as the temperature (the entropy
   already joins every objective); ``pdmorl-style`` is its Python direction on the same J.

The Q-Pensieve-*style* baseline of Table 6 is this trainer with LS, HER and the Q-buffer, e.g.
``pcrl train fruit-tree --algo sac-discrete --method ls --her 4 --q-buffer 5``: an LS soft
actor-critic with Q-Pensieve's two tricks (Hung et al., 2023), not the authors' algorithm or code.

Rounds, seeds and checkpoints follow PCRL-TD3: a round is ``steps_per_round`` env steps from fresh
episodes (envs reset with seeds of (seed, round)); the sampler, batch indices and relabelled
preferences of round r come from one generator seeded by (seed, r, 3), the episode preferences from
(seed, r, 4, episode); the checkpoint holds the networks, the optimizers, the replay buffer, the
start states and the Q-buffer's snapshots as tensors, so a run resumed from a round-end checkpoint
repeats the uninterrupted one bit for bit. Every round runs with denormals flushed to zero.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import torch
from torch import nn

from pcrl.agent import Agent, obs_transform_for
from pcrl.algos.buffers import best_by_preference
from pcrl.algos.networks import Actor, ObsTransform, conditioned_inputs, stacked_twin_forward, stacked_twin_layers
from pcrl.algos.offpolicy import STATE_VERSION, OffPolicyTrainer, scale_direction, scale_to_ls
from pcrl.algos.optim import adam_step
from pcrl.algos.td3 import (
    her_preferences,
    lam_at_update,
    make_envs,
)
from pcrl.config import RunConfig, SACDiscreteConfig
from pcrl.registry import config_direction, get_method
from pcrl.seeding import derive_seed


class DiscreteTwinCritic(nn.Module):
    """Twin critics Q_1, Q_2 (s, ., p): each maps [scaled s, p] to |A| x m values, as one stacked network.

    Layer l holds both critics' weights as one (2, in, out) tensor (one batched matmul per layer);
    initialization is ``nn.Linear``'s, independently for each critic.
    """

    def __init__(
        self,
        obs_dim: int,
        reward_dim: int,
        num_actions: int,
        hidden_layers: int = 3,
        hidden_units: int = 256,
        transform: ObsTransform | None = None,
    ):
        super().__init__()
        self.transform = transform if transform is not None else ObsTransform(obs_dim=obs_dim)
        self.reward_dim = int(reward_dim)
        self.num_actions = int(num_actions)
        widths = [self.transform.out_dim + self.reward_dim] + [hidden_units] * hidden_layers
        widths.append(self.num_actions * self.reward_dim)
        self.weights, self.biases = stacked_twin_layers(widths)

    def forward(self, obs: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """Returns both critics' values (2, B, |A|, m) for a batch of (s, p)."""
        x = conditioned_inputs(self.transform, obs, p)
        h = stacked_twin_forward(list(zip(self.weights, self.biases)), x, inplace=False)
        return h.reshape(2, x.shape[0], self.num_actions, self.reward_dim)


def soft_values(logits: torch.Tensor, q: torch.Tensor, alpha: float) -> torch.Tensor:
    """sum_a pi(a) (q(a) - alpha log pi(a)) per objective: logits (B, A), q (B, A, m) -> (B, m)."""
    log_pi = torch.log_softmax(logits, dim=-1)
    return (log_pi.exp().unsqueeze(-1) * (q - alpha * log_pi.unsqueeze(-1))).sum(1)


def logits_jacobian(probs: torch.Tensor, q: torch.Tensor) -> np.ndarray:
    """Eq. 36's J at the logits as an (m, B |A|) float32 C-contiguous array: pi_bj (Q_i(b, j) - sum_a pi_ba Q_i(b, a)).

    ``probs`` (B, A) is pi(. | s_b, p_b), ``q`` (B, A, m) the critics' values; column b |A| + j.
    """
    baseline = (probs.unsqueeze(-1) * q).sum(1, keepdim=True)
    jac = probs.unsqueeze(-1) * (q - baseline)
    return jac.permute(2, 0, 1).reshape(q.shape[2], -1).contiguous().numpy()


class Trainer(OffPolicyTrainer):
    """PCRL-SAC-discrete's loop and update, driven round by round by the run layer (``pcrl.run``)."""

    def __init__(self, config: RunConfig):
        config.validate()
        self.config = config
        self.hp: SACDiscreteConfig = config.algo_config
        self.method = get_method(config.method)
        hp = self.hp
        #: The entropy temperature: capql-style reads the run's entropy_alpha, every other method temperature.
        self.alpha = config.entropy_alpha if self.method.augments_reward else hp.temperature
        self.envs = make_envs(config, hp.num_envs, derive_seed(config.seed, 0, 1))
        action_space = self.envs.single_action_space
        if not hasattr(action_space, "n"):
            raise ValueError(f"env: sac-discrete needs a discrete action space, got {action_space}")
        self.obs_dim = int(np.prod(self.envs.single_observation_space.shape))
        self.num_actions = int(action_space.n)
        self.actor, self.critic = build_networks(config, self.obs_dim, self.num_actions)
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=hp.lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=hp.lr, fused=True)
        # The action index is one float32 column of the replay buffer.
        self._init_replay(1)
        #: Updates the whole run will make (the lambda schedule's length).
        self.planned_updates = max(1, (hp.total_steps - hp.start_steps) // hp.steps_per_update)

    # ---- the protocol ------------------------------------------------------------------

    def model_state(self) -> dict[str, Any]:
        """What model.pt and best.pt hold: the algorithm, the sizes and both networks."""
        return {
            "algo": "sac-discrete",
            "obs_dim": self.obs_dim,
            "num_actions": self.num_actions,
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
        }

    def agent(self) -> Agent:
        """The current agent over the live actor (for evaluation between rounds)."""
        return Agent(self.config, self.actor)

    # ---- the update --------------------------------------------------------------------

    def critic_targets(
        self, rewards: torch.Tensor, next_obs: torch.Tensor, terminated: torch.Tensor, prefs: torch.Tensor
    ) -> torch.Tensor:
        """The critics' targets y (R, m): soft values of s' under the target critics (or the Q-buffer's best)."""
        with torch.no_grad():
            q_next = self.target_critic(next_obs, prefs).amin(0)
            if self.q_buffer is not None and len(self.q_buffer):
                # Per sample and next action: the candidate vector with the largest p^T min_k Q_k.
                candidates = [q_next] + [q.amin(0) for q in self.q_buffer.values(self.critic, next_obs, prefs)]
                q_next = best_by_preference(torch.stack(candidates), prefs)
            v_next = soft_values(self.actor(next_obs, prefs), q_next, self.alpha)
            return rewards + self.hp.gamma * (1.0 - terminated).unsqueeze(-1) * v_next

    def _critic_update(self, obs, actions, target, prefs) -> float:
        # One step on both critics' squared errors (summed over critics and objectives, mean over the rows).
        q = self.critic(obs, prefs)
        index = actions.long().reshape(1, -1, 1, 1).expand(2, -1, 1, q.shape[-1])
        error = q.gather(2, index).squeeze(2) - target
        loss = error.pow(2).sum() / obs.shape[0]
        self.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        adam_step(self.critic_opt)
        return float(loss.detach())

    def _group_values(self, group_prefs: torch.Tensor, gen: torch.Generator) -> np.ndarray:
        # v_g = mean over start states of sum_a pi(a|s0,p_g) min_k Q_k(s0,a,p_g) (eq. 4), (G, m) float64.
        starts = self.starts.sample(self.hp.value_states, gen)
        count, groups = starts.shape[0], group_prefs.shape[0]
        obs, prefs = starts.repeat(groups, 1), group_prefs.repeat_interleave(count, dim=0)
        with torch.no_grad():
            probs = torch.softmax(self.actor(obs, prefs), dim=-1)
            values = (probs.unsqueeze(-1) * self.critic(obs, prefs).amin(0)).sum(1)
        return values.reshape(groups, count, -1).mean(1).double().numpy()

    def _actor_update(self, obs, prefs, group_prefs, row_groups, gen) -> dict[str, Any]:
        # One actor step along the MOO direction of the logits' J, then the target critics' Polyak step.
        cfg, hp = self.config, self.hp
        rows = obs.shape[0]
        logits = self.actor(obs, prefs)
        log_pi = torch.log_softmax(logits, dim=-1)
        probs = log_pi.exp()
        with torch.no_grad():
            q = self.critic(obs, prefs).amin(0)
        J = logits_jacobian(probs.detach(), q)
        num_groups = group_prefs.shape[0]
        V = self._group_values(group_prefs, gen) if self.method.uses_values else np.zeros((num_groups, cfg.reward_dim))
        lam = lam_at_update(cfg, self.total_updates, self.planned_updates)
        d = config_direction(
            cfg, J, row_groups.repeat_interleave(self.num_actions).numpy(), group_prefs.double().numpy(), V, lam
        )
        d = torch.as_tensor(d, dtype=torch.float32).reshape(rows, self.num_actions)
        d = scale_direction(hp.direction_scale, d, J, prefs, row_groups, num_groups)
        # Ascent along d (held fixed) plus alpha times the entropy.
        entropy = -(probs * log_pi).sum(-1).mean()
        loss = -(logits * d).sum() / rows - self.alpha * entropy
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        adam_step(self.actor_opt)
        with torch.no_grad():
            torch._foreach_lerp_(list(self.target_critic.parameters()), list(self.critic.parameters()), hp.tau)
        return {
            "actor_loss": float(loss.detach()),
            "entropy": float(entropy.detach()),
            "direction_norm": float(d.norm()),
            "q_mean": (probs.detach().unsqueeze(-1) * q).sum(1).mean(0).tolist(),
        }

    def update(self, gen: torch.Generator) -> dict[str, Any]:
        """One update from a replay batch: the critics, the actor, the targets, maybe a Q-buffer snapshot."""
        hp = self.hp
        obs, actions, rewards, next_obs, terminated, stored_prefs = self.buffer.sample(hp.batch_size, gen)
        prefs, group_prefs, row_groups = her_preferences(stored_prefs, hp.her, gen)
        if hp.her > 1:
            # HER: the batch's transitions once per preference (K row blocks).
            obs, actions, rewards, next_obs = (t.repeat(hp.her, 1) for t in (obs, actions, rewards, next_obs))
            terminated = terminated.repeat(hp.her)
        target = self.critic_targets(rewards, next_obs, terminated, prefs)
        stats: dict[str, Any] = {"critic_loss": self._critic_update(obs, actions, target, prefs)}
        stats.update(self._actor_update(obs, prefs, group_prefs, row_groups, gen))
        self.total_updates += 1
        if self.q_buffer is not None and self.total_updates % hp.q_buffer_every == 0:
            self.q_buffer.take(self.critic)
        return stats

    # ---- the loop ----------------------------------------------------------------------

    def _explore(self, obs: torch.Tensor, prefs: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
        # The collection actions: uniform before start_steps, then samples of pi(. | s, p).
        if self.total_steps < self.hp.start_steps:
            return torch.randint(self.num_actions, (obs.shape[0],), generator=gen)
        with torch.no_grad():
            probs = torch.softmax(self.actor(obs, prefs), dim=-1)
        return torch.multinomial(probs, 1, generator=gen).squeeze(-1)

    def _stored_actions(self, actions: torch.Tensor) -> torch.Tensor:
        """The action indices as one float32 column."""
        return actions.to(torch.float32).unsqueeze(-1)

    def _steps_per_update(self) -> int:
        """The config's steps_per_update."""
        return self.hp.steps_per_update

    def _record_lam(self) -> float:
        """Lambda at the current update."""
        return lam_at_update(self.config, self.total_updates, self.planned_updates)


def build_networks(config: RunConfig, obs_dim: int, num_actions: int) -> tuple[Actor, DiscreteTwinCritic]:
    """The categorical actor and the twin critics of a run, initialized from the run seed."""
    hp: SACDiscreteConfig = config.algo_config
    torch.manual_seed(config.seed)
    actor = Actor(
        obs_dim, config.reward_dim, num_actions, hp.hidden_layers, hp.hidden_units, obs_transform_for(config, obs_dim)
    )
    critic = DiscreteTwinCritic(
        obs_dim, config.reward_dim, num_actions, hp.hidden_layers, hp.hidden_units, obs_transform_for(config, obs_dim)
    )
    return actor, critic


def load_agent(config: RunConfig, state: dict[str, Any]) -> Agent:
    """The agent of a model file (model.pt, best.pt) or a checkpoint's trainer state (the categorical actor)."""
    hp: SACDiscreteConfig = config.algo_config
    obs_dim, num_actions = int(state["obs_dim"]), int(state["num_actions"])
    actor = Actor(
        obs_dim, config.reward_dim, num_actions, hp.hidden_layers, hp.hidden_units, obs_transform_for(config, obs_dim)
    )
    actor.load_state_dict(state["actor"])
    return Agent(config, actor)


#: The run layer's name for this module's trainer (``pcrl.algos.algo_module("sac-discrete").Trainer``).
SACDiscreteTrainer = Trainer

__all__ = [
    "STATE_VERSION",
    "DiscreteTwinCritic",
    "soft_values",
    "logits_jacobian",
    "scale_to_ls",
    "Trainer",
    "SACDiscreteTrainer",
    "build_networks",
    "load_agent",
]
