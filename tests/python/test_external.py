"""Tests of pcrl.external.morl_baselines: the policy wrappers and member rule with fake algorithms (everywhere),
and real morl-baselines training where the extra ``pcrl[external]`` is installed."""

from __future__ import annotations

import importlib.util
import json
import sys

import numpy as np
import pytest
import torch

import pcrl_core
from pcrl import cli
from pcrl.envs.fruit_tree import FruitTreeEnv
from pcrl.evaluate import evaluate
from pcrl.external import morl_baselines as mb

LEAVES = FruitTreeEnv(depth=6, reward_dim=6).leaf_returns(1.0)


class WeightAgent:
    """A fake weight-conditioned algorithm: right (1) while w's first weight is above 0.4, else left; counts calls."""

    def __init__(self):
        self.calls = 0

    def eval(self, obs, w):
        self.calls += 1
        assert obs.shape == (2,) and w.shape == (6,)
        return int(w[0] > 0.4)


def test_weight_policy_runs_the_algorithms_eval_per_env_and_scores_with_pcrls_evaluation():
    agent = WeightAgent()
    config = mb.eval_config(0)
    result = evaluate(mb.weight_policy(agent), config, episodes=1, resolution=0.5)
    prefs = np.asarray(pcrl_core.preference_grid(6, 0.5))
    # The policy is constant along an episode: always right is the last leaf, always left the first.
    expected = np.where((prefs[:, 0] > 0.4)[:, None], LEAVES[-1], LEAVES[0])
    np.testing.assert_allclose(result.values, expected)
    assert result.metrics["eval/distinct_values"] == 2
    assert agent.calls == len(prefs) * 6


def test_pick_members_by_utility_or_cosine():
    values = np.array([[10.0, 0.0], [5.0, 4.0]])
    prefs = np.array([[0.6, 0.4], [1.0, 0.0], [0.0, 1.0]])
    # 0.6 x 10 > 0.6 x 5 + 0.4 x 4, but [5, 4] points nearer [0.6, 0.4].
    assert mb.pick_members(values, prefs, "utility").tolist() == [0, 0, 1]
    assert mb.pick_members(values, prefs, "cosine").tolist() == [1, 0, 1]
    # Ties go to the first member; a zero member has cosine 0.
    assert mb.pick_members(np.array([[1.0, 1.0], [1.0, 1.0]]), prefs[:1]).tolist() == [0]
    assert mb.pick_members(np.array([[0.0, 0.0], [0.0, 1.0]]), prefs[:1], "cosine").tolist() == [1]
    with pytest.raises(ValueError, match="rule: expected one of utility, cosine, got 'max'"):
        mb.pick_members(values, prefs, "max")
    with pytest.raises(ValueError, match=r"values, prefs: expected .* got \(2, 2\) and \(1, 3\)"):
        mb.pick_members(values, np.ones((1, 3)))


class CommandRecorder:
    """A fake command-conditioned act function: records its inputs, goes right when the command's Protein is high."""

    def __init__(self):
        self.seen = []

    def __call__(self, obs, returns, horizons, deterministic, rng):
        self.seen.append((obs.copy(), returns.copy(), horizons.copy(), deterministic))
        return (returns[:, 0] > 5.0).astype(np.int64)


def test_set_policy_runs_each_preferences_member_with_pcns_countdown():
    act = CommandRecorder()
    # Member 0 reaches the last leaf with a command above the clip, member 1 the first leaf.
    commands = np.stack([LEAVES[-1] + 20.0, LEAVES[0]]).astype(np.float32)
    commands[1, 0] = 0.0
    max_return = LEAVES.max(axis=0).astype(np.float32)
    policy = mb.SetPolicy(
        commands=commands,
        horizons=np.array([6.0, 4.0], dtype=np.float32),
        values=np.stack([LEAVES[-1], LEAVES[0]]),
        act=act,
        max_return=max_return,
    )
    prefs = np.asarray(pcrl_core.preference_grid(6, 0.5))
    chosen = mb.pick_members(np.stack([LEAVES[-1], LEAVES[0]]), prefs)
    assert len(set(chosen.tolist())) == 2
    result = evaluate(policy.policy_fn(), mb.eval_config(0), episodes=1, resolution=0.5)
    # Member 0 goes right at the root (command above 5) and then right again (the clip keeps it above 5).
    np.testing.assert_allclose(result.values, np.where((chosen == 0)[:, None], LEAVES[-1], LEAVES[0]))
    rows_of_member1 = set()
    for obs, returns, horizons, deterministic in act.seen:
        assert deterministic
        row = obs[:, 0]
        # Member 0's Protein command stays above 5 (clipped to the leaves' maximum), member 1's is 0.
        member = np.where(returns[:, 0] > 5.0, 0, 1)
        rows_of_member1.update(row[member == 1].tolist())
        # The command is the member's, clipped to max_return from row 1 on; the horizon counts down to 1.
        expected = np.where((row >= 1)[:, None], np.minimum(commands[member], max_return), commands[member])
        np.testing.assert_allclose(returns, expected)
        np.testing.assert_array_equal(horizons, np.maximum(policy.horizons[member] - row, 1.0))
    assert rows_of_member1 == {0.0, 1.0, 2.0, 3.0, 4.0, 5.0}


