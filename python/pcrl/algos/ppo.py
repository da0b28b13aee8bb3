"""PCRL with PPO: one preference-conditioned agent trained with a policy-level MOO update.

This is the paper's Algorithm 2 for PPO (App. E, eq. 27-37), read top to bottom:

1. A *round* samples one preference per parallel env, uniformly from the simplex, and each
   env runs E episodes with its preference (the native vector env steps all of them with
   one batched forward pass per step).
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

With ``select_every`` > 0 the agent is evaluated on the test grid (the run's own protocol)
every that many rounds and at the end, and the best one by ``select_metric`` (HV or CS) is
kept as best.pt with its round and metrics in best.json and its values in best-eval.json /
best-eval.csv: the paper tests "the best-performing
agent" of each run (App. D). ``psi_eta`` > 0 gives PreCo, EPO and CAGrad the similarity
gradient of App. F.2 (eq. 38) in place of eq. 44.

Two baselines reuse the loop: ``capql-style`` (a CAPQL-*style* maximum-entropy LS, not the
original CAPQL: alpha times the policy entropy is added to every objective's reward, so
R + E of eq. 20 enters the advantages and the critic targets of eq. 21) and
``pdmorl-style`` (a PD-MORL-*style* update, not the original PD-MORL: the coefficients are
p + beta * |v| * d cos(p, v)/dv, the LS gradient plus the cosine-similarity gradient with no
conflict avoidance).

Determinism: torch runs single-threaded with deterministic algorithms; the action sampler,
the minibatch order, the preferences and the env seeds of each round are derived from
(seed, round), so a run resumed from a round-end checkpoint repeats the uninterrupted run.
"""

from __future__ import annotations

import math
import os
import random
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

import pcrl_core
from pcrl import io as pio
from pcrl.algos.baselines import entropy_augmented_rewards, pdmorl_style_direction
from pcrl.algos.buffers import Batch, RolloutBuffer
from pcrl.algos.networks import Actor, Critic, ObsTransform
from pcrl.config import TrainConfig

#: Update methods that the MOO core's group_directions computes directly.
CORE_METHODS = ("preco", "ls", "sdmgrad", "epo", "cagrad", "mgda")

#: Checkpoint format version.
CHECKPOINT_VERSION = 1


def derive_seed(seed: int, *keys: int) -> int:
    """A 31-bit seed derived from the run seed and integer keys (round index, stream id)."""
    state = np.random.SeedSequence([int(seed), *[int(k) for k in keys]]).generate_state(1)
    return int(state[0] & 0x7FFFFFFF)


def obs_transform_for(config: TrainConfig, obs_dim: int) -> ObsTransform:
    """The observation transform of a run (see ObsTransform and TrainConfig.obs_features)."""
    kind = config.obs_features
    if kind == "auto":
        kind = "fruit-tree-path" if config.env == "fruit-tree" else "identity"
    return ObsTransform(kind, depth=config.depth, obs_dim=obs_dim)


def build_networks(config: TrainConfig, obs_dim: int, num_actions: int) -> tuple[Actor, Critic]:
    """The actor and the critic of a run, initialized from the run seed."""
    torch.manual_seed(config.seed)
    actor = Actor(obs_dim, config.reward_dim, num_actions, config.hidden_layers, config.hidden_units,
                  obs_transform_for(config, obs_dim))
    critic = Critic(obs_dim, config.reward_dim, config.hidden_layers, config.hidden_units,
                    obs_transform_for(config, obs_dim))
    return actor, critic


def make_envs(config: TrainConfig, num_envs: int, seed: int) -> Any:
    """The native vector env of the run's env (``pcrl.envs.make_vec``)."""
    import pcrl.envs

    return pcrl.envs.make_vec(config.env_id, num_envs, seed=seed, threads=config.env_threads,
                              **config.env_options())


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


def lam_at(config: TrainConfig, round_index: int, num_rounds: int) -> float:
    """Lambda of PreCo / SDMGrad in a round: linear from lam_start to lam_end (App. D)."""
    if num_rounds <= 1:
        return config.lam_start
    frac = round_index / (num_rounds - 1)
    return config.lam_start + (config.lam_end - config.lam_start) * frac


