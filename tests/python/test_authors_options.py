"""PCRL-PPO's options from the authors' published code: similarity term, entropy sign, sphere preferences,
the authors_code switch and the ls-failure study."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from scipy.optimize import minimize
from tiny_configs import TINY_TREE

import pcrl_core
from pcrl.algos import ppo
from pcrl.config import PPOConfig, RunConfig, make_config
from pcrl.sweep_grid import expand
from pcrl.sweep_studies import study_grid

#: A tiny Fruit-Tree PPO config: 2 envs, 2 episodes per preference, a small network.
TINY = TINY_TREE


def _pull_by_hand(p: np.ndarray, returns: np.ndarray) -> np.ndarray:
    # The authors' pull, one sample and one objective at a time.
    m = len(p)
    p_unit = p / np.sqrt(sum(x * x for x in p))
    gap = np.zeros(m)
    for r in returns:
        size = np.sqrt(sum(x * x for x in r))
        for i in range(m):
            gap[i] += (p_unit[i] - (r[i] / size if size > 0 else 0.0)) / len(returns)
    gap = np.array([max(x, -0.2) for x in gap])
    return gap / np.sqrt(sum(x * x for x in gap))


def _min_norm_by_scipy(grads: np.ndarray) -> np.ndarray:
    # argmin over the simplex of |sum_i w_i grads_i|^2, by SLSQP from the centre.
    m = grads.shape[0]
    gram = grads @ grads.T
    result = minimize(
        lambda w: w @ gram @ w,
        np.full(m, 1.0 / m),
        jac=lambda w: 2.0 * gram @ w,
        bounds=[(0.0, 1.0)] * m,
        constraints=[{"type": "eq", "fun": lambda w: w.sum() - 1.0}],
        method="SLSQP",
        options={"ftol": 1e-15, "maxiter": 500},
    )
    return result.x


# ---- the options' values and defaults --------------------------------------------------------------


def test_defaults_are_pcrls_choices():
    hp = PPOConfig()
    assert (hp.similarity_term, hp.entropy_sign, hp.preference_sampling) == ("eq44", 1, "simplex")
    config = make_config(reward_dim=3)
    assert config.authors_code == "none" and not config.eval_stochastic and config.eval_episodes == 1
    assert type(ppo.Trainer(make_config(**TINY)).actor) is ppo.Actor


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("similarity_term", "paper", "similarity_term: expected eq44 or authors or outcome, got 'paper'"),
        ("entropy_sign", 0, "entropy_sign: expected 1 (bonus) or -1 (penalty), got 0"),
        ("entropy_sign", True, "entropy_sign: expected 1 (bonus) or -1 (penalty), got True"),
        (
            "preference_sampling",
            "sphere",
            "preference_sampling: expected simplex or faces or sphere-one-per-batch, got 'sphere'",
        ),
    ],
)
def test_bad_option_values_name_the_field(field, value, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        make_config(reward_dim=3, **{field: value})


@pytest.mark.parametrize("code", ["some", "entropy+entropy", "entropy+", "", "all+entropy"])
def test_bad_authors_code_is_an_error(code):
    with pytest.raises(ValueError, match="authors_code: expected none, all or a \\+ list of similarity"):
        make_config(reward_dim=3, authors_code=code)


def test_authors_code_sets_each_choice_and_refuses_a_conflict():
    config = make_config(reward_dim=3, authors_code="entropy+stochastic-eval")
    hp = config.algo_config
    assert (hp.similarity_term, hp.entropy_sign, hp.preference_sampling) == ("eq44", -1, "simplex")
    assert config.eval_stochastic and config.eval_episodes == 10
    config = make_config(reward_dim=3, authors_code="all")
    hp = config.algo_config
    assert (hp.similarity_term, hp.entropy_sign, hp.preference_sampling) == ("authors", -1, "sphere-one-per-batch")
    # A saved config reads back the same (applying the switch twice changes nothing).
    again = RunConfig.from_dict(config.to_dict())
    assert again.to_dict() == config.to_dict()
    # An explicit setting the switch would change is an error naming it, not silently overridden.
    with pytest.raises(ValueError, match="eval_episodes: expected 10 \\(authors_code stochastic-eval sets it\\)"):
        make_config(reward_dim=3, authors_code="stochastic-eval", eval_episodes=5)


# ---- the authors' similarity term ----------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_authors_pull_equals_a_hand_computation(seed):
    rng = np.random.default_rng(seed)
    p = rng.dirichlet(np.ones(3))
    returns = rng.uniform(0.0, 5.0, (7, 3))
    returns[2] = 0.0  # a zero return counts as the zero direction
    u = ppo.authors_similarity_pull(p, returns)
    np.testing.assert_allclose(u, _pull_by_hand(p, returns), rtol=1e-12, atol=1e-14)
    assert abs(np.linalg.norm(u) - 1.0) < 1e-12
    # The clamp: no entry of the mean gap below -0.2 survives (a return far off p in objective 0).
    off = np.tile([10.0, 0.0, 0.0], (5, 1))
    gap = np.array([1, 1, 1]) / np.sqrt(3) - np.array([1.0, 0.0, 0.0])
    want = np.maximum(gap, -0.2) / np.linalg.norm(np.maximum(gap, -0.2))
    np.testing.assert_allclose(ppo.authors_similarity_pull(np.full(3, 1 / 3), off), want, rtol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_authors_direction_equals_a_numpy_recomputation(seed):
    rng = np.random.default_rng(10 + seed)
    m, B, lam = 3, 12, 0.5 + seed
    J = rng.standard_normal((m, B)).astype(np.float32)
    groups = np.array([0, 1] * (B // 2), dtype=np.int64)
    P = rng.dirichlet(np.ones(m), 2)
    returns = rng.uniform(0.0, 3.0, (B, m))
    d = ppo.authors_preco_direction(J, groups, P, returns, lam)
    want = np.empty(B)
    for g in range(2):
        cols = groups == g
        Jg = J[:, cols].astype(np.float64)
        u = _pull_by_hand(P[g], returns[cols])
        # The min-norm over the gradients (g_i + lam g_Psi) / (1 + lam), g_i = row i of J, g_Psi = J^T u.
        grads = (Jg + lam * (u @ Jg)[None, :]) / (1.0 + lam)
        w = _min_norm_by_scipy(grads)
        want[cols] = w @ grads
    np.testing.assert_allclose(d, want, rtol=1e-5, atol=1e-6)


def _batch(J: np.ndarray, env_index: np.ndarray, returns: np.ndarray) -> SimpleNamespace:
    # The parts of a Batch that update_direction reads.
    return SimpleNamespace(
        J=torch.as_tensor(J),
        env_index=torch.as_tensor(env_index),
        returns=torch.as_tensor(returns, dtype=torch.float32),
    )


@pytest.mark.parametrize("method", ["preco", "ls"])
def test_update_direction_uses_the_authors_term_for_preco_only(method):
    rng = np.random.default_rng(3)
    J = np.ascontiguousarray(rng.standard_normal((3, 10)).astype(np.float32))
    env_index = np.array([0, 1, 0, 1, 0, 1, 0, 1, 0, 1], dtype=np.int64)
    returns = rng.uniform(0.0, 3.0, (10, 3)).astype(np.float32)
    prefs = rng.dirichlet(np.ones(3), 2)
    values = rng.uniform(0.0, 3.0, (2, 3))
    batch = _batch(J, env_index, returns)
    authors = make_config(reward_dim=3, method=method, similarity_term="authors")
    paper = make_config(reward_dim=3, method=method)
    d_authors, _, groups = ppo.update_direction(authors, batch, prefs, values, 2.0)
    d_paper, _, _ = ppo.update_direction(paper, batch, prefs, values, 2.0)
    if method == "ls":
        np.testing.assert_array_equal(d_authors.numpy(), d_paper.numpy())
        return
    want = ppo.authors_preco_direction(J, groups, prefs, returns.astype(np.float64), 2.0)
    np.testing.assert_array_equal(d_authors.numpy(), want.astype(np.float32))
    assert not np.allclose(d_authors.numpy(), d_paper.numpy())


# ---- the entropy sign ---------------------------------------------------------------------------


def test_entropy_sign_flips_the_entropy_gradient():
    torch.manual_seed(0)
    logits = torch.randn(6, 4, dtype=torch.float64)
    actions = torch.randint(0, 4, (6,))
    probs_old = torch.softmax(logits, -1).gather(-1, actions[:, None]).squeeze(-1)
    d = torch.randn(6, dtype=torch.float64)
    _, _, none = ppo.actor_objective_grad(logits, actions, probs_old, d, 0.2, 0.0)
    _, _, bonus = ppo.actor_objective_grad(logits, actions, probs_old, d, 0.2, 0.3)
    _, _, penalty = ppo.actor_objective_grad(logits, actions, probs_old, d, 0.2, -0.3)
    assert not torch.allclose(bonus, none)
    torch.testing.assert_close(penalty - none, -(bonus - none))


@pytest.mark.parametrize("sign", [1, -1])
def test_the_trainer_gives_the_signed_entropy_coefficient(sign, monkeypatch):
    seen = []
    real = ppo.actor_objective_grad

    def spy(logits, actions, probs_old, d, clip_eps, entropy_coef):
        seen.append(entropy_coef)
        return real(logits, actions, probs_old, d, clip_eps, entropy_coef)

    monkeypatch.setattr(ppo, "actor_objective_grad", spy)
    trainer = ppo.Trainer(make_config(**TINY, entropy_coef=0.25, entropy_sign=sign))
    trainer.run_round(0)
    trainer.close()
    assert seen and all(coef == sign * 0.25 for coef in seen)


# ---- sphere preferences, one per batch ----------------------------------------------------------


def test_sphere_preferences_are_positive_unit_vectors():
    p = ppo.sphere_preferences(2000, 4, 7)
    assert p.shape == (2000, 4) and (p >= 0).all()
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 1.0, rtol=1e-6)
    np.testing.assert_array_equal(p, p.astype(np.float32).astype(np.float64))
    # Uniform on the orthant: each coordinate's mean is E|z_i| / ... the same for every i, and not on the simplex.
    assert np.ptp(p.mean(0)) < 0.03 and not np.allclose(p.sum(1), 1.0)
    np.testing.assert_array_equal(p, ppo.sphere_preferences(2000, 4, 7))


def test_sphere_training_has_one_unit_preference_per_batch(monkeypatch):
    calls = []
    real = ppo.update_direction

    def spy(config, batch, group_prefs, group_values, lam, **kw):
        out = real(config, batch, group_prefs, group_values, lam, **kw)
        calls.append((batch.prefs.numpy().copy(), out[2].copy(), kw))
        return out

    monkeypatch.setattr(ppo, "update_direction", spy)
    config = make_config(**{**TINY, "episodes_per_preference": 4}, preference_sampling="sphere-one-per-batch")
    trainer = ppo.Trainer(config)
    # One round per preference; its 4 episodes spread over the 2 envs.
    assert trainer.num_rounds == 4 and trainer.episodes_per_env == 2
    assert isinstance(trainer.actor, ppo.SphereActor) and isinstance(trainer.critic, ppo.SphereCritic)
    record = trainer.run_round(0)
    assert record["train/episodes"] == 4
    first = len(calls)
    trainer.run_round(1)
    trainer.close()
    assert calls
    for prefs, groups, kw in calls:
        assert kw == {"sphere": True} and (groups == 0).all()
        # One preference in the whole batch, on the unit sphere.
        assert (prefs == prefs[0]).all()
        np.testing.assert_allclose(np.linalg.norm(prefs[0]), 1.0, rtol=1e-6)
    assert not np.array_equal(calls[0][0][0], calls[first][0][0])


def test_sphere_networks_take_the_unit_preference_at_evaluation_too():
    config = make_config(**TINY, preference_sampling="sphere-one-per-batch")
    trainer = ppo.Trainer(config)
    obs = torch.rand(5, trainer.obs_dim)
    simplex = torch.as_tensor(np.random.default_rng(0).dirichlet(np.ones(3), 5), dtype=torch.float32)
    unit = simplex / simplex.norm(dim=-1, keepdim=True)
    torch.testing.assert_close(trainer.actor(obs, simplex), trainer.actor(obs, unit))
    torch.testing.assert_close(trainer.critic(obs, simplex), trainer.critic(obs, unit))
    # The plain actor with the same weights sees a different input.
    plain = ppo.Actor(trainer.obs_dim, 3, trainer.num_actions, 2, 16, trainer.actor.transform)
    plain.load_state_dict(trainer.actor.state_dict())
    assert not torch.allclose(plain(obs, simplex), trainer.actor(obs, simplex))
    # A saved model loads into the sphere networks again (what evaluation and pcrl eval use).
    agent = ppo.load_agent(config, trainer.model_state())
    assert isinstance(agent.actor, ppo.SphereActor)
    torch.testing.assert_close(agent.actor(obs, simplex), trainer.actor(obs, unit))
    trainer.close()


# ---- the study ----------------------------------------------------------------------------------


def test_ls_failure_study_grid():
    tasks = expand(study_grid("ls-failure", 0.05))
    assert len(tasks) == 2 * 2 * 5 * 6 and not [t for t in tasks if t.error]
    codes = {t.settings["authors_code"] for t in tasks}
    assert codes == {"none", "similarity", "entropy", "sphere", "stochastic-eval", "all"}
    for task in tasks:
        ppo_cfg = task.config["ppo"]
        # Table 13 exactly, the budget scaled (3000 preferences x 0.05).
        assert ppo_cfg["entropy_coef"] == 0.001 and ppo_cfg["direction_normalization"] == "none"
        assert ppo_cfg["num_preference_samples"] == 150
        code = task.settings["authors_code"]
        assert ppo_cfg["entropy_sign"] == (-1 if code in ("entropy", "all") else 1)
        assert task.config["eval_stochastic"] == (code in ("stochastic-eval", "all"))


@pytest.mark.parametrize("method", ["ls", "preco"])
def test_sphere_batch_direction_is_one_group_of_the_unit_preference(method):
    rng = np.random.default_rng(5)
    J = np.ascontiguousarray(rng.standard_normal((3, 8)).astype(np.float32))
    returns = rng.uniform(0.0, 3.0, (8, 3)).astype(np.float32)
    p = ppo.sphere_preferences(1, 3, 2)[0]
    prefs, values = np.tile(p, (2, 1)), np.tile(rng.uniform(0.0, 3.0, 3), (2, 1))
    batch = _batch(J, np.array([0, 1] * 4, dtype=np.int64), returns)
    config = make_config(reward_dim=3, method=method, preference_sampling="sphere-one-per-batch")
    d, _, groups = ppo.update_direction(config, batch, prefs, values, 2.0, sphere=True)
    assert (groups == 0).all()
    if method == "ls":
        # J^T p with the unit p itself, not its simplex point.
        np.testing.assert_allclose(d.numpy(), p @ J.astype(np.float64), rtol=1e-5, atol=1e-6)
    else:
        # PreCo sees the simplex point of p's ray, one group for the whole batch.
        single = pcrl_core.preco_direction(J, p / p.sum(), 2.0, values[0])
        np.testing.assert_allclose(d.numpy(), single, rtol=1e-6, atol=1e-6)
