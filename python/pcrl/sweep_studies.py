"""The paper's studies as sweeps: ``pcrl reproduce NAME [--budget F]`` runs one and writes its report.

Each study is a grid of ``pcrl.sweep`` with the paper's settings: its env, its methods, 5 seeds
(App. D: "We run 5 seeds for each environment setting") and the env's paper preset (Tables 12
and 13, with the changes ``pcrl.presets`` documents). Studies that need what pcrl does not have
yet are listed too, and asking for one is an error that says what is missing.

``budget`` scales the training budget of every run: for PPO the number of preference samples N
(Alg. 2), for TD3 the total env steps. The scaled value is rounded to a whole number of rounds
(PPO: a round draws ``num_envs`` preferences; TD3: ``steps_per_round`` steps), and is at least
one round: Fruit-Tree's N = 3000 with 10 envs becomes 300 at ``budget=0.1`` (30 rounds),
MO-Reacher's 600 becomes 60 (6 rounds). Everything else (episodes per preference, the lambda
schedule per update, the evaluation) stays the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from pcrl.config import ALGOS, build_config
from pcrl.sweep_grid import Grid

#: The seeds of every study (App. D: 5 seeds per setting).
PAPER_SEEDS = [0, 1, 2, 3, 4]


@dataclass(frozen=True)
class Study:
    """One of the paper's studies as a sweep."""

    name: str
    """The name given to ``pcrl reproduce``."""
    description: str
    """One line for ``pcrl reproduce --help`` and the report."""
    envs: tuple[str, ...] = ()
    """The envs of the sweep."""
    settings: dict[str, list[Any]] = field(default_factory=dict)
    """The grid's settings (methods, seeds, reward_dims, anything fixed)."""
    preset: str | None = None
    """The preset (None: each env's paper preset)."""
    algo: str | None = None
    """The training algorithm the study needs (checked against ``pcrl.config.ALGOS``)."""
    missing: str | None = None
    """What pcrl lacks for this study (None when it can run, given ``algo``)."""
    runner: str | None = None
    """The module that runs the study itself when it is not a sweep (``pcrl reproduce`` calls it), or None."""

    def unavailable(self) -> str | None:
        """Why the study cannot run with this pcrl, or None."""
        if self.missing:
            return self.missing
        if self.algo is not None and self.algo not in ALGOS:
            return f"it trains with {self.algo}, which this pcrl does not have yet"
        return None


#: Every study, by name.
STUDIES: dict[str, Study] = {
    "table1": Study(
        "table1",
        "Table 1: Fruit-Tree (depth 6) with 3-6 objectives, PreCo, LS and SDMGrad, 5 seeds; each run "
        "keeps its best agent (select_every 10) as App. D does, and its final one",
        envs=("fruit-tree",),
        settings={
            "reward_dim": [3, 4, 5, 6],
            "method": ["preco", "ls", "sdmgrad"],
            "seed": list(PAPER_SEEDS),
            "select_every": [10],
        },
        algo="ppo",
    ),
    "table11": Study(
        "table11",
        "Table 11: MO-Reacher (4 objectives), the paper's seven methods, 5 seeds, final agents",
        envs=("mo-reacher",),
        settings={
            "method": ["ls", "sdmgrad", "capql-style", "pdmorl-style", "epo", "cagrad", "preco"],
            "seed": list(PAPER_SEEDS),
        },
        algo="ppo",
    ),
    "table7": Study(
        "table7",
        "Table 7: MO-Ant with 2 objectives, LS, SDMGrad, EPO, CAGrad and PreCo, 5 seeds",
        envs=("mo-ant-2obj",),
        settings={"method": ["ls", "sdmgrad", "epo", "cagrad", "preco"], "seed": list(PAPER_SEEDS)},
        algo="td3",
    ),
    "table9": Study(
        "table9",
        "Table 9: MO-Hopper with 2 objectives, LS, SDMGrad, EPO, CAGrad and PreCo, 5 seeds",
        envs=("mo-hopper-2obj",),
        settings={"method": ["ls", "sdmgrad", "epo", "cagrad", "preco"], "seed": list(PAPER_SEEDS)},
        algo="td3",
    ),
    "table2": Study(
        "table2",
        "Table 2: Fruit-Tree 6-D, morl-baselines' GPI-LS, Envelope and PCN beside PreCo, seeds 0-2, pcrl's "
        "evaluation (greedy; stochastic 10 episodes where the policy samples); needs pip install 'pcrl[external]'",
        runner="pcrl.external.morl_baselines",
    ),
    "table6": Study(
        "table6",
        "Table 6 on Fruit-Tree 6-D: off-policy PreCo with HER and a Q-buffer against the Q-Pensieve-style "
        "baseline (LS + HER + Q-buffer), seeds 0-2, sac-discrete at 30 000 env steps (the paper states no budget; "
        "bench/RESULTS.md, issue 16)",
        envs=("fruit-tree",),
        settings={
            "algo": ["sac-discrete"],
            "reward_dim": [6],
            "method": ["preco", "ls"],
            "seed": [0, 1, 2],
            "her": [4],
            "q_buffer": [5],
            "q_buffer_every": [500],
            "total_steps": [30_000],
            "steps_per_round": [1200],
            "start_steps": [1200],
            "steps_per_update": [2],
            "batch_size": [64],
            "hidden_units": [64],
        },
        algo="sac-discrete",
    ),
    "ls-failure": Study(
        "ls-failure",
        "The paper's LS collapse (issue 19, item 4): Fruit-Tree 3 and 6 objectives, PreCo and LS, 5 seeds, "
        "Table 13 exactly (fruit-tree-table13), each of the authors'-code choices alone, all together and none "
        "(authors_code); final agents",
        envs=("fruit-tree",),
        settings={
            "reward_dim": [3, 6],
            "method": ["preco", "ls"],
            "seed": list(PAPER_SEEDS),
            "authors_code": ["none", "similarity", "entropy", "sphere", "stochastic-eval", "all"],
        },
        preset="fruit-tree-table13",
        algo="ppo",
    ),
}


