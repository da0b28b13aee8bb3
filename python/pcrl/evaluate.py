"""Evaluation of a preference-conditioned agent on the test-preference grid (App. D).

For every test preference p of ``pcrl_core.preference_grid(m, 0.1)`` (66 / 286 / 1001 / 3003
points for 3-6 objectives) the agent runs ``episodes`` episodes and the mean return vector
v(p) is recorded. By default the agent acts with the mode of its policy (argmax action):
on deterministic Fruit-Tree one episode per preference then gives the exact value, and
MO-Reacher (random initial joint velocities) uses 10. ``stochastic=True`` samples actions.

Metrics (logged as ``eval/...``):

- ``eval/hypervolume``: HV of the set {v(p)} against the env profile's reference point
  (maximization; ``pcrl.envs.profiles``). Fruit-Tree: the origin. MO-Reacher: every
  objective's lowest possible return (-0.4 per step over the episode, discounted like the
  evaluation), a lower bound every return attains or exceeds.
- ``eval/cosine_similarity``: the mean over test preferences of cos(p, v(p)).
- ``eval/distinct_values``: the number of distinct value vectors (rounded to 1e-6).
- ``eval/hv_fraction``: HV divided by the best HV possible, where the profile knows it: for
  Fruit-Tree the HV of the non-dominated leaves for the first k nutrients (envs.md §1.1),
  computed from the env itself. That is the most a greedy (mode) evaluation can reach; the mean
  returns of a stochastic evaluation (``stochastic=True``, several episodes) are mixtures of
  leaves, not dominated by any single leaf, so their HV can exceed it (fraction above 1).
- ``eval/onr`` (several runs only): eq. 22, ``pcrl_core.onr`` over the runs' value sets.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import pcrl_core
from pcrl.envs.profiles import REACHER_MIN_STEP_REWARD
from pcrl.seeding import EVAL_KEY, derive_seed

#: A policy for evaluation: (obs (n, obs_dim) float64, p (n, m) float64) -> actions (n,) int.
PolicyFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass
class EvalResult:
    """The values of an agent on the test grid and the metrics computed from them."""

    prefs: np.ndarray
    """(K, m) test preferences."""
    values: np.ndarray
    """(K, m) mean return vector per test preference."""
    metrics: dict[str, Any] = field(default_factory=dict)
    """eval/... metrics."""


def rollout_values(
    policy: PolicyFn,
    make_envs: Callable[[int], Any],
    prefs: np.ndarray,
    episodes: int,
    gamma: float,
    num_envs: int,
    max_steps: int = 1_000_000,
) -> np.ndarray:
    """Mean (discounted with ``gamma``) return vector of ``episodes`` episodes per preference.

    The work items (preference, episode) are spread over a vector env of up to ``num_envs``
    envs; an env takes the next item when its episode ends (SAME_STEP autoreset). Runs with
    a policy that chooses all envs' actions in one call per step.
    """
    prefs = np.ascontiguousarray(prefs, dtype=np.float64)
    k, m = prefs.shape
    items = np.repeat(np.arange(k), episodes)
    n = int(min(num_envs, items.size))
    envs = make_envs(n)
    try:
        obs, _ = envs.reset()
        obs = np.asarray(obs, dtype=np.float64)
        assigned = items[:n].copy()
        next_item = n
        active = np.ones(n, dtype=bool)
        totals = np.zeros((k, m))
        running = np.zeros((n, m))
        discount = np.ones(n)
        for _ in range(max_steps):
            if not active.any():
                break
            actions = np.asarray(policy(obs, prefs[assigned]))
            obs, rewards, term, trunc, _ = envs.step(actions)
            obs = np.asarray(obs, dtype=np.float64)
            running += discount[:, None] * np.asarray(rewards, dtype=np.float64)
            discount *= gamma
            ended = (np.asarray(term, dtype=bool) | np.asarray(trunc, dtype=bool)) & active
            for i in np.flatnonzero(ended):
                totals[assigned[i]] += running[i]
                if next_item < items.size:
                    assigned[i] = items[next_item]
                    next_item += 1
                else:
                    active[i] = False
            running[ended] = 0.0
            discount[ended] = 1.0
        else:
            raise RuntimeError(f"rollout_values: episodes did not end within {max_steps} steps")
    finally:
        envs.close()
    return totals / episodes


def reference_point(config: Any) -> np.ndarray:
    """The HV reference point of a run's env (its profile's)."""
    return config.profile.reference_point(config)


def best_hypervolume(config: Any) -> float | None:
    """The largest HV any deterministic policy set can reach, where the env profile knows it."""
    return config.profile.best_hypervolume(config)


def compute_metrics(
    prefs: np.ndarray, values: np.ndarray, ref: np.ndarray, best_hv: float | None = None
) -> dict[str, Any]:
    """HV, CS, the number of distinct values and the HV fraction of a value set."""
    values = np.ascontiguousarray(values, dtype=np.float64)
    hv = float(pcrl_core.hypervolume(values, np.ascontiguousarray(ref, dtype=np.float64)))
    cs = float(np.mean([pcrl_core.cosine_similarity(p, v) for p, v in zip(prefs, values)]))
    distinct = int(np.unique(np.round(values, 6), axis=0).shape[0])
    metrics: dict[str, Any] = {
        "eval/hypervolume": hv,
        "eval/cosine_similarity": cs,
        "eval/distinct_values": distinct,
        "eval/num_preferences": int(prefs.shape[0]),
    }
    if best_hv is not None and best_hv > 0:
        metrics["eval/best_hypervolume"] = best_hv
        metrics["eval/hv_fraction"] = hv / best_hv
    return metrics


def evaluate(
    policy: PolicyFn, config: Any, *, episodes: int | None = None, resolution: float | None = None
) -> EvalResult:
    """Runs ``policy`` on the test grid of a run's env and computes the metrics."""
    prefs = np.asarray(pcrl_core.preference_grid(config.reward_dim, resolution or config.eval_resolution))
    episodes = episodes or config.eval_episodes
    seed = derive_seed(config.seed, EVAL_KEY, 5)
    profile = config.profile
    values = rollout_values(
        policy, lambda n: profile.make_vec(config, n, seed), prefs, episodes, config.eval_gamma, config.eval_envs
    )
    metrics = compute_metrics(prefs, values, reference_point(config), best_hypervolume(config))
    metrics["eval/episodes_per_preference"] = episodes
    return EvalResult(prefs=prefs, values=values, metrics=metrics)


