"""Training learns: a short Fruit-Tree run (k = 3) clearly beats the uniformly random policy, for PreCo and LS.

The floor is the uniformly random policy's value on the same test grid: with 2^depth equally likely
leaves, its expected return for every preference is the mean leaf, so its HV is the box of that
point and its CS the mean cosine to it. ``bench/random_policy_eval.py --env fruit-tree
--reward-dim 3 --episodes N`` estimates the same by sampling; the test checks the two agree. (With
one sampled episode per preference, that script's default, the "values" are 66 random leaves,
whose HV is that of a random leaf set, not of any policy's values.)

A trained agent is scored as ``pcrl eval`` scores it (the mode of the policy), after a run of
``SHORT`` settings: 24 000 env steps, well under a minute of CPU. With the sign of the actor's
objective or of the critic's loss flipped, these tests fail (checked by hand; see the issue's
report).
"""

from __future__ import annotations

import numpy as np
import pytest

import pcrl_core
from pcrl import io as pio
from pcrl.config import make_config
from pcrl.evaluate import evaluate
from pcrl.run import train

#: A short PPO budget: 500 preferences x 8 episodes (24 000 steps, 240 updates), a small network,
#: a trust region 10x Table 13's (0.001), a larger step (Table 13: 3e-4) and more entropy (pcrl's
#: preset: 0.3), so that the agent moves that far in 240 updates. Seeds 0-3 of this budget reached
#: HV 153-212 and CS 0.86-0.93 (PreCo and LS) against the floor's HV ~44 and CS ~0.80.
SHORT = dict(
    env="fruit-tree",
    reward_dim=3,
    num_preference_samples=500,
    episodes_per_preference=8,
    hidden_units=64,
    clip_eps=0.01,
    lr=1e-3,
    entropy_coef=0.5,
    checkpoint_every=10**6,
    progress=False,
)

#: How clearly the agent must beat the floor: HV by this factor, CS by this margin.
HV_FACTOR = 2.0
CS_MARGIN = 0.04


@pytest.fixture(scope="module")
def floor() -> dict[str, float]:
    """HV and CS of the uniformly random policy on the test grid (its exact expected values)."""
    config = make_config(**SHORT)
    leaves = config.profile.leaves(config)
    assert leaves.shape == (2**config.depth, 3)
    prefs = np.asarray(pcrl_core.preference_grid(3, config.eval_resolution))
    mean = leaves.mean(axis=0)
    cs = float(np.mean(prefs @ mean / (np.linalg.norm(prefs, axis=1) * np.linalg.norm(mean))))
    exact = {"hv": float(np.prod(mean)), "cs": cs}
    # The sampled estimate (what bench/random_policy_eval.py computes) agrees. Its HV is the higher: the
    # sampled means scatter around the mean leaf, and a scattered set dominates more than its centre.
    rng = np.random.default_rng(0)
    sampled = evaluate(lambda obs, p: rng.integers(2, size=obs.shape[0]), config, episodes=1000).metrics
    assert sampled["eval/cosine_similarity"] == pytest.approx(exact["cs"], abs=0.005)
    assert exact["hv"] <= sampled["eval/hypervolume"] <= 1.25 * exact["hv"]
    return {
        "hv": max(exact["hv"], sampled["eval/hypervolume"]),
        "cs": max(exact["cs"], sampled["eval/cosine_similarity"]),
    }


@pytest.mark.parametrize("method", ["preco", "ls"])
def test_a_short_run_clearly_beats_the_random_policy(method, floor, tmp_path):
    result = train(make_config(method=method, seed=0, **SHORT), tmp_path / "run", plots=False)
    hv, cs = result.metrics["eval/hypervolume"], result.metrics["eval/cosine_similarity"]
    assert hv >= HV_FACTOR * floor["hv"], f"{method}: HV {hv:.1f} against the random policy's {floor['hv']:.1f}"
    assert cs >= floor["cs"] + CS_MARGIN, f"{method}: CS {cs:.3f} against the random policy's {floor['cs']:.3f}"
    # The agent's values depend on p: more than one leaf is reached.
    assert result.metrics["eval/distinct_values"] >= 3
    # The critic learns: its loss over the last tenth of the rounds is well below the first tenth's.
    losses = [r["train/critic_loss"] for r in pio.read_metrics(tmp_path / "run") if "round" in r]
    tenth = len(losses) // 10
    assert np.mean(losses[-tenth:]) < 0.5 * np.mean(losses[:tenth]), (losses[:tenth], losses[-tenth:])
