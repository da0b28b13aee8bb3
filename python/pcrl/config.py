"""Hyper-parameters of a pcrl training run, their presets, and the CLI built from them.

``TrainConfig`` is a dataclass with a one-line docstring under every field. The
``pcrl train`` command builds one ``--flag`` per field and takes its help text from that
docstring (read with ``ast`` from this file's source), so the two never drift apart.

Presets follow the paper's hyper-parameter tables (App. D): ``fruit-tree`` is Table 13 and
``mo-reacher`` is Table 12. Where a table is silent (the λ schedule for Fruit-Tree, the
number of parallel envs), the choice is pcrl's own and says so in the field's docstring.
Two values differ from Table 13 on purpose: the entropy coefficient (0.3, not 0.001) and the
per-preference normalization of d. With Table 13's values every method here collapses to
one deterministic leaf within a few rounds (bench/RESULTS.md, issue 6); the exact table is
kept as the preset ``fruit-tree-table13``.
``quick`` is a small Fruit-Tree budget that finishes in a few minutes on two cores.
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

#: Update methods of the PCRL scheme (the MOO core's directions plus two baselines).
METHODS = ("preco", "ls", "sdmgrad", "epo", "cagrad", "mgda", "capql-style", "pdmorl-style")

#: Metrics that can pick a run's best agent, and the eval/... key each one reads.
SELECT_METRICS = {"hv": "eval/hypervolume", "cs": "eval/cosine_similarity"}

#: Environments the trainer knows, by short name, with their pcrl gymnasium ids.
ENV_IDS = {"fruit-tree": "pcrl/fruit-tree-v0", "mo-reacher": "pcrl/mo-reacher-v5"}


@dataclass
class TrainConfig:
    """Every setting of one PCRL-PPO run (defaults: the paper's Fruit-Tree table 13, two changes noted)."""

    env: str = "fruit-tree"
    """Environment short name: fruit-tree or mo-reacher."""
    method: str = "preco"
    """Update method: preco, ls, sdmgrad, epo, cagrad, mgda, capql-style or pdmorl-style."""
    seed: int = 0
    """Seed of everything random in the run (networks, actions, preferences, env resets)."""
    reward_dim: int = 6
    """Number of objectives; Fruit-Tree uses the first k nutrients (3 to 6), MO-Reacher has 4."""
    depth: int = 6
    """Fruit-Tree depth (5, 6 or 7); ignored by other envs."""
    max_episode_steps: int = 0
    """Episode step limit passed to the env (0: the env's own default; MO-Reacher preset 250)."""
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
    direction_normalization: str = "group"
    """Shift/scale d to zero mean and unit deviation per preference group (pcrl's default), per batch, or none."""
    critic_warmup_rounds: int = 0
    """Rounds at the start in which only the critic learns, so the first actor updates have a baseline."""
    value_coef: float = 1.0
    """Weight of the critic's squared error (the critic has its own optimizer)."""
    max_grad_norm: float = 0.0
    """Gradient-norm clipping of both networks (0: off, as in the paper's tables)."""
    lam_start: float = 1.0
    """Lambda of PreCo and SDMGrad at the first update (Fruit-Tree value is pcrl's choice; the paper is silent)."""
    lam_end: float = 5.0
    """Lambda at the last update; lambda increases linearly in between (App. D)."""
    psi_eta: float = 0.0
    """Similarity gradient of preco, epo, cagrad: 0 is eq. 44; eta > 0 is App. F.2's eq. 38 (on the simplex) with that eta."""
    epo_eps: float = 3e-4
    """EPO's similarity threshold epsilon (App. B.2, eq. 16-17)."""
    cagrad_c: float = 0.1
    """CAGrad's constraint constant c in (0, 1) (App. B.2, eq. 19)."""
    entropy_alpha: float = 0.01
    """capql-style: strength alpha of the entropy added to every objective's return (eq. 20-21)."""
    cos_weight: float = 1.0
    """pdmorl-style: weight of the cosine-similarity gradient added to the LS coefficients (scaled by |v|)."""
    obs_features: str = "auto"
    """Network input: auto (Fruit-Tree: fruit-tree-path, else identity), fruit-tree-path, fruit-tree or identity."""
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
    """Evaluate on the test grid every this many rounds and keep the best agent as best.pt (0: off; the paper picks each run's best)."""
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

    def validate(self) -> None:
        """Raises ValueError naming the first field whose value is out of range."""
        def need(ok: bool, name: str, expected: str) -> None:
            if not ok:
                raise ValueError(f"{name}: expected {expected}, got {getattr(self, name)!r}")

        need(self.env in ENV_IDS, "env", " or ".join(ENV_IDS))
        need(self.method in METHODS, "method", ", ".join(METHODS))
        need(self.seed >= 0, "seed", "a non-negative integer")
        if self.env == "fruit-tree":
            need(3 <= self.reward_dim <= 6, "reward_dim", "3..6 for fruit-tree")
            need(self.depth in (5, 6, 7), "depth", "5, 6 or 7")
        else:
            need(self.reward_dim == 4, "reward_dim", "4 for mo-reacher")
        need(self.max_episode_steps >= 0, "max_episode_steps", ">= 0")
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
        need(self.obs_features in ("auto", "identity", "fruit-tree", "fruit-tree-path"), "obs_features",
             "auto, identity, fruit-tree or fruit-tree-path")
        need(self.direction_normalization in ("group", "batch", "none"), "direction_normalization",
             "group, batch or none")
        need(self.critic_warmup_rounds >= 0, "critic_warmup_rounds", ">= 0")
        need(self.value_coef > 0, "value_coef", "> 0")
        need(self.max_grad_norm >= 0, "max_grad_norm", ">= 0")
        need(self.lam_start >= 0, "lam_start", ">= 0")
        need(self.lam_end >= 0, "lam_end", ">= 0")
        need(math.isfinite(self.psi_eta) and self.psi_eta >= 0, "psi_eta", "0 (eq. 44) or a finite eta > 0 (eq. 38)")
        need(self.epo_eps >= 0, "epo_eps", ">= 0")
        need(0.0 < self.cagrad_c < 1.0, "cagrad_c", "a value in (0, 1)")
        need(self.entropy_alpha >= 0, "entropy_alpha", ">= 0")
        need(self.cos_weight >= 0, "cos_weight", ">= 0")
        need(self.eval_episodes >= 1, "eval_episodes", ">= 1")
        need(0.0 < self.eval_resolution <= 1.0, "eval_resolution", "a value in (0, 1]")
        need(0.0 < self.eval_gamma <= 1.0, "eval_gamma", "a value in (0, 1]")
        need(self.eval_envs >= 1, "eval_envs", ">= 1")
        need(self.select_every >= 0, "select_every", ">= 0 (0: no selection)")
        need(self.select_metric in SELECT_METRICS, "select_metric", " or ".join(SELECT_METRICS))
        need(self.checkpoint_every >= 1, "checkpoint_every", ">= 1")
        need(self.torch_threads >= 1, "torch_threads", ">= 1")
        need(self.env_threads >= 1, "env_threads", ">= 1")

    @property
    def env_id(self) -> str:
        """The gymnasium id of the env."""
        return ENV_IDS[self.env]

    def env_options(self) -> dict[str, Any]:
        """Constructor options of the native env (passed to ``pcrl.envs.make_vec``)."""
        if self.env == "fruit-tree":
            return {"depth": self.depth, "reward_dim": self.reward_dim}
        options: dict[str, Any] = {}
        if self.max_episode_steps:
            options["max_episode_steps"] = self.max_episode_steps
        return options

    def default_run_name(self) -> str:
        """The run directory name, e.g. ``fruit-tree-6d-preco-s0``."""
        return f"{self.env}-{self.reward_dim}d-{self.method}-s{self.seed}"

    def to_dict(self) -> dict[str, Any]:
        """The config as a JSON-ready dict."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrainConfig":
        """Builds a config from a dict; unknown keys are an error naming them."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"config: unknown field(s) {unknown}")
        config = cls(**data)
        config.validate()
        return config

    def to_json(self) -> str:
        """The config as indented JSON text."""
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)


