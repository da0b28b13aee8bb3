"""PCRL-TD3: eq. 26's J, the hand-written critic pass, the preference groups, the actor update, runs, resume, errors."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from tiny_configs import TINY_TD3

import pcrl
import pcrl_core
from pcrl import io as pio
from pcrl.algos import offpolicy, td3
from pcrl.algos.buffers import best_by_preference
from pcrl.algos.networks import DeterministicActor, GaussianActor, TwinCritic
from pcrl.algos.optim import denormals_flushed
from pcrl.algos.sac import soft_actor_objective
from pcrl.config import TD3Config, build_config, make_config
from pcrl.evaluate import evaluate_agent
from pcrl.registry import METHOD_NAMES, direction
from pcrl.run import train

#: A tiny MO-Hopper budget: 3 rounds of 100 steps, 16-unit networks, 50-step episodes, a 3-point test grid.
TINY = TINY_TD3

#: Command-line flags of a 6-round tiny run (the kill test's).
TINY_FLAGS = [
    "--seed",
    "3",
    "--total-steps",
    "600",
    "--steps-per-round",
    "100",
    "--start-steps",
    "50",
    "--batch-size",
    "32",
    "--hidden-units",
    "16",
    "--hidden-layers",
    "2",
    "--max-episode-steps",
    "50",
    "--eval-resolution",
    "0.5",
    "--eval-episodes",
    "1",
    "--eval-envs",
    "8",
    "--checkpoint-every",
    "1",
    "--value-states",
    "2",
    "--preference-groups",
    "4",
    "--no-progress",
    "--no-plots",
]


def _env() -> dict[str, str]:
    """The environment of a subprocess: the same import path as this test process."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    return env


def _critic(seed: int, obs_dim: int = 7, m: int = 3, action_dim: int = 4, layers: int = 3) -> TwinCritic:
    torch.manual_seed(seed)
    return TwinCritic(obs_dim, m, action_dim, layers, 24)


def _batch(seed: int, n: int = 20, obs_dim: int = 7, m: int = 3, action_dim: int = 4):
    gen = torch.Generator().manual_seed(seed)
    obs = torch.randn(n, obs_dim, generator=gen)
    actions = torch.rand(n, action_dim, generator=gen) * 2 - 1
    return obs, actions, td3.uniform_preferences(n, m, gen)


# ---- networks ------------------------------------------------------------------------------


@pytest.mark.parametrize("seed,layers", [(0, 1), (1, 2), (2, 3)])
def test_action_jacobian_equals_per_objective_autograd_and_finite_differences(seed, layers):
    critic = _critic(seed, layers=layers)
    obs, actions, prefs = _batch(seed)
    q1, J = td3.action_jacobian(critic, obs, actions, prefs)
    m, n, action_dim = 3, obs.shape[0], actions.shape[1]
    assert J.dtype == np.float32 and J.shape == (m, n * action_dim) and J.flags.c_contiguous
    # Reference: one autograd backward per objective i of sum_b Q_1i(s_b, a_b, p_b).
    a = actions.clone().requires_grad_(True)
    q = critic.q1(obs, a, prefs)
    torch.testing.assert_close(q1, q.detach(), rtol=0, atol=0)
    for i in range(m):
        (grad,) = torch.autograd.grad(q[:, i].sum(), a, retain_graph=True)
        # Column b * |A| + j of row i is d Q_1i(s_b) / d a_bj.
        np.testing.assert_allclose(J[i], grad.reshape(-1).numpy(), rtol=1e-5, atol=1e-6, err_msg=f"seed={seed}")
    # Central differences in float64 on a copy of Q_1 (piecewise linear: exact away from ReLU kinks).
    weights = [w[0].detach().double() for w in critic.weights]
    biases = [b[0].detach().double() for b in critic.biases]

    def q1_64(a64: torch.Tensor) -> torch.Tensor:
        h = torch.cat((obs.double(), a64, prefs.double()), -1)
        for k, (w, b) in enumerate(zip(weights, biases)):
            h = h @ w + b
            if k < len(weights) - 1:
                h = torch.relu(h)
        return h

    eps = 1e-6
    for j in range(action_dim):
        step = torch.zeros(n, action_dim, dtype=torch.float64)
        step[:, j] = eps
        fd = (q1_64(actions.double() + step) - q1_64(actions.double() - step)) / (2 * eps)
        np.testing.assert_allclose(
            J.reshape(m, n, action_dim)[:, :, j], fd.T.numpy(), rtol=1e-3, atol=1e-4, err_msg=f"seed={seed} action {j}"
        )


