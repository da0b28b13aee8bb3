"""pcrl distill: the calibrated agent distilled into one actor (pcrl.distill)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import pcrl
from pcrl import cli
from pcrl.calibration import file_sha256
from pcrl.distill import DISTILL_FILE, default_out, distill_run, teacher_rows, train_student
from pcrl.evaluate import evaluate_agent
from pcrl.loading import read_config


@pytest.fixture(scope="module")
def calibrated_run(tmp_path_factory):
    """A tiny 3-objective Fruit-Tree run (seconds), calibrated with observed candidates."""
    run = tmp_path_factory.mktemp("distill") / "run"
    argv = [
        "train", "fruit-tree", "--run-dir", str(run), "--reward-dim", "3", "--num-preference-samples", "6",
        "--episodes-per-preference", "1", "--num-envs", "2", "--timesteps-per-update", "6", "--hidden-units", "16",
        "--eval-resolution", "0.25", "--no-progress", "--no-plots",
    ]  # fmt: skip
    assert cli.main(argv) == 0
    assert cli.main(["calibrate", str(run), "--samples", "30", "--candidates", "samples", "--no-plots"]) == 0
    return run


class _InputTeacher:
    """A stand-in teacher: action 1 where the input's first weight exceeds 0.5, else 0; records its inputs."""

    def __init__(self):
        self.inputs: list[np.ndarray] = []

    def act(self, obs, p, *, deterministic=True, rng=None):
        p = np.atleast_2d(p)
        self.inputs.append(p.copy())
        return (p[:, 0] > 0.5).astype(np.int64)


def test_teacher_rows_pair_the_students_p_with_the_teachers_actions_at_p_prime(calibrated_run):
    config = read_config(calibrated_run)
    rng = np.random.default_rng(4)
    prefs = rng.dirichlet(np.ones(3), size=37)
    inputs = rng.dirichlet(np.ones(3), size=37)
    config.eval_envs = 8  # five batches, the last one short
    teacher = _InputTeacher()
    obs, row_prefs, actions = teacher_rows(teacher, config, prefs, inputs, seed=3)
    # Fruit-Tree's episodes are depth steps long: one row per step of each of the 37 episodes.
    assert obs.shape == (37 * config.depth, 2) and row_prefs.shape == (37 * config.depth, 3)
    # The rows carry p (what the student sees); the teacher acted on p' (what it was given).
    seen = np.concatenate(teacher.inputs)
    assert {tuple(r) for r in seen} == {tuple(r) for r in inputs}
    assert {tuple(r) for r in row_prefs} == {tuple(r) for r in prefs}
    lookup = {tuple(p): int(q[0] > 0.5) for p, q in zip(prefs, inputs)}
    assert all(a == lookup[tuple(p)] for p, a in zip(row_prefs, actions))
    # The first row of every episode is the root; the teacher's choices move the episode down the tree.
    roots = obs[:8]
    np.testing.assert_array_equal(roots, np.zeros((8, 2)))
    assert np.unique(obs, axis=0).shape[0] > config.depth


def test_student_learns_the_rows_deterministically_and_leaves_the_actor_alone(calibrated_run):
    agent = pcrl.load(calibrated_run)
    config = agent.config
    rng = np.random.default_rng(0)
    prefs = rng.dirichlet(np.ones(3), size=400)
    obs, row_prefs, actions = teacher_rows(_InputTeacher(), config, prefs, prefs[:, [1, 2, 0]].copy(), seed=1)
    before = {k: v.clone() for k, v in agent.actor.state_dict().items()}
    student, records = train_student(agent.actor, obs, row_prefs, actions, epochs=30, lr=3e-3, batch_size=64, seed=5)
    assert [r["epoch"] for r in records] == list(range(1, 31))
    # The teacher sees p rotated, so the label is whether p_1 > 0.5, a function of p: the student learns it.
    with torch.no_grad():
        start = agent.actor(torch.as_tensor(obs, dtype=torch.float32), torch.as_tensor(row_prefs, dtype=torch.float32))
    assert records[-1]["agreement"] >= 0.97 > float((start.argmax(-1).numpy() == actions).mean())
    with torch.no_grad():
        modes = student(torch.as_tensor(obs, dtype=torch.float32), torch.as_tensor(row_prefs, dtype=torch.float32))
    agree = float((modes.argmax(-1).numpy() == actions).mean())
    assert agree == pytest.approx(records[-1]["agreement"], abs=1e-12)
    for key, value in agent.actor.state_dict().items():
        assert torch.equal(value, before[key]), key
    # The same seed gives the same student bit for bit; another seed another one.
    again, _ = train_student(agent.actor, obs, row_prefs, actions, epochs=30, lr=3e-3, batch_size=64, seed=5)
    other, _ = train_student(agent.actor, obs, row_prefs, actions, epochs=30, lr=3e-3, batch_size=64, seed=6)
    for key, value in student.state_dict().items():
        assert torch.equal(value, again.state_dict()[key]), key
    assert any(not torch.equal(v, other.state_dict()[k]) for k, v in student.state_dict().items())


