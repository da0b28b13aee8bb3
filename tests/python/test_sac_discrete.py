"""PCRL-SAC-discrete: the logits' J, the soft targets with HER and the Q-buffer, runs, resume, every method, errors."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import pcrl
from pcrl import io as pio
from pcrl.agent import Agent
from pcrl.algos import sac_discrete, td3
from pcrl.config import ALGOS, SACDiscreteConfig, build_config, make_config
from pcrl.evaluate import evaluate_agent
from pcrl.registry import METHOD_NAMES
from pcrl.run import train

#: A tiny Fruit-Tree budget: 3 rounds of 80 steps (4 envs), 16-unit networks, a 6-point test grid.
TINY = dict(
    env="fruit-tree",
    algo="sac-discrete",
    reward_dim=3,
    seed=0,
    total_steps=240,
    steps_per_round=80,
    num_envs=4,
    start_steps=40,
    batch_size=32,
    hidden_units=16,
    hidden_layers=2,
    eval_resolution=0.5,
    eval_envs=8,
    progress=False,
    checkpoint_every=1,
    value_states=2,
)

#: The brief's command line at the tiny budget: PreCo with HER (4 preferences) and a 5-snapshot Q-buffer.
TINY_FLAGS = [
    "--algo",
    "sac-discrete",
    "--method",
    "preco",
    "--her",
    "4",
    "--q-buffer",
    "5",
    "--q-buffer-every",
    "10",
    "--reward-dim",
    "3",
    "--seed",
    "2",
    "--total-steps",
    "240",
    "--steps-per-round",
    "80",
    "--num-envs",
    "4",
    "--start-steps",
    "40",
    "--batch-size",
    "32",
    "--hidden-units",
    "16",
    "--hidden-layers",
    "2",
    "--eval-resolution",
    "0.5",
    "--eval-envs",
    "8",
    "--checkpoint-every",
    "1",
    "--value-states",
    "2",
    "--no-progress",
    "--no-plots",
]


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Trainers built directly run with one torch thread, as the run layer runs them (the caller's count after)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


class _Crash(RuntimeError):
    """A stand-in for a process dying at the start of a round."""


def _crash_at(round_index: int):
    # A trainer factory whose trainer raises _Crash when round round_index starts.
    def build(config):
        trainer = sac_discrete.Trainer(config)
        run_round = trainer.run_round
        trainer.run_round = lambda r: (_ for _ in ()).throw(_Crash(f"round {r}")) if r == round_index else run_round(r)
        return trainer

    return build


def _env() -> dict[str, str]:
    # The environment of a subprocess: the same import path as this test process.
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    return env


def _final(run: Path) -> dict:
    # The round records (wall time left out) and the final evaluation of a run.
    metrics = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    records = [{k: v for k, v in r.items() if k != "wall_s"} for r in metrics if "round" in r]
    return {"eval": json.loads((run / "eval.json").read_text()), "train": records}


def _trained_trainer(**settings) -> sac_discrete.Trainer:
    # A trainer after one tiny round (its replay buffer holds 80 transitions).
    trainer = sac_discrete.Trainer(make_config(**{**TINY, **settings}))
    trainer.run_round(0)
    trainer.close()
    return trainer


# ---- the update's pieces ---------------------------------------------------------------------


def test_logits_jacobian_is_the_gradient_of_each_objectives_soft_actor_value():
    gen = torch.Generator().manual_seed(3)
    logits = torch.randn(5, 4, generator=gen, requires_grad=True)
    q = torch.randn(5, 4, 3, generator=gen)
    J = sac_discrete.logits_jacobian(torch.softmax(logits, -1).detach(), q)
    assert J.dtype == np.float32 and J.shape == (3, 20) and J.flags.c_contiguous
    for i in range(3):
        # Row i: d/d logits of sum_b sum_a pi(a | s_b) Q_i(s_b, a), column b * |A| + j.
        (grad,) = torch.autograd.grad((torch.softmax(logits, -1) * q[..., i]).sum(), logits)
        np.testing.assert_allclose(J[i], grad.reshape(-1).numpy(), rtol=1e-5, atol=1e-6)


def test_twin_critics_give_action_by_objective_values_and_differ():
    torch.manual_seed(0)
    critic = sac_discrete.DiscreteTwinCritic(2, 3, 2, 2, 8)
    obs, prefs = torch.randn(6, 2), td3.uniform_preferences(6, 3, torch.Generator().manual_seed(0))
    q = critic(obs, prefs)
    assert q.shape == (2, 6, 2, 3) and not torch.equal(q[0], q[1])
    other = td3.uniform_preferences(6, 3, torch.Generator().manual_seed(1))
    assert not torch.equal(critic(obs, other), q)


def test_soft_values_are_the_policy_mean_of_q_minus_alpha_log_pi():
    logits = torch.tensor([[0.0, math.log(3.0)]])
    q = torch.tensor([[[1.0, 2.0], [3.0, 0.0]]])
    got = sac_discrete.soft_values(logits, q, 0.5)
    pi = torch.tensor([0.25, 0.75])
    want = (pi.unsqueeze(-1) * (q[0] - 0.5 * pi.log().unsqueeze(-1))).sum(0)
    torch.testing.assert_close(got[0], want)


def test_q_buffer_changes_the_targets_to_the_best_snapshot_per_next_action():
    trainer = _trained_trainer(q_buffer=3, q_buffer_every=1000)
    assert len(trainer.q_buffer) == 0
    _, _, rewards, next_obs, terminated, prefs = trainer.buffer.sample(16, torch.Generator().manual_seed(0))
    plain = trainer.critic_targets(rewards, next_obs, terminated, prefs)
    # A snapshot raised by 10 on every output wins every (sample, action): its soft value is the target's.
    with torch.no_grad():
        trainer.critic.biases[-1].add_(10.0)
    trainer.q_buffer.take(trainer.critic)
    raised = trainer.critic_targets(rewards, next_obs, terminated, prefs)
    with torch.no_grad():
        q = trainer.critic(next_obs, prefs).amin(0)
        soft = sac_discrete.soft_values(trainer.actor(next_obs, prefs), q, trainer.alpha)
    keep = (1.0 - terminated).unsqueeze(-1)
    torch.testing.assert_close(raised, rewards + trainer.hp.gamma * keep * soft)
    assert torch.all(raised[terminated == 0] > plain[terminated == 0] + 5.0)
    assert torch.equal(raised[terminated == 1], plain[terminated == 1])
    # A worse snapshot next to it changes nothing: the best candidate is still the raised one.
    with torch.no_grad():
        trainer.critic.biases[-1].sub_(40.0)
    trainer.q_buffer.take(trainer.critic)
    assert torch.equal(trainer.critic_targets(rewards, next_obs, terminated, prefs), raised)


def test_her_gives_the_critics_k_row_blocks_with_fresh_preferences():
    trainer = _trained_trainer(her=3)
    seen = {}
    targets = trainer.critic_targets
    trainer.critic_targets = lambda *a: seen.setdefault("target", a) and targets(*a)
    trainer.update(torch.Generator().manual_seed(4))
    rewards, next_obs, terminated, prefs = seen["target"]
    assert rewards.shape == (96, 3) and prefs.shape == (96, 3) and terminated.shape == (96,)
    assert torch.equal(next_obs[32:64], next_obs[:32]) and torch.equal(next_obs[64:], next_obs[:32])
    assert torch.equal(prefs[32:64], prefs[32].expand(32, -1)) and not torch.equal(prefs[32], prefs[64])
    # The relabelled targets differ from the own-preference ones for the same transitions.
    own = trainer.critic_targets(rewards[:32], next_obs[:32], terminated[:32], prefs[:32])
    relabelled = trainer.critic_targets(rewards[:32], next_obs[:32], terminated[:32], prefs[32:64])
    assert not torch.equal(own, relabelled)


# ---- runs ------------------------------------------------------------------------------------


def test_short_run_trains_evaluates_loads_and_repeats_itself(tmp_path):
    config = make_config(**TINY, her=2, q_buffer=2, q_buffer_every=10)
    result = train(config, tmp_path / "a", plots=False)
    # Updates start once 40 steps (and a 32-row batch) are in: one per env step after that.
    assert (result.total_steps, result.total_updates) == (240, 204)
    records = [r for r in pio.read_metrics(tmp_path / "a") if "round" in r]
    assert [r["steps"] for r in records] == [80, 160, 240]
    assert all(math.isfinite(r["train/critic_loss"]) and r["train/entropy"] >= 0 for r in records)
    assert math.isfinite(result.metrics["eval/hypervolume"]) and result.metrics["eval/num_preferences"] == 6
    agent = pcrl.load(tmp_path / "a")
    assert isinstance(agent, Agent) and agent.act([0.0, 0.0], [0.2, 0.3, 0.5]) in (0, 1)
    assert evaluate_agent(agent, agent.config).values.tolist() == pio.read_json(tmp_path / "a" / "eval.json")["values"]
    stochastic = evaluate_agent(agent, agent.config, stochastic=True)
    assert stochastic.metrics["eval/episodes_per_preference"] == 10
    # The same config trains the same run, bit for bit.
    train(make_config(**TINY, her=2, q_buffer=2, q_buffer_every=10), tmp_path / "b", plots=False)
    assert _final(tmp_path / "a") == _final(tmp_path / "b")


def test_command_line_run_resumed_after_a_crash_equals_the_uninterrupted_one(tmp_path):
    straight = tmp_path / "straight"
    command = [sys.executable, "-m", "pcrl", "train", "fruit-tree", "--run-dir", str(straight), *TINY_FLAGS]
    out = subprocess.run(command, capture_output=True, text=True, env=_env(), timeout=120)
    assert out.returncode == 0, out.stderr
    config = json.loads((straight / "config.json").read_text())
    assert config["algo"] == "sac-discrete" and config["sac-discrete"]["her"] == 4
    assert config["sac-discrete"]["q_buffer"] == 5
    crashed = tmp_path / "crashed"
    with pytest.raises(_Crash):
        train(pcrl.config.RunConfig.from_dict(config), crashed, plots=False, trainer=_crash_at(2))
    state = pio.load_torch(crashed / "checkpoint.pt")
    assert state["run"]["next_round"] == 2 and len(state["trainer"]["q_buffer"]["snapshots"]) == 5
    resume = [sys.executable, "-m", "pcrl", "train", "--resume", str(crashed), "--no-plots"]
    out = subprocess.run(resume, capture_output=True, text=True, env=_env(), timeout=120)
    assert out.returncode == 0, out.stderr
    assert _final(crashed) == _final(straight)


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_every_method_trains_one_round(method):
    trainer = sac_discrete.Trainer(make_config(**{**TINY, "total_steps": 80, "method": method, "her": 2}))
    record = trainer.run_round(0)
    trainer.close()
    assert record["updates"] == 44 and math.isfinite(record["train/actor_loss"])
    assert math.isfinite(record["train/direction_norm"]) and record["train/direction_norm"] > 0
    assert trainer.alpha == (
        trainer.config.entropy_alpha if method == "capql-style" else SACDiscreteConfig().temperature
    )


def test_mo_reacher_trains_one_round():
    config = make_config(
        **{**TINY, "env": "mo-reacher", "reward_dim": 0, "max_episode_steps": 20, "q_buffer": 1, "q_buffer_every": 5}
    )
    trainer = sac_discrete.Trainer(config)
    record = trainer.run_round(0)
    trainer.close()
    assert trainer.num_actions == 9 and config.reward_dim == 4 and len(trainer.q_buffer) == 1
    assert len(record["train/q_mean"]) == 4


def test_steps_per_update_thins_the_updates():
    trainer = _trained_trainer(steps_per_update=8)
    # 40 steps after the random ones, from the step at which 40 are in: 44 env steps, one update per 8.
    assert trainer.total_updates == 5


# ---- settings --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "settings,message",
    [
        ({"her": 0}, r"her: expected an integer >= 1 \(1: off\), got 0"),
        ({"q_buffer": -2}, r"q_buffer: expected an integer >= 0 \(0: off\), got -2"),
        ({"q_buffer_every": 0}, "q_buffer_every: expected >= 1, got 0"),
        ({"steps_per_update": 0}, "steps_per_update: expected >= 1, got 0"),
        ({"temperature": -0.1}, "temperature: expected >= 0, got -0.1"),
        ({"num_envs": 3}, "steps_per_round: expected a positive multiple of num_envs"),
        ({"preference_groups": 4}, "preference_groups is not a setting of the run or of algo sac-discrete"),
        ({"env": "mo-hopper-2obj", "reward_dim": 0}, "mo-hopper-2obj has continuous actions, which sac-discrete"),
    ],
)
def test_bad_settings_are_clear_errors(settings, message):
    with pytest.raises(ValueError, match=message):
        make_config(**{**TINY, **settings})


def test_registered_as_a_discrete_algorithm_with_a_step_budget():
    spec = ALGOS["sac-discrete"]
    assert spec.config is SACDiscreteConfig and spec.action_family == "discrete" and spec.budget == "total_steps"
    assert (SACDiscreteConfig().her, SACDiscreteConfig().q_buffer) == (1, 0)


def test_q_pensieve_style_baseline_is_ls_soft_actor_critic_with_her_and_the_q_buffer(monkeypatch):
    """--method ls --her K --q-buffer K: d = J^T p per row, so the actor step is discrete SAC's on p^T Q."""
    trainer = _trained_trainer(method="ls", her=3, q_buffer=2, q_buffer_every=5)
    assert len(trainer.q_buffer) == 2
    seen = []
    real = sac_discrete.config_direction
    monkeypatch.setattr(sac_discrete, "config_direction", lambda *a: seen.append((a, real(*a))) or seen[-1][1])
    trainer.update(torch.Generator().manual_seed(2))
    (config, J, columns, P, _, _), d = seen[0]
    assert config.method == "ls" and J.shape == (3, 96 * 2)
    want = (P[columns] * J.T).sum(-1)
    np.testing.assert_allclose(d, want, rtol=1e-5, atol=1e-6)