@pytest.mark.parametrize("seed", range(3))
def test_hand_written_critic_pass_equals_autograd(seed):
    critic = _critic(seed)
    obs, actions, prefs = _batch(seed + 10)
    target = torch.randn(obs.shape[0], 3, generator=torch.Generator().manual_seed(seed))
    q = critic(obs, actions, prefs)
    assert q.shape == (2, obs.shape[0], 3)
    torch.testing.assert_close(q[0], critic.q1(obs, actions, prefs), rtol=1e-6, atol=1e-6)
    loss = (q - target).pow(2).sum(-1).mean(-1).sum()
    loss.backward()
    want = [p.grad.clone() for p in critic.parameters()]
    for p in critic.parameters():
        p.grad = None
    got_loss = critic.squared_error_backward(obs, actions, prefs, target)
    torch.testing.assert_close(got_loss, loss.detach(), rtol=1e-6, atol=1e-6)
    for g, w in zip((p.grad for p in critic.parameters()), want):
        torch.testing.assert_close(g, w, rtol=1e-5, atol=1e-6, msg=lambda text: f"seed={seed}: {text}")


def test_twin_critics_are_initialized_independently_like_linear():
    critic = _critic(0, obs_dim=11, m=2, action_dim=3)
    w = critic.weights[1].detach()
    assert not torch.equal(w[0], w[1])
    bound = 1.0 / math.sqrt(24)
    assert float(w.abs().max()) <= bound and float(w.abs().max()) > 0.9 * bound


def test_actors_stay_in_the_box_and_depend_on_p():
    low, high = torch.tensor([-1.0, 0.0, -2.0]), torch.tensor([1.0, 0.5, 3.0])
    torch.manual_seed(0)
    gen = torch.Generator().manual_seed(1)
    obs = torch.randn(64, 5, generator=gen) * 10
    for cls in (DeterministicActor, GaussianActor):
        actor = cls(5, 2, low, high, 2, 16)
        a = actor(obs, torch.tensor([[0.2, 0.8]]).expand(64, 2))
        assert bool(torch.all((a >= low) & (a <= high))), cls.__name__
        b = actor(obs, torch.tensor([[0.9, 0.1]]).expand(64, 2))
        assert not torch.equal(a, b), cls.__name__
    with pytest.raises(ValueError, match="action bounds"):
        DeterministicActor(5, 2, torch.tensor([1.0]), torch.tensor([1.0]))


def test_gaussian_log_density_matches_torch_distributions():
    torch.manual_seed(0)
    low, high = torch.tensor([-1.0, -0.5]), torch.tensor([1.0, 1.5])
    actor = GaussianActor(4, 2, low, high, 2, 16)
    obs, prefs = torch.randn(30, 4), td3.uniform_preferences(30, 2, torch.Generator().manual_seed(0))
    actions, log_prob = actor.sample(obs, prefs, torch.Generator().manual_seed(3))
    mean, log_std = actor.distribution(obs, prefs)
    dist = torch.distributions.TransformedDistribution(
        torch.distributions.Independent(torch.distributions.Normal(mean, log_std.exp()), 1),
        [torch.distributions.TanhTransform(), torch.distributions.AffineTransform((high + low) / 2, (high - low) / 2)],
    )
    torch.testing.assert_close(log_prob, dist.log_prob(actions), rtol=1e-3, atol=1e-3)


# ---- preference groups and the update ---------------------------------------------------------


def test_relabel_groups_are_contiguous_blocks_of_equal_size():
    groups = td3.relabel_groups(256, 8).numpy()
    assert np.all(np.diff(groups) >= 0)
    np.testing.assert_array_equal(np.bincount(groups), np.full(8, 32))
    np.testing.assert_array_equal(np.bincount(td3.relabel_groups(10, 3).numpy()), [4, 3, 3])
    prefs = td3.uniform_preferences(5000, 3, torch.Generator().manual_seed(0)).double()
    np.testing.assert_allclose(prefs.sum(-1).numpy(), 1.0, atol=1e-6)
    assert float(prefs.min()) >= 0
    # Uniform on the simplex: each entry has mean 1/3 and variance 1/18 (Dirichlet(1, 1, 1)).
    np.testing.assert_allclose(prefs.mean(0).numpy(), 1 / 3, atol=0.02)
    np.testing.assert_allclose(prefs.var(0).numpy(), 1 / 18, atol=0.005)


def test_episode_groups_are_the_distinct_stored_preferences():
    prefs = torch.tensor([[0.2, 0.8], [0.5, 0.5], [0.2, 0.8], [0.9, 0.1], [0.5, 0.5]])
    unique, rows = td3.episode_groups(prefs)
    assert unique.shape == (3, 2)
    torch.testing.assert_close(unique[rows], prefs, rtol=0, atol=0)


