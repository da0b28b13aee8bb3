"""Presets: named sets of settings, in one place; ``pcrl presets`` (and ``pcrl train --help``) shows them.

A preset maps each env it applies to onto flat settings (names of ``pcrl.config`` fields, run and
algorithm alike); ``pcrl train ENV --preset NAME`` applies them over the defaults, and explicit
flags over the preset. Without ``--preset`` an env gets its paper preset (its profile's
``paper_preset``), if it has one.

The paper presets follow its hyper-parameter tables (App. D): ``fruit-tree`` is Table 13,
``mo-reacher`` Table 12, ``mo-hopper`` Table 10 and ``mo-ant`` Table 8 (each for the 2- and the
3-objective variant; their TD3 values are ``pcrl.config.TD3Config``'s defaults, so the presets set
the run's part: 500-step episodes, the lambda schedule, CAGrad's c, 10 evaluation episodes).
Where a table is silent (the lambda schedule for Fruit-Tree, the number of parallel envs), the
choice is pcrl's own and the field's docstring says so. Two values differ from Table 13 on
purpose: the entropy coefficient (0.3, not 0.001) and the per-preference normalization of d.
With Table 13's values every method here collapses to one deterministic leaf within a few
rounds (bench/RESULTS.md, issue 6); the exact table is the preset ``fruit-tree-table13``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pcrl.envs.profiles import get_profile


@dataclass(frozen=True)
class Preset:
    """A named set of settings for one or more envs."""

    name: str
    """The name given to ``--preset``."""
    description: str
    """One line for ``pcrl presets``."""
    settings: dict[str, dict[str, Any]]
    """Env short name -> the settings the preset gives a run of that env."""


#: MO-Reacher's Table 12: 250-step episodes, 40 episodes x 600 preferences, lambda 10 -> 20, c = 0.1
#: (entropy and d normalization as pcrl's Fruit-Tree preset).
_REACHER_TABLE12: dict[str, Any] = {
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
}

#: MO-Hopper's Table 10 (the TD3 values are TD3Config's defaults): 500-step episodes, lambda 3 -> 11,
#: EPO eps 3e-4, CAGrad c = 0.1, 10 evaluation episodes; capql-style's SAC temperature 0.2 is pcrl's
#: choice (SAC's usual fixed alpha; the paper gives none for its continuous CAPQL runs).
_HOPPER_TABLE10: dict[str, Any] = {
    "max_episode_steps": 500,
    "lam_start": 3.0,
    "lam_end": 11.0,
    "epo_eps": 3e-4,
    "cagrad_c": 0.1,
    "entropy_alpha": 0.2,
    "eval_episodes": 10,
}

#: MO-Ant's Table 8: as MO-Hopper's, with lambda 1 -> 5 and CAGrad c = 0.2 (App. D.1).
_ANT_TABLE8: dict[str, Any] = {**_HOPPER_TABLE10, "lam_start": 1.0, "lam_end": 5.0, "cagrad_c": 0.2}

#: The quick locomotion budget: 5000 env steps (1000 of them random), 2 evaluation episodes per preference.
_LOCOMOTION_QUICK: dict[str, Any] = {"total_steps": 5000, "start_steps": 1000, "eval_episodes": 2}

#: Fruit-Tree's greedy-controllability setting (issue 15, bench/RESULTS.md): PreCo with the per-outcome
#: similarity, lr 1e-3, the entropy bonus annealed linearly to 0.1, 3x Table 13's preference samples, lambda
#: 5 -> 20 (measured best at k = 3; k = 4-6 measured best with --lam-start 10 --lam-end 40).
_TREE_CONTROLLABLE: dict[str, Any] = {
    "similarity_term": "outcome",
    "lr": 1e-3,
    "lam_start": 5.0,
    "lam_end": 20.0,
    "entropy_schedule": "linear",
    "entropy_coef_end": 0.1,
    "num_preference_samples": 9000,
}

#: Every preset, by name.
PRESETS: dict[str, Preset] = {
    "fruit-tree": Preset(
        "fruit-tree",
        "the paper's Table 13 with pcrl's two changes (entropy 0.3, per-preference normalized d)",
        {"fruit-tree": {}},
    ),
    "fruit-tree-table13": Preset(
        "fruit-tree-table13",
        "Table 13 exactly (entropy 0.001, d as the core gives it): collapses to one leaf here",
        {"fruit-tree": {"entropy_coef": 0.001, "direction_normalization": "none"}},
    ),
    "fruit-tree-controllable": Preset(
        "fruit-tree-controllable",
        "greedy controllability (issue 15): outcome similarity, lr 1e-3, entropy annealed to 0.1, 9000 "
        "preferences, lambda 5 -> 20 (k >= 4: add --lam-start 10 --lam-end 40); then pcrl calibrate --faces",
        {"fruit-tree": dict(_TREE_CONTROLLABLE)},
    ),
    "mo-reacher": Preset("mo-reacher", "the paper's Table 12", {"mo-reacher": dict(_REACHER_TABLE12)}),
    "mo-hopper": Preset(
        "mo-hopper",
        "the paper's Table 10 (PCRL-TD3)",
        {"mo-hopper": dict(_HOPPER_TABLE10), "mo-hopper-2obj": dict(_HOPPER_TABLE10)},
    ),
    "mo-ant": Preset(
        "mo-ant", "the paper's Table 8 (PCRL-TD3)", {"mo-ant": dict(_ANT_TABLE8), "mo-ant-2obj": dict(_ANT_TABLE8)}
    ),
    "quick": Preset(
        "quick",
        "a small budget for a first run (Fruit-Tree: a third of Table 13's, about a minute on two cores; "
        "MuJoCo locomotion: 5000 TD3 steps, a minute or two)",
        {
            "fruit-tree": {"num_preference_samples": 1000, "episodes_per_preference": 20, "checkpoint_every": 5},
            "mo-reacher": {**_REACHER_TABLE12, "num_preference_samples": 40, "episodes_per_preference": 2},
            "mo-hopper": {**_HOPPER_TABLE10, **_LOCOMOTION_QUICK},
            "mo-hopper-2obj": {**_HOPPER_TABLE10, **_LOCOMOTION_QUICK},
            "mo-ant": {**_ANT_TABLE8, **_LOCOMOTION_QUICK},
            "mo-ant-2obj": {**_ANT_TABLE8, **_LOCOMOTION_QUICK},
        },
    ),
}


def preset_settings(env: str, name: str | None) -> dict[str, Any]:
    """The settings a preset gives a run of ``env``; None names the env's paper preset (or none)."""
    profile = get_profile(env)
    if name is None:
        name = profile.paper_preset
        if name is None:
            return {}
    if name not in PRESETS:
        raise ValueError(f"preset: expected one of {', '.join(sorted(PRESETS))}, got {name!r}")
    preset = PRESETS[name]
    if env not in preset.settings:
        envs = ", ".join(preset.settings)
        raise ValueError(f"preset: {name!r} is a {envs} preset, got env {env!r}")
    return dict(preset.settings[env])


def describe_presets() -> str:
    """Every preset with what it sets, as text (``pcrl presets``)."""
    lines = []
    for preset in PRESETS.values():
        lines.append(f"{preset.name}: {preset.description}")
        for env, settings in preset.settings.items():
            text = ", ".join(f"{k}={v!r}" for k, v in settings.items()) or "the defaults"
            lines.append(f"    {env}: {text}")
    return "\n".join(lines)


__all__ = ["Preset", "PRESETS", "preset_settings", "describe_presets"]
