"""Table 2 of the paper against morl-baselines: its algorithms trained on Fruit-Tree, scored by pcrl.evaluate.

The algorithms (morl-baselines 1.3.0, the optional extra ``pcrl[external]``, wandb off):

- ``gpi-ls`` and ``gpi-pd`` (Alegre et al., 2023) and ``envelope`` (Yang et al., 2019) learn a
  Q-function conditioned on a weight vector w; their policy for a test preference p is the
  library's own ``agent.eval(obs, w=p)`` (GPI over the learned weight support for GPI-LS/PD, the
  greedy scalarized action for Envelope). Their actions are greedy, so only the greedy
  evaluation applies to them.
- ``pcn`` (Reymond et al., 2022) learns a set: a network conditioned on a command (a desired
  return and horizon) and a buffer of episodes. Its members are the commands PCN's own
  ``evaluate`` runs (the ``num_points_pf`` best buffer episodes by its crowding rule, each
  commanded with its own return and length); a member's value is the return its greedy episode
  achieves. For each test preference p the policy runs the member of largest utility p . v (the
  linear utility morl-baselines scores a set-based front with, its expected-utility metric);
  ``member_rule="cosine"`` picks the member of largest cos(p, v) instead. Commands follow
  PCN's own execution: the horizon counts down one per step (at least 1) and the desired return
  loses each reward, which on Fruit-Tree is zero before the leaf, so the command at a node is the
  member's return (clipped to ``max_return`` after the first step, as PCN does) and its horizon
  less the node's row. PCN's actions are a categorical distribution: greedy takes its mode,
  stochastic samples it (the paper's 10-episode protocol).

Training uses MO-Gymnasium's ``fruit-tree-v0`` (depth 6, 6 objectives), the env morl-baselines
users run; the evaluation runs pcrl's native Fruit-Tree, which is step for step the same env
(``pcrl.envs.fruit_tree``), on the test grid of ``pcrl.evaluate`` (resolution 0.1: 3003
preferences for 6 objectives), greedy with one episode per preference and, for the policies that
sample, stochastic with 10. The budget is PreCo's paper budget in env steps (3000 preference
samples x 20 episodes x 6 steps = 360 000) times ``budget``.

``run_table2`` trains every (algorithm, seed) into ``OUT/runs/<algo>-s<seed>`` (a finished one,
with its result.json, is not trained again), PreCo with ``pcrl.train`` at the same scaled
budget, and writes ``OUT/table2.md`` and ``OUT/table2.csv`` beside the paper's Table 2.
"""

from __future__ import annotations

import contextlib
import csv
import importlib
import os
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pcrl.evaluate import PolicyFn

#: The extra that installs morl-baselines (``pip install 'pcrl[external]'``).
EXTRA = "external"
#: The pinned requirement of that extra.
REQUIREMENT = "morl-baselines==1.3.0"
#: The morl-baselines algorithms this adapter trains.
EXTERNAL_ALGOS = ("gpi-ls", "gpi-pd", "envelope", "pcn")
#: The morl-baselines module of each external algorithm.
ALGO_MODULES = {
    "gpi-ls": "morl_baselines.multi_policy.gpi_pd.gpi_pd",
    "gpi-pd": "morl_baselines.multi_policy.gpi_pd.gpi_pd",
    "envelope": "morl_baselines.multi_policy.envelope.envelope",
    "pcn": "morl_baselines.multi_policy.pcn.pcn",
}
#: Every method of Table 2 here: the external algorithms and pcrl's PreCo.
TABLE2_METHODS = (*EXTERNAL_ALGOS, "preco")
#: The methods ``run_table2`` runs when none are named.
DEFAULT_METHODS = ("gpi-ls", "envelope", "pcn", "preco")
#: PreCo's paper budget on Fruit-Tree in env steps: 3000 preference samples x 20 episodes x depth 6.
PAPER_STEPS = 3000 * 20 * 6
#: Fruit-Tree's depth and number of objectives in Table 2.
DEPTH, REWARD_DIM = 6, 6
#: The rules that pick a set-based algorithm's member for a test preference.
MEMBER_RULES = ("utility", "cosine")
#: Table 2 of the paper: HV (1e3) and CS, mean and std over 5 seeds.
PAPER_TABLE2 = (
    ("LS/GPI-LS", 5.74, 0.88, 0.72, 0.01),
    ("CAPQL (entropy coef 0.01)", 5.95, 1.12, 0.72, 0.02),
    ("PDMORL (with HER)", 9.30, 0.08, 0.89, 0.05),
    ("EPO", 14.97, 2.29, 0.77, 0.03),
    ("PreCo", 15.61, 0.75, 0.78, 0.03),
)
#: Which paper row each method of this table sits beside.
PAPER_ROW = {"gpi-ls": "LS/GPI-LS", "gpi-pd": "LS/GPI-LS", "preco": "PreCo"}