@pytest.mark.parametrize("method", ["preco", "ls", "sdmgrad", "epo", "cagrad", "mgda"])
def test_grouped_direction_is_each_groups_own_direction(method):
    # A batch of 24 samples x 4 actions relabelled into 3 preference groups: d of group g is the core's
    # direction of that group's columns alone, with its own p and v.
    critic = _critic(4)
    obs, actions, _ = _batch(4, n=24)
    gen = torch.Generator().manual_seed(5)
    group_prefs = td3.uniform_preferences(3, 3, gen)
    rows = td3.relabel_groups(24, 3)
    _, J = td3.action_jacobian(critic, obs, actions, group_prefs[rows])
    P = group_prefs.double().numpy()
    V = np.abs(np.random.default_rng(0).normal(size=(3, 3))) + 0.5
    columns = rows.repeat_interleave(4).numpy()
    d = direction(method, J, columns, P, V, lam=3.0, eps=3e-4, c=0.1, eta=0.0, cos_weight=1.0)
    for g in range(3):
        block = np.ascontiguousarray(J[:, columns == g])
        want, _ = pcrl_core.direction(method, block, P[g], V[g], lam=3.0, eps=3e-4, c=0.1, eta=0.0, return_coeffs=True)
        np.testing.assert_allclose(d[columns == g], np.asarray(want), rtol=1e-5, atol=1e-6, err_msg=f"group {g}")


def test_ls_actor_step_is_td3s_scalarized_policy_gradient():
    # With LS, d = J^T p, and the surrogate -(mu . d).sum() / B has TD3's gradient -mean p^T Q_1(s, mu(s, p), p).
    torch.manual_seed(0)
    low, high = -torch.ones(4), torch.ones(4)
    actor, critic = DeterministicActor(7, 3, low, high, 2, 16), _critic(1)
    obs, _, prefs = _batch(2, n=32)
    a = actor(obs, prefs)
    _, J = td3.action_jacobian(critic, obs, a.detach(), prefs)
    rows = torch.arange(32)
    d = direction(
        "ls",
        J,
        rows.repeat_interleave(4).numpy(),
        prefs.double().numpy(),
        np.zeros((32, 3)),
        lam=0.0,
        eps=0.0,
        c=0.1,
        eta=0.0,
        cos_weight=1.0,
    )
    surrogate = -(a * torch.as_tensor(d).reshape(32, 4)).sum() / 32
    got = torch.autograd.grad(surrogate, list(actor.parameters()))
    reference = -(prefs * critic.q1(obs, actor(obs, prefs), prefs)).sum(-1).mean()
    want = torch.autograd.grad(reference, list(actor.parameters()))
    for g, w in zip(got, want):
        torch.testing.assert_close(g, w, rtol=1e-4, atol=1e-6)
    # The SAC-based baseline's objective adds alpha times the mean log density.
    log_prob = torch.tensor([0.5, -1.5])
    loss = soft_actor_objective(torch.ones(2, 4), log_prob, torch.full((2, 4), 2.0), 0.2)
    assert float(loss) == pytest.approx(0.2 * -0.5 - 8.0)


def test_scale_by_group_gives_every_group_unit_rms():
    gen = torch.Generator().manual_seed(0)
    d = torch.randn(12, 3, generator=gen) * torch.tensor([1.0, 10.0, 100.0]).repeat_interleave(4).unsqueeze(-1)
    rows = td3.relabel_groups(12, 3)
    out = td3.scale_by_group(d, rows, 3)
    for g in range(3):
        block = out[rows == g]
        assert float(block.pow(2).mean().sqrt()) == pytest.approx(1.0, rel=1e-5)
        # The direction within a group is kept.
        torch.testing.assert_close(block / block.norm(), d[rows == g] / d[rows == g].norm())


def test_scale_direction_modes():
    gen = torch.Generator().manual_seed(3)
    rows = td3.relabel_groups(12, 3)
    d = torch.randn(12, 4, generator=gen) * 1e4
    J = torch.randn(2, 12 * 4, generator=gen).numpy()
    prefs = td3.uniform_preferences(3, 2, gen)[rows]
    assert offpolicy.scale_direction("none", d, J, prefs, rows, 3) is d
    torch.testing.assert_close(offpolicy.scale_direction("group", d, J, prefs, rows, 3), td3.scale_by_group(d, rows, 3))
    out = offpolicy.scale_direction("ls", d, J, prefs, rows, 3)
    # ls: each group's part has the norm of its LS direction J^T p, seed 3.
    ls = (torch.from_numpy(J).T.reshape(12, 4, 2) * prefs.unsqueeze(1)).sum(-1)
    for g in range(3):
        assert float(out[rows == g].norm()) == pytest.approx(float(ls[rows == g].norm()), rel=1e-5), g
        torch.testing.assert_close(out[rows == g] / out[rows == g].norm(), d[rows == g] / d[rows == g].norm())
    with pytest.raises(ValueError, match="direction_scale: expected none, group or ls, got 'unit'"):
        offpolicy.scale_direction("unit", d, J, prefs, rows, 3)


