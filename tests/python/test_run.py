"""The run layer (pcrl.run): a stand-in trainer through the protocol, resume, selection, errors, safe loading."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

import pcrl
from pcrl import io as pio
from pcrl.config import make_config
from pcrl.run import ConfigMismatchError, RunExistsError, RunLockedError, read_result, train
from pcrl.seeding import derive_seed

DEPTH = 5


class LeafAgent:
    """A Fruit-Tree policy that walks to leaf (skill + 11 * argmax p) mod 2^depth."""

    def __init__(self, skill: int):
        self.skill = skill

    def policy_fn(self, *, deterministic: bool = True, seed: int = 0):
        def act(obs, p):
            obs = np.atleast_2d(obs)
            leaf = (self.skill + 11 * np.argmax(p, axis=1)) % 2**DEPTH
            row = obs[:, 0].astype(np.int64)
            return ((leaf >> np.maximum(DEPTH - 1 - row, 0)) & 1).astype(np.int64)

        return act


class StandInTrainer:
    """A trainer of the protocol without networks: its 'skill' moves by a seeded draw each round."""

    instances: list[StandInTrainer] = []

    def __init__(self, config, crash_at: int | None = None):
        self.config = config
        self.num_rounds = 7
        self.total_steps = 0
        self.total_updates = 0
        self.skill = 0
        self.crash_at = crash_at
        self.rounds_run: list[int] = []
        self.loaded = False
        self.closed = False
        StandInTrainer.instances.append(self)

    def run_round(self, r):
        if r == self.crash_at:
            raise RuntimeError(f"stand-in crash in round {r}")
        rng = np.random.default_rng(derive_seed(self.config.seed, r, 9))
        self.skill = (self.skill * 7 + int(rng.integers(2**DEPTH))) % 2**DEPTH
        self.total_steps += 10
        self.total_updates += 1
        self.rounds_run.append(r)
        return {"round": r, "steps": self.total_steps, "skill": self.skill}

    def state_dict(self):
        return {
            "skill": self.skill,
            "steps": self.total_steps,
            "updates": self.total_updates,
            "weights": torch.full((2,), float(self.skill)),
        }

    def load_state_dict(self, state):
        self.skill = int(state["skill"])
        self.total_steps = int(state["steps"])
        self.total_updates = int(state["updates"])
        assert torch.equal(state["weights"], torch.full((2,), float(self.skill)))
        self.loaded = True

    def agent(self):
        return LeafAgent(self.skill)

    def model_state(self):
        return {"algo": "stand-in", "skill": self.skill}

    def close(self):
        self.closed = True


def _config(**extra):
    settings = dict(
        env="fruit-tree", reward_dim=3, depth=DEPTH, eval_resolution=0.25, checkpoint_every=2, progress=False
    )
    return make_config(**{**settings, **extra})


def _records(run_dir):
    return [{k: v for k, v in r.items() if k not in ("wall_s", "train_wall_s")} for r in pio.read_metrics(run_dir)]


def _train(config, run_dir, crash_at=None, **kwargs):
    return train(config, run_dir, plots=False, trainer=lambda c: StandInTrainer(c, crash_at), **kwargs)


@pytest.mark.parametrize("select_every", [0, 2])
def test_crash_then_resume_equals_the_uninterrupted_run(select_every, tmp_path):
    config = _config(select_every=select_every, select_metric="hv")
    straight = _train(config, tmp_path / "straight")
    assert straight.total_steps == 70 and straight.metrics["eval/num_preferences"] == 15
    with pytest.raises(RuntimeError, match="stand-in crash in round 5"):
        _train(config, tmp_path / "crashed", crash_at=5)
    assert read_result(tmp_path / "crashed") is None
    state = pio.load_torch(tmp_path / "crashed" / pio.CHECKPOINT_FILE)
    # Checkpoints every 2 rounds: the last one before round 5 is after round 3 (next_round 4).
    assert state["run"]["next_round"] == 4
    resumed = _train(config, tmp_path / "crashed", resume=True)
    trainer = StandInTrainer.instances[-1]
    assert trainer.loaded and trainer.closed and trainer.rounds_run == [4, 5, 6]
    assert resumed.resumed and resumed.metrics == straight.metrics
    assert _records(tmp_path / "crashed") == _records(tmp_path / "straight")
    for name in ("eval.json", "eval.csv"):
        assert (tmp_path / "crashed" / name).read_bytes() == (tmp_path / "straight" / name).read_bytes()
    if select_every:
        assert resumed.best == straight.best
        records = [r for r in pio.read_metrics(tmp_path / "straight") if "select/round" in r]
        # Every 2nd round and the last: after rounds 1, 3, 5 and 6.
        assert [r["select/round"] for r in records] == [1, 3, 5, 6]
        scores = [r["select/score"] for r in records]
        assert straight.best["score"] == max(scores)
        assert straight.best["round"] == records[int(np.argmax(scores))]["select/round"]
        best_model = pio.load_torch(tmp_path / "straight" / pio.BEST_MODEL_FILE)
        assert best_model["algo"] == "stand-in" and best_model["config"] == config.to_dict()
    else:
        assert resumed.best is None and not (tmp_path / "straight" / pio.BEST_MODEL_FILE).exists()


def test_selection_scores_the_agent_of_that_round(tmp_path):
    result = _train(_config(select_every=1, select_metric="cs"), tmp_path / "run")
    records = [r for r in pio.read_metrics(tmp_path / "run") if "select/round" in r]
    assert len(records) == 7
    from pcrl.evaluate import evaluate_agent

    # The stand-in's skill after each round is known: re-evaluate it and compare with the record.
    trainer = StandInTrainer(result.config)
    for record in records:
        trainer.run_round(record["select/round"])
        again = evaluate_agent(trainer.agent(), result.config).metrics
        assert record["select/cosine_similarity"] == again["eval/cosine_similarity"]
        assert record["select/score"] == again["eval/cosine_similarity"]


def test_finished_run_is_not_trained_again(tmp_path):
    config = _config()
    first = _train(config, tmp_path / "run")
    count = len(StandInTrainer.instances)
    again = _train(config, tmp_path / "run", resume=True)
    # No trainer is built for a finished run: its stored result comes back.
    assert len(StandInTrainer.instances) == count
    assert again.resumed and again.extra["continued"] is False
    assert (again.metrics, again.total_steps, again.best) == (first.metrics, first.total_steps, first.best)


def test_existing_run_needs_resume_or_overwrite(tmp_path):
    config = _config()
    _train(config, tmp_path / "run")
    with pytest.raises(RunExistsError, match="already holds a run"):
        _train(config, tmp_path / "run")
    with pytest.raises(ValueError, match="resume, overwrite"):
        _train(config, tmp_path / "run", resume=True, overwrite=True)
    other = _config(seed=3)
    with pytest.raises(ConfigMismatchError, match=r"seed \(0 in the run, 3 given\)"):
        _train(other, tmp_path / "run", resume=True)
    # progress may differ on resume: it changes nothing computed.
    _train(_config(progress=True), tmp_path / "run", resume=True)
    fresh = _train(other, tmp_path / "run", overwrite=True)
    assert fresh.config.seed == 3 and json.loads((tmp_path / "run" / "config.json").read_text())["seed"] == 3


def test_second_process_is_refused_by_the_lock(tmp_path):
    run_dir = tmp_path / "run"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            (
                "import sys, time; from pcrl.io import RunLock; lock = RunLock(sys.argv[1]); lock.acquire(); "
                "print('locked', flush=True); time.sleep(60)"
            ),
            str(run_dir),
        ],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)},
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(RunLockedError, match=rf"in use by another pcrl process \(pid {holder.pid}\)"):
            _train(_config(), run_dir)
        assert not (run_dir / "config.json").exists()
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()
    # A killed holder leaves no stale lock.
    assert _train(_config(), run_dir).total_steps == 70


def test_train_raises_clear_errors_on_bad_configs(tmp_path):
    with pytest.raises(ValueError, match="env: expected one of fruit-tree, mo-reacher"):
        make_config(env="cart-pole")
    with pytest.raises(ValueError, match="lr: expected > 0, got -1"):
        make_config(env="fruit-tree", lr=-1)
    with pytest.raises(ValueError, match="reward_dim: expected 3, 4, 5, 6 for fruit-tree, got 9"):
        make_config(env="fruit-tree", reward_dim=9)
    with pytest.raises(ValueError, match="not a setting of the run or of algo ppo"):
        make_config(env="fruit-tree", learning_rate=1e-3)
    with pytest.raises(ValueError, match="method: expected one of preco"):
        make_config(env="fruit-tree", method="sgd")
    with pytest.raises(ValueError, match="mo-hopper has continuous actions, which ppo cannot train"):
        make_config(env="mo-hopper", algo="ppo")
    with pytest.raises(ValueError, match="config: unknown field"):
        pcrl.train({"version": 2, "env": "fruit-tree", "algo": "ppo", "colour": "red"}, tmp_path / "a")
    with pytest.raises(ValueError, match="config: expected a pcrl.config.RunConfig"):
        pcrl.train("fruit-tree", tmp_path / "b")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_config_round_trips_and_reads_version_1(tmp_path):
    config = make_config(env="mo-reacher", method="epo", lr=1e-3, max_episode_steps=250)
    again = type(config).from_dict(json.loads(config.to_json()))
    assert again == config and again.algo_config.lr == 1e-3 and again.reward_dim == 4
    flat = {
        **{k: v for k, v in config.to_dict().items() if k not in ("version", "ppo", "algo")},
        **config.to_dict()["ppo"],
    }
    assert type(config).from_dict(flat) == config
    with pytest.raises(ValueError, match="config: expected version 1 or 2, got 7"):
        type(config).from_dict({**config.to_dict(), "version": 7})


def test_checkpoint_with_a_pickled_callable_is_refused(tmp_path):
    config = _config()
    _train(config, tmp_path / "run")
    path = tmp_path / "run" / pio.MODEL_FILE
    # A model file carrying a callable: loading must not run (or even import) it.
    torch.save({"config": config.to_dict(), "algo": "ppo", "hook": os.getcwd}, path)
    with pytest.raises(pio.RunFileError, match=r"model\.pt: refused to load, it holds objects other than tensors"):
        pcrl.load(tmp_path / "run")
    torch.save({"config": config.to_dict(), "algo": "ppo"}, path)
    path.write_bytes(path.read_bytes()[:40])
    with pytest.raises(pio.RunFileError, match=r"model\.pt: truncated or corrupt"):
        pcrl.load(tmp_path / "run")


def test_truncated_files_name_themselves(tmp_path):
    config = _config()
    _train(config, tmp_path / "run")
    checkpoint = tmp_path / "run" / pio.CHECKPOINT_FILE
    checkpoint.write_bytes(checkpoint.read_bytes()[:100])
    # Without the previous checkpoint to fall back to (tests/python/test_faults.py covers the fallback).
    (tmp_path / "run" / pio.CHECKPOINT_PREV_FILE).unlink()
    (tmp_path / "run" / "result.json").unlink()
    with pytest.raises(pio.RunFileError, match=r"checkpoint\.pt: truncated or corrupt"):
        _train(config, tmp_path / "run", resume=True)
    (tmp_path / "run" / "config.json").write_text('{"env": "fruit')
    with pytest.raises(pio.RunFileError, match=r"config\.json: truncated or corrupt JSON"):
        pcrl.load(tmp_path / "run")
    (tmp_path / "run" / "metrics.jsonl").write_text('{"round": 0}\n{"round"')
    with pytest.raises(pio.RunFileError, match=r"metrics\.jsonl: line 2 is truncated"):
        pio.read_metrics(tmp_path / "run")


def test_missing_run_directory_says_so(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        pcrl.load(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="not a pcrl run directory"):
        pcrl.load(tmp_path / "empty")
