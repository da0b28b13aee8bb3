"""The paper's reported results as data, so that summaries and reports can quote them.

Every number here was read from the paper's text (``shared/paper/pcrl-preco-paper.txt``; mean ±
std over 5 seeds, each seed's best agent, App. D) and converted from the printed unit to a plain
number: "15.61" in Table 1 (HV in units of 1e3) is stored as 15610.0. The text extraction of
the tables is partly garbled; each table's block below says what was read, how it was
cross-checked and what was left out.

Settings as pcrl names them: Fruit-Tree is ``fruit-tree`` with reward_dim 3-6 (the paper does not
state the depth; App. D.4's 3-objective values [4.71, 5.39, 5.40] and [4.01, 7.17, 1.47] are
depth-6 leaves, pcrl's default, and no depth-5 or depth-7 leaf is near them); the paper's
MO-Ant and MO-Hopper have 2 objectives (App. C.1: x / y velocity, forward / jump), pcrl's
``mo-ant-2obj`` and ``mo-hopper-2obj``. The paper states no HV reference point for MO-Reacher,
MO-Ant or MO-Hopper, so only ratios of HVs compare with pcrl's there (``PAPER_NOTES``).

``paper_result(env, reward_dim, method)`` returns a dict with keys among ``hypervolume``,
``hypervolume_std``, ``cosine_similarity``, ``cosine_similarity_std`` and ``source`` (the
table, e.g. "Table 1"), or None where the paper reports nothing readable for that setting.
"""

from __future__ import annotations

from typing import Any

#: (env, reward_dim, method) -> (HV mean, HV std, CS mean, CS std, source); None for a value not given.
_Row = tuple[float | None, float | None, float | None, float | None, str]

# Table 1: Fruit-Tree, "HV|CS", HV in units of 1e3 (x 1000 here). The 3D, 5D and 6D columns
# were read for all five methods; the 6D entries agree with Tables 2 and 4, and bench/RESULTS.md
# quotes the same PreCo values (0.15e3 / 4.33e3 / 15.61e3, CS 0.84 / 0.87 / 0.78). The 4D column
# survives only for LS and SDMGrad (the extraction dropped EPO's, CAGrad's and PreCo's cells),
# so those three are left out at 4D.
_TABLE1: dict[tuple[int, str], _Row] = {
    (3, "ls"): (120.0, 10.0, 0.78, 0.03, "Table 1"),
    (3, "sdmgrad"): (140.0, 10.0, 0.78, 0.03, "Table 1"),
    (3, "epo"): (150.0, 10.0, 0.84, 0.02, "Table 1"),
    (3, "cagrad"): (140.0, 20.0, 0.78, 0.02, "Table 1"),
    (3, "preco"): (150.0, 10.0, 0.84, 0.02, "Table 1"),
    (4, "ls"): (330.0, 130.0, 0.76, 0.05, "Table 1"),
    (4, "sdmgrad"): (660.0, 20.0, 0.72, 0.00, "Table 1"),
    (5, "ls"): (1590.0, 290.0, 0.74, 0.01, "Table 1"),
    (5, "sdmgrad"): (2740.0, 90.0, 0.66, 0.01, "Table 1"),
    (5, "epo"): (3980.0, 480.0, 0.86, 0.03, "Table 1"),
    (5, "cagrad"): (1230.0, 140.0, 0.69, 0.01, "Table 1"),
    (5, "preco"): (4330.0, 210.0, 0.87, 0.01, "Table 1"),
    (6, "ls"): (5740.0, 880.0, 0.72, 0.01, "Table 1"),
    (6, "sdmgrad"): (13300.0, 150.0, 0.72, 0.01, "Table 1"),
    (6, "epo"): (14970.0, 2290.0, 0.77, 0.03, "Table 1"),
    (6, "cagrad"): (4930.0, 810.0, 0.60, 0.09, "Table 1"),
    (6, "preco"): (15610.0, 750.0, 0.78, 0.03, "Table 1"),
}