def test_distill_writes_a_run_that_loads_and_evaluates(calibrated_run, capsys):
    out = calibrated_run.parent / "student"
    argv = ["distill", str(calibrated_run), "--out", str(out), "--samples", "200", "--epochs", "8"]
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    # The source has no calibrated evaluation file, so the summary compares with its own agent only.
    assert "agreement" in text and "distilled (one network)" in text and "the run's agent" in text
    assert "  calibrated:" not in text
    assert {p.name for p in out.iterdir()} >= {"config.json", "model.pt", DISTILL_FILE, "eval.json", "eval.csv"}
    assert [p.name for p in calibrated_run.parent.iterdir() if p.name.startswith(".")] == []
    record = json.loads((out / DISTILL_FILE).read_text())
    assert record["format"] == "pcrl-distill" and record["version"] == 1 and record["agent"] == "final"
    assert record["model_sha256"] == file_sha256(calibrated_run / "model.pt")
    assert record["calibration_sha256"] == file_sha256(calibrated_run / "calibration.json")
    assert record["settings"] == {"samples": 200, "epochs": 8, "lr": 1e-3, "batch_size": 256, "seed": 0}
    assert record["rows"] == 200 * read_config(calibrated_run).depth and len(record["epochs"]) == 8
    assert 0.0 <= record["agreement"] <= 1.0 and record["agreement"] == record["epochs"][-1]["agreement"]
    # The student is a plain run: the critic is the source's, the actor is new, and pcrl eval repeats eval.json.
    source, student = torch.load(calibrated_run / "model.pt"), torch.load(out / "model.pt")
    for key, value in source["critic"].items():
        assert torch.equal(value, student["critic"][key])
    assert any(not torch.equal(v, student["actor"][k]) for k, v in source["actor"].items())
    agent = pcrl.load(out)
    stored = json.loads((out / "eval.json").read_text())
    again = evaluate_agent(agent, agent.config)
    assert again.values.tolist() == stored["values"]
    assert cli.main(["eval", str(out)]) == 0
    # The same request again: the directory exists, a clear error, nothing touched.
    before = (out / "model.pt").read_bytes()
    assert cli.main(argv) == 2
    assert "out: expected a directory that does not exist yet" in capsys.readouterr().err
    assert (out / "model.pt").read_bytes() == before
    # Default output name beside the run.
    assert default_out(calibrated_run, "final").name == "run-distilled"
    assert default_out(calibrated_run, "best").name == "run-best-distilled"


def test_a_failed_distillation_leaves_nothing(calibrated_run, monkeypatch):
    import pcrl.distill as distill

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(distill, "write_eval", broken)
    out = calibrated_run.parent / "broken"
    with pytest.raises(OSError, match="No space left"):
        distill_run(calibrated_run, out=out, samples=20, epochs=1)
    assert not out.exists()
    assert [p.name for p in calibrated_run.parent.iterdir() if p.name.startswith(".")] == []


def test_bad_requests_get_clear_errors(calibrated_run, tmp_path, capsys):
    out = tmp_path / "x"
    for kwargs, message in (
        ({"samples": 0}, "samples: expected an integer >= 1, got 0"),
        ({"epochs": 1.5}, "epochs: expected an integer >= 1, got 1.5"),
        ({"batch_size": True}, "batch_size: expected an integer >= 1, got True"),
        ({"lr": float("nan")}, "lr: expected a finite number > 0, got nan"),
        ({"lr": -1.0}, "lr: expected a finite number > 0, got -1.0"),
        ({"seed": -2}, "seed: expected an integer >= 0, got -2"),
        ({"which": "last"}, "which: expected 'final' or 'best', got 'last'"),
    ):
        with pytest.raises(ValueError, match=message):
            distill_run(calibrated_run, out=out, **kwargs)
    assert not out.exists()
    # A run without a calibration points to pcrl calibrate.
    bare = tmp_path / "bare"
    bare.mkdir()
    for name in ("config.json", "model.pt"):
        (bare / name).write_bytes((calibrated_run / name).read_bytes())
    assert cli.main(["distill", str(bare), "--out", str(out)]) == 2
    assert "has no calibration.json (run pcrl calibrate" in capsys.readouterr().err
    # A calibration of sampled actions cannot be distilled into the mode.
    assert cli.main(["calibrate", str(bare), "--samples", "10", "--stochastic", "--no-plots"]) == 0
    capsys.readouterr()
    assert cli.main(["distill", str(bare), "--out", str(out)]) == 2
    assert "expected one fitted on the policy's mode, got one fitted with sampled actions" in capsys.readouterr().err
    assert not out.exists()
