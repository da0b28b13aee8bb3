"""PCRL-PPO: returns/advantages, the eq. 33 objective, the update direction, smoke runs, resume."""

from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from tiny_configs import TINY_TREE

import pcrl_core
from pcrl import io as pio
from pcrl.algos import ppo
from pcrl.algos.baselines import entropy_augmented_rewards, pdmorl_style_direction
from pcrl.algos.buffers import RolloutBuffer, compute_gae
from pcrl.algos.networks import Actor, Critic, ObsTransform, mlp_backward, mlp_forward, mlp_layers
from pcrl.algos.optim import adam_step, denormals_flushed, flush_denormals
from pcrl.config import make_config
from pcrl.registry import METHOD_NAMES as METHODS
from pcrl.run import train
from pcrl.seeding import derive_seed

REPO = Path(__file__).resolve().parents[2]

#: A tiny Fruit-Tree budget: 2 envs x 2 rounds x 2 episodes, a small network.
TINY = [
    "--reward-dim",
    "3",
    "--num-preference-samples",
    "4",
    "--episodes-per-preference",
    "2",
    "--num-envs",
    "2",
    "--timesteps-per-update",
    "6",
    "--hidden-units",
    "16",
    "--hidden-layers",
    "2",
    "--eval-resolution",
    "0.5",
    "--no-progress",
    "--no-plots",
]


