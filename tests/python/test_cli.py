"""The pcrl command and the config: help from docstrings, presets, clear errors on bad input."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import pytest

from pcrl import cli
from pcrl import io as pio
from pcrl.config import PPOConfig, RunConfig, build_config, field_docs, make_config
from pcrl.presets import PRESETS


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    return env


@pytest.mark.parametrize("cls", [RunConfig, PPOConfig])
def test_every_field_has_a_docstring(cls):
    docs = field_docs(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    assert sorted(docs) == sorted(names)
    assert all(len(doc) > 10 and doc.endswith((".", ")")) for doc in docs.values())


def _exit_code(argv) -> int:
    # argparse errors exit (SystemExit 2); the commands' own errors return 2.
    try:
        return cli.main(argv)
    except SystemExit as exit_info:
        return exit_info.code


def test_help_text_comes_from_the_docstrings(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--help"])
    assert exit_info.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    for cls in (RunConfig, PPOConfig):
        for name, doc in field_docs(cls).items():
            if name in ("env", "algo_config"):
                continue
            assert "--" + name.replace("_", "-") in out
            assert " ".join(doc.split()[:6]) in out, name
    # The epilog says what each preset sets.
    for name in PRESETS:
        assert f"{name}:" in out
    assert "entropy_coef=0.001" in out and "max_episode_steps=250" in out


def test_presets_follow_the_paper_tables():
    tree_run = build_config("fruit-tree", None, {})
    tree = tree_run.algo_config
    assert tree_run.algo == "ppo" and tree_run.reward_dim == 6
    assert (tree.lr, tree.hidden_layers, tree.hidden_units, tree.clip_eps) == (3e-4, 3, 256, 0.001)
    assert (tree.entropy_coef, tree.direction_normalization) == (0.3, "group")
    table13 = build_config("fruit-tree", "fruit-tree-table13", {}).algo_config
    assert (table13.entropy_coef, table13.direction_normalization) == (0.001, "none")
    with pytest.raises(ValueError, match="fruit-tree preset"):
        build_config("mo-reacher", "fruit-tree-table13", {})
    assert (tree.update_epochs, tree.timesteps_per_update, tree.episodes_per_preference) == (3, 100, 20)
    assert tree.num_preference_samples == 3000 and tree.gamma == 0.99
    reacher = build_config("mo-reacher", None, {"method": "epo", "seed": 1})
    hp = reacher.algo_config
    assert (reacher.max_episode_steps, hp.episodes_per_preference, hp.num_preference_samples) == (250, 40, 600)
    assert (reacher.lam_start, reacher.lam_end, reacher.cagrad_c, reacher.eval_episodes) == (10.0, 20.0, 0.1, 10)
    assert reacher.default_run_name() == "mo-reacher-4d-epo-s1"
    # Another trainer of the same setting gets a directory of its own.
    sac = build_config("mo-reacher", None, {"method": "epo", "seed": 1, "algo": "sac-discrete"})
    assert sac.default_run_name() == "mo-reacher-4d-sac-discrete-epo-s1"
    assert build_config("mo-reacher", None, {"algo": "ppo"}).default_run_name() == "mo-reacher-4d-preco-s0"
    quick = build_config("fruit-tree", "quick", {"reward_dim": 5})
    assert quick.algo_config.num_preference_samples < tree.num_preference_samples and quick.reward_dim == 5
    quick_reacher = build_config("mo-reacher", "quick", {})
    assert (quick_reacher.max_episode_steps, quick_reacher.algo_config.num_preference_samples) == (250, 40)
    controllable = build_config("fruit-tree", "fruit-tree-controllable", {"reward_dim": 4, "lam_end": 40.0})
    hp = controllable.algo_config
    assert (hp.similarity_term, hp.lr, hp.entropy_schedule, hp.entropy_coef_end) == ("outcome", 1e-3, "linear", 0.1)
    assert hp.num_preference_samples == 3 * tree.num_preference_samples and hp.episodes_per_preference == 20
    # Explicit flags over the preset.
    assert (controllable.lam_start, controllable.lam_end, controllable.reward_dim) == (5.0, 40.0, 4)
    assert set(PRESETS) == {
        "fruit-tree",
        "fruit-tree-table13",
        "fruit-tree-controllable",
        "mo-reacher",
        "mo-hopper",
        "mo-ant",
        "quick",
    }


def test_presets_command_lists_what_each_preset_sets(capsys):
    assert cli.main(["presets"]) == 0
    out = capsys.readouterr().out
    for preset in PRESETS.values():
        assert out.count(f"{preset.name}: {preset.description}") == 1
        for settings in preset.settings.values():
            for key, value in settings.items():
                assert f"{key}={value!r}" in out


def test_config_round_trips_and_rejects_unknown_fields():
    config = build_config("fruit-tree", "quick", {"method": "ls", "seed": 4})
    assert RunConfig.from_dict(json.loads(config.to_json())) == config
    with pytest.raises(ValueError, match="unknown field"):
        RunConfig.from_dict({**config.to_dict(), "learning_rate": 1.0})
    with pytest.raises(ValueError, match="unknown ppo field"):
        RunConfig.from_dict({**config.to_dict(), "ppo": {"learning_rate": 1.0}})


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("method", "sgd", "method"),
        ("reward_dim", 7, "reward_dim"),
        ("depth", 4, "depth"),
        ("gamma", 1.5, "gamma"),
        ("cagrad_c", 1.0, "cagrad_c"),
        ("num_envs", 0, "num_envs"),
        ("timesteps_per_update", 1, "timesteps_per_update"),
        ("seed", -1, "seed"),
        ("select_every", -1, "select_every"),
        ("select_metric", "onr", "select_metric"),
        ("psi_eta", -0.1, "psi_eta"),
        ("psi_eta", float("nan"), "psi_eta"),
    ],
)
def test_validate_names_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        make_config(**{field: value})


@pytest.mark.parametrize(
    "argv,message",
    [
        (["train", "fruit-tree", "--method", "sgd"], "invalid choice: 'sgd'"),
        (["train", "fruit-tree", "--seed", "abc"], "invalid int value: 'abc'"),
        (["train", "fruit-tree", "--reward-dim", "9"], "reward_dim: expected 3, 4, 5, 6 for fruit-tree, got 9"),
        (["train", "fruit-tree", "--gamma", "0"], "gamma: expected a value in (0, 1]"),
        (["train", "pong"], "invalid choice: 'pong'"),
        (["train"], "give an ENV"),
        (["train", "--resume", "/nonexistent/run"], "'/nonexistent/run' does not exist"),
        (["eval", "/nonexistent/run"], "'/nonexistent/run' does not exist"),
        (["plot", "/nonexistent/run"], "'/nonexistent/run' does not exist"),
        (["train", "mo-ant", "--algo", "ppo"], "mo-ant has continuous actions, which ppo cannot train"),
        (["eval", "x", "--episodes", "0"], "expected a positive integer"),
        (["train", "fruit-tree", "--select-metric", "onr"], "invalid choice: 'onr'"),
        (["eval", "x", "--agent", "worst"], "invalid choice: 'worst'"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_is_a_clear_error(argv, message, capsys):
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    if "invalid" not in message and "positive integer" not in message:
        # The commands' own errors are one line, without the usage text.
        assert "usage:" not in err and len(err.strip().splitlines()) == 1


def test_resume_rejects_new_settings(tmp_path, capsys):
    (tmp_path / pio.CONFIG_FILE).write_text(make_config().to_json())
    assert _exit_code(["train", "--resume", str(tmp_path), "--seed", "2"]) == 2
    assert "give no ENV" in capsys.readouterr().err


def test_existing_run_is_not_overwritten_silently(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text("{}")
    assert _exit_code(["train", "fruit-tree", "--run-dir", str(run)]) == 2
    err = capsys.readouterr().err
    assert "already holds a run" in err and "--resume" in err and "--overwrite" in err
    assert (run / "config.json").read_text() == "{}"


def test_console_entry_exits_non_zero_in_a_subprocess():
    out = subprocess.run(
        [sys.executable, "-m", "pcrl", "train", "fruit-tree", "--clip-eps", "-1"],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=60,
    )
    assert out.returncode == 2
    assert "clip_eps: expected > 0" in out.stderr


def test_eval_and_plot_of_a_trained_run(tmp_path, capsys):
    run = tmp_path / "run"
    argv = [
        "train",
        "fruit-tree",
        "--run-dir",
        str(run),
        "--reward-dim",
        "3",
        "--num-preference-samples",
        "2",
        "--episodes-per-preference",
        "1",
        "--num-envs",
        "2",
        "--timesteps-per-update",
        "4",
        "--hidden-units",
        "8",
        "--eval-resolution",
        "0.5",
        "--no-progress",
        "--no-plots",
    ]
    assert cli.main(argv) == 0
    other = tmp_path / "other"
    argv[argv.index(str(run))] = str(other)
    argv[argv.index("--num-preference-samples") + 1] = "4"
    assert cli.main(argv) == 0
    capsys.readouterr()
    assert cli.main(["eval", str(run), str(other)]) == 0
    out = capsys.readouterr().out
    assert out.count("eval/onr") == 2 and "eval/hypervolume" in out
    payload = json.loads((run / "eval.json").read_text())
    assert 0.0 <= payload["eval/onr"] <= 1.0
    # Another protocol writes files of its own and leaves the run's eval.json as it was.
    before = (run / "eval.json").read_bytes()
    assert cli.main(["eval", "--stochastic", "--episodes", "2", str(run)]) == 0
    assert (run / "eval.json").read_bytes() == before
    other_protocol = json.loads((run / "eval-stochastic-e2-r0.5.json").read_text())
    assert other_protocol["eval/stochastic"] is True and other_protocol["eval/episodes_per_preference"] == 2
    assert (run / "eval-stochastic-e2-r0.5.csv").exists()
    # A run trained without --select-every has no best agent: a clear error, no file written.
    assert _exit_code(["eval", "--agent", "best", str(run)]) == 2
    assert "has no best.pt" in capsys.readouterr().err
    assert not list(run.glob("best-*"))
    assert cli.main(["plot", str(run)]) == 0
    for name in ("values_3d.png", "values_pairs.png"):
        path = run / "figures" / name
        assert path.exists() and path.read_bytes()[:4] == b"\x89PNG"


def test_eval_mode_takes_the_mode_of_a_run_that_evaluates_sampled_actions(tmp_path, capsys):
    run = tmp_path / "run"
    argv = ["train", "fruit-tree", "--run-dir", str(run), "--reward-dim", "3", "--num-preference-samples", "2"]
    argv += ["--episodes-per-preference", "1", "--num-envs", "2", "--timesteps-per-update", "4"]
    argv += ["--hidden-units", "8", "--eval-resolution", "0.5", "--eval-stochastic", "--eval-episodes", "2"]
    assert cli.main([*argv, "--no-progress", "--no-plots"]) == 0
    assert json.loads((run / "eval.json").read_text())["eval/stochastic"] is True
    before = (run / "eval.json").read_bytes()
    capsys.readouterr()
    # --mode: the argmax actions, in files of their own; the run's eval.json (sampled) stays.
    assert cli.main(["eval", "--mode", str(run)]) == 0
    assert "measured with the mode of the policy" in capsys.readouterr().out
    mode = json.loads((run / "eval-mode-e2-r0.5.json").read_text())
    assert mode["eval/stochastic"] is False and mode["eval/episodes_per_preference"] == 2
    assert (run / "eval.json").read_bytes() == before
    # Both at once is a usage error.
    assert _exit_code(["eval", "--mode", "--stochastic", str(run)]) == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_bench_reports_throughput(capsys):
    assert cli.main(["bench", "--rounds", "1", "--reward-dim", "3"]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["env_steps"] == 10 * 20 * 6  # 10 envs x 20 episodes x 6 steps
    assert report["updates"] == 12 and report["steps_per_s"] > 0


def test_toy_subcommand_dispatches_to_pcrl_toy():
    out = subprocess.run(
        [sys.executable, "-m", "pcrl", "toy", "--help"], capture_output=True, text=True, env=_env(), timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert "usage" in out.stdout.lower()
