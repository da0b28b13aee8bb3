"""Extending a run's budget on resume (pcrl.run): finished and killed PPO runs, refusals, the CLI, one TD3 run."""

from __future__ import annotations

import json
import re
import shutil

import pytest
from crashing import Crash, crashing_trainer

from pcrl import io as pio
from pcrl.algos import ppo
from pcrl.cli import main
from pcrl.config import make_config
from pcrl.run import ConfigMismatchError, extended_config, read_result, train

#: The budget of the small PPO runs (8 rounds of 2 envs) and the one they are extended to.
SMALL, LARGE = 16, 32


def _small_config(**extra):
    """8 rounds of 2 envs x 2 episodes on 3-objective Fruit-Tree, a checkpoint after every round."""
    settings = dict(
        env="fruit-tree",
        reward_dim=3,
        seed=5,
        num_preference_samples=SMALL,
        episodes_per_preference=2,
        num_envs=2,
        timesteps_per_update=8,
        hidden_units=16,
        checkpoint_every=1,
        eval_resolution=0.5,
        progress=False,
    )
    return make_config(**{**settings, **extra})


def _rounds(run_dir):
    # The round numbers of metrics.jsonl's round records, in file order.
    return [r["round"] for r in pio.read_metrics(run_dir) if "round" in r]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A small PPO run trained to its budget with selection and figures, and its files' bytes at the end."""
    run_dir = tmp_path_factory.mktemp("extend") / "run"
    result = train(_small_config(select_every=4), run_dir)
    assert result.extra["figures"]
    files = {
        name: (run_dir / name).read_bytes()
        for name in ("result.json", "model.pt", "eval.json", "eval.csv", "metrics.jsonl", "best.json", "best.pt")
    }
    return run_dir, result, files


def test_a_finished_run_extended_keeps_its_end_in_budget_folder_and_trains_to_the_new_budget(finished, tmp_path):
    source, before, files = finished
    run_dir = tmp_path / "run"
    # A copy of the finished run, so that the fixture's stays as it was.
    shutil.copytree(source, run_dir)
    config = extended_config(run_dir, LARGE)
    assert config.algo_config.num_preference_samples == LARGE
    result = train(config, run_dir, resume=True, plots=False)
    assert result.resumed and "continued" not in result.extra
    # The old end's files are in budget-16/, byte for byte (metrics.jsonl and best-agent files copied).
    kept = run_dir / f"budget-{SMALL}"
    for name, data in files.items():
        assert (kept / name).read_bytes() == data, name
    assert {p.name for p in (kept / pio.FIGURES_DIR).iterdir()} == {p.split("/")[-1] for p in before.extra["figures"]}
    assert not (run_dir / pio.FIGURES_DIR).exists()
    assert not (run_dir / pio.METRICS_FILE).read_bytes() == files["metrics.jsonl"]
    # result.json reports the new budget and where the old end went.
    stored = json.loads((run_dir / "result.json").read_text())
    assert stored["budget"] == {"num_preference_samples": LARGE}
    assert stored["earlier_budgets"] == [f"budget-{SMALL}"]
    assert json.loads(files["result.json"])["budget"] == {"num_preference_samples": SMALL}
    assert result.total_steps > before.total_steps and result.total_updates > before.total_updates
    assert json.loads((run_dir / pio.CONFIG_FILE).read_text())["ppo"]["num_preference_samples"] == LARGE
    # metrics.jsonl continues: the old round and selection records, then rounds 8-15, then the new final record.
    old = [json.loads(line) for line in files["metrics.jsonl"].decode().splitlines()]
    new = pio.read_metrics(run_dir)
    assert new[: len(old) - 1] == old[:-1] and "eval/cosine_similarity" in old[-1]
    assert _rounds(run_dir) == list(range(2 * 8)) and "eval/cosine_similarity" in new[-1]
    # The lambda schedule is re-derived from the new budget: round 8 continues below lam_end.
    lam = {r["round"]: r["lam"] for r in new if "lam" in r}
    assert lam[7] == pytest.approx(config.lam_end) and lam[8] < config.lam_end
    assert (run_dir / "eval.json").exists() and (run_dir / "model.pt").read_bytes() != files["model.pt"]
    # Resuming at the new budget returns the stored result, as for any finished run.
    again = train(config, run_dir, resume=True, plots=False)
    assert again.extra["continued"] is False and again.total_steps == result.total_steps


@pytest.mark.parametrize("budget", [SMALL, SMALL - 4])
def test_a_budget_that_is_not_larger_is_refused_and_leaves_the_run_alone(finished, budget):
    run_dir, _, files = finished
    with pytest.raises(ConfigMismatchError, match=rf"ppo.num_preference_samples: expected a value larger than {SMALL}"):
        extended_config(run_dir, budget)
    if budget < SMALL:
        with pytest.raises(ConfigMismatchError, match=rf"expected a value larger than {SMALL}.*got {budget}"):
            train(_small_config(select_every=4, num_preference_samples=budget), run_dir, resume=True, plots=False)
    assert (run_dir / "result.json").read_bytes() == files["result.json"]
    assert not list(run_dir.glob("budget-*"))


def test_another_change_with_a_larger_budget_is_still_refused(finished):
    run_dir, _, files = finished
    config = _small_config(select_every=4, num_preference_samples=LARGE, lr=1e-2)
    with pytest.raises(ConfigMismatchError, match=r"started with other settings: ppo\.lr"):
        train(config, run_dir, resume=True, plots=False)
    assert (run_dir / "result.json").read_bytes() == files["result.json"]
    assert not list(run_dir.glob("budget-*"))