def _env() -> dict[str, str]:
    """The environment of a subprocess: the same import path as this test process."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    return env


def _reference_gae(rewards, values, next_values, terminated, ended, gamma, lam):
    """Scalar-loop GAE, one env and one objective at a time."""
    T, N, m = rewards.shape
    adv = np.zeros_like(rewards)
    for n in range(N):
        for k in range(m):
            running = 0.0
            for t in reversed(range(T)):
                boot = 0.0 if terminated[t, n] else next_values[t, n, k]
                delta = rewards[t, n, k] + gamma * boot - values[t, n, k]
                running = delta + gamma * lam * (0.0 if ended[t, n] else running)
                adv[t, n, k] = running
    return adv


@pytest.mark.parametrize("seed", range(5))
def test_compute_gae_matches_scalar_loop(seed):
    rng = np.random.default_rng(seed)
    T, N, m = 9, 3, 4
    rewards, values, next_values = (rng.normal(size=(T, N, m)) for _ in range(3))
    terminated = rng.random((T, N)) < 0.2
    ended = terminated | (rng.random((T, N)) < 0.2)
    for gamma, lam in ((0.99, 1.0), (0.9, 0.95), (1.0, 0.0)):
        adv, ret = compute_gae(
            *(torch.as_tensor(a) for a in (rewards, values, next_values)),
            torch.as_tensor(terminated),
            torch.as_tensor(ended),
            gamma,
            lam,
        )
        want = _reference_gae(rewards, values, next_values, terminated, ended, gamma, lam)
        np.testing.assert_allclose(adv.numpy(), want, atol=1e-12, err_msg=f"seed={seed} gamma={gamma} lam={lam}")
        np.testing.assert_allclose(ret.numpy(), want + values, atol=1e-12, err_msg=f"seed={seed}")


def test_gae_lambda_one_is_return_minus_value():
    # One 3-step episode ending in a termination: R_t = sum of discounted rewards to the end.
    rewards = torch.tensor([[[1.0, 0.0]], [[0.0, 2.0]], [[3.0, 1.0]]])
    values = torch.tensor([[[0.5, 0.5]], [[0.25, 0.0]], [[1.0, 2.0]]])
    next_values = torch.full_like(values, 100.0)  # must be ignored: every step is in-episode or terminal
    next_values[0], next_values[1] = values[1], values[2]
    terminated = torch.tensor([[False], [False], [True]])
    adv, ret = compute_gae(rewards, values, next_values, terminated, terminated, 0.5, 1.0)
    want_ret = torch.tensor([[[1 + 0.25 * 3, 0.5 * 2 + 0.25 * 1]], [[1.5, 2.5]], [[3.0, 1.0]]])
    torch.testing.assert_close(ret, want_ret)
    torch.testing.assert_close(adv, want_ret - values)


def test_compute_gae_rejects_bad_shapes_and_does_not_mutate():
    r = torch.zeros(4, 2, 3)
    with pytest.raises(ValueError, match="rewards/values/next_values"):
        compute_gae(
            r,
            torch.zeros(4, 2, 2),
            r,
            torch.zeros(4, 2, dtype=torch.bool),
            torch.zeros(4, 2, dtype=torch.bool),
            0.9,
            1.0,
        )
    with pytest.raises(ValueError, match="terminated/ended"):
        compute_gae(r, r, r, torch.zeros(4, dtype=torch.bool), torch.zeros(4, 2, dtype=torch.bool), 0.9, 1.0)
    rewards = torch.randn(4, 2, 3, generator=torch.Generator().manual_seed(0))
    before = rewards.clone()
    compute_gae(rewards, r, r, torch.zeros(4, 2, dtype=torch.bool), torch.zeros(4, 2, dtype=torch.bool), 0.9, 1.0)
    torch.testing.assert_close(rewards, before)


def test_buffer_batch_drops_invalid_steps_and_bootstraps_truncation():
    buffer = RolloutBuffer(steps=2, num_envs=2, obs_dim=1, reward_dim=1)

    class ConstantCritic(torch.nn.Module):
        def forward(self, obs, p):
            return obs.clone()  # v(s, p) = s

    ones = torch.ones(2)
    # Step 0: env 0 truncates (bootstrap v(next)=5), env 1 continues.
    buffer.add(
        torch.tensor([[1.0], [2.0]]),
        torch.ones(2, 1),
        torch.tensor([0, 1]),
        ones,
        torch.tensor([[1.0], [1.0]]),
        torch.tensor([[5.0], [3.0]]),
        torch.tensor([False, False]),
        torch.tensor([True, False]),
        torch.tensor([True, True]),
    )
    # Step 1: env 0 is past its budget (invalid), env 1 terminates.
    buffer.add(
        torch.tensor([[0.0], [3.0]]),
        torch.ones(2, 1),
        torch.tensor([0, 0]),
        ones,
        torch.tensor([[7.0], [2.0]]),
        torch.tensor([[0.0], [9.0]]),
        torch.tensor([False, True]),
        torch.tensor([False, True]),
        torch.tensor([False, True]),
    )
    batch = buffer.batch(ConstantCritic(), gamma=0.5, lam=1.0)
    assert batch.obs.shape[0] == 3
    assert batch.env_index.tolist() == [0, 1, 1]
    # env 0: 1 + 0.5 * 5; env 1: 1 + 0.5 * 2 then 2 (terminal).
    torch.testing.assert_close(batch.returns[:, 0], torch.tensor([3.5, 2.0, 2.0]))
    torch.testing.assert_close(batch.advantages[:, 0], torch.tensor([2.5, 0.0, -1.0]))


def test_fruit_tree_obs_transform_by_hand():
    t = ObsTransform("fruit-tree", depth=6)
    out = t(torch.tensor([[0.0, 0.0], [1.0, 1.0], [6.0, 5.0]]))
    torch.testing.assert_close(out, torch.tensor([[0.0, 0.5], [1 / 6, 0.75], [1.0, 5.5 / 64]]))
    with pytest.raises(ValueError, match="kind"):
        ObsTransform("pixels")


def test_fruit_tree_path_features_by_hand():
    t = ObsTransform("fruit-tree-path", depth=6)
    assert t.out_dim == 7
    # Root: no action yet. (3, 5): 5 = 101b, so right, left, right. Leaf 58 = 111010b.
    out = t(torch.tensor([[0.0, 0.0], [3.0, 5.0], [6.0, 58.0]]))
    want = torch.tensor([[0.0, 0, 0, 0, 0, 0, 0], [0.5, 1, -1, 1, 0, 0, 0], [1.0, 1, 1, 1, -1, 1, -1]])
    torch.testing.assert_close(out, want)


def test_networks_shapes_and_preference_conditioning():
    torch.manual_seed(0)
    actor = Actor(2, 3, 2, hidden_layers=3, hidden_units=8, transform=ObsTransform("fruit-tree", 6))
    critic = Critic(2, 3, hidden_layers=3, hidden_units=8)
    obs = torch.zeros(5, 2)
    p = torch.rand(5, 3)
    assert actor(obs, p).shape == (5, 2)
    assert critic(obs, p).shape == (5, 3)
    assert sum(isinstance(x, torch.nn.Linear) for x in actor.body) == 4
    # The same state with different preferences gives different logits.
    assert not torch.allclose(actor(obs[:1], p[:1]), actor(obs[:1], p[1:2]))


def test_actor_objective_value_and_gradient():
    torch.manual_seed(1)
    actor = Actor(2, 2, 3, hidden_layers=1, hidden_units=8)
    obs, prefs = torch.randn(4, 2), torch.full((4, 2), 0.5)
    with torch.no_grad():
        pi = torch.softmax(actor(obs, prefs), -1)
    actions = torch.tensor([0, 1, 2, 1])
    pi_a = pi.gather(-1, actions[:, None]).squeeze(-1)
    d = torch.tensor([1.0, -2.0, 0.5, 3.0])
    eps = 0.01
    # Samples 2 and 3 sit outside the trust band, so they give no gradient.
    probs_old = pi_a.clone()
    probs_old[2] = pi_a[2] + 0.5
    probs_old[3] = pi_a[3] - 0.5
    objective, entropy = ppo.actor_objective(actor, actor.inputs(obs, prefs), actions, probs_old, d, eps, 0.0)
    clipped = torch.minimum(torch.maximum(pi_a, probs_old - eps), probs_old + eps)
    torch.testing.assert_close(objective, (clipped / probs_old * d).mean())
    actor.zero_grad()
    objective.backward()
    grads = [p.grad.clone() for p in actor.parameters()]
    # Reference: the usual ratio * d * grad log pi, over the in-band samples only.
    actor.zero_grad()
    logp = torch.log_softmax(actor(obs, prefs), -1).gather(-1, actions[:, None]).squeeze(-1)
    ratio = (logp.exp() / probs_old).detach()
    (ratio[:2] * d[:2] * logp[:2]).sum().div(4).backward()
    for got, want in zip(grads, (p.grad for p in actor.parameters())):
        torch.testing.assert_close(got, want, atol=1e-6, rtol=1e-5)
    assert float(entropy.detach()) > 0


@pytest.mark.parametrize("entropy_coef", [0.0, 0.3])
def test_actor_objective_grad_equals_autograd(entropy_coef):
    """The written-out gradient of the objective wrt the logits is autograd's, in and out of the clip band."""
    gen = torch.Generator().manual_seed(4)
    logits = torch.randn(64, 3, generator=gen)
    actions = torch.randint(0, 3, (64,), generator=gen)
    d = torch.randn(64, generator=gen)
    pi = torch.softmax(logits, -1).gather(-1, actions[:, None]).squeeze(-1)
    # A third of the samples in the band, a third below it and a third above it.
    shift = torch.tensor([0.0, 0.3, -0.3]).repeat(22)[:64]
    probs_old = (pi + shift).clamp(0.05, 0.95)
    leaf = logits.clone().requires_grad_(True)
    log_probs = torch.log_softmax(leaf, -1)
    probs_all = log_probs.exp()
    pi_leaf = probs_all.gather(-1, actions[:, None]).squeeze(-1)
    want = (torch.clamp(pi_leaf, probs_old - 0.01, probs_old + 0.01) / probs_old * d).mean()
    want = want + entropy_coef * (-(probs_all * log_probs).sum(-1).mean())
    want.backward()
    objective, entropy, grad = ppo.actor_objective_grad(logits, actions, probs_old, d, 0.01, entropy_coef)
    torch.testing.assert_close(objective, want.detach(), rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(grad, leaf.grad, rtol=1e-5, atol=1e-7)
    assert float(grad.abs().sum()) > 0 and float(entropy) > 0


def test_mlp_passes_equal_autograd():
    """mlp_forward is body(x) bit for bit; mlp_backward's gradients are autograd's."""
    torch.manual_seed(2)
    actor = Actor(4, 2, 3, hidden_layers=3, hidden_units=32)
    x = torch.randn(50, 6)
    out, kept = mlp_forward(mlp_layers(actor.body), x, keep=True)
    assert torch.equal(out, actor.body(x)) and len(kept) == 4
    upstream = torch.randn(50, 3)
    actor.zero_grad()
    (actor.body(x) * upstream).sum().backward()
    want = [p.grad.clone() for p in actor.body.parameters()]
    for p in actor.body.parameters():
        p.grad = None
    mlp_backward(mlp_layers(actor.body), kept, upstream)
    for got, ref in zip((p.grad for p in actor.body.parameters()), want):
        torch.testing.assert_close(got, ref, rtol=1e-5, atol=1e-6)


def test_adam_step_equals_torch_step():
    """adam_step gives torch's fused Adam step bit for bit, from the first step on and after a reload."""
    torch.manual_seed(3)
    nets = [Actor(2, 2, 3, hidden_layers=2, hidden_units=16) for _ in range(2)]
    nets[1].load_state_dict(nets[0].state_dict())
    opts = [torch.optim.Adam(n.parameters(), lr=1e-2, fused=True) for n in nets]
    gen = torch.Generator().manual_seed(0)
    for step in range(12):
        grads = [torch.randn(p.shape, generator=gen) for p in nets[0].parameters()]
        for net in nets:
            for p, g in zip(net.parameters(), grads):
                p.grad = g.clone()
        opts[0].step()
        adam_step(opts[1])
        if step == 5:
            # A reload replaces the state tensors; adam_step reads the new ones.
            opts[1].load_state_dict(copy.deepcopy(opts[0].state_dict()))
    for a, b in zip(nets[0].parameters(), nets[1].parameters()):
        assert torch.equal(a, b)
    assert not torch.equal(next(nets[0].parameters()), next(Actor(2, 2, 3, 2, 16).parameters()))


def test_flush_denormals_scopes_and_restores():
    """Inside the scope a denormal float32 flushes to zero; the caller's setting comes back either way."""
    for outer in (False, True):
        torch.set_flush_denormal(outer)
        try:
            assert denormals_flushed() is outer
            with flush_denormals() as on:
                if on:
                    assert denormals_flushed()
                    assert float(torch.tensor([1e-39]).mul(2.0)[0]) == 0.0
            assert denormals_flushed() is outer
        finally:
            torch.set_flush_denormal(False)
    assert float(torch.tensor([1e-39]).mul(2.0)[0]) == pytest.approx(2e-39, rel=1e-3)


def test_a_round_restores_the_callers_denormal_setting():
    """A trainer round flushes denormals inside and leaves the caller's setting as it found it."""
    config = make_config(num_preference_samples=2, episodes_per_preference=1, num_envs=2, hidden_units=8)
    trainer = ppo.Trainer(config)
    seen = []
    real = trainer._update
    trainer._update = lambda *a, **k: seen.append(denormals_flushed()) or real(*a, **k)
    assert not denormals_flushed()
    trainer.run_round(0)
    trainer.close()
    assert seen and all(seen) and not denormals_flushed()


def test_lambda_schedule_is_linear():
    config = make_config(lam_start=1.0, lam_end=5.0)
    assert ppo.lam_at(config, 0, 5) == 1.0
    assert ppo.lam_at(config, 4, 5) == 5.0
    assert ppo.lam_at(config, 2, 5) == pytest.approx(3.0)
    assert ppo.lam_at(config, 0, 1) == 1.0


def test_derive_seed_is_stable_and_distinct():
    assert derive_seed(0, 1, 2) == derive_seed(0, 1, 2)
    seeds = {derive_seed(s, r, k) for s in range(3) for r in range(3) for k in range(3)}
    assert len(seeds) == 27


def test_entropy_augmented_rewards():
    probs = torch.tensor([[0.5, 0.5], [1.0, 0.0]])
    out = entropy_augmented_rewards(torch.zeros(2, 3), probs, alpha=0.1)
    torch.testing.assert_close(out, torch.tensor([[0.1 * np.log(2)] * 3, [0.0] * 3], dtype=torch.float32))


@pytest.mark.parametrize("seed", range(3))
def test_pdmorl_style_direction_matches_numpy(seed):
    rng = np.random.default_rng(seed)
    m, B, G = 3, 12, 3
    J = rng.normal(size=(m, B))
    groups = rng.integers(0, G, size=B)
    P = rng.dirichlet(np.ones(m), size=G)
    V = rng.uniform(0.5, 5.0, size=(G, m))
    got = pdmorl_style_direction(J, groups, P, V, weight=0.7)
    want = np.empty(B)
    for b in range(B):
        p, v = P[groups[b]], V[groups[b]]
        nv, npn = np.linalg.norm(v), np.linalg.norm(p)
        cos_grad = p / (npn * nv) - (p @ v) * v / (npn * nv**3)
        want[b] = J[:, b] @ (p + 0.7 * nv * cos_grad)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12, err_msg=f"seed={seed}")