def test_ls_scaled_preco_trains_and_differs_from_unscaled(tmp_path):
    runs = {}
    for scale in ("none", "ls"):
        result = train(make_config(**{**TINY, "direction_scale": scale}), tmp_path / scale, plots=False)
        assert math.isfinite(result.metrics["eval/hypervolume"])
        runs[scale] = pio.load_torch(tmp_path / scale / "model.pt")["actor"]
    # The scaling reaches the actor's update: the same seed trains another actor.
    assert any(not torch.equal(runs["none"][k], runs["ls"][k]) for k in runs["none"])


def test_group_values_average_q1_over_start_states():
    torch.manual_seed(0)
    actor = DeterministicActor(7, 3, -torch.ones(4), torch.ones(4), 2, 16)
    critic = _critic(2)
    starts = torch.randn(5, 7)
    group_prefs = td3.uniform_preferences(2, 3, torch.Generator().manual_seed(1))
    V = td3.group_values(actor, critic, starts, group_prefs)
    assert V.shape == (2, 3) and V.dtype == np.float64
    for g in range(2):
        p = group_prefs[g].expand(5, 3)
        want = critic.q1(starts, actor(starts, p), p).mean(0).detach().double().numpy()
        np.testing.assert_allclose(V[g], want, rtol=1e-5, atol=1e-6)


def test_lambda_rises_linearly_over_the_actor_updates():
    config = build_config("mo-hopper-2obj", None, {})
    assert (config.lam_start, config.lam_end, config.cagrad_c) == (3.0, 11.0, 0.1)
    assert td3.lam_at_update(config, 0, 101) == 3.0
    assert td3.lam_at_update(config, 50, 101) == pytest.approx(7.0)
    assert td3.lam_at_update(config, 100, 101) == 11.0
    assert td3.lam_at_update(config, 500, 101) == 11.0
    ant = build_config("mo-ant-2obj", None, {})
    assert (ant.lam_start, ant.lam_end, ant.cagrad_c) == (1.0, 5.0, 0.2)


def test_replay_buffer_wraps_and_round_trips():
    buf = td3.ReplayBuffer(5, 2, 1, 2)
    for k in range(7):
        row = torch.full((1, 2), float(k))
        buf.add(row, row[:, :1], row, row + 0.5, torch.tensor([k % 2], dtype=torch.float32), row / 10)
    assert buf.size == 5 and buf.pos == 2
    assert sorted(buf.obs[:, 0].tolist()) == [2.0, 3.0, 4.0, 5.0, 6.0]
    other = td3.ReplayBuffer(5, 2, 1, 2)
    other.load_state_dict(buf.state_dict())
    for name in td3.ReplayBuffer.FIELDS:
        assert torch.equal(getattr(other, name), getattr(buf, name)), name
    gen_a, gen_b = torch.Generator().manual_seed(0), torch.Generator().manual_seed(0)
    for x, y in zip(buf.sample(8, gen_a), other.sample(8, gen_b)):
        assert torch.equal(x, y)
    with pytest.raises(ValueError, match="replay buffer: expected a capacity of at most 4, got 5"):
        td3.ReplayBuffer(4, 2, 1, 2).load_state_dict(buf.state_dict())
    # A larger buffer (an extended run's) takes the full ring oldest first and appends after the newest.
    grown = td3.ReplayBuffer(8, 2, 1, 2)
    grown.load_state_dict(buf.state_dict())
    assert grown.size == 5 and grown.pos == 5
    assert grown.obs[:5, 0].tolist() == [2.0, 3.0, 4.0, 5.0, 6.0] and grown.next_obs[:5, 0].tolist()[0] == 2.5
    for k in range(7, 11):
        row = torch.full((1, 2), float(k))
        grown.add(row, row[:, :1], row, row + 0.5, torch.tensor([0.0]), row / 10)
    assert grown.obs[:, 0].tolist() == [10.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0] and grown.size == 8
    # A ring that never wrapped keeps its rows and position.
    young = td3.ReplayBuffer(5, 2, 1, 2)
    young.add(torch.ones(2, 2), torch.ones(2, 1), torch.ones(2, 2), torch.ones(2, 2), torch.zeros(2), torch.ones(2, 2))
    grown = td3.ReplayBuffer(8, 2, 1, 2)
    grown.load_state_dict(young.state_dict())
    assert (grown.size, grown.pos) == (2, 2) and torch.equal(grown.obs[:2], young.obs[:2])