# Table 2: 6-objective Fruit-Tree against MORL methods, HV in units of 1e3 (its header omits the
# unit; its LS, EPO and PreCo rows equal Table 1's 6D column, and Table 4 repeats CAPQL in 1e3).
# CAPQL (entropy coefficient 0.01) is pcrl's capql-style, PDMORL (with HER) its pdmorl-style; both
# are the paper's own implementations of those methods, not the originals. Table 4 gives CAPQL's
# CS as 0.722 ± 0.006, Table 2 as 0.72 ± 0.02; Table 2's is kept, as this entry cites it.
_TABLE2: dict[tuple[int, str], _Row] = {
    (6, "capql-style"): (5950.0, 1120.0, 0.72, 0.02, "Table 2"),
    (6, "pdmorl-style"): (9300.0, 80.0, 0.89, 0.05, "Table 2"),
}

# Table 11: MO-Reacher (4 objectives). The caption says HV in units of 1e6, the table's header
# "HV(*1e^8)"; the two disagree and the reference point is unstated, so the HVs are stored in the
# table's printed numbers times 1e6 (the caption's unit) and only their ratios should be used
# (PreCo / random = 2.46 either way). The header's 1e8 would put the random policy at 1.35e9, the
# magnitude pcrl's random policy reaches against its own reference point (1.19e9, RESULTS.md),
# which hints that the header is right; neither is certain. "random" is the randomly initialised
# agent (no std).
_TABLE11: dict[str, _Row] = {
    "random": (13.47e6, None, 0.758, None, "Table 11"),
    "ls": (15.66e6, 8.03e6, 0.652, 0.030, "Table 11"),
    "sdmgrad": (20.37e6, 0.37e6, 0.761, 0.001, "Table 11"),
    "capql-style": (20.56e6, 0.47e6, 0.760, 0.001, "Table 11"),
    "pdmorl-style": (22.69e6, 0.15e6, 0.754, 0.002, "Table 11"),
    "epo": (9.87e6, 3.11e6, 0.845, 0.078, "Table 11"),
    "cagrad": (13.46e6, 9.71e6, 0.760, 0.002, "Table 11"),
    "preco": (33.11e6, 6.29e6, 0.906, 0.002, "Table 11"),
}

# Table 7: MO-Ant with 2 objectives (App. C.1.2), HV in units of 1e6 (caption and header agree).
# CAGrad's CS std is printed as 0.0004 (one more digit than the others); kept as printed.
_TABLE7: dict[str, _Row] = {
    "ls": (6.81e6, 0.24e6, 0.988, 0.012, "Table 7"),
    "sdmgrad": (3.67e6, 1.76e6, 0.937, 0.014, "Table 7"),
    "capql-style": (1.53e6, 0.22e6, 0.976, 0.008, "Table 7"),
    "epo": (6.75e6, 0.08e6, 0.989, 0.004, "Table 7"),
    "cagrad": (6.79e6, 0.20e6, 0.988, 0.0004, "Table 7"),
    "preco": (6.85e6, 0.21e6, 0.990, 0.004, "Table 7"),
}

# Table 9: MO-Hopper. Only its caption survived the text extraction (no row of numbers), and the
# prose of App. C.1.1 gives no values, so the paper offers nothing for mo-hopper-2obj here.
# Table 6 (PreCo with HER and a Q-buffer against Q-Pensieve) is another setting than pcrl's
# methods and is left out too.

#: Env -> {reward_dim: {method: row}}.
_RESULTS: dict[str, dict[int, dict[str, _Row]]] = {
    "fruit-tree": {},
    "mo-reacher": {4: dict(_TABLE11)},
    "mo-ant-2obj": {2: dict(_TABLE7)},
}
for (_k, _method), _row in {**_TABLE1, **_TABLE2}.items():
    _RESULTS["fruit-tree"].setdefault(_k, {})[_method] = _row

#: Env -> one line on how the paper's numbers for it compare with pcrl's.
PAPER_NOTES: dict[str, str] = {
    "fruit-tree": (
        "The paper does not state the depth (pcrl: 6) and measures HV from the origin; its 5- and "
        "6-objective HVs exceed what any set of leaves reaches, which fits a sampling (stochastic) "
        "evaluation's mean returns, not the mode of the policy."
    ),
    "mo-reacher": (
        "The paper does not state its HV reference point and prints the HV unit as both 1e6 and 1e8: "
        "compare only HV ratios (e.g. against its random agent) and CS."
    ),
    "mo-ant-2obj": "The paper does not state its HV reference point: compare only HV ratios and CS.",
}


