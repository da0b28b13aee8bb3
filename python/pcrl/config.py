"""The settings of a pcrl training run: a run config plus one config per training algorithm.

``RunConfig`` holds what every trainer shares: the env and its options, the update method and its
parameters, the seed, evaluation, best-agent selection, checkpoints and threads. Its ``algo_config``
holds the chosen algorithm's own hyper-parameters (``PPOConfig`` for PCRL-PPO). Every class is a
dataclass with a one-line docstring under each field; the ``pcrl train`` command builds one
``--flag`` per field of all of them and takes its help text from that docstring (read with ``ast``
from this file's source), so the two never drift apart.

Settings are given flat (``{"lr": 1e-3, "seed": 2}``, as presets and flags give them) and sorted
into the run config or the algorithm's config by name (``make_config``). Presets live in
``pcrl.presets``; env facts (reward_dim choices, the default algorithm) in ``pcrl.envs.profiles``;
method names in ``pcrl.registry``.

config.json holds ``{"version": 2, <run fields>, "<algo>": {<algo fields>}}``; the flat files of
pcrl 0.1 (version 1, PPO only) are read too.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import json
import math
import textwrap
from dataclasses import dataclass, fields
from typing import Any

from pcrl.envs.profiles import PROFILES, get_profile
from pcrl.presets import preset_settings
from pcrl.registry import METHOD_NAMES, get_method

#: The config.json format written by this version.
CONFIG_VERSION = 2

#: Metrics that can pick a run's best agent, and the eval/... key each one reads.
SELECT_METRICS = {"hv": "eval/hypervolume", "cs": "eval/cosine_similarity"}

#: Observation transforms of the networks (``auto``: the env profile's).
OBS_FEATURES = ("auto", "identity", "fruit-tree", "fruit-tree-path")

#: Normalizations of the policy-level direction d.
DIRECTION_NORMALIZATIONS = ("group", "batch", "none")

#: PreCo's similarity terms in PCRL-PPO: pcrl's (eq. 44 / eq. 38) and the authors' published code's.
SIMILARITY_TERMS = ("eq44", "authors", "outcome")

#: Schedules of PCRL-PPO's entropy coefficient over the rounds of a run.
ENTROPY_SCHEDULES = ("constant", "linear")

#: Which value estimate PCRL-PPO gives the methods that read v (PreCo's similarity, EPO, CAGrad).
SIMILARITY_VALUES = ("mean", "mode")

#: How PCRL-PPO draws its training preferences: pcrl's and the authors' published code's.
PREFERENCE_SAMPLINGS = ("simplex", "faces", "sphere-one-per-batch")


def _need(config: Any, ok: bool, name: str, expected: str) -> None:
    # Raises the standard error of a field: its name, what was expected and what it holds.
    if not ok:
        raise ValueError(f"{name}: expected {expected}, got {getattr(config, name)!r}")


@dataclass
class PPOConfig:
    """PCRL-PPO's hyper-parameters (defaults: the paper's Fruit-Tree table 13, two changes noted)."""

    gamma: float = 0.99
    """Discount factor of the training returns."""
    gae_lambda: float = 1.0
    """GAE lambda; 1.0 gives the paper's advantage R - v(s, p) with R the (bootstrapped) return."""
    lr: float = 3e-4
    """Adam learning rate of both the actor and the critic."""
    hidden_layers: int = 3
    """Number of hidden layers of the actor and of the critic."""
    hidden_units: int = 256
    """Units per hidden layer (ReLU)."""
    num_preference_samples: int = 3000
    """Number of preferences sampled uniformly from the simplex during training (N of Alg. 2)."""
    episodes_per_preference: int = 20
    """Episodes run with each sampled preference (E of Alg. 2)."""
    num_envs: int = 10
    """Parallel envs in the native vector env, each with its own preference (pcrl's choice)."""
    timesteps_per_update: int = 100
    """Env steps (summed over the parallel envs) collected between two updates."""
    minibatch_size: int = 100
    """Minibatch size of the PPO epochs (capped at the batch collected per update)."""
    update_epochs: int = 3
    """PPO epochs over each batch."""
    clip_eps: float = 0.001
    """Trust-region width epsilon of eq. 33: pi(a|s,p) is clipped to pi_old(a|s,p) +- epsilon."""
    entropy_coef: float = 0.3
    """Weight of the policy-entropy bonus (Table 13 says 0.001; with group-normalized d pcrl uses 0.3, see RESULTS)."""
    entropy_schedule: str = "constant"
    """How the entropy coefficient moves over the run: constant (entropy_coef throughout) or linear (from
    entropy_coef at the first round to entropy_coef_end at the fraction entropy_decay_end of the rounds, then held)."""
    entropy_coef_end: float = 0.0
    """The entropy coefficient at the end of a linear schedule (ignored by constant)."""
    entropy_decay_end: float = 1.0
    """Fraction of the rounds, in (0, 1], after which a linear schedule holds entropy_coef_end."""
    similarity_value: str = "mean"
    """The value estimate v of each preference for the methods that read it (PreCo, EPO, CAGrad): mean (the mean
    discounted return of the episodes the round has finished, eq. 5) or mode (the discounted return of one episode
    of the policy's mode, argmax actions, run from the round's start state before the round: the value a greedy
    evaluation scores; the extra episode is not trained on and not counted in the run's steps)."""
    direction_normalization: str = "group"
    """Shift/scale d to zero mean and unit deviation per preference group (pcrl's default), per batch, or none."""
    critic_warmup_rounds: int = 0
    """Rounds at the start in which only the critic learns, so the first actor updates have a baseline."""
    value_coef: float = 1.0
    """Weight of the critic's squared error (the critic has its own optimizer)."""
    max_grad_norm: float = 0.0
    """Gradient-norm clipping of both networks (0: off, as in the paper's tables)."""
    similarity_term: str = "eq44"
    """PreCo's pull toward p: eq44 (pcrl's, the paper's eq. 44 or eq. 38 with psi_eta) or authors (the authors'
    published code: the unit vector of clamp(batch mean of p/|p| - R_t/|R_t|, -0.2) with R_t the returns-to-go,
    min-norm over (g_i + lambda g_Psi)/(1 + lambda)) or outcome (the similarity of each sample's own return: PreCo's
    min-norm with the policy gradient of E[cos(p, R)] scaled by |v| in place of the gradient of Psi(p, v), see
    ``pcrl.algos.ppo.outcome_preco_direction``); other methods ignore it."""
    entropy_sign: int = 1
    """Sign of the entropy term: 1 (pcrl's and the paper's: entropy_coef rewards entropy) or -1 (the authors'
    published code: it penalizes entropy)."""
    preference_sampling: str = "simplex"
    """Training preferences: simplex (pcrl's: one uniform p per env, E episodes each), faces (one p per env on the
    simplex and its faces, each face size as often as the test grid of step eval_resolution has points there:
    ``pcrl.preferences.sample_preferences(faces=True)``) or sphere-one-per-batch (the
    authors' published code: one p per round, uniform on the positive unit sphere, its E episodes spread over the
    envs, every network input p L2-normalized, evaluation too)."""

    def validate(self) -> None:
        """Raises ValueError naming the first field whose value is out of range."""
        need = lambda ok, name, expected: _need(self, ok, name, expected)  # noqa: E731
        need(0.0 < self.gamma <= 1.0, "gamma", "a value in (0, 1]")
        need(0.0 <= self.gae_lambda <= 1.0, "gae_lambda", "a value in [0, 1]")
        need(self.lr > 0, "lr", "> 0")
        need(self.hidden_layers >= 1, "hidden_layers", ">= 1")
        need(self.hidden_units >= 1, "hidden_units", ">= 1")
        need(self.num_preference_samples >= 1, "num_preference_samples", ">= 1")
        need(self.episodes_per_preference >= 1, "episodes_per_preference", ">= 1")
        need(self.num_envs >= 1, "num_envs", ">= 1")
        need(self.timesteps_per_update >= self.num_envs, "timesteps_per_update", f">= num_envs ({self.num_envs})")
        need(self.minibatch_size >= 1, "minibatch_size", ">= 1")
        need(self.update_epochs >= 1, "update_epochs", ">= 1")
        need(self.clip_eps > 0, "clip_eps", "> 0")
        need(self.entropy_coef >= 0, "entropy_coef", ">= 0")
        need(self.entropy_schedule in ENTROPY_SCHEDULES, "entropy_schedule", " or ".join(ENTROPY_SCHEDULES))
        need(
            math.isfinite(self.entropy_coef_end) and self.entropy_coef_end >= 0,
            "entropy_coef_end",
            "a finite value >= 0",
        )
        need(0.0 < self.entropy_decay_end <= 1.0, "entropy_decay_end", "a value in (0, 1]")
        need(self.similarity_value in SIMILARITY_VALUES, "similarity_value", " or ".join(SIMILARITY_VALUES))
        need(
            self.direction_normalization in DIRECTION_NORMALIZATIONS,
            "direction_normalization",
            ", ".join(DIRECTION_NORMALIZATIONS),
        )
        need(self.critic_warmup_rounds >= 0, "critic_warmup_rounds", ">= 0")
        need(self.value_coef > 0, "value_coef", "> 0")
        need(self.max_grad_norm >= 0, "max_grad_norm", ">= 0")
        need(self.similarity_term in SIMILARITY_TERMS, "similarity_term", " or ".join(SIMILARITY_TERMS))
        need(
            self.entropy_sign in (1, -1) and not isinstance(self.entropy_sign, bool),
            "entropy_sign",
            "1 (bonus) or -1 (penalty)",
        )
        need(
            self.preference_sampling in PREFERENCE_SAMPLINGS,
            "preference_sampling",
            " or ".join(PREFERENCE_SAMPLINGS),
        )