def _rounded_budget(value: int, unit: int, budget: float) -> int:
    # budget x value rounded to a whole number of units (rounds), at least one.
    return max(1, round(budget * value / unit)) * unit


def study_grid(name: str, budget: float = 1.0) -> Grid:
    """The sweep grid of study ``name`` with its training budget scaled by ``budget`` (see the module doc).

    Raises ValueError for an unknown name, a study pcrl cannot run yet (saying what it lacks) or a
    budget that is not a positive number.
    """
    if name not in STUDIES:
        raise ValueError(f"study: expected one of {', '.join(STUDIES)}, got {name!r}")
    study = STUDIES[name]
    why = study.unavailable()
    if why:
        raise ValueError(f"study {name} ({study.description}): {why}")
    if study.runner is not None:
        raise ValueError(f"study {name}: it is not a sweep; {study.runner} runs it (pcrl reproduce {name})")
    if not (isinstance(budget, (int, float)) and budget > 0):
        raise ValueError(f"budget: expected a number > 0, got {budget!r}")
    settings = {k: list(v) for k, v in study.settings.items()}
    if budget != 1.0:
        # The budget field of each env's algorithm, from the config the study's preset gives.
        for env in study.envs:
            hp = build_config(env, study.preset, {"algo": study.algo} if study.algo else {}).algo_config
            if hasattr(hp, "num_preference_samples"):
                key, value = "num_preference_samples", _rounded_budget(hp.num_preference_samples, hp.num_envs, budget)
            elif hasattr(hp, "total_steps"):
                key, value = "total_steps", _rounded_budget(hp.total_steps, hp.steps_per_round, budget)
            else:
                raise ValueError(f"budget: the {type(hp).__name__} of {env} has no budget setting to scale")
            if key in study.settings:
                # A budget the study fixes itself (table6's 30 000 steps) is scaled from that value.
                unit = study.settings.get("steps_per_round", [getattr(hp, "steps_per_round", 1)])[0]
                unit = unit if key == "total_steps" else hp.num_envs
                settings[key] = [_rounded_budget(study.settings[key][0], unit, budget)]
                continue
            if key in settings and settings[key] != [value]:
                raise ValueError(f"budget: the study's envs scale {key} to different values")
            settings[key] = [value]
    return Grid(envs=list(study.envs), preset=study.preset, settings=settings)


def describe_studies() -> str:
    """Every study, one line each, with what it lacks where it cannot run."""
    lines = []
    for study in STUDIES.values():
        why = study.unavailable()
        note = f" (not yet: {why})" if why else f" (not a sweep: {study.runner} runs it)" if study.runner else ""
        lines.append(f"{study.name}: {study.description}{note}")
    return "\n".join(lines)


__all__ = ["PAPER_SEEDS", "Study", "STUDIES", "study_grid", "describe_studies"]