def paper_result(env: str, reward_dim: int, method: str) -> dict[str, Any] | None:
    """The paper's mean (± std) HV and CS for an env, number of objectives and method, or None.

    The keys are those the paper gives for the setting, among ``hypervolume``,
    ``hypervolume_std``, ``cosine_similarity`` and ``cosine_similarity_std`` (plain numbers), and
    ``source``, the table they come from.
    """
    row = _RESULTS.get(env, {}).get(int(reward_dim), {}).get(method)
    if row is None:
        return None
    keys = ("hypervolume", "hypervolume_std", "cosine_similarity", "cosine_similarity_std")
    out: dict[str, Any] = {key: value for key, value in zip(keys, row[:4]) if value is not None}
    out["source"] = row[4]
    return out


#: Env -> the run settings the paper's numbers for it were measured with (its Fruit-Tree is depth 6).
PAPER_RUN_SETTINGS: dict[str, dict[str, Any]] = {"fruit-tree": {"depth": 6}}


def paper_result_for(config: Any) -> dict[str, Any] | None:
    """``paper_result`` for a run config, or None when the run's settings differ from the paper's.

    The settings compared: the env's ``PAPER_RUN_SETTINGS`` (Fruit-Tree's depth), the training
    algorithm (the env's default one, whose table the paper's number comes from) and the training
    budget (the paper preset's: Fruit-Tree's 3000 preference samples, MO-Ant's 1M TD3 steps). A
    run at a tenth of the budget is not shown beside the paper's full-budget number. ``config`` is
    a RunConfig or a namespace of ``RunConfig.to_dict()``'s keys (the algorithm's part nested).
    """
    if paper_difference(config) is not None:
        return None
    return paper_result(config.env, config.reward_dim, config.method)


def paper_difference(config: Any) -> str | None:
    """Why the paper's number for the run's setting is not comparable with the run, or None.

    None also when the paper has no number for the env, number of objectives and method. The text
    names the setting, the paper's value and the run's: "trained with ppo.num_preference_samples
    3000 (this run: 300)".
    """
    if paper_result(config.env, config.reward_dim, config.method) is None:
        return None
    for key, value in PAPER_RUN_SETTINGS.get(config.env, {}).items():
        if getattr(config, key) != value:
            return f"measured at {key} {value!r} (this run: {getattr(config, key)!r})"
    (algo, value), (paper_algo, paper_value) = _budget(config), _paper_budget(config.env, config.reward_dim)
    if algo != paper_algo:
        return f"measured with algo {paper_algo} (this run: {algo})"
    if value != paper_value:
        from pcrl.config import ALGOS

        return f"trained with {algo}.{ALGOS[algo].budget} {paper_value} (this run: {value})"
    return None


def _budget(config: Any) -> tuple[str, Any]:
    # The run's algorithm and its budget setting's value (a RunConfig or a namespace of its to_dict()).
    from pcrl.config import ALGOS

    algo = getattr(config, "algo", None)
    if algo not in ALGOS:
        return (str(algo), None)
    name = ALGOS[algo].budget
    algo_config = getattr(config, "algo_config", None)
    value = getattr(algo_config, name) if algo_config is not None else (getattr(config, algo, None) or {}).get(name)
    return (algo, value)


def _paper_budget(env: str, reward_dim: int) -> tuple[str, Any]:
    # The paper preset's algorithm and budget for the env.
    from pcrl.config import build_config

    return _budget(build_config(env, None, {"reward_dim": reward_dim}))


def paper_settings() -> list[tuple[str, int, str]]:
    """Every (env, reward_dim, method) the paper reports a result for."""
    return [
        (env, k, method) for env, dims in _RESULTS.items() for k, methods in sorted(dims.items()) for method in methods
    ]


def paper_note(env: str) -> str | None:
    """One line on how the paper's numbers for ``env`` compare with pcrl's, or None."""
    return PAPER_NOTES.get(env)


__all__ = [
    "PAPER_NOTES",
    "PAPER_RUN_SETTINGS",
    "paper_result",
    "paper_result_for",
    "paper_difference",
    "paper_settings",
    "paper_note",
]