def check_off_policy(config: Any) -> None:
    """Checks the fields every off-policy config has, in field order: gamma, lr, the hidden sizes, total_steps,
    num_envs, steps_per_round, batch_size, buffer_size and start_steps (``TD3Config``, ``SACDiscreteConfig``).

    Raises ValueError naming the first field whose value is out of range.
    """
    need = lambda ok, name, expected: _need(config, ok, name, expected)  # noqa: E731
    need(0.0 < config.gamma <= 1.0, "gamma", "a value in (0, 1]")
    need(config.lr > 0, "lr", "> 0")
    need(config.hidden_layers >= 1, "hidden_layers", ">= 1")
    need(config.hidden_units >= 1, "hidden_units", ">= 1")
    need(config.total_steps >= 1, "total_steps", ">= 1")
    need(config.num_envs >= 1, "num_envs", ">= 1")
    need(
        config.steps_per_round >= config.num_envs and config.steps_per_round % config.num_envs == 0,
        "steps_per_round",
        f"a positive multiple of num_envs ({config.num_envs})",
    )
    need(config.batch_size >= 1, "batch_size", ">= 1")
    need(config.buffer_size >= config.batch_size, "buffer_size", f">= batch_size ({config.batch_size})")
    need(config.start_steps >= 0, "start_steps", ">= 0")