#: Overrides of the defaults per preset (paper tables 13 and 12, and a small budget).
PRESETS: dict[str, dict[str, Any]] = {
    # Table 13 (Fruit-Tree) with pcrl's two changes: entropy 0.3 and per-preference normalized d.
    "fruit-tree": {},
    # Table 13 exactly (entropy 0.001, d as it comes from the core): collapses to one leaf here.
    "fruit-tree-table13": {"entropy_coef": 0.001, "direction_normalization": "none"},
    # Table 12 (MO-Reacher): 250-step episodes, 40 episodes x 600 preferences, lambda 10 -> 20, c = 0.1
    # (entropy and d normalization as pcrl's Fruit-Tree preset).
    "mo-reacher": {
        "env": "mo-reacher",
        "reward_dim": 4,
        "max_episode_steps": 250,
        "num_preference_samples": 600,
        "episodes_per_preference": 40,
        "minibatch_size": 250,
        "lam_start": 10.0,
        "lam_end": 20.0,
        "cagrad_c": 0.1,
        "eval_episodes": 10,
        "eval_envs": 286,
        "checkpoint_every": 1,
    },
    # A third of the Fruit-Tree budget, for a first run and for the README (under a minute on two cores).
    "quick": {
        "num_preference_samples": 1000,
        "episodes_per_preference": 20,
        "checkpoint_every": 5,
    },
}