class MissingExtraError(ImportError):
    """morl-baselines is not installed; the message names the extra that installs it."""


def require() -> Any:
    """Imports morl-baselines (wandb off) and returns the module; MissingExtraError when it is absent."""
    os.environ.setdefault("WANDB_MODE", "disabled")
    try:
        # The algorithms' modules, once, with their dependencies' deprecation warnings (wandb's telemetry) quiet.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            for name in ALGO_MODULES.values():
                importlib.import_module(name)
        return importlib.import_module("morl_baselines")
    except ImportError as error:
        raise MissingExtraError(
            f"Table 2 needs morl-baselines ({REQUIREMENT}), the optional extra {EXTRA!r}: "
            f"pip install 'pcrl[{EXTRA}]' (got: {error})"
        ) from None


def scaled_steps(budget: float) -> int:
    """The env steps of one external run at ``budget`` times PreCo's paper budget (at least one episode)."""
    if not (isinstance(budget, (int, float)) and budget > 0):
        raise ValueError(f"budget: expected a number > 0, got {budget!r}")
    return max(DEPTH, round(PAPER_STEPS * budget))


def scaled_preference_samples(budget: float, num_envs: int = 10) -> int:
    """PreCo's preference samples at ``budget`` (3000 x budget, whole rounds of ``num_envs``, at least one)."""
    return max(1, round(3000 * budget / num_envs)) * num_envs


def weight_policy(agent: Any) -> PolicyFn:
    """The batched (obs, p) -> actions policy of a weight-conditioned algorithm: ``agent.eval(obs, p)`` per row."""

    def policy(obs: np.ndarray, prefs: np.ndarray) -> np.ndarray:
        # One library call per env: its eval takes a single observation and weight.
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float32))
        prefs = np.atleast_2d(np.asarray(prefs, dtype=np.float32))
        return np.array([int(agent.eval(o, w)) for o, w in zip(obs, prefs)], dtype=np.int64)

    return policy


def pick_members(values: np.ndarray, prefs: np.ndarray, rule: str = "utility") -> np.ndarray:
    """Index of the member (row of ``values``) each preference (row of ``prefs``) runs under ``rule``.

    ``utility``: the largest p . v; ``cosine``: the largest cos(p, v) (a zero value has cosine 0).
    Ties go to the first member.
    """
    if rule not in MEMBER_RULES:
        raise ValueError(f"rule: expected one of {', '.join(MEMBER_RULES)}, got {rule!r}")
    values = np.asarray(values, dtype=np.float64)
    prefs = np.asarray(prefs, dtype=np.float64)
    if values.ndim != 2 or prefs.ndim != 2 or values.shape[1] != prefs.shape[1] or len(values) == 0:
        raise ValueError(f"values, prefs: expected (n >= 1, m) and (K, m) arrays, got {values.shape} and {prefs.shape}")
    if rule == "utility":
        return np.argmax(prefs @ values.T, axis=1)
    # Unit vectors of both; a zero member stays zero.
    norms = np.linalg.norm(values, axis=1, keepdims=True)
    unit_v = np.divide(values, norms, out=np.zeros_like(values), where=norms > 0)
    unit_p = prefs / np.linalg.norm(prefs, axis=1, keepdims=True)
    return np.argmax(unit_p @ unit_v.T, axis=1)


#: A command-conditioned action function: (obs (n, d), returns (n, m), horizons (n,), deterministic, rng) -> actions.
CommandActFn = Callable[[np.ndarray, np.ndarray, np.ndarray, bool, np.random.Generator], np.ndarray]