def test_set_policy_clips_the_command_only_after_the_root():
    act = CommandRecorder()
    policy = mb.SetPolicy(
        commands=np.array([[30.0] * 6], dtype=np.float32),
        horizons=np.array([6.0], dtype=np.float32),
        values=np.array([LEAVES[-1]]),
        act=act,
        max_return=np.full(6, 9.0, dtype=np.float32),
    )
    fn = policy.policy_fn()
    obs = np.array([[0.0, 0.0], [1.0, 1.0], [5.0, 31.0]])
    assert fn(obs, np.full((3, 6), 1 / 6)).tolist() == [1, 1, 1]
    _, returns, horizons, _ = act.seen[0]
    np.testing.assert_array_equal(returns[:, 0], [30.0, 9.0, 9.0])
    np.testing.assert_array_equal(horizons, [6.0, 5.0, 1.0])


class FixedModel(torch.nn.Module):
    """PCN's network stand-in: log-probabilities [log 0.25, log 0.75] for every input; checks the input shapes."""

    def forward(self, obs, returns, horizons):
        assert obs.shape[1] == 2 and returns.shape[1] == 6 and horizons.shape == (obs.shape[0], 1)
        return torch.log(torch.tensor([[0.25, 0.75]]).repeat(obs.shape[0], 1))


class FakePCN:
    model = FixedModel()


def test_pcn_act_fn_takes_the_mode_or_samples_the_categorical():
    act = mb.pcn_act_fn(FakePCN())
    n = 4000
    obs, returns, horizons = np.zeros((n, 2)), np.zeros((n, 6), np.float32), np.full(n, 6.0, np.float32)
    assert act(obs, returns, horizons, True, np.random.default_rng(0)).tolist() == [1] * n
    first = act(obs, returns, horizons, False, np.random.default_rng(3))
    again = act(obs, returns, horizons, False, np.random.default_rng(3))
    np.testing.assert_array_equal(first, again)
    assert set(first.tolist()) == {0, 1} and abs(first.mean() - 0.75) < 0.03


def test_missing_morl_baselines_is_an_error_naming_the_extra(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "morl_baselines", None)
    with pytest.raises(mb.MissingExtraError, match=r"pip install 'pcrl\[external\]'"):
        mb.require()
    with pytest.raises(mb.MissingExtraError, match="morl-baselines==1.3.0"):
        mb.run_table2(tmp_path / "t2", 0.01, seeds=[0], methods=["pcn"])
    assert not (tmp_path / "t2").exists()
    assert cli.main(["reproduce", "table2", "--budget", "0.01", "--out", str(tmp_path / "t2")]) == 2
    err = capsys.readouterr().err
    assert "pcrl reproduce: error: reproduce table2: Table 2 needs morl-baselines" in err and "[external]" in err


def test_budgets_scale_preco_s_paper_budget():
    assert mb.scaled_steps(1.0) == 360_000 and mb.scaled_steps(0.1) == 36_000 and mb.scaled_steps(1e-9) == 6
    assert mb.scaled_preference_samples(0.1) == 300 and mb.scaled_preference_samples(1e-4) == 10
    with pytest.raises(ValueError, match="budget: expected a number > 0, got 0"):
        mb.scaled_steps(0)
    with pytest.raises(ValueError, match=r"methods: expected names among .*got \['dqn'\]"):
        mb.run_table2("unused", 0.1, methods=["dqn"])
    with pytest.raises(ValueError, match="member_rule: expected one of utility, cosine, got 'x'"):
        mb.run_table2("unused", 0.1, methods=["preco"], member_rule="x")