# ---- runs ------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_smoke_train_every_method(method, tmp_path):
    result = train(make_config(**TINY, method=method), tmp_path / "run", plots=False)
    assert result.total_steps == 300
    # Updates start at step 50: one per env step after that.
    assert result.total_updates == 251
    metrics = result.metrics
    assert metrics["eval/num_preferences"] == 3 and math.isfinite(metrics["eval/hypervolume"])
    for name in ("config.json", "metrics.jsonl", "checkpoint.pt", "model.pt", "eval.json", "eval.csv"):
        assert (tmp_path / "run" / name).exists(), name
    records = [r for r in pio.read_metrics(tmp_path / "run") if "round" in r]
    assert [r["steps"] for r in records] == [100, 200, 300]
    assert all(math.isfinite(r["train/critic_loss"]) for r in records)
    assert all(math.isfinite(r["train/actor_loss"]) for r in records)
    # pcrl.load gives the trained agent back: it repeats the run's own evaluation.
    agent = pcrl.load(tmp_path / "run")
    again = evaluate_agent(agent, agent.config)
    assert again.values.tolist() == json.loads((tmp_path / "run" / "eval.json").read_text())["values"]
    state = pio.load_torch(tmp_path / "run" / "model.pt")
    assert state["actor_kind"] == ("gaussian" if method == "capql-style" else "deterministic")


def test_episode_grouping_and_group_scaling_train(tmp_path):
    result = train(
        make_config(**{**TINY, "preference_groups": 0, "direction_scale": "group"}), tmp_path / "run", plots=False
    )
    assert math.isfinite(result.metrics["eval/hypervolume"])


def test_three_objective_ant_trains_and_uses_its_energy_reference(tmp_path):
    config = make_config(**{**TINY, "env": "mo-ant", "total_steps": 200, "max_episode_steps": 20})
    assert config.algo == "td3" and config.reward_dim == 3
    result = train(config, tmp_path / "run", plots=False)
    assert result.metrics["eval/num_preferences"] == 6  # preference_grid(3, 0.5)
    ref = config.profile.reference_point(config)
    # The energy objective's floor: -8 actuators * 1^2 per step over the 20-step limit.
    np.testing.assert_allclose(ref, [0.0, 0.0, -160.0])


def test_agent_acts_float32_inside_the_action_space(tmp_path):
    train(make_config(**{**TINY, "total_steps": 200}), tmp_path / "run", plots=False)
    agent = pcrl.load(tmp_path / "run")
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(40, 11)) * 5
    for deterministic in (True, False):
        actions = agent.act(obs, [0.3, 0.7], deterministic=deterministic, rng=rng)
        assert actions.dtype == np.float32 and actions.shape == (40, 3)
        assert np.all(actions >= -1.0) and np.all(actions <= 1.0)
    one = agent.act(obs[0], [0.3, 0.7])
    assert one.dtype == np.float32 and one.shape == (3,)
    np.testing.assert_array_equal(one, agent.act(obs[:1], [0.3, 0.7])[0])
    assert agent.value(obs[0], [0.3, 0.7]).shape == (2,)
    for p, message in (([0.5, 0.6], "summing to 1"), ([1.0], "2 entries"), ([-0.5, 1.5], "non-negative")):
        with pytest.raises(ValueError, match=message):
            agent.act(obs, p)
    with pytest.raises(ValueError, match="one preference or one per observation"):
        agent.act(obs, [[0.5, 0.5]] * 3)


def _final(run: Path) -> dict:
    metrics = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    train_records = [{k: v for k, v in r.items() if k != "wall_s"} for r in metrics if "round" in r]
    return {"eval": json.loads((run / "eval.json").read_text()), "train": train_records}