@dataclass
class SetPolicy:
    """The preference-conditioned policy of a set-based algorithm: each p runs the member its rule picks.

    A member is a command (a desired return and horizon) with the value its greedy episode reached.
    At a Fruit-Tree node [row, col] the command is the member's return (clipped to ``max_return``
    from row 1 on) and horizon max(horizon - row, 1): PCN's own countdown, whose rewards are zero
    before the leaf.
    """

    commands: np.ndarray
    """(n, m) desired returns of the members."""
    horizons: np.ndarray
    """(n,) desired horizons of the members at the root."""
    values: np.ndarray
    """(n, m) value each member reached (what the rule compares)."""
    act: CommandActFn
    """The algorithm's command-conditioned action function."""
    max_return: np.ndarray
    """(m,) the upper clip of a desired return after the first step."""
    rule: str = "utility"
    """How a preference picks its member (``MEMBER_RULES``)."""

    def members_for(self, prefs: np.ndarray) -> np.ndarray:
        """The member index each preference runs."""
        return pick_members(self.values, prefs, self.rule)

    def policy_fn(self, *, deterministic: bool = True, seed: int = 0) -> PolicyFn:
        """A batched (obs, p) -> actions function for pcrl.evaluate; sampling draws from a generator seeded ``seed``."""
        rng = np.random.default_rng(seed)

        def policy(obs: np.ndarray, prefs: np.ndarray) -> np.ndarray:
            obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
            chosen = self.members_for(np.atleast_2d(prefs))
            # The command at this node: PCN's countdown from the member's root command.
            row = obs[:, 0]
            returns = self.commands[chosen].astype(np.float32)
            later = row >= 1
            returns[later] = np.minimum(returns[later], self.max_return)
            horizons = np.maximum(self.horizons[chosen] - row, 1.0).astype(np.float32)
            return np.asarray(self.act(obs, returns, horizons, deterministic, rng), dtype=np.int64)

        return policy


def pcn_act_fn(agent: Any) -> CommandActFn:
    """The batched command-conditioned action function of a morl-baselines PCN (its network, one call per step)."""
    import torch

    def act(
        obs: np.ndarray, returns: np.ndarray, horizons: np.ndarray, deterministic: bool, rng: np.random.Generator
    ) -> np.ndarray:
        with torch.no_grad():
            log_probs = agent.model(
                torch.as_tensor(obs, dtype=torch.float32),
                torch.as_tensor(returns, dtype=torch.float32),
                torch.as_tensor(horizons, dtype=torch.float32).unsqueeze(1),
            ).numpy()
        if deterministic:
            return np.argmax(log_probs, axis=1)
        # One categorical draw per row by inverse CDF.
        probs = np.exp(log_probs.astype(np.float64))
        cdf = np.cumsum(probs / probs.sum(axis=1, keepdims=True), axis=1)
        return np.minimum((cdf < rng.random((len(cdf), 1))).sum(axis=1), probs.shape[1] - 1)

    return act


def pcn_set_policy(agent: Any, env: Any, max_return: np.ndarray, n: int = 100, rule: str = "utility") -> SetPolicy:
    """The members of a trained PCN as PCN's ``evaluate`` runs them, with the values their greedy episodes reach."""
    n = min(n, len(agent.experience_replay))
    episodes = agent._nlargest(n)
    commands = np.array([e[2][0].reward for e in episodes], dtype=np.float32)
    horizons = np.array([len(e[2]) for e in episodes], dtype=np.float32)
    values = []
    for command, horizon in zip(commands, horizons):
        # PCN's own greedy episode under this command; its first transition holds the return.
        transitions = agent._run_episode(env, command, np.float32(horizon), max_return, eval_mode=True)
        values.append(np.sum([t.reward for t in transitions], axis=0))
    return SetPolicy(
        commands=commands,
        horizons=horizons,
        values=np.asarray(values, dtype=np.float64),
        act=pcn_act_fn(agent),
        max_return=np.asarray(max_return, dtype=np.float32),
        rule=rule,
    )


def make_env(seed: int) -> Any:
    """MO-Gymnasium's Fruit-Tree (depth 6, 6 objectives) with its action space seeded."""
    import mo_gymnasium

    env = mo_gymnasium.make("fruit-tree-v0", depth=DEPTH)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return env