def update_direction(config: TrainConfig, batch: Batch, group_prefs: np.ndarray, group_values: np.ndarray,
                     lam: float) -> tuple[torch.Tensor, np.ndarray, np.ndarray]:
    """The policy-level update direction d (B,) of a batch, from its J = advantages^T.

    Returns ``(d, J, groups)``: d as float32 torch, and the J (m, B) float64 and groups (B,)
    int64 given to the core, so a caller can check d against the core.
    """
    # J (m, B): row i holds every transition's advantage of objective i (eq. 37).
    J = np.ascontiguousarray(batch.advantages.numpy().astype(np.float64).T)
    # Compact the env indices of the batch to groups 0..G-1, one per preference.
    present, groups = np.unique(batch.env_index.numpy(), return_inverse=True)
    groups = groups.astype(np.int64)
    P = np.ascontiguousarray(group_prefs[present], dtype=np.float64)
    V = np.ascontiguousarray(group_values[present], dtype=np.float64)
    method = config.method
    if method == "capql-style":
        method = "ls"
    if method in CORE_METHODS:
        d, _ = pcrl_core.group_directions(method, J, groups, P, V, lam=lam, eps=config.epo_eps,
                                          c=config.cagrad_c, eta=config.psi_eta)
        return torch.as_tensor(np.asarray(d), dtype=torch.float32), J, groups
    # pdmorl-style: LS coefficients plus the cosine-similarity gradient, no conflict avoidance.
    d = pdmorl_style_direction(J, groups, P, V, config.cos_weight)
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