def test_resume_after_kill_equals_uninterrupted_run(tmp_path):
    def command(run: Path) -> list[str]:
        return [
            sys.executable,
            "-m",
            "pcrl",
            "train",
            "mo-hopper-2obj",
            "--method",
            "preco",
            "--run-dir",
            str(run),
            *TINY_FLAGS,
        ]

    # The uninterrupted run, through the command line: the env's paper preset under the flags.
    straight = tmp_path / "straight"
    out = subprocess.run(command(straight), capture_output=True, text=True, env=_env(), timeout=120)
    assert out.returncode == 0, out.stderr
    assert "eval/hypervolume" in out.stdout
    config = json.loads((straight / "config.json").read_text())
    assert config["algo"] == "td3" and config["td3"]["total_steps"] == 600 and config["td3"]["start_steps"] == 50
    assert config["max_episode_steps"] == 50 and config["lam_end"] == 11.0
    # The same run, killed as soon as its first checkpoint exists (well before its 6 rounds end).
    killed = tmp_path / "killed"
    proc = subprocess.Popen(command(killed), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_env())
    checkpoint = killed / "checkpoint.pt"
    deadline = time.time() + 60
    while not checkpoint.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.005)
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert not (killed / "eval.json").exists()
    state = pio.load_torch(checkpoint)
    assert 1 <= state["run"]["next_round"] < 6
    # The checkpoint holds the replay buffer as tensors (it loads with weights_only=True).
    assert isinstance(state["trainer"]["buffer"]["obs"], torch.Tensor)
    out = subprocess.run(
        [sys.executable, "-m", "pcrl", "train", "--resume", str(killed), "--no-plots"],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    a, b = _final(straight), _final(killed)
    assert len(b["train"]) == 6
    assert a["train"] == b["train"]
    assert a["eval"] == b["eval"]


# ---- settings --------------------------------------------------------------------------------


def test_paper_presets_and_defaults():
    hp = TD3Config()
    assert (hp.batch_size, hp.buffer_size, hp.start_steps, hp.policy_delay, hp.tau) == (256, 1_000_000, 2500, 2, 5e-3)
    assert (hp.exploration_noise, hp.noise_clip, hp.lr, hp.gamma, hp.hidden_layers, hp.hidden_units) == (
        0.1,
        0.5,
        3e-4,
        0.99,
        3,
        256,
    )
    for env in ("mo-hopper", "mo-hopper-2obj", "mo-ant", "mo-ant-2obj"):
        config = build_config(env, None, {"total_steps": 5000})
        assert config.algo == "td3" and config.max_episode_steps == 500 and config.eval_episodes == 10
        assert config.algo_config.total_steps == 5000
        quick = build_config(env, "quick", {})
        assert quick.algo_config.total_steps == 5000 and quick.max_episode_steps == 500


@pytest.mark.parametrize(
    "settings,message",
    [
        ({"total_steps": 0}, "total_steps: expected >= 1, got 0"),
        ({"num_envs": 3}, "steps_per_round: expected a positive multiple of num_envs"),
        ({"preference_groups": 300}, "preference_groups: expected 0 .* or 1..batch_size"),
        ({"value_states": 0}, "value_states: expected >= 1"),
        ({"direction_scale": "batch"}, "direction_scale: expected none, group or ls, got 'batch'"),
        ({"tau": 0.0}, r"tau: expected a value in \(0, 1\]"),
        ({"buffer_size": 10}, "buffer_size: expected >= batch_size"),
        ({"policy_delay": 0}, "policy_delay: expected >= 1"),
        ({"algo": "ppo"}, "algo: mo-hopper-2obj has continuous actions, which ppo cannot train"),
        ({"num_preference_samples": 10}, "num_preference_samples is not a setting of the run or of algo td3"),
    ],
)
def test_bad_settings_are_clear_errors(settings, message):
    with pytest.raises(ValueError, match=message):
        make_config(env="mo-hopper-2obj", **settings)


def test_td3_cannot_train_discrete_actions():
    with pytest.raises(ValueError, match="fruit-tree has discrete actions, which td3 cannot train"):
        make_config(env="fruit-tree", algo="td3", reward_dim=3)


def test_deterministic_actor_written_out_pass_equals_autograd():
    """act is forward bit for bit; backward_actions gives autograd's gradients of a loss on the actions."""
    torch.manual_seed(6)
    low, high = torch.tensor([-1.0, -0.5, 0.0]), torch.tensor([1.0, 2.0, 0.4])
    actor = DeterministicActor(5, 2, low, high, 3, 32)
    obs, prefs = torch.randn(40, 5), td3.uniform_preferences(40, 2, torch.Generator().manual_seed(1))
    assert torch.equal(actor.act(obs, prefs), actor(obs, prefs))
    actions, kept, squashed = actor.act_kept(obs, prefs)
    assert torch.equal(actions, actor(obs, prefs))
    upstream = torch.randn(40, 3)
    want = torch.autograd.grad((actor(obs, prefs) * upstream).sum(), list(actor.body.parameters()))
    actor.backward_actions(kept, squashed, upstream)
    for got, ref in zip((p.grad for p in actor.body.parameters()), want):
        torch.testing.assert_close(got, ref, rtol=1e-5, atol=1e-6)


def test_a_td3_round_flushes_denormals_and_restores_the_callers_setting():
    """Updates run with denormals flushed to zero; after the round the caller's setting is back."""
    trainer = td3.Trainer(make_config(**{**TINY, "total_steps": 100, "start_steps": 40}))
    seen = []
    real = trainer.update
    trainer.update = lambda gen: seen.append(denormals_flushed()) or real(gen)
    assert not denormals_flushed()
    trainer.run_round(0)
    trainer.close()
    assert seen and all(seen) and not denormals_flushed()


# ---- HER and the Q-buffer ----------------------------------------------------------------------


class _Crash(RuntimeError):
    """A stand-in for a process dying at the start of a round."""


def crash_at(module, round_index: int):
    """A trainer factory for ``train(..., trainer=...)``: ``module.Trainer`` raising _Crash when round_index starts."""

    def build(config):
        trainer = module.Trainer(config)
        run_round = trainer.run_round

        def run_or_crash(r):
            if r == round_index:
                raise _Crash(f"crash in round {r}")
            return run_round(r)

        trainer.run_round = run_or_crash
        return trainer

    return build


def test_her_pairs_every_transition_with_its_own_and_k_minus_1_shared_fresh_preferences():
    gen = torch.Generator().manual_seed(0)
    stored = td3.uniform_preferences(3, 3, gen)[torch.tensor([0, 1, 0, 2, 1])]
    rows, group_prefs, groups = td3.her_preferences(stored, 3, torch.Generator().manual_seed(1))
    assert rows.shape == (15, 3) and group_prefs.shape == (5, 3) and groups.shape == (15,)
    assert torch.equal(rows[:5], stored)
    # Each row's group holds its preference; the fresh ones are 2 groups of 5 rows, uniform on the simplex.
    assert torch.equal(group_prefs[groups], rows)
    assert groups[5:].tolist() == [3] * 5 + [4] * 5
    torch.testing.assert_close(group_prefs.sum(-1), torch.ones(5))
    assert not torch.equal(rows[5], rows[10])
    # K = 1 draws nothing and is the episode grouping.
    off = torch.Generator().manual_seed(1)
    same = td3.her_preferences(stored, 1, off)
    assert torch.equal(same[0], stored) and torch.equal(same[1], td3.episode_groups(stored)[0])
    assert torch.equal(off.get_state(), torch.Generator().manual_seed(1).get_state())


def test_her_feeds_k_copies_of_the_batch_to_the_critics_and_the_actor():
    config = make_config(**{**TINY, "total_steps": 100, "preference_groups": 0, "her": 3})
    trainer = td3.Trainer(config)
    trainer.run_round(0)
    seen = {}
    critic_update, actor_update = trainer._critic_update, trainer._actor_update
    trainer._critic_update = lambda *a: seen.setdefault("critic", a) and critic_update(*a)
    trainer._actor_update = lambda *a: seen.setdefault("actor", a) and actor_update(*a)
    trainer.total_updates = 1  # the next update is an actor update too
    trainer.update(torch.Generator().manual_seed(5))
    trainer.close()
    obs, actions, rewards, next_obs, terminated, prefs, _ = seen["critic"]
    assert obs.shape[0] == prefs.shape[0] == 96 and terminated.shape == (96,)
    # The three row blocks are the same 32 transitions; blocks 1 and 2 each carry one fresh p.
    for block in (1, 2):
        rows = slice(32 * block, 32 * block + 32)
        assert torch.equal(obs[rows], obs[:32]) and torch.equal(rewards[rows], rewards[:32])
        assert torch.equal(prefs[rows], prefs[32 * block].expand(32, -1))
    actor_obs, actor_prefs, group_prefs, row_groups, _ = seen["actor"]
    assert torch.equal(actor_obs, obs) and torch.equal(group_prefs[row_groups], actor_prefs)


def test_best_by_preference_keeps_the_vector_with_the_largest_scalarization():
    values = torch.tensor([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 2.0], [2.0, 0.0]], [[0.5, 0.5], [0.5, 0.5]]])
    prefs = torch.tensor([[1.0, 0.0], [0.5, 0.5]])
    got = best_by_preference(values, prefs)
    # Sample 0 (p = e1): candidate 0 (1.0); sample 1: candidates 1 (1.0) beats 0 (0.5) and 2 (0.5).
    assert got.tolist() == [[1.0, 0.0], [2.0, 0.0]]
    # Per further index (a next action): (C, B, A, m).
    per_action = torch.stack([values, values.flip(0)], dim=2)
    assert best_by_preference(per_action, prefs)[:, 0].tolist() == got.tolist()
    with pytest.raises(ValueError, match=r"values: expected \(C, B, ..., m\)"):
        best_by_preference(values[0], prefs)