@pytest.mark.parametrize(
    "method,norm,eta",
    [
        ("preco", "none", 0.0),
        ("sdmgrad", "none", 0.0),
        ("epo", "none", 0.0),
        ("cagrad", "none", 0.0),
        ("ls", "none", 0.0),
        ("mgda", "none", 0.0),
        ("capql-style", "none", 0.0),
        ("preco", "group", 0.0),
        ("preco", "none", 0.1),
    ],
)
def test_direction_of_a_real_update_equals_the_core(method, norm, eta, monkeypatch, tmp_path):
    """Spy on a real training run: the d the actor is trained with is the core's d for J, p, v."""
    calls, batches, used, pointers, orders = [], [], [], [], []
    real_group_directions = pcrl_core.group_directions
    real_update_direction = ppo.update_direction
    real_objective = ppo.actor_objective_grad
    real_randperm = torch.randperm

    def spy_directions(name, J, groups, P, V, **kw):
        out = real_group_directions(name, J, groups, P, V, **kw)
        calls.append((name, np.array(J), np.array(groups), np.array(P), np.array(V), dict(kw), np.array(out[0])))
        pointers.append(J.ctypes.data)
        return out

    def spy_update_direction(config, batch, group_prefs, group_values, lam, **kw):
        batches.append((batch, group_prefs.copy(), group_values.copy(), lam))
        return real_update_direction(config, batch, group_prefs, group_values, lam, **kw)

    def spy_objective(logits, actions, probs_old, d, clip_eps, entropy_coef):
        used.append((d.clone(), actions.clone(), probs_old.clone()))
        return real_objective(logits, actions, probs_old, d, clip_eps, entropy_coef)

    def spy_randperm(n, *args, **kwargs):
        # The minibatch order of an update (one epoch, one minibatch: one order per update).
        out = real_randperm(n, *args, **kwargs)
        orders.append(out.clone())
        return out

    monkeypatch.setattr(ppo.pcrl_core, "group_directions", spy_directions)
    monkeypatch.setattr(ppo.torch, "randperm", spy_randperm)
    monkeypatch.setattr(ppo, "update_direction", spy_update_direction)
    monkeypatch.setattr(ppo, "actor_objective_grad", spy_objective)
    config = make_config(**TINY_TREE, method=method, direction_normalization=norm, psi_eta=eta)
    trainers = []
    train(
        config,
        tmp_path / "run",
        evaluate=False,
        plots=False,
        trainer=lambda c: trainers.append(ppo.Trainer(c)) or trainers[-1],
    )
    trainer = trainers[0]
    assert calls and len(calls) == len(batches) == len(used) == len(orders) == trainer.total_updates
    # The orders are real shuffles, so a d paired with the wrong sample would show.
    assert any(not torch.equal(order, torch.arange(len(order))) for order in orders)
    for (name, J, groups, P, V, kw, d), (batch, group_prefs, group_values, lam), (
        d_used,
        actions_used,
        probs_used,
    ), pointer, order in zip(calls, batches, used, pointers, orders):
        assert name == ("ls" if method == "capql-style" else method)
        # J is the advantage matrix of the batch, one column per transition (eq. 37), as float32 without a copy.
        assert J.dtype == np.float32 and pointer == batch.J.data_ptr()
        np.testing.assert_array_equal(J, batch.advantages.numpy().T)
        # Each transition's group carries its env's preference and value estimate.
        np.testing.assert_array_equal(P[groups], group_prefs[batch.env_index.numpy()])
        np.testing.assert_array_equal(V[groups], group_values[batch.env_index.numpy()])
        # The core sees exactly the preference the networks were conditioned on.
        np.testing.assert_array_equal(P[groups], batch.prefs.numpy().astype(np.float64))
        # The same inputs given to the core again give the same direction...
        again, _ = real_group_directions(name, J, groups, P, V, **kw)
        np.testing.assert_array_equal(np.asarray(again), d)
        # ...and the actor was trained with exactly that d (normalized if asked), each entry beside its own
        # sample: the minibatch takes the samples in the update's order, and d in the same order.
        want = ppo.normalize_direction(torch.as_tensor(d.astype(np.float32)), groups, norm).numpy()
        order = order.numpy()
        assert sorted(order.tolist()) == list(range(len(want)))
        np.testing.assert_array_equal(d_used.numpy(), want[order])
        np.testing.assert_array_equal(actions_used.numpy(), batch.actions.numpy()[order])
        np.testing.assert_array_equal(probs_used.numpy(), batch.probs_old.numpy()[order])
        assert kw == {"lam": lam, "eps": config.epo_eps, "c": config.cagrad_c, "eta": eta}
        if eta > 0:
            # Group by group, the eq. 38 PreCo direction of the core's single-batch entry point.
            for g in range(len(P)):
                cols = groups == g
                single = pcrl_core.preco_direction(np.ascontiguousarray(J[:, cols]), P[g], lam, V[g], eta=eta)
                np.testing.assert_allclose(d[cols], single, rtol=1e-12, atol=1e-12)
        assert config.lam_start <= lam <= config.lam_end