def check_tricks(config: Any) -> None:
    """Checks the off-policy tricks of a config with ``her``, ``q_buffer``, ``q_buffer_every`` (and maybe
    ``preference_groups``).

    HER and TD3's preference groups both relabel a batch, so they do not compose: preference groups
    replace every transition's own p with one of K fresh ones, HER keeps it and adds K-1 more.
    """
    need = lambda ok, name, expected: _need(config, ok, name, expected)  # noqa: E731
    need(isinstance(config.her, int) and config.her >= 1, "her", "an integer >= 1 (1: off)")
    groups = getattr(config, "preference_groups", 0)
    if config.her > 1 and groups != 0:
        raise ValueError(
            f"her: expected 1 (off) while preference_groups is {groups} (preference groups already relabel "
            f"every transition with fresh preferences; set preference_groups 0 to use HER), got {config.her}"
        )
    need(isinstance(config.q_buffer, int) and config.q_buffer >= 0, "q_buffer", "an integer >= 0 (0: off)")
    need(config.q_buffer_every >= 1, "q_buffer_every", ">= 1")


@dataclass
class TD3Config:
    """PCRL-TD3's hyper-parameters (defaults: the paper's Tables 8 and 10; pcrl's own choices are noted)."""

    gamma: float = 0.99
    """Discount factor of the critics' targets."""
    lr: float = 3e-4
    """Adam learning rate of the actor and of the critics."""
    hidden_layers: int = 3
    """Number of hidden layers of the actor and of each critic."""
    hidden_units: int = 256
    """Units per hidden layer (ReLU)."""
    total_steps: int = 1_000_000
    """Env steps of the whole run (the paper does not state its budget; 1e6 is TD3's usual MuJoCo budget)."""
    steps_per_round: int = 1000
    """Env steps of one round (checkpoint, resume and selection unit); a round starts fresh episodes."""
    num_envs: int = 1
    """Parallel envs collecting transitions, each with its own preference (one update per env step in all)."""
    batch_size: int = 256
    """Transitions per update, sampled uniformly from the replay buffer."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity in transitions (allocated up to total_steps only)."""
    start_steps: int = 2500
    """Env steps with uniformly random actions before the first update."""
    exploration_noise: float = 0.1
    """Std of the Gaussian exploration noise N(0, sigma^2), in units of half the action range."""
    policy_noise: float = 0.2
    """Std of the target policy smoothing noise (TD3's 0.2; Tables 8 and 10 list only the clip)."""
    noise_clip: float = 0.5
    """Clip of the target policy smoothing noise."""
    policy_delay: int = 2
    """Critic updates per actor (and target network) update."""
    tau: float = 5e-3
    """Target network update rate (Polyak averaging)."""
    preference_groups: int = 8
    """K preferences per batch: each sampled transition gets one of K fresh uniform p (0: its episode's own p)."""
    value_states: int = 8
    """Episode-start states per preference group over which v = Q_1(s_0, mu(s_0, p), p) is averaged (eq. 4)."""
    direction_scale: str = "none"
    """Scaling of d: none (the core's d, the paper's), group (each preference group's part to unit RMS) or ls
    (each group's part to the norm of its LS direction J^T p)."""
    her: int = 1
    """HER relabelling: each sampled transition with its own p plus K-1 fresh uniform p (1: off; needs
    preference_groups 0)."""
    q_buffer: int = 0
    """Q-buffer: snapshots of the critics kept; the target takes the best by p^T Q of them and the target critics
    (0: off)."""
    q_buffer_every: int = 1000
    """Critic updates between two Q-buffer snapshots (the oldest is replaced once q_buffer are kept)."""

    def validate(self) -> None:
        """Raises ValueError naming the first field whose value is out of range."""
        need = lambda ok, name, expected: _need(self, ok, name, expected)  # noqa: E731
        check_off_policy(self)
        need(self.exploration_noise >= 0, "exploration_noise", ">= 0")
        need(self.policy_noise >= 0, "policy_noise", ">= 0")
        need(self.noise_clip >= 0, "noise_clip", ">= 0")
        need(self.policy_delay >= 1, "policy_delay", ">= 1")
        need(0.0 < self.tau <= 1.0, "tau", "a value in (0, 1]")
        need(
            0 <= self.preference_groups <= self.batch_size,
            "preference_groups",
            f"0 (each transition's own p) or 1..batch_size ({self.batch_size})",
        )
        need(self.value_states >= 1, "value_states", ">= 1")
        need(self.direction_scale in ("none", "group", "ls"), "direction_scale", "none, group or ls")
        check_tricks(self)


