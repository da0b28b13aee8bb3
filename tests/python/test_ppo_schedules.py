"""PCRL-PPO's entropy schedule (issue 15): the coefficient of each round, what the update receives, and checks."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tiny_configs import TINY_TREE

import pcrl_core
from pcrl.algos import ppo
from pcrl.config import PPOConfig, make_config

#: A tiny Fruit-Tree PPO config with 4 rounds (8 preferences over 2 envs).
TINY = {**TINY_TREE, "num_preference_samples": 8}


def test_constant_schedule_keeps_the_coefficient():
    hp = PPOConfig(entropy_coef=0.3, entropy_coef_end=0.0)
    assert [ppo.entropy_coef_at(hp, r, 10) for r in (0, 4, 9)] == [0.3, 0.3, 0.3]


def test_linear_schedule_runs_from_start_to_end():
    hp = PPOConfig(entropy_coef=0.3, entropy_schedule="linear", entropy_coef_end=0.1)
    values = [ppo.entropy_coef_at(hp, r, 11) for r in range(11)]
    assert values[0] == 0.3 and values[-1] == pytest.approx(0.1, abs=1e-15)
    steps = [a - b for a, b in zip(values, values[1:])]
    assert all(step == pytest.approx(0.02) for step in steps), steps


def test_linear_schedule_holds_the_end_after_the_decay_fraction():
    hp = PPOConfig(entropy_coef=0.4, entropy_schedule="linear", entropy_coef_end=0.0, entropy_decay_end=0.5)
    # 21 rounds: the decay ends at round 10, halfway through.
    assert ppo.entropy_coef_at(hp, 5, 21) == pytest.approx(0.2)
    assert [ppo.entropy_coef_at(hp, r, 21) for r in (10, 15, 20)] == [0.0, 0.0, 0.0]
    # One round: the start value.
    assert ppo.entropy_coef_at(hp, 0, 1) == 0.4


def test_the_trainer_gives_each_round_its_coefficient(monkeypatch):
    seen = []
    real = ppo.actor_objective_grad

    def spy(logits, actions, probs_old, d, clip_eps, entropy_coef):
        seen.append(entropy_coef)
        return real(logits, actions, probs_old, d, clip_eps, entropy_coef)

    monkeypatch.setattr(ppo, "actor_objective_grad", spy)
    config = make_config(**TINY, entropy_coef=0.3, entropy_schedule="linear", entropy_coef_end=0.0)
    trainer = ppo.Trainer(config)
    assert trainer.num_rounds == 4
    records = []
    for r in range(trainer.num_rounds):
        seen.clear()
        records.append(trainer.run_round(r))
        expected = 0.3 * (1 - r / 3)
        assert seen and all(coef == pytest.approx(expected, abs=1e-15) for coef in seen), (r, seen)
    trainer.close()
    assert [rec["entropy_coef"] for rec in records] == pytest.approx([0.3, 0.2, 0.1, 0.0], abs=1e-15)


def test_the_schedule_changes_training_and_constant_does_not():
    # constant with another end value trains bit for bit as the default; linear does not.
    def final_logits(**settings):
        trainer = ppo.Trainer(make_config(**TINY, seed=3, **settings))
        for r in range(trainer.num_rounds):
            trainer.run_round(r)
        trainer.close()
        return [p.detach().clone() for p in trainer.actor.parameters()]

    base = final_logits()
    same = final_logits(entropy_coef_end=0.05)
    other = final_logits(entropy_schedule="linear", entropy_coef_end=0.0)
    assert all((a == b).all() for a, b in zip(base, same))
    assert any((a != b).any() for a, b in zip(base, other))


@pytest.mark.parametrize(
    "settings, name",
    [
        ({"entropy_schedule": "cosine"}, "entropy_schedule"),
        ({"entropy_coef_end": -0.1}, "entropy_coef_end"),
        ({"entropy_coef_end": float("nan")}, "entropy_coef_end"),
        ({"entropy_decay_end": 0.0}, "entropy_decay_end"),
        ({"entropy_decay_end": 1.5}, "entropy_decay_end"),
    ],
)
def test_bad_schedule_settings_name_the_field(settings, name):
    with pytest.raises(ValueError, match=rf"^{name}: expected"):
        PPOConfig(**settings).validate()


# ---- similarity_value="mode": v from the policy's greedy episode --------------------------------


def test_mode_values_are_the_greedy_episode_returns():
    from pcrl.evaluate import rollout_values

    config = make_config(**TINY, seed=5, similarity_value="mode")
    trainer = ppo.Trainer(config)
    trainer.run_round(0)
    prefs_np = np.array([[0.2, 0.3, 0.5], [0.7, 0.1, 0.2]], dtype=np.float32).astype(np.float64)
    prefs = torch.as_tensor(prefs_np, dtype=torch.float32)
    got = trainer._mode_values(prefs, 123)
    # The same greedy episodes through the evaluation's rollout, discounted with the training gamma.
    agent = trainer.agent()
    want = rollout_values(
        agent.policy_fn(deterministic=True),
        lambda n: ppo.make_envs(config, n, 0),
        prefs_np,
        1,
        config.algo_config.gamma,
        2,
    )
    trainer.close()
    np.testing.assert_allclose(got, want, rtol=1e-6)
    assert (got > 0).any()


def test_the_trainer_gives_the_core_the_mode_values(monkeypatch):
    seen = []
    real = ppo.update_direction

    def spy(config, batch, group_prefs, group_values, lam, sphere=False):
        seen.append(np.array(group_values))
        return real(config, batch, group_prefs, group_values, lam, sphere=sphere)

    monkeypatch.setattr(ppo, "update_direction", spy)
    trainer = ppo.Trainer(make_config(**TINY, seed=1, similarity_value="mode"))
    modes = []
    real_mode = trainer._mode_values

    def mode_spy(prefs, reset_seed):
        modes.append(real_mode(prefs, reset_seed))
        return modes[-1]

    trainer._mode_values = mode_spy
    trainer.run_round(0)
    trainer.close()
    # One greedy pass per round, and every update of the round uses its values.
    assert len(modes) == 1 and len(seen) >= 2
    assert all(np.array_equal(values, modes[0]) for values in seen)


@pytest.mark.parametrize("method, made", [("preco", True), ("ls", False)])
def test_mode_envs_exist_only_for_methods_that_read_v(method, made):
    trainer = ppo.Trainer(make_config(**TINY, method=method, similarity_value="mode"))
    assert (trainer.mode_envs is not None) == made
    trainer.close()
    default = ppo.Trainer(make_config(**TINY, method=method))
    assert default.mode_envs is None
    default.close()


def test_bad_similarity_value_names_the_field():
    with pytest.raises(ValueError, match=r"^similarity_value: expected mean or mode, got 'median'"):
        PPOConfig(similarity_value="median").validate()


# ---- similarity_term="outcome": PreCo with the similarity of each sample's outcome --------------


def _outcome_by_hand(J, p, v, R, lam, seed):
    # The same direction from its definition: s by a loop, w* by a generic solver over the simplex.
    from scipy.optimize import minimize

    m, B = J.shape
    cos = np.array([R[b] @ p / (np.linalg.norm(R[b]) * np.linalg.norm(p)) for b in range(B)])
    s = np.linalg.norm(v) * (cos - cos.mean())
    best = None
    rng = np.random.default_rng(seed)
    for _ in range(5):
        start = rng.dirichlet(np.ones(m))
        res = minimize(
            lambda w: float(np.sum((J.T @ w + lam * s) ** 2)),
            start,
            constraints=[{"type": "eq", "fun": lambda w: w.sum() - 1.0}],
            bounds=[(0.0, 1.0)] * m,
            method="SLSQP",
            options={"ftol": 1e-14, "maxiter": 500},
        )
        if best is None or res.fun < best.fun:
            best = res
    return J.T @ best.x + lam * s, best.fun


@pytest.mark.parametrize("seed", range(6))
def test_outcome_direction_matches_its_definition(seed):
    rng = np.random.default_rng(seed)
    m, sizes = 3 + seed % 3, [7, 12]
    groups = np.concatenate([np.full(n, g) for g, n in enumerate(sizes)]).astype(np.int64)
    B = groups.size
    J = rng.normal(size=(m, B))
    P = rng.dirichlet(np.ones(m), size=len(sizes))
    V = rng.uniform(1, 5, size=(len(sizes), m))
    R = rng.uniform(0.1, 9, size=(B, m))
    lam = float(rng.uniform(0.5, 5))
    d = ppo.outcome_preco_direction(J, groups, P, V, R, lam)
    for g in range(len(sizes)):
        cols = groups == g
        want, objective = _outcome_by_hand(J[:, cols], P[g], V[g], R[cols], lam, seed)
        # The solver's optimum is at least as good as the generic one, and the directions agree.
        got_objective = float(np.sum(d[cols] ** 2))
        assert got_objective <= objective + 1e-9 * max(1.0, objective), f"seed {seed} group {g}"
        np.testing.assert_allclose(d[cols], want, atol=1e-4 * max(1.0, np.abs(want).max()), err_msg=f"seed {seed}")


def test_outcome_direction_without_the_similarity_is_mgda():
    rng = np.random.default_rng(11)
    J = rng.normal(size=(4, 9))
    groups = np.zeros(9, dtype=np.int64)
    P = rng.dirichlet(np.ones(4), size=1)
    d = ppo.outcome_preco_direction(J, groups, P, np.ones((1, 4)), rng.uniform(1, 2, size=(9, 4)), 0.0)
    np.testing.assert_allclose(d, np.asarray(pcrl_core.mgda_direction(J)), atol=1e-10)


def test_outcome_similarity_pushes_toward_outcomes_on_the_ray():
    # Two samples with zero objective gradients: the direction is lam * s alone, up for the aligned outcome.
    J = np.zeros((2, 2))
    P = np.array([[0.5, 0.5]])
    R = np.array([[1.0, 1.0], [2.0, 0.1]])
    d = ppo.outcome_preco_direction(J, np.zeros(2, dtype=np.int64), P, np.array([[3.0, 4.0]]), R, 2.0)
    assert d[0] > 0 > d[1]
    np.testing.assert_allclose(d[0], -d[1])
    np.testing.assert_allclose(d[0] - d[1], 2.0 * 5.0 * (1.0 - (2.1 / np.sqrt(2 * 4.01))))


def test_the_trainer_uses_the_outcome_direction(monkeypatch):
    calls = []
    real = ppo.outcome_preco_direction

    def spy(*args):
        calls.append(args)
        return real(*args)

    monkeypatch.setattr(ppo, "outcome_preco_direction", spy)
    trainer = ppo.Trainer(make_config(**TINY, similarity_term="outcome"))
    trainer.run_round(0)
    trainer.close()
    assert calls
    other = ppo.Trainer(make_config(**TINY, method="ls", similarity_term="outcome"))
    calls.clear()
    other.run_round(0)
    other.close()
    assert not calls