def evaluate_agent(
    agent: Any,
    config: Any,
    *,
    stochastic: bool | None = None,
    episodes: int | None = None,
    resolution: float | None = None,
) -> EvalResult:
    """Evaluates a ``pcrl.Agent`` under a run's protocol, or under the one given.

    ``stochastic`` None means the run's own (``config.eval_stochastic``, with the run's
    ``eval_episodes``). A sampling evaluation asked for on a run whose own protocol is greedy gets
    the env profile's ``stochastic_eval_episodes`` (Fruit-Tree: 10, Table 13) unless ``episodes``
    says otherwise. Samples come from a generator seeded with the run seed, so the result repeats.
    """
    sample = config.eval_stochastic if stochastic is None else bool(stochastic)
    default = config.profile.stochastic_eval_episodes
    if sample and not config.eval_stochastic and episodes is None and default is not None:
        episodes = default
    result = evaluate(
        agent.policy_fn(deterministic=not sample, seed=config.seed), config, episodes=episodes, resolution=resolution
    )
    result.metrics["eval/stochastic"] = sample
    return result


def onr_across(value_sets: Sequence[np.ndarray]) -> list[float]:
    """ONR (eq. 22) of each value set against the union of all of them."""
    fronts = [np.ascontiguousarray(v, dtype=np.float64) for v in value_sets]
    return [float(x) for x in pcrl_core.onr(fronts)]


def eval_stem(config: Any, stochastic: bool, episodes: int | None, resolution: float | None) -> str:
    """File stem of an evaluation: ``eval`` for the run's own protocol, else one naming the protocol.

    A re-evaluation under another protocol (``pcrl eval --stochastic --episodes 10``) thus
    writes ``eval-stochastic-e10-r0.1.json`` beside the run's ``eval.json`` instead of
    replacing it.
    """
    episodes = episodes or config.eval_episodes
    resolution = resolution or config.eval_resolution
    if (
        stochastic == config.eval_stochastic
        and episodes == config.eval_episodes
        and resolution == config.eval_resolution
    ):
        return "eval"
    return f"eval-{'stochastic' if stochastic else 'mode'}-e{episodes}-r{resolution:g}"


def evaluate_run(
    run_dir: Any,
    *,
    episodes: int | None = None,
    stochastic: bool | None = None,
    resolution: float | None = None,
    which: str = "final",
) -> tuple[EvalResult, str]:
    """Evaluates the agent of a run directory; returns the result and its file stem (``eval_stem``).

    ``which="best"`` evaluates the best agent of a run trained with ``select_every``; its stem is
    ``best-<stem>``. Nothing is written (``write_eval(run_dir, result, stem)`` does that).
    """
    from pcrl.loading import load

    agent = load(run_dir, which=which)
    config = agent.config
    result = evaluate_agent(agent, config, stochastic=stochastic, episodes=episodes, resolution=resolution)
    stem = eval_stem(
        config, result.metrics["eval/stochastic"], int(result.metrics["eval/episodes_per_preference"]), resolution
    )
    if which == "best":
        stem = "best-" + stem
    return result, stem


def write_eval(run_dir: Any, result: EvalResult, stem: str = "eval") -> None:
    """Writes <stem>.json (metrics + values) and <stem>.csv (one row per test preference) atomically.

    The default stem gives the run's ``eval.json`` and ``eval.csv``.
    """
    from pathlib import Path

    from pcrl import io as pio

    run_dir = Path(run_dir)
    m = result.prefs.shape[1]
    payload = dict(result.metrics)
    payload["prefs"] = result.prefs.tolist()
    payload["values"] = result.values.tolist()
    json_name = pio.EVAL_JSON if stem == "eval" else f"{stem}.json"
    csv_name = pio.EVAL_CSV if stem == "eval" else f"{stem}.csv"
    pio.atomic_write_json(run_dir / json_name, payload)
    header = [f"p{i}" for i in range(m)] + [f"v{i}" for i in range(m)] + ["cosine_similarity"]
    rows = []
    for p, v in zip(result.prefs, result.values):
        rows.append([f"{x:.6g}" for x in p] + [f"{x:.9g}" for x in v] + [f"{pcrl_core.cosine_similarity(p, v):.9g}"])
    pio.atomic_write_csv(run_dir / csv_name, header, rows)


__all__ = [
    "EvalResult",
    "REACHER_MIN_STEP_REWARD",
    "rollout_values",
    "reference_point",
    "best_hypervolume",
    "compute_metrics",
    "evaluate",
    "evaluate_agent",
    "eval_stem",
    "evaluate_run",
    "onr_across",
    "write_eval",
]