def _record(method, seed, hv, cs, stochastic=None):
    record = {
        "method": method,
        "seed": seed,
        "env_steps": 36000,
        "train_seconds": 10.0 + seed,
        "greedy": {"hypervolume": hv, "cosine_similarity": cs, "distinct_values": 10 + seed},
    }
    if stochastic is not None:
        record["stochastic"] = {"hypervolume": stochastic, "cosine_similarity": cs, "distinct_values": 3003}
    return record


def test_table_gives_mean_and_std_over_seeds_beside_the_papers(tmp_path):
    records = [_record("pcn", 0, 6000.0, 0.8, 12000.0), _record("pcn", 1, 8000.0, 0.9, 14000.0)]
    records.append(_record("envelope", 0, 7000.0, 0.7))
    rows = mb.table_rows(records)
    assert [r["method"] for r in rows] == ["envelope", "pcn"]
    pcn = rows[1]
    assert pcn["seeds"] == "0,1" and pcn["greedy_distinct"] == "10/11"
    assert pcn["greedy_hv_1e3"] == f"7 ± {np.std([6.0, 8.0], ddof=1):.3g}" and pcn["stochastic_hv_1e3"].startswith(
        "13 "
    )
    assert rows[0]["stochastic_hv_1e3"] == "-" and rows[0]["greedy_hv_1e3"] == "7"
    md, csv_path = mb.write_table(tmp_path, records)
    text = md.read_text()
    assert "| pcn | 0,1 | 36000 |" in text and "| PreCo | 15.61 ± 0.75 | 0.78 ± 0.03 |" in text
    assert "| LS/GPI-LS | 5.74 ± 0.88 | 0.72 ± 0.01 |" in text
    assert csv_path.read_text().splitlines()[0].startswith("method,seeds,env_steps")


def test_a_finished_run_is_read_back_not_trained(tmp_path):
    run_dir = tmp_path / "runs" / "pcn-s0"
    run_dir.mkdir(parents=True)
    (run_dir / "result.json").write_text(json.dumps(_record("pcn", 0, 5000.0, 0.8)))
    assert mb.run_one("pcn", 0, 0.1, run_dir)["greedy"]["hypervolume"] == 5000.0


# ---- with morl-baselines (the extra's environment only) ---------------------------------------------------------

if importlib.util.find_spec("morl_baselines") is not None:

    def test_pcn_trains_and_each_preference_reaches_its_members_value(tmp_path, monkeypatch):
        monkeypatch.chdir(tmp_path)
        trained = mb.train_external("pcn", 600, 0, "utility")
        assert trained.info["members"] >= 1 and trained.stochastic is not None
        result = evaluate(trained.greedy, mb.eval_config(0), episodes=1, resolution=0.5)
        # The members' values came from MO-Gymnasium's env; pcrl's native env reaches the same, bit for bit.
        agent = trained.agent
        members = mb.pcn_set_policy(agent, mb.make_env(1), mb.fruit_tree_max_return())
        chosen = members.members_for(result.prefs)
        np.testing.assert_array_equal(result.values, members.values[chosen])

    def test_envelope_policy_takes_the_preference(tmp_path, monkeypatch):
        # (GPI-LS goes through the same weight_policy; in 6-D its linear-support step takes minutes, too long here.)
        monkeypatch.chdir(tmp_path)
        trained = mb.train_external("envelope", 150, 0)
        assert trained.stochastic is None
        result = evaluate(trained.greedy, mb.eval_config(0), episodes=1, resolution=0.5)
        # Every value is a leaf, and the greedy policy is the library's own eval for each preference.
        assert all(np.any(np.all(np.isclose(v, LEAVES), axis=1)) for v in result.values)
        env = mb.make_env(0)
        for p, v in zip(result.prefs[:5], result.values[:5]):
            obs, _ = env.reset()
            total = np.zeros(6)
            for _ in range(6):
                obs, reward, terminated, _, _ = env.step(trained.agent.eval(obs, p.astype(np.float32)))
                total += reward
            np.testing.assert_allclose(total, v)