def test_q_buffer_snapshots_ring_and_the_target_takes_the_best_snapshot():
    config = make_config(**{**TINY, "total_steps": 100, "q_buffer": 2, "q_buffer_every": 3})
    trainer = td3.Trainer(config)
    trainer.run_round(0)
    trainer.close()
    # 51 critic updates, one snapshot every 3: 17 taken, the last 2 kept (ring position 17 % 2).
    assert trainer.total_updates == 51 and len(trainer.q_buffer) == 2 and trainer.q_buffer.pos == 1
    assert trainer.q_buffer.nbytes() == 2 * sum(p.numel() * 4 for p in trainer.critic.parameters())
    obs, actions, _, next_obs, _, prefs = trainer.buffer.sample(16, torch.Generator().manual_seed(0))
    plain = trainer.target_critic(next_obs, actions, prefs).amin(0)
    # A snapshot whose output bias is raised by 10 wins everywhere and its values are taken whole.
    with torch.no_grad():
        trainer.critic.biases[-1].add_(10.0)
    trainer.q_buffer.take(trainer.critic)
    best = trainer._q_buffer_values(next_obs, actions, prefs)
    torch.testing.assert_close(best, trainer.critic(next_obs, actions, prefs).amin(0))
    assert torch.all(best > plain + 5.0)
    # Snapshots far below the target critics lose everywhere: the target critics' values come back.
    with torch.no_grad():
        trainer.critic.biases[-1].sub_(30.0)
    trainer.q_buffer.take(trainer.critic)
    trainer.q_buffer.take(trainer.critic)
    assert torch.equal(trainer._q_buffer_values(next_obs, actions, prefs), plain)