@dataclass
class SACDiscreteConfig:
    """PCRL-SAC-discrete's hyper-parameters (pcrl's own choices: the paper gives no table for this trainer)."""

    gamma: float = 0.99
    """Discount factor of the critics' targets."""
    lr: float = 3e-4
    """Adam learning rate of the actor and of the critics."""
    hidden_layers: int = 3
    """Number of hidden layers of the actor and of each critic."""
    hidden_units: int = 256
    """Units per hidden layer (ReLU)."""
    total_steps: int = 60_000
    """Env steps of the whole run (Fruit-Tree: 10000 six-step episodes)."""
    steps_per_round: int = 1200
    """Env steps of one round (checkpoint, resume and selection unit); a round starts fresh episodes."""
    num_envs: int = 4
    """Parallel envs collecting transitions, each with its own preference."""
    batch_size: int = 256
    """Transitions per update, sampled uniformly from the replay buffer."""
    buffer_size: int = 100_000
    """Replay buffer capacity in transitions (allocated up to total_steps only)."""
    start_steps: int = 1200
    """Env steps with uniformly random actions before the first update."""
    steps_per_update: int = 1
    """Env steps (summed over the envs) per update: 1 is one update per env step, 4 one per four."""
    tau: float = 5e-3
    """Target network update rate (Polyak averaging)."""
    temperature: float = 0.3
    """SAC's fixed entropy temperature alpha, joining every objective (capql-style: the run's entropy_alpha); 0.3
    as PPO's Fruit-Tree entropy (0.05 collapsed to one leaf)."""
    value_states: int = 8
    """Episode-start states over which v(p) = E_s0 sum_a pi(a|s0,p) Q(s0,a,p) is averaged (eq. 4)."""
    direction_scale: str = "ls"
    """Scaling of d: ls (each preference group's part to the norm of its LS direction J^T p, pcrl's choice), none
    (the core's d) or group (unit RMS per group)."""
    her: int = 1
    """HER relabelling: each sampled transition with its own p plus K-1 fresh uniform p (1: off)."""
    q_buffer: int = 0
    """Q-buffer: snapshots of the critics kept; the target takes the best by p^T Q of them and the target critics
    (0: off)."""
    q_buffer_every: int = 1000
    """Critic updates between two Q-buffer snapshots (the oldest is replaced once q_buffer are kept)."""

    def validate(self) -> None:
        """Raises ValueError naming the first field whose value is out of range."""
        need = lambda ok, name, expected: _need(self, ok, name, expected)  # noqa: E731
        check_off_policy(self)
        need(self.steps_per_update >= 1, "steps_per_update", ">= 1")
        need(0.0 < self.tau <= 1.0, "tau", "a value in (0, 1]")
        need(self.temperature >= 0, "temperature", ">= 0")
        need(self.value_states >= 1, "value_states", ">= 1")
        need(self.direction_scale in ("ls", "none", "group"), "direction_scale", "ls, none or group")
        check_tricks(self)


@dataclass(frozen=True)
class AlgoSpec:
    """One training algorithm: its hyper-parameter config, its module and the actions it trains."""

    name: str
    """The ``--algo`` name."""
    config: type
    """Its hyper-parameter dataclass."""
    module: str
    """The module holding its ``Trainer`` and ``load_agent`` (imported only when it trains or loads)."""
    action_family: str
    """The action-space family (``EnvProfile.action_family``) it trains."""
    description: str
    """One line for help texts."""
    budget: str
    """The hyper-parameter that sets the run's length (``pcrl train --resume RUN --<budget> N`` may raise it)."""


#: Every training algorithm, by ``--algo`` name: the one table of them.
ALGOS: dict[str, AlgoSpec] = {
    "ppo": AlgoSpec(
        "ppo",
        PPOConfig,
        "pcrl.algos.ppo",
        "discrete",
        "PCRL-PPO: a preference-conditioned categorical policy with a policy-level MOO update",
        "num_preference_samples",
    ),
    "td3": AlgoSpec(
        "td3",
        TD3Config,
        "pcrl.algos.td3",
        "continuous",
        "PCRL-TD3: a preference-conditioned deterministic policy, twin m-output critics, the MOO "
        "direction on grad_a Q (capql-style: a SAC-based baseline)",
        "total_steps",
    ),
    "sac-discrete": AlgoSpec(
        "sac-discrete",
        SACDiscreteConfig,
        "pcrl.algos.sac_discrete",
        "discrete",
        "PCRL-SAC-discrete: an off-policy soft actor-critic with a preference-conditioned categorical actor, "
        "twin m-output critics Q(s, ., p) and the MOO direction at the logits (HER and a Q-buffer optional)",
        "total_steps",
    ),
}