def test_a_trainer_that_cannot_take_the_checkpoint_leaves_the_finished_run_alone(finished):
    run_dir, _, files = finished

    def refusing(config):
        trainer = ppo.Trainer(config)

        def load_state_dict(state):
            raise ValueError("stand-in: expected a state of this budget, got another")

        trainer.load_state_dict = load_state_dict
        return trainer

    config = extended_config(run_dir, LARGE)
    with pytest.raises(ConfigMismatchError, match=r"ppo.num_preference_samples: the trainer cannot continue"):
        train(config, run_dir, resume=True, plots=False, trainer=refusing)
    assert (run_dir / "result.json").read_bytes() == files["result.json"]
    assert json.loads((run_dir / pio.CONFIG_FILE).read_text())["ppo"]["num_preference_samples"] == SMALL
    assert not list(run_dir.glob("budget-*"))


def test_a_killed_run_extended_continues_from_its_checkpoint(tmp_path):
    run_dir = tmp_path / "run"
    with pytest.raises(Crash):
        train(_small_config(), run_dir, plots=False, trainer=crashing_trainer(5))
    assert read_result(run_dir) is None and _rounds(run_dir) == [0, 1, 2, 3, 4]
    result = train(extended_config(run_dir, LARGE), run_dir, resume=True, plots=False)
    assert result.resumed and result.extra["budget"] == {"num_preference_samples": LARGE}
    assert result.extra["earlier_budgets"] == [] and not list(run_dir.glob("budget-*"))
    # Rounds 5-15 follow the checkpoint after round 4, each once.
    assert _rounds(run_dir) == list(range(16))


def test_a_checkpoint_at_a_larger_budget_than_config_json_is_refused(tmp_path):
    run_dir = tmp_path / "run"
    with pytest.raises(Crash):
        train(_small_config(num_preference_samples=LARGE), run_dir, plots=False, trainer=crashing_trainer(3))
    # config.json edited down by hand: the checkpoint was written at the larger budget.
    config = _small_config()
    pio.atomic_write_text(run_dir / pio.CONFIG_FILE, config.to_json() + "\n")
    with pytest.raises(ConfigMismatchError, match=r"ppo\.num_preference_samples \(32 in checkpoint.pt, 16 in config"):
        train(config, run_dir, resume=True, plots=False)


def test_cli_resume_with_the_budget_flag_extends_and_other_flags_are_refused(finished, tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(finished[0], run_dir)
    assert main(["train", "--resume", str(run_dir), "--lr", "0.01", "--no-plots"]) == 2
    assert "the run's config.json is used; give no ENV, --preset or settings" in capsys.readouterr().err
    assert main(["train", "--resume", str(run_dir), "--total-steps", "100", "--no-plots"]) == 2
    assert "expected --num-preference-samples (the budget of ppo" in capsys.readouterr().err
    assert main(["train", "--resume", str(run_dir), "--num-preference-samples", str(SMALL), "--no-plots"]) == 2
    assert f"expected a value larger than {SMALL}" in capsys.readouterr().err
    assert not list(run_dir.glob("budget-*"))
    # How the run is shown may change with --resume (it is not a setting of the computation).
    cmd = ["train", "--resume", str(run_dir), "--num-preference-samples", str(LARGE), "--no-plots"]
    assert main(cmd + ["--no-progress", "--no-tensorboard"]) == 0
    assert (run_dir / f"budget-{SMALL}" / "result.json").exists()
    assert read_result(run_dir).extra["budget"] == {"num_preference_samples": LARGE}
    assert _rounds(run_dir) == list(range(16))
    capsys.readouterr()
    assert main(["train", "--resume", str(run_dir), "--no-progress"]) == 0
    assert "had already finished" in capsys.readouterr().out


def test_cli_help_says_the_schedule_is_re_derived(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    # argparse wraps the help at spaces and after hyphens.
    text = re.sub(r"-\s+", "-", " ".join(capsys.readouterr().out.split()))
    assert "lambda schedule is re-derived from the new budget" in text


@pytest.mark.parametrize("buffer_size", [150, 1_000_000])
def test_a_finished_td3_run_extended_to_more_steps(tmp_path, buffer_size):
    # 2 rounds of 100 steps, then 3: a buffer smaller than either budget keeps its capacity; the default
    # (1e6, larger than both) grows with the budget and takes the old rows.
    settings = dict(
        env="mo-hopper-2obj",
        total_steps=200,
        steps_per_round=100,
        start_steps=50,
        batch_size=32,
        buffer_size=buffer_size,
        hidden_units=16,
        hidden_layers=2,
        max_episode_steps=50,
        eval_resolution=0.5,
        eval_envs=8,
        progress=False,
        checkpoint_every=1,
        value_states=2,
        preference_groups=4,
    )
    run_dir = tmp_path / "run"
    first = train(make_config(**settings), run_dir, plots=False)
    assert first.total_steps == 200
    result = train(extended_config(run_dir, 300), run_dir, resume=True, plots=False)
    assert result.total_steps == 300 and result.extra["budget"] == {"total_steps": 300}
    assert json.loads((run_dir / "budget-200" / "result.json").read_text())["total_steps"] == 200
    assert _rounds(run_dir) == [0, 1, 2]