@pytest.mark.parametrize("seed", range(3))
def test_normalize_direction_matches_numpy(seed):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=20) * 10
    groups = rng.integers(0, 3, size=20)
    groups[:3] = [0, 1, 2]
    got = ppo.normalize_direction(torch.as_tensor(d), groups, "group").numpy()
    want = np.empty_like(d)
    for g in range(3):
        x = d[groups == g]
        want[groups == g] = (x - x.mean()) / (x.std() + 1e-8)
    np.testing.assert_allclose(got, want, rtol=1e-10, err_msg=f"seed={seed}")
    batch = ppo.normalize_direction(torch.as_tensor(d), groups, "batch").numpy()
    np.testing.assert_allclose(batch, (d - d.mean()) / (d.std() + 1e-8), rtol=1e-10, err_msg=f"seed={seed}")
    np.testing.assert_array_equal(ppo.normalize_direction(torch.as_tensor(d), groups, "none").numpy(), d)


@pytest.mark.parametrize("method", METHODS)
def test_smoke_train_every_method(method, tmp_path):
    run = tmp_path / "run"
    out = subprocess.run(
        [sys.executable, "-m", "pcrl", "train", "fruit-tree", "--method", method, "--run-dir", str(run), *TINY],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "eval/hypervolume" in out.stdout and "eval/cosine_similarity" in out.stdout
    for name in ("config.json", "metrics.jsonl", "checkpoint.pt", "model.pt", "eval.json", "eval.csv"):
        assert (run / name).exists(), name
    result = json.loads((run / "eval.json").read_text())
    assert len(result["values"]) == 6  # preference_grid(3, 0.5)
    assert result["eval/hypervolume"] >= 0.0
    assert json.loads((run / "config.json").read_text())["method"] == method


def _train_cmd(run: Path, extra=()) -> list[str]:
    return [
        sys.executable,
        "-m",
        "pcrl",
        "train",
        "fruit-tree",
        "--run-dir",
        str(run),
        "--seed",
        "3",
        "--reward-dim",
        "3",
        "--num-preference-samples",
        "24",
        "--episodes-per-preference",
        "4",
        "--num-envs",
        "2",
        "--timesteps-per-update",
        "8",
        "--hidden-units",
        "32",
        "--checkpoint-every",
        "1",
        "--eval-resolution",
        "0.25",
        "--no-progress",
        "--no-plots",
        *extra,
    ]


def _final(run: Path) -> dict:
    result = json.loads((run / "eval.json").read_text())
    metrics = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    train_records = [{k: v for k, v in r.items() if k != "wall_s"} for r in metrics if "round" in r]
    return {"eval": result, "train": train_records}


@pytest.mark.parametrize("extra", [(), ("--select-every", "3")], ids=["plain", "with-selection"])
def test_resume_after_kill_equals_uninterrupted_run(extra, tmp_path):
    straight = tmp_path / "straight"
    out = subprocess.run(_train_cmd(straight, extra), capture_output=True, text=True, env=_env(), timeout=120)
    assert out.returncode == 0, out.stderr
    killed = tmp_path / "killed"
    proc = subprocess.Popen(_train_cmd(killed, extra), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_env())
    checkpoint = killed / "checkpoint.pt"
    deadline = time.time() + 60
    # Kill the run as soon as its first checkpoint exists (well before its 12 rounds end).
    while not checkpoint.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert not (killed / "eval.json").exists()
    state = pio.load_torch(checkpoint)
    assert 1 <= state["run"]["next_round"] < 12
    out = subprocess.run(
        [sys.executable, "-m", "pcrl", "train", "--resume", str(killed), "--no-plots"],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    a, b = _final(straight), _final(killed)
    assert len(b["train"]) == 12
    assert a["train"] == b["train"]
    assert a["eval"] == b["eval"]
    if extra:
        assert json.loads((straight / "best.json").read_text()) == json.loads((killed / "best.json").read_text())
        assert (killed / "best-eval.json").read_bytes() == (straight / "best-eval.json").read_bytes()


def _select_records(run: Path) -> list[dict]:
    lines = (run / "metrics.jsonl").read_text().splitlines()
    return [r for r in map(json.loads, lines) if "select/round" in r]


@pytest.mark.parametrize("metric", ["hv", "cs"])
def test_best_agent_selection_keeps_the_best_evaluated_agent(metric, tmp_path):
    plain, selected = tmp_path / "plain", tmp_path / "selected"
    for run, extra in ((plain, ()), (selected, ("--select-every", "5", "--select-metric", metric))):
        out = subprocess.run(_train_cmd(run, extra), capture_output=True, text=True, env=_env(), timeout=120)
        assert out.returncode == 0, out.stderr
    # Selection evaluates without touching the training streams: the same run, the same result.
    assert _final(plain) == _final(selected)
    assert not (plain / "best.pt").exists()
    records = _select_records(selected)
    # 12 rounds, every 5th and the last: after rounds 4, 9 and 11 (0-based).
    assert [r["select/round"] for r in records] == [4, 9, 11]
    key = {"hv": "select/hypervolume", "cs": "select/cosine_similarity"}[metric]
    scores = [r[key] for r in records]
    assert [r["select/score"] for r in records] == scores
    best = json.loads((selected / "best.json").read_text())
    first_max = int(np.argmax(scores))
    assert best["metric"] == metric and best["score"] == max(scores)
    assert best["round"] == records[first_max]["select/round"]
    assert [r["select/improved"] for r in records] == [i == 0 or s > max(scores[:i]) for i, s in enumerate(scores)]
    # The last selection evaluates the final agent: its metrics are eval.json's.
    final = json.loads((selected / "eval.json").read_text())
    assert records[-1]["select/hypervolume"] == final["eval/hypervolume"]
    # best.pt holds the agent that scored: evaluated again (greedy, deterministic env) it repeats exactly.
    again = json.loads((selected / "best-eval.json").read_text())
    assert {k: again[k] for k in best["metrics"]} == best["metrics"]
    from pcrl.evaluate import evaluate_agent
    from pcrl.loading import load

    agent = load(selected, which="best")
    assert evaluate_agent(agent, agent.config).metrics == best["metrics"]
    # The files the selection wrote are the ones `pcrl eval --agent best` writes.
    from pcrl import cli

    written = {name: (selected / name).read_bytes() for name in ("best-eval.json", "best-eval.csv")}
    assert cli.main(["eval", "--agent", "best", str(selected)]) == 0
    assert {name: (selected / name).read_bytes() for name in written} == written
    # Selection records carry their env steps, increasing; pcrl plot draws them.
    steps = [r["select/steps"] for r in records]
    assert steps == sorted(steps) and steps[-1] == 12 * 2 * 4 * 6  # 12 rounds x 2 envs x 4 episodes x depth 6
    from pcrl.plots import plot_run

    names = [path.name for path in plot_run(selected)]
    assert "selection.png" in names
    assert (selected / "figures" / "selection.png").read_bytes()[:4] == b"\x89PNG"
    assert "selection.png" not in [path.name for path in plot_run(plain)]
    with pytest.raises(FileNotFoundError, match="best.pt"):
        load(plain, which="best")
    with pytest.raises(ValueError, match="which"):
        load(plain, which="latest")


def test_training_is_deterministic_across_processes_and_seeds_differ(tmp_path):
    runs = []
    for name, seed in (("a", "3"), ("b", "3"), ("c", "4")):
        run = tmp_path / name
        cmd = _train_cmd(run)
        cmd[cmd.index("--seed") + 1] = seed
        cmd[cmd.index("--num-preference-samples") + 1] = "4"
        out = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=120)
        assert out.returncode == 0, out.stderr
        runs.append(_final(run)["train"])
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_critic_warmup_leaves_the_actor_untouched_then_trains_it():
    config = make_config(
        reward_dim=3,
        num_preference_samples=4,
        episodes_per_preference=2,
        num_envs=2,
        timesteps_per_update=4,
        hidden_units=8,
        critic_warmup_rounds=1,
        progress=False,
    )
    trainer = ppo.Trainer(config)
    assert trainer.num_rounds == 2

    def snapshot(net):
        return {k: v.clone() for k, v in net.state_dict().items()}

    actor_before, critic_before = snapshot(trainer.actor), snapshot(trainer.critic)
    trainer.run_round(0)
    assert trainer.total_updates > 0
    assert all(torch.equal(actor_before[k], v) for k, v in trainer.actor.state_dict().items())
    assert not all(torch.equal(critic_before[k], v) for k, v in trainer.critic.state_dict().items())
    # After the warm-up round the actor learns too.
    trainer.run_round(1)
    trainer.close()
    assert not all(torch.equal(actor_before[k], v) for k, v in trainer.actor.state_dict().items())