#: The hyper-parameter config of each training algorithm.
ALGO_CONFIGS: dict[str, type] = {name: spec.config for name, spec in ALGOS.items()}


@dataclass
class RunConfig:
    """Every setting of one pcrl run that does not belong to the training algorithm."""

    env: str = "fruit-tree"
    """Environment short name (an env profile: fruit-tree, mo-reacher, mo-hopper, mo-hopper-2obj, mo-ant,
    mo-ant-2obj)."""
    algo: str = "auto"
    """Training algorithm: auto (the one that fits the env's action space), ppo (discrete actions) or td3
    (continuous)."""
    method: str = "preco"
    """Update method: preco, ls, sdmgrad, epo, cagrad, mgda, capql-style or pdmorl-style."""
    seed: int = 0
    """Seed of everything random in the run (networks, actions, preferences, env resets)."""
    reward_dim: int = 0
    """Number of objectives (0: the env's default); Fruit-Tree uses the first k nutrients (3 to 6), MO-Reacher has 4."""
    depth: int = 6
    """Fruit-Tree depth (5, 6 or 7); ignored by other envs."""
    max_episode_steps: int = 0
    """Episode step limit passed to the env (0: the env's own default; MO-Reacher preset 250)."""
    lam_start: float = 1.0
    """Lambda of PreCo and SDMGrad at the first update (Fruit-Tree value is pcrl's choice; the paper is silent)."""
    lam_end: float = 5.0
    """Lambda at the last update; lambda increases linearly in between (App. D)."""
    psi_eta: float = 0.0
    """Similarity gradient of preco, epo, cagrad: 0 is eq. 44; eta > 0 is App. F.2's eq. 38 (on the simplex)
    with that eta."""
    epo_eps: float = 3e-4
    """EPO's similarity threshold epsilon (App. B.2, eq. 16-17)."""
    cagrad_c: float = 0.1
    """CAGrad's constraint constant c in (0, 1) (App. B.2, eq. 19)."""
    entropy_alpha: float = 0.01
    """capql-style: strength alpha of the entropy added to every objective's return (eq. 20-21)."""
    cos_weight: float = 1.0
    """pdmorl-style: weight of the cosine-similarity gradient added to the LS coefficients (scaled by |v|)."""
    authors_code: str = "none"
    """PCRL-PPO's choices of the authors' published code, switched on together (to reproduce the paper): none, all
    or a + list of similarity, entropy, sphere, stochastic-eval; each sets its setting (similarity_term authors,
    entropy_sign -1, preference_sampling sphere-one-per-batch, eval_stochastic with eval_episodes 10)."""
    obs_features: str = "auto"
    """Network input: auto (the env's: Fruit-Tree fruit-tree-path, else identity), fruit-tree-path, fruit-tree
    or identity."""
    eval_episodes: int = 1
    """Evaluation episodes per test preference (1 suffices for a greedy policy on deterministic Fruit-Tree)."""
    eval_resolution: float = 0.1
    """Grid step of the test preferences (0.1: 66/286/1001/3003 points for 3-6 objectives)."""
    eval_gamma: float = 1.0
    """Discount of the evaluation returns (1.0: undiscounted, the paper's Fruit-Tree setting)."""
    eval_stochastic: bool = False
    """Evaluate the sampling policy instead of its mode (argmax action)."""
    eval_envs: int = 256
    """Parallel envs used by the evaluation."""
    select_every: int = 0
    """Evaluate on the test grid every this many rounds and keep the best agent as best.pt (0: off; the paper
    picks each run's best)."""
    select_metric: str = "hv"
    """Metric that picks the best agent: hv (hypervolume) or cs (mean cosine similarity)."""
    checkpoint_every: int = 10
    """Write a checkpoint every this many rounds (a round: each parallel env runs E episodes with its p)."""
    torch_threads: int = 1
    """Torch intra-op threads (1 keeps the run deterministic and leaves a core to the envs)."""
    env_threads: int = 1
    """Threads of the native vector env."""
    progress: bool = True
    """Show a progress bar."""
    tensorboard: bool = False
    """Also log to TensorBoard when the tensorboard package is installed (never required)."""
    algo_config: Any = None
    """The training algorithm's hyper-parameters (a PPOConfig for ppo; filled in by resolve())."""

    # ---- resolution and checks ---------------------------------------------------------------

    def resolve(self) -> RunConfig:
        """Fills in what "auto" and 0 leave to the env (algo, reward_dim, algo_config) and validates."""
        if self.env not in PROFILES:
            raise ValueError(f"env: expected one of {', '.join(PROFILES)}, got {self.env!r}")
        profile = get_profile(self.env)
        if self.algo == "auto":
            self.algo = profile.default_algo
        if self.algo not in ALGO_CONFIGS:
            if self.algo == profile.default_algo:
                raise ValueError(
                    f"algo: {self.env} has {profile.action_family} actions, which need {self.algo}; "
                    f"this pcrl trains only {', '.join(ALGO_CONFIGS)} so far"
                )
            raise ValueError(f"algo: expected auto or one of {', '.join(ALGO_CONFIGS)}, got {self.algo!r}")
        if self.reward_dim == 0:
            self.reward_dim = profile.default_reward_dim
        if self.algo_config is None:
            self.algo_config = ALGO_CONFIGS[self.algo]()
        apply_authors_code(self)
        self.validate()
        return self

    def validate(self) -> None:
        """Raises ValueError naming the first field whose value is out of range."""
        need = lambda ok, name, expected: _need(self, ok, name, expected)  # noqa: E731
        need(self.env in PROFILES, "env", ", ".join(PROFILES))
        profile = get_profile(self.env)
        need(self.algo in ALGO_CONFIGS, "algo", ", ".join(ALGO_CONFIGS) + " (after resolve())")
        if ALGOS[self.algo].action_family != profile.action_family:
            raise ValueError(
                f"algo: {self.env} has {profile.action_family} actions, which {self.algo} cannot "
                f"train (it needs {ALGOS[self.algo].action_family} actions)"
            )
        get_method(self.method)
        need(isinstance(self.seed, int) and self.seed >= 0, "seed", "a non-negative integer")
        profile.validate(self)
        need(self.max_episode_steps >= 0, "max_episode_steps", ">= 0")
        need(self.lam_start >= 0, "lam_start", ">= 0")
        need(self.lam_end >= 0, "lam_end", ">= 0")
        need(math.isfinite(self.psi_eta) and self.psi_eta >= 0, "psi_eta", "0 (eq. 44) or a finite eta > 0 (eq. 38)")
        need(self.epo_eps >= 0, "epo_eps", ">= 0")
        need(0.0 < self.cagrad_c < 1.0, "cagrad_c", "a value in (0, 1)")
        need(self.entropy_alpha >= 0, "entropy_alpha", ">= 0")
        need(self.cos_weight >= 0, "cos_weight", ">= 0")
        authors_code_settings(self.authors_code)
        need(self.obs_features in OBS_FEATURES, "obs_features", ", ".join(OBS_FEATURES))
        need(self.eval_episodes >= 1, "eval_episodes", ">= 1")
        need(0.0 < self.eval_resolution <= 1.0, "eval_resolution", "a value in (0, 1]")
        need(0.0 < self.eval_gamma <= 1.0, "eval_gamma", "a value in (0, 1]")
        need(self.eval_envs >= 1, "eval_envs", ">= 1")
        need(self.select_every >= 0, "select_every", ">= 0 (0: no selection)")
        need(self.select_metric in SELECT_METRICS, "select_metric", " or ".join(SELECT_METRICS))
        need(self.checkpoint_every >= 1, "checkpoint_every", ">= 1")
        need(self.torch_threads >= 1, "torch_threads", ">= 1")
        need(self.env_threads >= 1, "env_threads", ">= 1")
        expected = ALGO_CONFIGS[self.algo]
        if not isinstance(self.algo_config, expected):
            raise ValueError(
                f"algo_config: expected a {expected.__name__} for algo {self.algo}, "
                f"got {type(self.algo_config).__name__}"
            )
        self.algo_config.validate()

    # ---- derived facts -----------------------------------------------------------------------

    @property
    def profile(self) -> Any:
        """The env profile (``pcrl.envs.profiles``)."""
        return get_profile(self.env)

    @property
    def env_id(self) -> str:
        """The gymnasium id of the env."""
        return self.profile.env_id

    def env_options(self) -> dict[str, Any]:
        """Constructor options of the native env (passed to ``pcrl.envs.make_vec``)."""
        return self.profile.env_options(self)

    def default_run_name(self) -> str:
        """The run directory name, e.g. ``fruit-tree-6d-preco-s0``.

        An algorithm other than the env's default one is named too (``fruit-tree-6d-sac-discrete-preco-s0``),
        so runs of two trainers of the same setting do not share a directory.
        """
        default = get_profile(self.env).default_algo
        algo = f"{self.algo}-" if self.algo not in ("auto", default) else ""
        return f"{self.env}-{self.reward_dim}d-{algo}{self.method}-s{self.seed}"

    # ---- serialization -----------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The config as a JSON-ready dict: the run fields, and the algorithm's under its name."""
        data: dict[str, Any] = {"version": CONFIG_VERSION}
        data.update({f.name: getattr(self, f.name) for f in fields(self) if f.name != "algo_config"})
        if self.algo_config is not None:
            data[self.algo] = dataclasses.asdict(self.algo_config)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunConfig:
        """Builds and validates a config from ``to_dict()``'s output (or a version-1 flat dict)."""
        if not isinstance(data, dict):
            raise ValueError(f"config: expected a JSON object, got {type(data).__name__}")
        data = dict(data)
        version = data.pop("version", 1)
        if version == 1:
            # pcrl 0.1 wrote one flat PPO config.
            return make_config(**{"algo": "ppo", **data})
        if version != CONFIG_VERSION:
            raise ValueError(f"config: expected version 1 or {CONFIG_VERSION}, got {version!r}")
        algo = data.get("algo")
        if algo not in ALGO_CONFIGS:
            raise ValueError(f"config: algo expected one of {', '.join(ALGO_CONFIGS)}, got {algo!r}")
        algo_data = data.pop(algo, {})
        run_names = {f.name for f in fields(cls)} - {"algo_config"}
        unknown = sorted(set(data) - run_names)
        if unknown:
            raise ValueError(f"config: unknown field(s) {unknown}")
        algo_cls = ALGO_CONFIGS[algo]
        unknown = sorted(set(algo_data) - {f.name for f in fields(algo_cls)})
        if unknown:
            raise ValueError(f"config: unknown {algo} field(s) {unknown}")
        return cls(**data, algo_config=algo_cls(**algo_data)).resolve()

    def to_json(self) -> str:
        """The config as indented JSON text."""
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    def flat(self) -> dict[str, Any]:
        """Every setting by name, run and algorithm fields together (what flags and presets set)."""
        data = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "algo_config"}
        if self.algo_config is not None:
            data.update(dataclasses.asdict(self.algo_config))
        return data