def actor_objective(actor: Actor, obs: torch.Tensor, prefs: torch.Tensor, actions: torch.Tensor,
                    probs_old: torch.Tensor, d: torch.Tensor, clip_eps: float, entropy_coef: float
                    ) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. 33 with d as the advantage, plus the entropy bonus; returns (objective, entropy).

    clip(pi, pi_old - eps, pi_old + eps) has zero gradient outside the band, which keeps
    every action probability within eps of where the rollout saw it.
    """
    logits = actor(obs, prefs)
    log_probs = torch.log_softmax(logits, dim=-1)
    probs_all = log_probs.exp()
    pi = probs_all.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
    clipped = torch.clamp(pi, probs_old - clip_eps, probs_old + clip_eps)
    surrogate = (clipped / probs_old * d).mean()
    entropy = -(probs_all * log_probs).sum(-1).mean()
    return surrogate + entropy_coef * entropy, entropy


class PPOTrainer:
    """Trains one PCRL-PPO run into ``run_dir`` (config.json, metrics.jsonl, checkpoint.pt, ...)."""

    def __init__(self, config: TrainConfig, run_dir: str | os.PathLike):
        config.validate()
        self.config = config
        self.run_dir = Path(run_dir)
        torch.set_num_threads(config.torch_threads)
        torch.use_deterministic_algorithms(True)
        self.envs = make_envs(config, config.num_envs, derive_seed(config.seed, 0, 1))
        obs_space = self.envs.single_observation_space
        self.obs_dim = int(np.prod(obs_space.shape))
        self.num_actions = int(self.envs.single_action_space.n)
        self.actor, self.critic = build_networks(config, self.obs_dim, self.num_actions)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.lr)
        self.num_rounds = math.ceil(config.num_preference_samples / config.num_envs)
        self.steps_per_update = max(1, config.timesteps_per_update // config.num_envs)
        self.buffer = RolloutBuffer(self.steps_per_update, config.num_envs, self.obs_dim, config.reward_dim)
        self.next_round = 0
        self.total_steps = 0
        self.total_updates = 0
        self.metrics_offset: int | None = None
        #: The best agent so far when ``select_every`` > 0: round, steps, score and metrics.
        self.best: dict[str, Any] | None = None

    # ---- checkpoints -------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue the run from the current round boundary."""
        return {
            "version": CHECKPOINT_VERSION,
            "config": self.config.to_dict(),
            "obs_dim": self.obs_dim,
            "num_actions": self.num_actions,
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "next_round": self.next_round,
            "total_steps": self.total_steps,
            "total_updates": self.total_updates,
            "metrics_offset": self.metrics_offset,
            "best": self.best,
            # Each round re-derives its generators and env seeds from (seed, round); the
            # global states are kept too so that code outside the loop resumes identically.
            "rng": {
                "torch": torch.get_rng_state(),
                "numpy": np.random.get_state(),
                "python": random.getstate(),
                "next_round_env_seed": derive_seed(self.config.seed, self.next_round, 2),
            },
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores a checkpoint written by state_dict()."""
        if state.get("version") != CHECKPOINT_VERSION:
            raise ValueError(f"checkpoint: expected version {CHECKPOINT_VERSION}, got {state.get('version')!r}")
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.next_round = int(state["next_round"])
        self.total_steps = int(state["total_steps"])
        self.total_updates = int(state["total_updates"])
        self.metrics_offset = state["metrics_offset"]
        self.best = state.get("best")
        torch.set_rng_state(state["rng"]["torch"])
        np.random.set_state(state["rng"]["numpy"])
        random.setstate(state["rng"]["python"])

    def save_checkpoint(self) -> None:
        """Writes checkpoint.pt atomically."""
        pio.atomic_torch_save(self.run_dir / pio.CHECKPOINT_FILE, self.state_dict())

    def resume(self) -> None:
        """Loads the run's last checkpoint, if there is one."""
        path = self.run_dir / pio.CHECKPOINT_FILE
        if path.exists():
            self.load_state_dict(torch.load(path, weights_only=False))

    # ---- best-agent selection ---------------------------------------------------------

    def _model_state(self) -> dict[str, Any]:
        """What model.pt and best.pt hold: the config and both networks."""
        return {
            "config": self.config.to_dict(),
            "obs_dim": self.obs_dim,
            "num_actions": self.num_actions,
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
        }

    def _select(self, log: Any) -> None:
        """Evaluates the current agent on the test grid; keeps it as best.pt if it beats the best so far.

        The paper tests each run's best-performing agent (App. D); this is that selection, on
        the run's own evaluation protocol and test grid, so the best agent's score is a
        selected maximum, not an independent estimate. Ties keep the earlier agent. The
        evaluation draws from its own seeded generators, so training continues exactly as
        it would without it.
        """
        from pcrl.agent import Agent
        from pcrl.config import SELECT_METRICS
        from pcrl.evaluate import evaluate_agent, write_eval

        cfg = self.config
        result = evaluate_agent(Agent(cfg, self.actor), cfg)
        self.actor.train()
        score = float(result.metrics[SELECT_METRICS[cfg.select_metric]])
        improved = self.best is None or score > self.best["score"]
        record: dict[str, Any] = {"select/round": self.next_round - 1, "select/steps": self.total_steps,
                                  "select/score": score, "select/improved": improved}
        record.update({"select/" + k.split("/", 1)[1]: v for k, v in result.metrics.items()})
        log.write(record, step=self.total_steps)
        if improved:
            self.best = {"round": self.next_round - 1, "steps": self.total_steps, "updates": self.total_updates,
                         "metric": cfg.select_metric, "score": score, "metrics": dict(result.metrics)}
            pio.atomic_torch_save(self.run_dir / pio.BEST_MODEL_FILE, self._model_state())
            pio.atomic_write_json(self.run_dir / pio.BEST_JSON, self.best)
            # The kept agent's values on the grid, as `pcrl eval --agent best` would write them.
            write_eval(self.run_dir, result, "best-eval")

    # ---- the loop ----------------------------------------------------------------------

    def _group_values(self, prefs: torch.Tensor, start_obs: torch.Tensor, return_sum: torch.Tensor,
                      episodes_done: torch.Tensor) -> np.ndarray:
        """v of each env's preference: mean finished-episode return, else v(s_0, p)."""
        with torch.no_grad():
            critic_v = self.critic(start_obs, prefs)
        done = episodes_done > 0
        values = torch.where(done.unsqueeze(-1), return_sum / episodes_done.clamp(min=1).unsqueeze(-1), critic_v)
        return values.numpy().astype(np.float64)

    def _update(self, prefs: torch.Tensor, values: np.ndarray, lam: float, gen: torch.Generator,
                train_actor: bool = True) -> dict[str, float]:
        """One PPO update from the buffer: direction from the core, then the epochs."""
        cfg = self.config
        batch = self.buffer.batch(self.critic, cfg.gamma, cfg.gae_lambda)
        self.buffer.clear()
        size = batch.obs.shape[0]
        if size == 0:
            return {}
        d, _, groups = update_direction(cfg, batch, prefs.numpy().astype(np.float64), values, lam)
        d = normalize_direction(d, groups, cfg.direction_normalization)
        minibatch = min(cfg.minibatch_size, size)
        stats = {"actor_objective": 0.0, "critic_loss": 0.0, "entropy": 0.0}
        count = 0
        for _ in range(cfg.update_epochs):
            order = torch.randperm(size, generator=gen)
            for start in range(0, size, minibatch):
                idx = order[start:start + minibatch]
                objective, entropy = actor_objective(self.actor, batch.obs[idx], batch.prefs[idx],
                                                     batch.actions[idx], batch.probs_old[idx], d[idx],
                                                     cfg.clip_eps, cfg.entropy_coef)
                if train_actor:
                    self.actor_opt.zero_grad(set_to_none=True)
                    (-objective).backward()
                    if cfg.max_grad_norm > 0:
                        torch.nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.max_grad_norm)
                    self.actor_opt.step()
                critic_loss = cfg.value_coef * ((self.critic(batch.obs[idx], batch.prefs[idx])
                                                 - batch.returns[idx]) ** 2).sum(-1).mean()
                self.critic_opt.zero_grad(set_to_none=True)
                critic_loss.backward()
                if cfg.max_grad_norm > 0:
                    torch.nn.utils.clip_grad_norm_(self.critic.parameters(), cfg.max_grad_norm)
                self.critic_opt.step()
                stats["actor_objective"] += float(objective.detach())
                stats["critic_loss"] += float(critic_loss.detach())
                stats["entropy"] += float(entropy.detach())
                count += 1
        self.total_updates += 1
        stats = {k: v / count for k, v in stats.items()}
        stats["direction_norm"] = float(d.norm())
        return stats

    def _run_round(self, r: int) -> dict[str, Any]:
        """Round r: one preference per env, E episodes each, updates every few steps."""
        cfg = self.config
        n, m = cfg.num_envs, cfg.reward_dim
        gen = torch.Generator().manual_seed(derive_seed(cfg.seed, r, 3))
        prefs_np = np.asarray(pcrl_core.sample_preferences(n, m, derive_seed(cfg.seed, r, 4)), dtype=np.float64)
        prefs = torch.as_tensor(prefs_np, dtype=torch.float32)
        obs_np, _ = self.envs.reset(seed=derive_seed(cfg.seed, r, 2))
        obs = torch.as_tensor(np.asarray(obs_np, dtype=np.float64), dtype=torch.float32)
        start_obs = obs.clone()
        lam = lam_at(cfg, r, self.num_rounds)
        episodes_done = torch.zeros(n, dtype=torch.int64)
        return_sum = torch.zeros(n, m)
        disc_return = torch.zeros(n, m)
        discount = torch.ones(n)
        undisc_sum = torch.zeros(n, m)
        stats_sum: dict[str, float] = {}
        updates = 0
        while bool((episodes_done < cfg.episodes_per_preference).any()):
            valid = episodes_done < cfg.episodes_per_preference
            # One batched forward pass chooses every env's action.
            with torch.no_grad():
                logits = self.actor(obs, prefs)
                probs_all = torch.softmax(logits, dim=-1)
                actions = torch.multinomial(probs_all, 1, generator=gen).squeeze(-1)
                probs = probs_all.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
            next_obs_np, rewards_np, term_np, trunc_np, infos = self.envs.step(actions.numpy())
            term_np = np.asarray(term_np, dtype=bool)
            ended_np = term_np | np.asarray(trunc_np, dtype=bool)
            rewards = torch.as_tensor(np.asarray(rewards_np, dtype=np.float32))
            final_obs = torch.as_tensor(final_observations(next_obs_np, infos, ended_np), dtype=torch.float32)
            if cfg.method == "capql-style":
                # Eq. 20: alpha * H(pi(.|s, p)) joins every objective's reward.
                train_rewards = entropy_augmented_rewards(rewards, probs_all, cfg.entropy_alpha)
            else:
                train_rewards = rewards
            terminated = torch.as_tensor(term_np)
            ended = torch.as_tensor(ended_np)
            self.buffer.add(obs, prefs, actions, probs, train_rewards, final_obs, terminated, ended, valid)
            self.total_steps += int(valid.sum())
            # Episode bookkeeping: discounted returns estimate v^{pi_p} (eq. 5).
            disc_return += discount.unsqueeze(-1) * train_rewards
            undisc_sum += rewards
            discount *= cfg.gamma
            finished = ended & valid
            return_sum[finished] += disc_return[finished]
            episodes_done[finished] += 1
            disc_return[ended] = 0.0
            discount[ended] = 1.0
            obs = torch.as_tensor(np.asarray(next_obs_np, dtype=np.float64), dtype=torch.float32)
            start_obs[ended] = obs[ended]
            round_over = not bool((episodes_done < cfg.episodes_per_preference).any())
            if self.buffer.size == self.steps_per_update or round_over:
                values = self._group_values(prefs, start_obs, return_sum, episodes_done)
                stats = self._update(prefs, values, lam, gen, train_actor=r >= cfg.critic_warmup_rounds)
                for key, value in stats.items():
                    stats_sum[key] = stats_sum.get(key, 0.0) + value
                updates += 1
        mean_return = (return_sum / episodes_done.unsqueeze(-1)).mean(0)
        record: dict[str, Any] = {
            "round": r,
            "steps": self.total_steps,
            "updates": self.total_updates,
            "lam": lam,
            "train/mean_discounted_return": [float(x) for x in mean_return],
            "train/episodes": int(episodes_done.sum()),
        }
        record.update({f"train/{k}": v / max(updates, 1) for k, v in stats_sum.items()})
        return record

    def train(self, *, progress: bool | None = None) -> None:
        """Runs (or continues) the rounds, checkpointing at round ends; writes model.pt at the end."""
        cfg = self.config
        self.run_dir.mkdir(parents=True, exist_ok=True)
        pio.atomic_write_text(self.run_dir / pio.CONFIG_FILE, cfg.to_json() + "\n")
        log = pio.MetricsLog(self.run_dir, offset=self.metrics_offset, tensorboard=cfg.tensorboard)
        show = cfg.progress if progress is None else progress
        bar = None
        if show:
            from tqdm import tqdm

            bar = tqdm(total=self.num_rounds, initial=self.next_round, desc=f"train {cfg.default_run_name()}",
                       unit="round", dynamic_ncols=True)
        try:
            start = time.perf_counter()
            while self.next_round < self.num_rounds:
                r = self.next_round
                record = self._run_round(r)
                record["wall_s"] = time.perf_counter() - start
                log.write(record, step=self.total_steps)
                self.next_round = r + 1
                if cfg.select_every and (self.next_round % cfg.select_every == 0
                                         or self.next_round == self.num_rounds):
                    self._select(log)
                self.metrics_offset = log.offset
                if self.next_round % cfg.checkpoint_every == 0 or self.next_round == self.num_rounds:
                    self.save_checkpoint()
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(steps=self.total_steps, lam=f"{record['lam']:.2f}")
        finally:
            if bar is not None:
                bar.close()
            log.close()
        pio.atomic_torch_save(self.run_dir / pio.MODEL_FILE, self._model_state())

    def close(self) -> None:
        """Closes the envs."""
        self.envs.close()


__all__ = [
    "CORE_METHODS",
    "derive_seed",
    "obs_transform_for",
    "build_networks",
    "make_envs",
    "final_observations",
    "lam_at",
    "update_direction",
    "normalize_direction",
    "actor_objective",
    "PPOTrainer",
]