@pytest.mark.parametrize("method", ["preco", "capql-style"])
def test_her_and_q_buffer_resume_equals_uninterrupted_run(method, tmp_path):
    settings = {**TINY, "method": method, "preference_groups": 0, "her": 2, "q_buffer": 2, "q_buffer_every": 20}
    straight = train(make_config(**settings), tmp_path / "straight", plots=False)
    with pytest.raises(_Crash):
        train(make_config(**settings), tmp_path / "run", plots=False, trainer=crash_at(td3, 2))
    state = pio.load_torch(tmp_path / "run" / "checkpoint.pt")
    assert len(state["trainer"]["q_buffer"]["snapshots"]) == 2
    resumed = train(make_config(**settings), tmp_path / "run", resume=True, plots=False)
    assert _final(tmp_path / "run") == _final(tmp_path / "straight")
    assert resumed.metrics == straight.metrics


@pytest.mark.parametrize(
    "settings,message",
    [
        ({"her": 2}, "her: expected 1 .off. while preference_groups is 8 .* set preference_groups 0"),
        ({"her": 0, "preference_groups": 0}, r"her: expected an integer >= 1 \(1: off\), got 0"),
        ({"q_buffer": -1}, r"q_buffer: expected an integer >= 0 \(0: off\), got -1"),
        ({"q_buffer": 2, "q_buffer_every": 0}, "q_buffer_every: expected >= 1, got 0"),
    ],
)
def test_bad_trick_settings_are_clear_errors(settings, message):
    with pytest.raises(ValueError, match=message):
        make_config(env="mo-hopper-2obj", **settings)


def test_polyak_step_moves_every_target_parameter_toward_its_online_one():
    """The cached Polyak lists pair each target parameter with its online one; one actor update lerps all by tau."""
    trainer = td3.Trainer(make_config(**TINY, method="ls"))
    try:
        targets, onlines = trainer._polyak_lists()
        want_t = list(trainer.target_critic.parameters()) + list(trainer.target_actor.parameters())
        want_o = list(trainer.critic.parameters()) + list(trainer.actor.parameters())
        assert all(a is b for a, b in zip(targets, want_t)) and len(targets) == len(want_t)
        assert all(a is b for a, b in zip(onlines, want_o)) and len(onlines) == len(want_o)
        assert trainer._polyak_lists()[0] is targets
        with torch.no_grad():
            for p in onlines:
                p.add_(1.0)
        before = [t.clone() for t in targets]
        gen = torch.Generator().manual_seed(0)
        obs = torch.randn(8, trainer.obs_dim)
        prefs = td3.uniform_preferences(8, trainer.config.reward_dim, gen)
        trainer._actor_update(obs, prefs, prefs[:1], torch.zeros(8, dtype=torch.int64), gen)
        tau = trainer.hp.tau
        for t, b, o in zip(targets, before, onlines):
            assert torch.allclose(t, b + tau * (o - b), atol=1e-6)
            assert not torch.equal(t, b)
    finally:
        trainer.close()