def test_mo_reachers_paper_preset_gives_sac_discrete_its_run_settings_only():
    config = build_config("mo-reacher", None, {"algo": "sac-discrete", "total_steps": 500})
    # Table 12's run settings stay; its PPO settings are left out for another algorithm.
    assert (config.algo, config.max_episode_steps, config.lam_start, config.lam_end) == (
        "sac-discrete",
        250,
        10.0,
        20.0,
    )
    assert config.algo_config.total_steps == 500 and config.eval_episodes == 10
    assert build_config("mo-reacher", None, {}).algo_config.num_preference_samples == 600
    with pytest.raises(ValueError, match="num_preference_samples is not a setting of the run or of algo sac-discrete"):
        build_config("mo-reacher", None, {"algo": "sac-discrete", "num_preference_samples": 3})


def test_scale_to_ls_gives_each_group_its_ls_directions_norm_and_keeps_its_direction():
    gen = torch.Generator().manual_seed(7)
    J = torch.randn(3, 8 * 2, generator=gen)
    row_groups = torch.tensor([0, 0, 1, 1, 1, 2, 2, 0])
    group_prefs = td3.uniform_preferences(3, 3, gen)
    prefs = group_prefs[row_groups]
    d = torch.randn(8, 2, generator=gen) * 1000.0
    d[5:7] = 0.0  # group 2 has a zero direction
    got = sac_discrete.scale_to_ls(d, J.numpy(), prefs, row_groups, 3)
    ls = (J.T.reshape(8, 2, 3) * prefs.unsqueeze(1)).sum(-1)
    for g in (0, 1):
        rows = row_groups == g
        torch.testing.assert_close(got[rows].norm(), ls[rows].norm())
        torch.testing.assert_close(got[rows] / got[rows].norm(), d[rows] / d[rows].norm())
    assert torch.equal(got[5:7], torch.zeros(2, 2))
    # The LS direction itself keeps its size.
    torch.testing.assert_close(sac_discrete.scale_to_ls(ls, J.numpy(), prefs, row_groups, 3), ls)