#: The authors'-code choices ``authors_code`` names, each with the settings it gives (where: run or algo).
AUTHORS_CODE: dict[str, tuple[tuple[str, str, Any], ...]] = {
    "similarity": (("algo", "similarity_term", "authors"),),
    "entropy": (("algo", "entropy_sign", -1),),
    "sphere": (("algo", "preference_sampling", "sphere-one-per-batch"),),
    "stochastic-eval": (("run", "eval_stochastic", True), ("run", "eval_episodes", 10)),
}


def authors_code_settings(text: str) -> tuple[tuple[str, str, Any], ...]:
    """The settings an ``authors_code`` value gives: none -> (), all -> every choice, else its + list's.

    Raises ValueError naming authors_code for an unknown or repeated choice.
    """
    expected = f"none, all or a + list of {', '.join(AUTHORS_CODE)}"
    if not isinstance(text, str):
        raise ValueError(f"authors_code: expected {expected}, got {text!r}")
    if text == "none":
        return ()
    names = list(AUTHORS_CODE) if text == "all" else text.split("+")
    if any(name not in AUTHORS_CODE for name in names) or len(set(names)) != len(names):
        raise ValueError(f"authors_code: expected {expected}, got {text!r}")
    return tuple(item for name in names for item in AUTHORS_CODE[name])


