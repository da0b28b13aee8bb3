"""PCRL with PPO: one preference-conditioned agent trained with a policy-level MOO update.

This is the paper's Algorithm 2 for PPO (App. E, eq. 27-37), read top to bottom:

1. A *round* samples one preference per parallel env, uniformly from the simplex
   (``preference_sampling="faces"``: on it and its faces, as the test grid), and each env runs
   E episodes with its preference (the native vector env steps all of them with one batched
   forward pass per step).
2. Every ``timesteps_per_update`` steps the rollout becomes a batch: the critic v(s, p)
   gives the multi-objective advantages A = R - v(s, p) (eq. 27), and the policy-level
   gradient is J = A^T, an m x B matrix, one column per transition (eq. 37).
3. The MOO core turns J into one update direction d (B,) with one coefficient vector per
   preference in the batch (``pcrl_core.group_directions``: PreCo, LS, SDMGrad, EPO,
   CAGrad, MGDA). The value estimate v of each preference (for Psi) is the mean discounted
   return of the episodes it has finished in this round (eq. 5), or v(s_0, p) before it has
   finished one.
4. By default (``direction_normalization="group"``, pcrl's choice) each preference's part of d
   is shifted and scaled to zero mean and unit deviation: a per-preference baseline, and equal
   weight for every preference of the batch. ``"none"`` uses the core's d as it is.
5. The actor maximizes the trust-region objective of eq. 33,
   E[clip(pi(a|s,p), pi_old - eps, pi_old + eps) * d / pi_old] (d / pi_old is the
   probability-space direction of eq. 31), plus an entropy bonus; the critic regresses the
   returns (eq. 21). Optionally the first ``critic_warmup_rounds`` rounds train the critic only.

``psi_eta`` > 0 gives PreCo, EPO and CAGrad the similarity gradient of App. F.2 (eq. 38) in
place of eq. 44.

Three options aim at the greedy (mode) evaluation (bench/RESULTS.md, issue 15; defaults off):
``entropy_schedule="linear"`` moves the entropy coefficient from ``entropy_coef`` to
``entropy_coef_end`` (``entropy_coef_at``); ``similarity_value="mode"`` gives the methods that read v
the return of one greedy episode per preference (``Trainer._mode_values``) instead of the sampled
episodes' mean; ``similarity_term="outcome"`` gives PreCo the similarity of each sample's own outcome
(``outcome_preco_direction``).

Three choices of the authors' published code, which differs from the paper's equations, are
options (defaults: pcrl's, as above; ``authors_code`` in the run config switches them on by name):
``similarity_term="authors"`` (PreCo's pull toward p is the unit vector of
clamp(mean over the group of p/|p| - R_t/|R_t|, -0.2, inf), R_t the returns-to-go, and the
min-norm runs over (g_i + lambda g_Psi)/(1 + lambda): ``authors_preco_direction``, composed from
the core's ``gram`` and ``min_norm``), ``entropy_sign=-1`` (entropy_coef penalizes entropy) and
``preference_sampling="sphere-one-per-batch"`` (each round draws one p uniformly on the positive
unit sphere, shared by every env, whose E episodes are spread over the envs: N rounds of one
preference, so every update batch holds one; the networks take p L2-normalized, at evaluation too).

This module is the loop and the update only. The run layer (``pcrl.run``) owns the run directory,
checkpoints, resume, best-agent selection, evaluation and plots, and drives ``Trainer`` through
its protocol: ``num_rounds``, ``run_round(r)``, ``state_dict()`` / ``load_state_dict()``,
``agent()``, ``model_state()``, ``close()``. Settings: ``config`` is the run config
(``pcrl.config.RunConfig``: env, method and its parameters, seed) and ``config.algo_config`` the
``PPOConfig``.

Two baselines reuse the loop: ``capql-style`` (a CAPQL-*style* maximum-entropy LS, not the
original CAPQL: alpha times the policy entropy is added to every objective's reward, so
R + E of eq. 20 enters the advantages and the critic targets of eq. 21) and
``pdmorl-style`` (a PD-MORL-*style* update, not the original PD-MORL: the coefficients are
p + beta * |v| * d cos(p, v)/dv, the LS gradient plus the cosine-similarity gradient with no
conflict avoidance).

Determinism: torch runs single-threaded with deterministic algorithms (set by the run layer);
the action sampler, the minibatch order, the preferences and the env seeds of each round are
derived from (seed, round) (``pcrl.seeding``), so a run resumed from a round-end checkpoint
repeats the uninterrupted run. Training preferences are rounded once to float32 when sampled:
the networks take float32 inputs, and the core then sees exactly the preference the policy is
conditioned on, as float64 without further conversions.

Speed: the minibatch step runs without autograd (``networks.mlp_forward`` / ``mlp_backward`` and
``actor_objective_grad``, gradients equal to autograd's up to rounding) with fused Adam
(``optim.adam_step``), and every round runs with denormal floats flushed to zero
(``optim.flush_denormals``; the caller's setting is restored), so Adam's decaying moments of dead
units cannot slow a long run down (bench/RESULTS.md, issue 20).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

import pcrl_core
from pcrl.agent import Agent, obs_transform_for
from pcrl.algos.baselines import entropy_augmented_rewards
from pcrl.algos.buffers import Batch, RolloutBuffer
from pcrl.algos.fast import sample_categorical
from pcrl.algos.networks import Actor, Critic, mlp_backward, mlp_forward, mlp_layers
from pcrl.algos.optim import adam_step, adam_steps, flush_denormals
from pcrl.config import PPOConfig, RunConfig
from pcrl.preferences import sample_preferences
from pcrl.registry import config_direction, get_method
from pcrl.seeding import derive_seed

#: Trainer state format version (inside the run layer's checkpoint).
STATE_VERSION = 2


def unit_preferences(p: torch.Tensor) -> torch.Tensor:
    """p scaled to unit L2 norm along its last axis (the network input of sphere-one-per-batch)."""
    return p / p.norm(dim=-1, keepdim=True).clamp_min(1e-12)


class SphereActor(Actor):
    """The actor of ``preference_sampling="sphere-one-per-batch"``: it takes p L2-normalized, as its training fed it."""

    def inputs(self, obs: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """The input rows [scaled s, p / |p|] (a simplex test preference becomes its unit vector)."""
        return super().inputs(obs, unit_preferences(p))


class SphereCritic(Critic):
    """The critic of ``preference_sampling="sphere-one-per-batch"``: it takes p L2-normalized."""

    def inputs(self, obs: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """The input rows [scaled s, p / |p|]."""
        return super().inputs(obs, unit_preferences(p))


def network_classes(hp: PPOConfig) -> tuple[type[Actor], type[Critic]]:
    """The actor and critic classes of a config: the sphere ones for sphere-one-per-batch (same parameters)."""
    if hp.preference_sampling == "sphere-one-per-batch":
        return SphereActor, SphereCritic
    return Actor, Critic


def build_networks(config: RunConfig, obs_dim: int, num_actions: int) -> tuple[Actor, Critic]:
    """The actor and the critic of a run, initialized from the run seed."""
    hp: PPOConfig = config.algo_config
    actor_cls, critic_cls = network_classes(hp)
    torch.manual_seed(config.seed)
    actor = actor_cls(
        obs_dim, config.reward_dim, num_actions, hp.hidden_layers, hp.hidden_units, obs_transform_for(config, obs_dim)
    )
    critic = critic_cls(
        obs_dim, config.reward_dim, hp.hidden_layers, hp.hidden_units, obs_transform_for(config, obs_dim)
    )
    return actor, critic


def sphere_preferences(count: int, m: int, seed: int) -> np.ndarray:
    """``count`` preferences (count, m) float64 drawn uniformly on the positive unit sphere, rounded to float32.

    |z| / ||z|| of a standard normal z is uniform on the sphere's positive orthant; the float32
    rounding is what the networks take (as for the simplex preferences).
    """
    z = np.abs(np.random.default_rng(seed).standard_normal((count, m)))
    p = z / np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-300)
    return p.astype(np.float32).astype(np.float64)


def make_envs(config: RunConfig, num_envs: int, seed: int) -> Any:
    """The native vector env of the run's env (its profile's ``make_vec``)."""
    return config.profile.make_vec(config, num_envs, seed)


def final_observations(obs: np.ndarray, infos: dict, ended: np.ndarray) -> np.ndarray:
    """The observation each env's step led to: the final one where the episode ended.

    With SAME_STEP autoreset ``obs`` already holds the reset observation of ended envs; the
    final one is in ``infos["final_obs"]`` (gymnasium 1.x).
    """
    next_obs = np.array(obs, dtype=np.float64, copy=True)
    if ended.any():
        if "final_obs" not in infos:
            raise RuntimeError("vector env: an episode ended but infos has no 'final_obs'")
        final = infos["final_obs"]
        for i in np.flatnonzero(ended):
            next_obs[i] = np.asarray(final[i], dtype=np.float64)
    return next_obs


def lam_at(config: RunConfig, round_index: int, num_rounds: int) -> float:
    """Lambda of PreCo / SDMGrad in a round: linear from lam_start to lam_end (App. D)."""
    if num_rounds <= 1:
        return config.lam_start
    frac = round_index / (num_rounds - 1)
    return config.lam_start + (config.lam_end - config.lam_start) * frac


def entropy_coef_at(hp: PPOConfig, round_index: int, num_rounds: int) -> float:
    """The entropy coefficient of a round: ``entropy_coef``, or for ``entropy_schedule="linear"`` linear from it
    at round 0 to ``entropy_coef_end`` at the fraction ``entropy_decay_end`` of the rounds, and that value after."""
    if hp.entropy_schedule == "constant" or num_rounds <= 1:
        return hp.entropy_coef
    frac = min(1.0, round_index / ((num_rounds - 1) * hp.entropy_decay_end))
    return hp.entropy_coef + (hp.entropy_coef_end - hp.entropy_coef) * frac


def authors_similarity_pull(p: np.ndarray, returns: np.ndarray) -> np.ndarray:
    """The authors' code's pull toward p (m,): the unit vector of clamp(mean_t(p/|p| - R_t/|R_t|), -0.2, inf).

    ``returns`` (T, m) are the samples' discounted returns-to-go R_t; a zero R_t counts as the zero
    direction, and a zero mean gives a zero pull.
    """
    p = np.asarray(p, dtype=np.float64)
    returns = np.asarray(returns, dtype=np.float64)
    norms = np.linalg.norm(returns, axis=1, keepdims=True)
    r_unit = returns / np.where(norms > 0, norms, 1.0)
    gap = np.maximum((p / np.linalg.norm(p) - r_unit).mean(axis=0), -0.2)
    size = float(np.linalg.norm(gap))
    return gap / size if size > 0 else np.zeros_like(gap)


def authors_preco_coefficients(J: np.ndarray, p: np.ndarray, returns: np.ndarray, lam: float) -> np.ndarray:
    """The authors' code's PreCo coefficients c (m,) of one preference group: d = J^T c.

    u = ``authors_similarity_pull(p, returns)``; the min-norm point of the gradients (g_i + lam J^T u)/(1 + lam)
    has weights w = argmin ||J^T (w + lam u)|| over the simplex (the core's ``min_norm`` on G = J J^T),
    so c = (w + lam u) / (1 + lam).
    """
    u = authors_similarity_pull(p, returns)
    w = np.asarray(pcrl_core.min_norm(pcrl_core.gram(J), u, lam).w)
    return (w + lam * u) / (1.0 + lam)


def authors_preco_direction(
    J: np.ndarray, groups: np.ndarray, P: np.ndarray, returns: np.ndarray, lam: float
) -> np.ndarray:
    """The authors' code's PreCo direction d (B,) float64 of a batch: column b of J times its group's coefficients.

    ``J`` (m, B), ``groups`` (B,) in 0..G-1, ``P`` (G, m) the groups' preferences, ``returns`` (B, m) the
    samples' returns-to-go.
    """
    coeffs = np.empty((P.shape[0], J.shape[0]), dtype=np.float64)
    for g in range(P.shape[0]):
        cols = groups == g
        coeffs[g] = authors_preco_coefficients(np.ascontiguousarray(J[:, cols]), P[g], returns[cols], lam)
    return np.einsum("mb,bm->b", J.astype(np.float64), coeffs[groups])


def outcome_preco_direction(
    J: np.ndarray, groups: np.ndarray, P: np.ndarray, V: np.ndarray, returns: np.ndarray, lam: float
) -> np.ndarray:
    """PreCo with the similarity of each sample's own outcome (``similarity_term="outcome"``): d (B,) float64.

    Per group g (preference p, value estimate v): the similarity "gradient" is the per-sample policy-gradient
    weight s_b = |v| (cos(p, R_b) - mean over the group's samples of cos(p, R_b)), R_b the sample's return, so
    it ascends E[cos(p, R)] (the similarity of the outcomes, which only a policy concentrated on outcomes near
    the ray of p scores well) rather than cos(p, E[R]) (which a mixture of outcomes on both sides of the ray
    satisfies); |v| gives it the scale of eq. 44's gradient. Then PreCo's eq. 6-7 in sample space:
    w* = argmin over the simplex of ||J_g^T w + lam s||, d_g = J_g^T w* + lam s. The core's ``min_norm`` solves
    it from G = J_g J_g^T and the u with G u = J_g s (u = pinv(G) J_g s, exact since J_g s lies in G's range).
    """
    d = np.empty(J.shape[1], dtype=np.float64)
    J64 = J.astype(np.float64)
    for g in range(P.shape[0]):
        cols = np.flatnonzero(groups == g)
        Jg = np.ascontiguousarray(J64[:, cols])
        R = returns[cols].astype(np.float64)
        norms = np.linalg.norm(R, axis=1)
        cos = np.divide(R @ P[g], norms * np.linalg.norm(P[g]), out=np.zeros(len(cols)), where=norms > 0)
        s = np.linalg.norm(V[g]) * (cos - cos.mean())
        G = Jg @ Jg.T
        u = np.linalg.pinv(G) @ (Jg @ s)
        w = np.asarray(pcrl_core.min_norm(G, u, lam).w)
        d[cols] = Jg.T @ w + lam * s
    return d


def update_direction(
    config: RunConfig,
    batch: Batch,
    group_prefs: np.ndarray,
    group_values: np.ndarray,
    lam: float,
    sphere: bool = False,
) -> tuple[torch.Tensor, np.ndarray, np.ndarray]:
    """The policy-level update direction d (B,) of a batch, from its J = advantages^T (eq. 37).

    ``batch.J`` (m, B) float32 reaches the core as it is (no copy). Returns ``(d, J, groups)``: d as
    float32 torch, and the J and groups (B,) int64 given to the core, so a caller can check d.
    ``sphere`` (sphere-one-per-batch): the whole batch is one preference group, row 0 of ``group_prefs``
    (a unit vector) and ``group_values``; the core, which takes simplex preferences, gets p / sum(p)
    (the same ray: PreCo's and the other methods' directions do not depend on the scale of p) and an
    LS direction (ls, capql-style) is scaled back by sum(p), so that it is J^T p with the unit p. The
    config's ``similarity_term="authors"`` gives PreCo ``authors_preco_direction`` (from the batch's returns).
    """
    J = batch.J.numpy()
    if sphere:
        groups = np.zeros(J.shape[1], dtype=np.int64)
        scale = float(group_prefs[0].sum())
        P = np.ascontiguousarray(group_prefs[:1] / scale)
        V = np.ascontiguousarray(group_values[:1])
    else:
        # Compact the env indices of the batch to groups 0..G-1, one per preference.
        present, groups = np.unique(batch.env_index.numpy(), return_inverse=True)
        groups = groups.astype(np.int64)
        P = np.ascontiguousarray(group_prefs[present])
        V = np.ascontiguousarray(group_values[present])
    if config.method == "preco" and config.algo_config.similarity_term == "authors":
        d = authors_preco_direction(J, groups, P, batch.returns.numpy(), lam)
        return torch.as_tensor(d, dtype=torch.float32), J, groups
    if config.method == "preco" and config.algo_config.similarity_term == "outcome":
        d = outcome_preco_direction(J, groups, P, V, batch.returns.numpy(), lam)
        return torch.as_tensor(d, dtype=torch.float32), J, groups
    d = config_direction(config, J, groups, P, V, lam)
    if sphere and get_method(config.method).core == "ls":
        # LS is linear in p: J^T p of the unit p.
        d = d * np.asarray(scale, dtype=d.dtype)
    return torch.as_tensor(d, dtype=torch.float32), J, groups


def normalize_direction(d: torch.Tensor, groups: np.ndarray, mode: str) -> torch.Tensor:
    """Shifts and scales d to zero mean and unit deviation, per preference group or per batch.

    The shift acts as a baseline (a constant per preference leaves the expected policy
    gradient unchanged) and the scale gives every preference of the batch the same weight,
    whatever the magnitude of its lambda * grad Psi; the direction within a group is kept.
    ``mode`` is "group", "batch" or "none".
    """
    if mode == "none":
        return d
    if mode == "batch":
        return (d - d.mean()) / (d.std(correction=0) + 1e-8)
    g = torch.as_tensor(groups, dtype=torch.int64)
    count = torch.bincount(g).to(d.dtype)
    mean = torch.zeros_like(count).index_add_(0, g, d) / count
    centred = d - mean[g]
    var = torch.zeros_like(count).index_add_(0, g, centred * centred) / count
    return centred / (var[g].sqrt() + 1e-8)


def actor_objective(
    actor: Actor,
    inputs: torch.Tensor,
    actions: torch.Tensor,
    probs_old: torch.Tensor,
    d: torch.Tensor,
    clip_eps: float,
    entropy_coef: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. 33 with d as the advantage, plus the entropy bonus; returns (objective, entropy).

    ``inputs`` are the actor's input rows ``actor.inputs(obs, prefs)`` (computed once per batch by
    the update). clip(pi, pi_old - eps, pi_old + eps) has zero gradient outside the band, which
    keeps every action probability within eps of where the rollout saw it.
    """
    logits = actor.body(inputs)
    log_probs = torch.log_softmax(logits, dim=-1)
    probs_all = log_probs.exp()
    pi = probs_all.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
    clipped = torch.clamp(pi, probs_old - clip_eps, probs_old + clip_eps)
    surrogate = (clipped / probs_old * d).mean()
    entropy = -(probs_all * log_probs).sum(-1).mean()
    return surrogate + entropy_coef * entropy, entropy


def actor_objective_grad(
    logits: torch.Tensor,
    actions: torch.Tensor,
    probs_old: torch.Tensor,
    d: torch.Tensor,
    clip_eps: float,
    entropy_coef: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``actor_objective`` from the logits (B, A), with its gradient written out; returns (objective, entropy, grad).

    grad is d objective / d logits (B, A), what autograd gives through ``actor_objective`` (the
    tests compare): with w_b = [pi_b inside the clip band] d_b / (pi_old,b B) the surrogate's part
    is w_b pi_b (onehot(a_b) - p_b), and the entropy's -coef / B p_bj (log p_bj + H_b).
    """
    with torch.no_grad():
        batch = logits.shape[0]
        log_probs = torch.log_softmax(logits, dim=-1)
        probs_all = log_probs.exp()
        index = actions.unsqueeze(-1)
        pi = probs_all.gather(-1, index).squeeze(-1)
        low, high = probs_old - clip_eps, probs_old + clip_eps
        clipped = torch.clamp(pi, low, high)
        ratio_d = d / probs_old
        surrogate = (clipped * ratio_d).mean()
        row_entropy = -(probs_all * log_probs).sum(-1)
        entropy = row_entropy.mean()
        # clamp passes the gradient inside the band, bounds included (torch's rule).
        weight = ((pi >= low) & (pi <= high)).to(pi.dtype) * ratio_d * pi / batch
        grad = probs_all * (-weight).unsqueeze(-1)
        grad.scatter_add_(-1, index, weight.unsqueeze(-1))
        grad -= (entropy_coef / batch) * probs_all * (log_probs + row_entropy.unsqueeze(-1))
    return surrogate + entropy_coef * entropy, entropy, grad


class Trainer:
    """PCRL-PPO's loop and update, driven round by round by the run layer (``pcrl.run``)."""

    def __init__(self, config: RunConfig):
        config.validate()
        self.config = config
        self.hp: PPOConfig = config.algo_config
        self.method = get_method(config.method)
        hp = self.hp
        self.envs = make_envs(config, hp.num_envs, derive_seed(config.seed, 0, 1))
        obs_space = self.envs.single_observation_space
        self.obs_dim = int(np.prod(obs_space.shape))
        self.num_actions = int(self.envs.single_action_space.n)
        self.actor, self.critic = build_networks(config, self.obs_dim, self.num_actions)
        # Fused Adam: one kernel per parameter for the whole step, not torch's per-parameter op loop.
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=hp.lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=hp.lr, fused=True)
        #: Rounds of the whole run: each of the num_envs envs runs E episodes with its own p (simplex), or
        #: the envs share one p and its E episodes (sphere-one-per-batch: one round per preference).
        self.sphere = hp.preference_sampling == "sphere-one-per-batch"
        if self.sphere:
            self.num_rounds = hp.num_preference_samples
            self.episodes_per_env = math.ceil(hp.episodes_per_preference / hp.num_envs)
        else:
            self.num_rounds = math.ceil(hp.num_preference_samples / hp.num_envs)
            self.episodes_per_env = hp.episodes_per_preference
        self.steps_per_update = max(1, hp.timesteps_per_update // hp.num_envs)
        self.buffer = RolloutBuffer(self.steps_per_update, hp.num_envs, self.obs_dim, config.reward_dim)
        self.total_steps = 0
        self.total_updates = 0
        #: The entropy coefficient of the round being run (``entropy_coef_at``).
        self.entropy_coef = hp.entropy_coef
        #: similarity_value="mode": envs that replay each round's start states under the policy's mode.
        self.mode_envs = None
        if hp.similarity_value == "mode" and self.method.uses_values:
            self.mode_envs = make_envs(config, hp.num_envs, derive_seed(config.seed, 0, 1))

    # ---- the protocol ------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """The networks, the optimizers and the counters (tensors and plain data only)."""
        return {
            "version": STATE_VERSION,
            **self.model_state(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "total_steps": self.total_steps,
            "total_updates": self.total_updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores a state written by state_dict()."""
        if state.get("version") != STATE_VERSION:
            raise ValueError(f"trainer state: expected version {STATE_VERSION}, got {state.get('version')!r}")
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.total_steps = int(state["total_steps"])
        self.total_updates = int(state["total_updates"])

    def model_state(self) -> dict[str, Any]:
        """What model.pt and best.pt hold: the algorithm, the sizes and both networks."""
        return {
            "algo": "ppo",
            "obs_dim": self.obs_dim,
            "num_actions": self.num_actions,
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
        }

    def agent(self) -> Agent:
        """The current agent over the live networks (for evaluation between rounds)."""
        return Agent(self.config, self.actor)

    def close(self) -> None:
        """Closes the envs."""
        self.envs.close()
        if self.mode_envs is not None:
            self.mode_envs.close()

    # ---- the loop ----------------------------------------------------------------------

    def _group_values(
        self, prefs: torch.Tensor, start_obs: torch.Tensor, return_sum: torch.Tensor, episodes_done: torch.Tensor
    ) -> np.ndarray:
        """v of each env's preference: mean finished-episode return, else v(s_0, p).

        With sphere-one-per-batch the envs share p: every row is the mean over all envs' finished
        episodes, else the mean of v(s_0, p) over the envs.
        """
        with torch.no_grad():
            # The critic's forward written out (the same values, no module calls).
            critic_v = mlp_forward(mlp_layers(self.critic.body), self.critic.inputs(start_obs, prefs))[0]
        if self.sphere:
            count = int(episodes_done.sum())
            shared = return_sum.sum(0) / count if count > 0 else critic_v.mean(0)
            return shared.expand_as(critic_v).numpy().astype(np.float64)
        done = episodes_done > 0
        values = torch.where(done.unsqueeze(-1), return_sum / episodes_done.clamp(min=1).unsqueeze(-1), critic_v)
        return values.numpy().astype(np.float64)

    def _mode_values(self, prefs: torch.Tensor, reset_seed: int) -> np.ndarray:
        """v of each env's preference under the policy's mode: the discounted return (gamma) of one episode of argmax
        actions from the start state the round's own reset gives (``reset_seed``); (n, m) float64.

        With sphere-one-per-batch every row is the mean over the envs (they share p).
        """
        hp = self.hp
        n, m = hp.num_envs, self.config.reward_dim
        obs_np, _ = self.mode_envs.reset(seed=reset_seed)
        layers = mlp_layers(self.actor.body)
        running = np.ones(n, dtype=bool)
        values = np.zeros((n, m), dtype=np.float64)
        discount = np.ones(n, dtype=np.float64)
        while running.any():
            with torch.no_grad():
                obs = torch.as_tensor(np.asarray(obs_np), dtype=torch.float32)
                logits, _ = mlp_forward(layers, self.actor.inputs(obs, prefs))
            obs_np, rewards, term, trunc, _ = self.mode_envs.step(logits.argmax(-1).numpy())
            # Only each env's first episode counts; an env that has ended keeps stepping its next one unread.
            values[running] += discount[running, None] * np.asarray(rewards, dtype=np.float64)[running]
            discount *= hp.gamma
            running &= ~(np.asarray(term, dtype=bool) | np.asarray(trunc, dtype=bool))
        if self.sphere:
            values[:] = values.mean(0)
        return values

    def _update(
        self, prefs_np: np.ndarray, values: np.ndarray, lam: float, gen: torch.Generator, train_actor: bool = True
    ) -> dict[str, float]:
        """One PPO update from the buffer: direction from the core, then the epochs."""
        cfg, hp = self.config, self.hp
        batch = self.buffer.batch(self.critic, hp.gamma, hp.gae_lambda)
        self.buffer.clear()
        size = batch.obs.shape[0]
        if size == 0:
            return {}
        sphere = hp.preference_sampling == "sphere-one-per-batch"
        d, _, groups = update_direction(cfg, batch, prefs_np, values, lam, sphere=sphere)
        d = normalize_direction(d, groups, hp.direction_normalization)
        minibatch = min(hp.minibatch_size, size)
        # The networks' input rows, once per batch (the observation transform is parameter-free).
        actor_x = self.actor.inputs(batch.obs, batch.prefs)
        critic_x = self.critic.inputs(batch.obs, batch.prefs)
        columns = (actor_x, critic_x, batch.actions, batch.probs_old, d, batch.returns)
        actor_params = list(self.actor.parameters())
        critic_params = list(self.critic.parameters())
        actor_layers, critic_layers = mlp_layers(self.actor.body), mlp_layers(self.critic.body)
        # entropy_sign -1 (the authors' code) turns the bonus into a penalty.
        entropy_coef = hp.entropy_sign * self.entropy_coef
        stats = {"actor_objective": 0.0, "critic_loss": 0.0, "entropy": 0.0}
        count = 0
        for _ in range(hp.update_epochs):
            order = torch.randperm(size, generator=gen)
            # One gather per column and epoch; each minibatch is then a slice (a view).
            shuffled = [column[order] for column in columns]
            for start in range(0, size, minibatch):
                x_a, x_c, actions, probs_old, d_mb, returns = (c[start : start + minibatch] for c in shuffled)
                # Forward and backward written out (no autograd graph); the gradients are autograd's.
                logits, actor_in = mlp_forward(actor_layers, x_a, keep=train_actor)
                objective, entropy, grad_logits = actor_objective_grad(
                    logits, actions, probs_old, d_mb, hp.clip_eps, entropy_coef
                )
                values, critic_in = mlp_forward(critic_layers, x_c, keep=True)
                error = values - returns
                critic_loss = hp.value_coef * (error * error).sum(-1).mean()
                mlp_backward(critic_layers, critic_in, error.mul_(2.0 * hp.value_coef / error.shape[0]))
                if train_actor:
                    mlp_backward(actor_layers, actor_in, grad_logits.neg_())
                if hp.max_grad_norm > 0:
                    if train_actor:
                        torch.nn.utils.clip_grad_norm_(actor_params, hp.max_grad_norm)
                    torch.nn.utils.clip_grad_norm_(critic_params, hp.max_grad_norm)
                # Both networks' Adam steps in one fused kernel call (the same bits as two steps).
                if train_actor:
                    adam_steps(self.actor_opt, self.critic_opt)
                else:
                    adam_step(self.critic_opt)
                stats["actor_objective"] += float(objective)
                stats["critic_loss"] += float(critic_loss)
                stats["entropy"] += float(entropy)
                count += 1
        self.total_updates += 1
        stats = {k: v / count for k, v in stats.items()}
        stats["direction_norm"] = float(d.norm())
        return stats

    def run_round(self, r: int) -> dict[str, Any]:
        """Round r: one preference per env, E episodes each, updates every few steps; returns its record.

        The round runs with denormal floats flushed to zero (``pcrl.algos.optim.flush_denormals``),
        the caller's setting restored after it, and without autograd (every pass is written out).
        """
        # No autograd graph anywhere in a round: every pass is written out.
        with flush_denormals(), torch.no_grad():
            return self._run_round(r)

    def _run_round(self, r: int) -> dict[str, Any]:
        # The round itself (run_round's body).
        cfg, hp = self.config, self.hp
        self.actor.train()
        n, m = hp.num_envs, cfg.reward_dim
        gen = torch.Generator().manual_seed(derive_seed(cfg.seed, r, 3))
        if self.sphere:
            # One preference for every env, uniform on the positive unit sphere (float32-rounded).
            prefs_np = np.repeat(sphere_preferences(1, m, derive_seed(cfg.seed, r, 4)), n, axis=0)
        else:
            # Preferences uniform on the simplex (or on it and its faces), rounded once to float32 (what the
            # networks take).
            faces = hp.preference_sampling == "faces"
            sampled = sample_preferences(m, n, derive_seed(cfg.seed, r, 4), cfg.eval_resolution, faces=faces)
            prefs_np = sampled.astype(np.float32).astype(np.float64)
        prefs = torch.as_tensor(prefs_np, dtype=torch.float32)
        mode_values = None
        if self.mode_envs is not None:
            # similarity_value="mode": v of each preference is its greedy episode's return, read once per round.
            mode_values = self._mode_values(prefs, derive_seed(cfg.seed, r, 2))
        obs_np, _ = self.envs.reset(seed=derive_seed(cfg.seed, r, 2))
        obs = torch.as_tensor(obs_np, dtype=torch.float32)
        start_obs = obs.clone()
        lam = lam_at(cfg, r, self.num_rounds)
        self.entropy_coef = entropy_coef_at(hp, r, self.num_rounds)
        # Episode bookkeeping in numpy (float32, the same element-wise ops as torch: the same bits, less overhead).
        episodes_done = np.zeros(n, dtype=np.int64)
        return_sum = np.zeros((n, m), dtype=np.float32)
        disc_return = np.zeros((n, m), dtype=np.float32)
        discount = np.ones(n, dtype=np.float32)
        gamma = np.float32(hp.gamma)
        stats_sum: dict[str, float] = {}
        updates = 0
        augment = self.method.augments_reward
        actor_layers = mlp_layers(self.actor.body)
        # The actor's input rows, rewritten in place each step: the observation columns from the transform
        # (numpy), the preference columns as actor.inputs made them once for the round.
        transform, width = self.actor.transform, self.actor.transform.out_dim
        x_np = self.actor.inputs(obs, prefs).numpy().copy()
        actor_x = torch.from_numpy(x_np)
        valid_np = episodes_done < self.episodes_per_env
        while valid_np.any():
            # One batched forward pass chooses every env's action (the round runs without autograd).
            logits, _ = mlp_forward(actor_layers, actor_x)
            probs_all = torch.softmax(logits, dim=-1)
            actions = sample_categorical(probs_all, gen)
            probs = probs_all.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
            next_obs_np, rewards_np, term_np, trunc_np, infos = self.envs.step(actions.numpy())
            term_np = np.asarray(term_np, dtype=bool)
            ended_np = term_np | np.asarray(trunc_np, dtype=bool)
            rewards = torch.as_tensor(np.asarray(rewards_np, dtype=np.float32))
            final_obs = torch.as_tensor(final_observations(next_obs_np, infos, ended_np), dtype=torch.float32)
            # capql-style, eq. 20: alpha * H(pi(.|s, p)) joins every objective's reward.
            train_rewards = entropy_augmented_rewards(rewards, probs_all, cfg.entropy_alpha) if augment else rewards
            self.buffer.add(obs, prefs, actions, probs, train_rewards, final_obs, term_np, ended_np, valid_np)
            self.total_steps += int(valid_np.sum())
            # Discounted returns estimate v^{pi_p} (eq. 5).
            disc_return += discount[:, None] * train_rewards.numpy()
            discount *= gamma
            obs = torch.as_tensor(next_obs_np, dtype=torch.float32)
            x_np[:, :width] = transform.numpy_rows(next_obs_np)
            if ended_np.any():
                finished = ended_np & valid_np
                return_sum[finished] += disc_return[finished]
                episodes_done[finished] += 1
                disc_return[ended_np] = 0.0
                discount[ended_np] = 1.0
                index = torch.as_tensor(np.flatnonzero(ended_np))
                start_obs[index] = obs[index]
                valid_np = episodes_done < self.episodes_per_env
            round_over = not valid_np.any()
            if self.buffer.size == self.steps_per_update or round_over:
                if mode_values is not None:
                    values = mode_values
                else:
                    values = self._group_values(
                        prefs, start_obs, torch.as_tensor(return_sum), torch.as_tensor(episodes_done)
                    )
                stats = self._update(prefs_np, values, lam, gen, train_actor=r >= hp.critic_warmup_rounds)
                for key, value in stats.items():
                    stats_sum[key] = stats_sum.get(key, 0.0) + value
                updates += 1
        done = torch.as_tensor(episodes_done)
        mean_return = (torch.as_tensor(return_sum) / done.unsqueeze(-1)).mean(0)
        record: dict[str, Any] = {
            "round": r,
            "steps": self.total_steps,
            "updates": self.total_updates,
            "lam": lam,
            "train/mean_discounted_return": [float(x) for x in mean_return],
            "train/episodes": int(done.sum()),
        }
        record.update({f"train/{k}": v / max(updates, 1) for k, v in stats_sum.items()})
        if hp.entropy_schedule != "constant":
            record["entropy_coef"] = self.entropy_coef
        return record


def load_agent(config: RunConfig, state: dict[str, Any]) -> Agent:
    """The agent of a model file (model.pt, best.pt) or a checkpoint's trainer state."""
    hp: PPOConfig = config.algo_config
    obs_dim = int(state["obs_dim"])
    num_actions = int(state["num_actions"])
    actor_cls, critic_cls = network_classes(hp)
    actor = actor_cls(
        obs_dim, config.reward_dim, num_actions, hp.hidden_layers, hp.hidden_units, obs_transform_for(config, obs_dim)
    )
    actor.load_state_dict(state["actor"])
    critic = critic_cls(
        obs_dim, config.reward_dim, hp.hidden_layers, hp.hidden_units, obs_transform_for(config, obs_dim)
    )
    critic.load_state_dict(state["critic"])
    return Agent(config, actor, critic)


#: The run layer's name for this module's trainer (``pcrl.algos.algo_module("ppo").Trainer``).
PPOTrainer = Trainer

__all__ = [
    "STATE_VERSION",
    "build_networks",
    "make_envs",
    "final_observations",
    "lam_at",
    "unit_preferences",
    "SphereActor",
    "SphereCritic",
    "network_classes",
    "sphere_preferences",
    "authors_similarity_pull",
    "authors_preco_coefficients",
    "authors_preco_direction",
    "update_direction",
    "normalize_direction",
    "actor_objective",
    "actor_objective_grad",
    "Trainer",
    "PPOTrainer",
    "load_agent",
]