def fruit_tree_max_return() -> np.ndarray:
    """Each nutrient's largest leaf value (PCN's clip of a desired return)."""
    from pcrl.envs.fruit_tree import FruitTreeEnv

    return FruitTreeEnv(depth=DEPTH, reward_dim=REWARD_DIM).leaf_returns(1.0).max(axis=0).astype(np.float32)


@dataclass
class Trained:
    """A trained external algorithm and what pcrl evaluates it with."""

    agent: Any
    """The morl-baselines agent."""
    greedy: PolicyFn
    """Its greedy preference-conditioned policy."""
    stochastic: PolicyFn | None
    """Its sampling policy (None where the algorithm's policy is greedy)."""
    info: dict[str, Any]
    """Settings and sizes worth recording (members, weight support)."""


def train_external(algo: str, steps: int, seed: int, member_rule: str = "utility") -> Trained:
    """Trains morl-baselines' ``algo`` for ``steps`` env steps on Fruit-Tree and wraps its policy.

    Library defaults throughout except: wandb logging off, CPU, ``seed``; GPI-LS/PD run
    min(10 000, steps // 3) steps per weight iteration (the default 10 000 leaves no iteration at
    small budgets; in 6-D each iteration's linear-support step costs minutes, so at least 3
    iterations rather than more) and save no checkpoints; PCN scales returns and horizon by 0.1 (Fruit-Tree's
    nutrients lie in [0, 10], its horizon is 6) and clips desired returns at the leaves' maxima.
    """
    if algo not in EXTERNAL_ALGOS:
        raise ValueError(f"algo: expected one of {', '.join(EXTERNAL_ALGOS)}, got {algo!r}")
    require()
    import torch

    # The library's nets draw from torch's global generator, its exploration from numpy's and its own.
    torch.manual_seed(seed)
    np.random.seed(seed)
    env, eval_env = make_env(seed), make_env(seed + 1)
    ref = np.zeros(REWARD_DIM)
    info: dict[str, Any] = {"steps": steps}
    if algo == "envelope":
        from morl_baselines.multi_policy.envelope.envelope import Envelope

        agent = Envelope(env, log=False, seed=seed, device="cpu")
        agent.train(total_timesteps=steps, eval_env=None, ref_point=ref)
        return Trained(agent, weight_policy(agent), None, info)
    if algo in ("gpi-ls", "gpi-pd"):
        from morl_baselines.multi_policy.gpi_pd.gpi_pd import GPILS, GPIPD

        cls = GPILS if algo == "gpi-ls" else GPIPD
        agent = cls(env, log=False, seed=seed, device="cpu")
        per_iter = max(1, min(10_000, steps // 3))
        agent.train(
            total_timesteps=steps, eval_env=eval_env, ref_point=ref, timesteps_per_iter=per_iter, checkpoints=False
        )
        info.update(timesteps_per_iter=per_iter, weight_support=len(agent.weight_support))
        return Trained(agent, weight_policy(agent), None, info)
    from morl_baselines.multi_policy.pcn.pcn import PCN

    max_return = fruit_tree_max_return()
    agent = PCN(env, scaling_factor=np.full(REWARD_DIM + 1, 0.1), log=False, seed=seed, device="cpu")
    agent.train(total_timesteps=steps, eval_env=eval_env, ref_point=ref, max_return=max_return)
    members = pcn_set_policy(agent, eval_env, max_return, rule=member_rule)
    info.update(members=len(members.values), member_rule=member_rule)
    return Trained(
        agent, members.policy_fn(deterministic=True), members.policy_fn(deterministic=False, seed=seed), info
    )


def eval_config(seed: int) -> Any:
    """pcrl's Fruit-Tree config (depth 6, 6 objectives, the paper preset) whose evaluation scores every method."""
    from pcrl.config import build_config

    return build_config("fruit-tree", None, {"reward_dim": REWARD_DIM, "depth": DEPTH, "seed": seed})


def _scores(result: Any) -> dict[str, Any]:
    # The metrics a table row reads, from one pcrl.evaluate result.
    keys = ("eval/hypervolume", "eval/cosine_similarity", "eval/distinct_values", "eval/hv_fraction")
    return {key.split("/", 1)[1]: result.metrics[key] for key in keys if key in result.metrics}


@contextlib.contextmanager
def _in_directory(path: Path, log: Path) -> Any:
    # Runs the block in ``path`` (PCN saves its model under ./weights) with stdout in ``log``.
    here = os.getcwd()
    with open(log, "a") as stream, contextlib.redirect_stdout(stream):
        os.chdir(path)
        try:
            yield
        finally:
            os.chdir(here)


def run_one(method: str, seed: int, budget: float, run_dir: Path, member_rule: str = "utility") -> dict[str, Any]:
    """Trains and evaluates one (method, seed) into ``run_dir`` and returns its record (result.json)."""
    from pcrl import io as pio
    from pcrl.evaluate import evaluate, evaluate_agent, write_eval

    result_path = run_dir / "result.json"
    if result_path.exists():
        return pio.read_json(result_path)
    if method not in TABLE2_METHODS:
        raise ValueError(f"method: expected one of {', '.join(TABLE2_METHODS)}, got {method!r}")
    run_dir.mkdir(parents=True, exist_ok=True)
    config = eval_config(seed)
    record: dict[str, Any] = {"method": method, "seed": seed, "budget": budget}
    start = time.perf_counter()
    if method == "preco":
        import pcrl

        samples = scaled_preference_samples(budget, config.algo_config.num_envs)
        overrides = {"reward_dim": REWARD_DIM, "depth": DEPTH, "seed": seed, "method": "preco"}
        overrides["num_preference_samples"] = samples
        from pcrl.config import build_config

        run_config = build_config("fruit-tree", None, overrides)
        pcrl.train(run_config, run_dir / "pcrl", resume=True, plots=False, progress=False)
        agent = pcrl.load(run_dir / "pcrl")
        record["train_seconds"] = time.perf_counter() - start
        hp = run_config.algo_config
        record["env_steps"] = samples * hp.episodes_per_preference * DEPTH
        greedy = evaluate_agent(agent, run_config, stochastic=False)
        stochastic = evaluate_agent(agent, run_config, stochastic=True)
    else:
        steps = scaled_steps(budget)
        with _in_directory(run_dir, run_dir / "train.log"):
            trained = train_external(method, steps, seed, member_rule)
        record["train_seconds"] = time.perf_counter() - start
        record["env_steps"] = steps
        record.update(trained.info)
        greedy = evaluate(trained.greedy, config, episodes=1)
        stochastic = None
        if trained.stochastic is not None:
            stochastic = evaluate(trained.stochastic, config, episodes=config.profile.stochastic_eval_episodes)
    write_eval(run_dir, greedy, "eval-greedy")
    record["greedy"] = _scores(greedy)
    if stochastic is not None:
        write_eval(run_dir, stochastic, "eval-stochastic")
        record["stochastic"] = _scores(stochastic)
    pio.atomic_write_json(result_path, record)
    return record


def _mean_std(values: Sequence[float]) -> str:
    # "mean ± std" over seeds (std with ddof 1; one value alone).
    if not values:
        return "-"
    if len(values) == 1:
        return f"{values[0]:.4g}"
    return f"{np.mean(values):.4g} ± {np.std(values, ddof=1):.3g}"


def table_rows(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per method (TABLE2_METHODS order): seeds, budget, HV (1e3), CS, distinct values per protocol."""
    rows = []
    for method in TABLE2_METHODS:
        mine = sorted((r for r in records if r["method"] == method), key=lambda r: r["seed"])
        if not mine:
            continue
        row: dict[str, Any] = {
            "method": method,
            "seeds": ",".join(str(r["seed"]) for r in mine),
            "env_steps": ",".join(sorted({str(r["env_steps"]) for r in mine})),
            "train_seconds": _mean_std([r["train_seconds"] for r in mine]),
        }
        for protocol in ("greedy", "stochastic"):
            scored = [r[protocol] for r in mine if protocol in r]
            row[f"{protocol}_hv_1e3"] = _mean_std([s["hypervolume"] / 1e3 for s in scored])
            row[f"{protocol}_cs"] = _mean_std([s["cosine_similarity"] for s in scored])
            row[f"{protocol}_distinct"] = "/".join(str(s["distinct_values"]) for s in scored) or "-"
        row["paper"] = PAPER_ROW.get(method, "-")
        rows.append(row)
    return rows


def write_table(out: Path, records: Sequence[dict[str, Any]]) -> list[Path]:
    """Writes ``out/table2.md`` (this table, then the paper's) and ``out/table2.csv``; returns their paths."""
    rows = table_rows(records)
    columns = list(rows[0]) if rows else ["method"]
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "table2.csv"
    with open(csv_path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        "# Table 2: Fruit-Tree 6-D (depth 6), pcrl's evaluation (test grid 0.1, 3003 preferences)",
        "",
        "| method | seeds | env steps | train s | HV 1e3 greedy | CS greedy | distinct greedy | "
        "HV 1e3 stochastic (10 ep) | CS stochastic | beside the paper's |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['method']} | {row['seeds']} | {row['env_steps']} | {row['train_seconds']} | "
            f"{row['greedy_hv_1e3']} | {row['greedy_cs']} | {row['greedy_distinct']} | "
            f"{row['stochastic_hv_1e3']} | {row['stochastic_cs']} | {row['paper']} |"
        )
    lines += ["", "The paper's Table 2 (5 seeds):", "", "| method | HV 1e3 | CS |", "|---|---|---|"]
    for name, hv, hv_std, cs, cs_std in PAPER_TABLE2:
        lines.append(f"| {name} | {hv:.2f} ± {hv_std:.2f} | {cs:.2f} ± {cs_std:.2f} |")
    md_path = out / "table2.md"
    md_path.write_text("\n".join(lines) + "\n")
    return [md_path, csv_path]


def run_table2(
    out: str | os.PathLike,
    budget: float = 1.0,
    seeds: Sequence[int] = (0, 1, 2),
    methods: Sequence[str] = DEFAULT_METHODS,
    member_rule: str = "utility",
) -> list[Path]:
    """Trains and evaluates every (method, seed) of Table 2 into ``out`` and writes the table; returns its files.

    Every method gets ``budget`` times PreCo's paper budget (360 000 env steps); finished runs are
    read back, not trained again. Raises MissingExtraError when an external method is asked for
    and morl-baselines is absent, before anything trains.
    """
    unknown = [m for m in methods if m not in TABLE2_METHODS]
    if unknown or not methods:
        raise ValueError(f"methods: expected names among {', '.join(TABLE2_METHODS)}, got {list(methods)}")
    if member_rule not in MEMBER_RULES:
        raise ValueError(f"member_rule: expected one of {', '.join(MEMBER_RULES)}, got {member_rule!r}")
    scaled_steps(budget)
    if any(m in EXTERNAL_ALGOS for m in methods):
        require()
    import torch

    # Single-threaded, as every pcrl worker.
    torch.set_num_threads(1)
    out = Path(out)
    records = []
    for method in methods:
        for seed in seeds:
            run_dir = out / "runs" / f"{method}-s{seed}"
            records.append(run_one(method, int(seed), budget, run_dir, member_rule))
            print(f"{method} seed {seed}: {records[-1]['greedy']}", flush=True)
    # Every finished run in the directory goes into the table, also those of earlier calls.
    from pcrl import io as pio

    every = [pio.read_json(p) for p in sorted((out / "runs").glob("*/result.json"))]
    return write_table(out, every)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pcrl.external.morl_baselines``: ``run_table2`` with its options as flags."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m pcrl.external.morl_baselines", description=run_table2.__doc__)
    parser.add_argument("--out", required=True, help="the table's directory (runs under OUT/runs)")
    parser.add_argument("--budget", type=float, default=1.0, help="fraction of 360 000 env steps (default 1)")
    parser.add_argument("--seeds", default="0,1,2", help="comma list of seeds (default 0,1,2)")
    parser.add_argument(
        "--methods", default=",".join(DEFAULT_METHODS), help=f"comma list of {', '.join(TABLE2_METHODS)}"
    )
    parser.add_argument("--member-rule", default="utility", choices=MEMBER_RULES, help="how PCN picks a member per p")
    args = parser.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    paths = run_table2(args.out, args.budget, seeds, args.methods.split(","), args.member_rule)
    for path in paths:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