def apply_authors_code(config: RunConfig) -> None:
    """Sets the settings ``config.authors_code`` names (on the run config and its PPOConfig).

    A setting that already holds another value than its default and the choice's is an error naming
    it, so ``authors_code`` never silently overrides an explicit setting; applying twice changes nothing.
    """
    items = authors_code_settings(config.authors_code)
    if items and not isinstance(config.algo_config, PPOConfig):
        raise ValueError(
            f"authors_code: expected none for algo {config.algo} (the choices are PCRL-PPO's), got "
            f"{config.authors_code!r}"
        )
    for where, name, value in items:
        target = config if where == "run" else config.algo_config
        default = getattr(type(target)(), name)
        current = getattr(target, name)
        if current != value and current != default:
            raise ValueError(
                f"{name}: expected {value!r} (authors_code {config.authors_code} sets it) or the default "
                f"{default!r}, got {current!r}"
            )
        setattr(target, name, value)


def run_fields() -> tuple[str, ...]:
    """Names of the run config's settings."""
    return tuple(f.name for f in fields(RunConfig) if f.name != "algo_config")


def make_config(**settings: Any) -> RunConfig:
    """A resolved, validated config from flat settings (run fields and the algorithm's together).

    ``make_config(env="fruit-tree", reward_dim=3, num_envs=2)`` sorts ``num_envs`` into the PPO
    config; a name that neither the run config nor the chosen algorithm has is an error naming it.
    """
    run_names = set(run_fields())
    run = {k: v for k, v in settings.items() if k in run_names}
    rest = {k: v for k, v in settings.items() if k not in run_names}
    if "algo_config" in rest:
        raise ValueError("algo_config: give the algorithm's settings flat (make_config(lr=...)), not a config object")
    config = RunConfig(**run)
    if config.env not in PROFILES:
        raise ValueError(f"env: expected one of {', '.join(PROFILES)}, got {config.env!r}")
    algo = config.algo if config.algo != "auto" else get_profile(config.env).default_algo
    if algo not in ALGO_CONFIGS:
        config.resolve()  # raises the error that says which algorithm is missing
    algo_cls = ALGO_CONFIGS[algo]
    algo_names = {f.name for f in fields(algo_cls)}
    unknown = sorted(set(rest) - algo_names)
    if unknown:
        others = [name for name, cls in ALGO_CONFIGS.items() if set(unknown) & {f.name for f in fields(cls)}]
        hint = f" (settings of {', '.join(others)})" if others else ""
        raise ValueError(
            f"settings: {', '.join(unknown)} {'is' if len(unknown) == 1 else 'are'} not a setting of "
            f"the run or of algo {algo}{hint}"
        )
    config.algo_config = algo_cls(**rest)
    return config.resolve()