def preset_for(env: str, name: str | None) -> dict[str, Any]:
    """The overrides of a named preset, or the env's paper preset when name is None."""
    if name is None:
        name = env
    if name not in PRESETS:
        raise ValueError(f"preset: expected one of {sorted(PRESETS)}, got {name!r}")
    values = dict(PRESETS[name])
    if name == "fruit-tree-table13" and env != "fruit-tree":
        raise ValueError(f"preset: 'fruit-tree-table13' is a fruit-tree preset, got env {env!r}")
    if name == "quick" and env != "fruit-tree":
        values = {**PRESETS[env], "num_preference_samples": 40, "episodes_per_preference": 2}
    values.setdefault("env", env)
    return values


def field_docs(cls: type = TrainConfig) -> dict[str, str]:
    """Maps each dataclass field to the docstring written under it in the source."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    # A field's docstring is the string expression right after its annotated assignment.
    for node, after in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            if isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str):
                docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def add_config_arguments(parser: Any, skip: tuple[str, ...] = ()) -> None:
    """Adds one ``--field`` option per config field, help text from the field's docstring.

    Every option defaults to None so that the caller can tell which ones the user set.
    """
    import argparse

    docs = field_docs()
    defaults = TrainConfig()
    for f in fields(TrainConfig):
        if f.name in skip:
            continue
        flag = "--" + f.name.replace("_", "-")
        help_text = f"{docs[f.name]} (default: {getattr(defaults, f.name)!r}, or the preset's)"
        if f.type in ("bool", bool):
            parser.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction, default=None, help=help_text)
            continue
        kind = {"int": int, "float": float, "str": str}.get(f.type if isinstance(f.type, str) else f.type.__name__, str)
        kwargs: dict[str, Any] = {"dest": f.name, "type": kind, "default": None, "help": help_text}
        if f.name == "method":
            kwargs["choices"] = METHODS
        if f.name == "obs_features":
            kwargs["choices"] = ("auto", "identity", "fruit-tree", "fruit-tree-path")
        if f.name == "direction_normalization":
            kwargs["choices"] = ("group", "batch", "none")
        if f.name == "select_metric":
            kwargs["choices"] = tuple(SELECT_METRICS)
        parser.add_argument(flag, **kwargs)


def build_config(env: str, preset: str | None, overrides: dict[str, Any]) -> TrainConfig:
    """Builds a validated config: dataclass defaults, then the preset, then explicit overrides."""
    values = preset_for(env, preset)
    values.update({k: v for k, v in overrides.items() if v is not None})
    values["env"] = env
    config = TrainConfig(**values)
    config.validate()
    return config


__all__ = [
    "METHODS",
    "SELECT_METRICS",
    "ENV_IDS",
    "PRESETS",
    "TrainConfig",
    "preset_for",
    "field_docs",
    "add_config_arguments",
    "build_config",
]