def field_docs(cls: type = RunConfig) -> dict[str, str]:
    """Maps each dataclass field to the docstring written under it in the source."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    # A field's docstring is the string expression right after its annotated assignment.
    for node, after in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            if (
                isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)
            ):
                docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def setting_fields() -> dict[str, tuple[dataclasses.Field, str, tuple[str, ...]]]:
    """Every flat setting: its dataclass field, its docstring and the algorithms that have it ("run": all)."""
    out: dict[str, tuple[dataclasses.Field, str, tuple[str, ...]]] = {}
    docs = field_docs(RunConfig)
    for f in fields(RunConfig):
        if f.name != "algo_config":
            out[f.name] = (f, docs[f.name], ("run",))
    for algo, cls in ALGO_CONFIGS.items():
        docs = field_docs(cls)
        for f in fields(cls):
            if f.name in out:
                field_, doc, owners = out[f.name]
                out[f.name] = (field_, doc, owners + (algo,))
            else:
                out[f.name] = (f, docs[f.name], (algo,))
    return out


#: The choices of the settings that have a fixed list of values (for --flag choices).
SETTING_CHOICES: dict[str, tuple[str, ...]] = {
    "method": METHOD_NAMES,
    "algo": ("auto", *ALGO_CONFIGS),
    "obs_features": OBS_FEATURES,
    "direction_normalization": DIRECTION_NORMALIZATIONS,
    "select_metric": tuple(SELECT_METRICS),
    "similarity_term": SIMILARITY_TERMS,
    "entropy_schedule": ENTROPY_SCHEDULES,
    "similarity_value": SIMILARITY_VALUES,
    "preference_sampling": PREFERENCE_SAMPLINGS,
}


def add_config_arguments(parser: Any, skip: tuple[str, ...] = ()) -> None:
    """Adds one ``--setting`` option per setting of the run and of every algorithm, help from its docstring.

    Every option defaults to None so that the caller can tell which ones the user set.
    """
    import argparse

    run_defaults = RunConfig()
    for name, (f, doc, owners) in setting_fields().items():
        if name in skip:
            continue
        flag = "--" + name.replace("_", "-")
        if owners == ("run",):
            default = getattr(run_defaults, name)
            where = ""
        else:
            default = getattr(ALGO_CONFIGS[owners[0]](), name)
            where = f"{', '.join(owners)} only; "
        help_text = f"{doc} ({where}default: {default!r}, or the preset's)"
        if f.type in ("bool", bool):
            parser.add_argument(flag, dest=name, action=argparse.BooleanOptionalAction, default=None, help=help_text)
            continue
        kind = {"int": int, "float": float, "str": str}.get(f.type if isinstance(f.type, str) else f.type.__name__, str)
        kwargs: dict[str, Any] = {"dest": name, "type": kind, "default": None, "help": help_text}
        if name in SETTING_CHOICES:
            kwargs["choices"] = SETTING_CHOICES[name]
        parser.add_argument(flag, **kwargs)


def build_config(env: str, preset: str | None, overrides: dict[str, Any]) -> RunConfig:
    """Builds a validated config: the defaults, then the preset (the env's paper table when None), then overrides.

    The paper table is written for the env's default algorithm: with another ``algo`` (sac-discrete on
    MO-Reacher) its settings that the chosen algorithm does not have are left out. A named preset is
    applied whole (a setting the algorithm lacks stays an error).
    """
    settings = preset_settings(env, preset)
    given = {k: v for k, v in overrides.items() if v is not None}
    algo = given.get("algo", settings.get("algo", "auto"))
    if preset is None and env in PROFILES and algo in ALGO_CONFIGS and algo != get_profile(env).default_algo:
        keep = set(run_fields()) | {f.name for f in fields(ALGO_CONFIGS[algo])}
        settings = {k: v for k, v in settings.items() if k in keep}
    settings.update(given)
    settings["env"] = env
    return make_config(**settings)


__all__ = [
    "CONFIG_VERSION",
    "SELECT_METRICS",
    "OBS_FEATURES",
    "DIRECTION_NORMALIZATIONS",
    "ENTROPY_SCHEDULES",
    "SIMILARITY_VALUES",
    "SIMILARITY_TERMS",
    "PREFERENCE_SAMPLINGS",
    "AUTHORS_CODE",
    "authors_code_settings",
    "apply_authors_code",
    "ALGO_CONFIGS",
    "AlgoSpec",
    "ALGOS",
    "SETTING_CHOICES",
    "PPOConfig",
    "TD3Config",
    "SACDiscreteConfig",
    "check_tricks",
    "RunConfig",
    "run_fields",
    "make_config",
    "field_docs",
    "setting_fields",
    "add_config_arguments",
    "build_config",
]
