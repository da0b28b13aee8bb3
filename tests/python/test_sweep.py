"""pcrl sweep / reproduce and the sweep report: real sweeps of tiny runs on the process pool and on a local Ray."""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import pcrl_core
from pcrl.config import make_config
from pcrl.sweep import Grid, expand, parse_values, read_sweep, read_toml
from pcrl.sweep_studies import STUDIES, describe_studies, study_grid

#: Tiny Fruit-Tree runs (depth 5, 3 objectives, 30 rounds of 2 envs, a checkpoint every 2 rounds): ~2 s each.
SETTINGS = [
    "--reward-dims",
    "3",
    "--depth",
    "5",
    "--num-preference-samples",
    "60",
    "--episodes-per-preference",
    "2",
    "--num-envs",
    "2",
    "--timesteps-per-update",
    "10",
    "--hidden-units",
    "32",
    "--hidden-layers",
    "1",
    "--eval-resolution",
    "0.25",
    "--checkpoint-every",
    "2",
]

#: The sweep of most tests: 2 methods x 2 seeds.
GRID = ["fruit-tree", "--methods", "preco,ls", "--seeds", "0-1", *SETTINGS]

#: Its run names.
NAMES = ["fruit-tree-3d-preco-s0", "fruit-tree-3d-ls-s0", "fruit-tree-3d-preco-s1", "fruit-tree-3d-ls-s1"]


def _pcrl(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    # The pcrl command in a fresh process, as a user runs it.
    return subprocess.run([sys.executable, "-m", "pcrl", *args], capture_output=True, text=True, timeout=timeout)


def _start(out: Path, *args: str) -> subprocess.Popen:
    # The pcrl command started in the background, its output in a file beside the sweep directory.
    with open(out.parent / f"{out.name}.out", "w") as log:
        return subprocess.Popen([sys.executable, "-m", "pcrl", *args], stdout=log, stderr=subprocess.STDOUT)


def _output(out: Path) -> str:
    return (out.parent / f"{out.name}.out").read_text()


def _wait_for(condition, proc: subprocess.Popen, out: Path, timeout: float = 240.0):
    # Polls until condition() returns something truthy; fails with the sweep's output if the sweep ends first.
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = condition()
        if found:
            return found
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended (rc {proc.returncode}) before the condition held:\n{_output(out)}")
        time.sleep(0.02)
    proc.kill()
    pytest.fail(f"timed out waiting; sweep output:\n{_output(out)}")


def _rounds_logged(run_dir: Path) -> int:
    path = run_dir / "metrics.jsonl"
    return path.read_text().count("\n") if path.exists() else 0


def _attempt_pids(log: Path) -> list[int]:
    # The pid of every attempt's header line in a task log.
    return [int(m.group(2)) for m in re.finditer(r"attempt (\d+), pid (\d+)", log.read_text())]


def _mid_run(out: Path, names=NAMES):
    # A task that is past its first checkpoint and far from its end (30 rounds): (name, the pid running it).
    for name in names:
        run_dir = out / "runs" / name
        if (
            (run_dir / "checkpoint.pt").exists()
            and not (run_dir / "result.json").exists()
            and 3 <= _rounds_logged(run_dir) <= 20
        ):
            pids = _attempt_pids(out / "logs" / f"{name}.log")
            if pids:
                return name, pids[-1]
    return None


def _eval(run_dir: Path) -> dict:
    return json.loads((run_dir / "eval.json").read_text())


def _same_runs(a: Path, b: Path, names=NAMES) -> None:
    # Every run of sweep a has exactly the final metrics and values of the same run of sweep b.
    for name in names:
        assert _eval(a / "runs" / name) == _eval(b / "runs" / name), name


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def pool_sweep(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("pool") / "sweep"
    result = _pcrl("sweep", *GRID, "--out", str(out), "--workers", "2")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "4/4 done" in result.stdout and "ETA" in result.stdout
    return out


@pytest.fixture(scope="module")
def ray_sweep(tmp_path_factory) -> tuple[Path, str, int]:
    # A sweep on a local Ray (ray.init(num_cpus=2)) in which one Ray worker is killed mid-task.
    out = tmp_path_factory.mktemp("ray") / "sweep"
    proc = _start(
        out, "sweep", *GRID, "--out", str(out), "--workers", "2", "--ray", "local", "--retries", "2", "--no-report"
    )
    name, worker = _wait_for(lambda: _mid_run(out), proc, out)
    os.kill(worker, signal.SIGKILL)
    assert proc.wait(300) == 0, _output(out)
    assert "local Ray (2 CPUs" in _output(out)
    return out, name, worker


# ---- the grid --------------------------------------------------------------------------------------


def test_values_parse_by_the_settings_type():
    assert parse_values("seed", "0-2,7") == [0, 1, 2, 7]
    assert parse_values("lr", "3e-4,1e-3") == [3e-4, 1e-3]
    assert parse_values("method", "preco, ls") == ["preco", "ls"]
    assert parse_values("eval_stochastic", "true,false") == [True, False]
    with pytest.raises(ValueError, match=r"seed: expected an integer, got '1\.5'"):
        parse_values("seed", "1.5")
    with pytest.raises(ValueError, match="seed: expected a range LOW-HIGH"):
        parse_values("seed", "4-2")
    with pytest.raises(ValueError, match="'learning_rate' is not a pcrl setting"):
        parse_values("learning_rate", "1")
    with pytest.raises(ValueError, match="lr: expected a comma list"):
        parse_values("lr", "1e-3,")


def test_grid_checks_envs_settings_and_choices():
    with pytest.raises(ValueError, match="env: expected names among .*got 'cart-pole'"):
        Grid(envs=["cart-pole"])
    with pytest.raises(ValueError, match="method: expected values among .*got \\['sgd'\\]"):
        Grid(envs=["fruit-tree"], settings={"method": ["preco", "sgd"]})
    with pytest.raises(ValueError, match="seed: expected distinct values"):
        Grid(envs=["fruit-tree"], settings={"seed": [0, 0]})
    with pytest.raises(ValueError, match="give the envs as envs"):
        Grid(envs=["fruit-tree"], settings={"env": ["mo-reacher"]})


def test_expand_names_orders_and_validates_each_point():
    grid = Grid(
        envs=["fruit-tree"],
        preset="quick",
        settings={"method": ["preco", "ls"], "seed": [0, 1], "reward_dim": [3, 5], "lr": [3e-4, -1.0]},
    )
    tasks = expand(grid)
    assert len(tasks) == 16
    # reward_dim, then the other swept settings, then seed, then method.
    assert [t.name for t in tasks[:5]] == [
        "fruit-tree-3d-preco-s0-lr=0.0003",
        "fruit-tree-3d-ls-s0-lr=0.0003",
        "fruit-tree-3d-preco-s1-lr=0.0003",
        "fruit-tree-3d-ls-s1-lr=0.0003",
        "fruit-tree-3d-preco-s0-lr=-1",
    ]
    good = tasks[0]
    assert good.error is None and good.threads == 1
    expected = make_config(
        env="fruit-tree",
        method="preco",
        seed=0,
        reward_dim=3,
        lr=3e-4,
        progress=False,
        num_preference_samples=1000,
        episodes_per_preference=20,
        checkpoint_every=5,
    )
    assert good.config == expected.to_dict()
    bad = tasks[4]
    assert bad.config is None and bad.error == "ValueError: lr: expected > 0, got -1.0"
    # Thread settings become the CPUs a task asks for.
    threaded = expand(Grid(envs=["fruit-tree"], settings={"torch_threads": [2], "env_threads": [3]}))[0]
    assert threaded.name == "fruit-tree-6d-preco-s0" and threaded.threads == 3


def test_toml_file_gives_the_same_grid_as_flags(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text(
        'env = "fruit-tree"\npreset = "quick"\nmethods = ["preco", "ls"]\nseeds = "0-1"\n'
        "workers = 2\n\n[settings]\nnum_preference_samples = 20\nentropy_coef = [0.1, 0.3]\n"
    )
    grid, options = read_toml(path)
    assert grid.to_dict() == {
        "envs": ["fruit-tree"],
        "preset": "quick",
        "settings": {
            "num_preference_samples": [20],
            "entropy_coef": [0.1, 0.3],
            "method": ["preco", "ls"],
            "seed": [0, 1],
        },
    }
    assert options == {"workers": 2}
    assert grid.axes == ["entropy_coef", "method", "seed"]
    path.write_text('env = "fruit-tree"\nmethod = "ls"\n')
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['method'\]"):
        read_toml(path)


# ---- sweeps on the pool and on Ray -----------------------------------------------------------------


def test_pool_and_ray_give_identical_runs(pool_sweep, ray_sweep):
    ray_sweep, killed, _ = ray_sweep
    _, tasks = read_sweep(pool_sweep)
    assert [t.name for t in tasks] == NAMES
    _same_runs(pool_sweep, ray_sweep)
    for name in NAMES:
        a = json.loads((pool_sweep / "runs" / name / "result.json").read_text())
        b = json.loads((ray_sweep / "runs" / name / "result.json").read_text())
        assert a["metrics"] == b["metrics"] and a["total_steps"] == b["total_steps"] == 600
        # Each log names its attempt, process and host: one attempt, two for the run whose worker was killed.
        assert len(_attempt_pids(ray_sweep / "logs" / f"{name}.log")) == (2 if name == killed else 1)
    status = json.loads((ray_sweep / "status.json").read_text())["tasks"]
    assert {s["status"] for s in status.values()} == {"done"}
    # The two methods learn differently: the comparison is not vacuous.
    assert _eval(pool_sweep / "runs" / NAMES[0])["values"] != _eval(pool_sweep / "runs" / NAMES[1])["values"]


def test_a_second_start_recomputes_nothing(pool_sweep):
    stamps = {n: (pool_sweep / "runs" / n / "result.json").stat().st_mtime_ns for n in NAMES}
    logs = {n: (pool_sweep / "logs" / f"{n}.log").read_text() for n in NAMES}
    result = _pcrl("sweep", *GRID, "--out", str(pool_sweep), "--no-report")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "nothing to run (4 finished earlier" in result.stdout
    assert {n: (pool_sweep / "runs" / n / "result.json").stat().st_mtime_ns for n in NAMES} == stamps
    assert {n: (pool_sweep / "logs" / f"{n}.log").read_text() for n in NAMES} == logs


def test_killed_sweep_and_killed_worker_finish_without_recomputing(tmp_path, pool_sweep):
    out = tmp_path / "sweep"
    args = ("sweep", *GRID, "--out", str(out), "--no-report", "--workers", "1")
    proc = _start(out, *args)
    # Kill the sweep process once the first run has finished and the second is mid-run.
    name, worker = _wait_for(
        lambda: (out / "runs" / NAMES[0] / "result.json").exists() and _mid_run(out, NAMES[1:2]), proc, out
    )
    finished = (out / "runs" / NAMES[0] / "result.json").stat().st_mtime_ns
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(30)
    # Its worker dies with it (PR_SET_PDEATHSIG), so no run stays locked.
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and os.path.exists(f"/proc/{worker}"):
        time.sleep(0.05)
    assert not os.path.exists(f"/proc/{worker}"), f"worker {worker} outlived the sweep"
    assert not (out / "runs" / name / "result.json").exists()
    # The same command again finishes the sweep; there a pool worker is killed mid-task, and retried.
    proc = _start(out, *args, "--retries", "2")
    second, second_worker = _wait_for(lambda: _mid_run(out, NAMES[2:]), proc, out)
    os.kill(second_worker, signal.SIGKILL)
    assert proc.wait(300) == 0, _output(out)
    assert "1 finished earlier" in _output(out) and "resumed from its checkpoint" in _output(out)
    _check_retried(out, second, second_worker)
    assert (out / "runs" / NAMES[0] / "result.json").stat().st_mtime_ns == finished
    assert len(_attempt_pids(out / "logs" / f"{NAMES[0]}.log")) == 1
    log = (out / "logs" / f"{name}.log").read_text()
    assert len(_attempt_pids(out / "logs" / f"{name}.log")) == 2 and "resuming from" in log
    # The resumed run repeats the uninterrupted one.
    _same_runs(out, pool_sweep)


def _check_retried(out: Path, name: str, worker: int) -> None:
    # The killed attempt was retried from its checkpoint by another process and every run finished.
    status = json.loads((out / "status.json").read_text())["tasks"]
    assert {n: s["status"] for n, s in status.items()} == {n: "done" for n in NAMES}
    assert status[name]["attempts"] == 2
    assert re.search(rf"retrying {re.escape(name)} after attempt 1 failed: \w+", _output(out))
    pids = _attempt_pids(out / "logs" / f"{name}.log")
    assert pids[-2] == worker and pids[-1] != worker
    assert "resuming from" in (out / "logs" / f"{name}.log").read_text().split(f"pid {worker}")[-1]


def test_killed_ray_worker_is_retried_from_its_checkpoint(ray_sweep, pool_sweep):
    out, name, worker = ray_sweep
    _check_retried(out, name, worker)
    _same_runs(out, pool_sweep)


def test_failed_tasks_are_recorded_and_the_others_finish(tmp_path):
    out = tmp_path / "sweep"
    names = [
        "fruit-tree-3d-ls-s0-lr=0.0003",
        "fruit-tree-3d-ls-s1-lr=0.0003",
        "fruit-tree-3d-ls-s0-lr=-1",
        "fruit-tree-3d-ls-s1-lr=-1",
    ]
    # One run directory is broken before the sweep starts: a checkpoint without its config.
    broken = out / "runs" / names[1]
    broken.mkdir(parents=True)
    (broken / "checkpoint.pt").write_bytes(b"not a checkpoint")
    result = _pcrl(
        "sweep",
        "fruit-tree",
        "--methods",
        "ls",
        "--seeds",
        "0-1",
        "--lr",
        "3e-4,-1",
        *SETTINGS,
        "--out",
        str(out),
        "--workers",
        "2",
        "--retries",
        "1",
    )
    assert result.returncode == 1, result.stdout + result.stderr
    status = json.loads((out / "status.json").read_text())["tasks"]
    assert status[names[0]]["status"] == "done"
    assert status[names[1]]["status"] == "failed" and status[names[1]]["attempts"] == 2
    assert "is not a pcrl run directory (no config.json)" in status[names[1]]["error"]
    for name in names[2:]:
        assert status[name] == {
            **status[name],
            "status": "failed",
            "attempts": 0,
            "error": "ValueError: lr: expected > 0, got -1.0",
        }
        assert "its settings are invalid" in (out / "logs" / f"{name}.log").read_text()
    # The broken run's log holds each attempt's traceback.
    assert (out / "logs" / f"{names[1]}.log").read_text().count("Traceback") == 2
    assert f"failed: {names[1]} after 2 attempt(s)" in result.stdout
    # The report marks the missing runs.
    report = (out / "report" / "report.md").read_text()
    missing = report.split("## Missing runs")[1]
    assert all(f"| {n} | failed |" in missing for n in names[1:]) and names[0] not in missing
    states = {row["task"]: row["state"] for row in _csv_rows(out / "report" / "runs.csv")}
    assert states == {names[0]: "done", names[1]: "failed", names[2]: "failed", names[3]: "failed"}
    assert "| ls | 1 of 2 |" in report


def test_refusals_are_one_line_errors(pool_sweep, tmp_path):
    other = _pcrl("sweep", "fruit-tree", "--methods", "preco", *SETTINGS, "--out", str(pool_sweep))
    assert other.returncode == 2 and "holds another sweep" in other.stderr
    resumed = _pcrl("sweep", "--resume", str(pool_sweep), "--lr", "1e-3")
    assert resumed.returncode == 2 and "give no ENV, --file, --preset or settings" in resumed.stderr
    missing = _pcrl("sweep", "--resume", str(tmp_path / "none"))
    assert missing.returncode == 2 and "is not a pcrl sweep directory" in missing.stderr
    # Without Ray installed, --ray names the extra to install.
    code = (
        "import sys; sys.modules['ray'] = None; from pcrl.cli import main; "
        f"raise SystemExit(main(['sweep', 'fruit-tree', '--out', {str(tmp_path / 'r')!r}, '--ray', 'local']))"
    )
    no_ray = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert no_ray.returncode == 2 and "pip install 'pcrl[ray]'" in no_ray.stderr
    assert not (tmp_path / "r").exists()


# ---- the report ------------------------------------------------------------------------------------


def _std(xs):
    return float(np.std(xs, ddof=1))


def test_report_numbers_equal_a_direct_computation(pool_sweep):
    from scipy import stats

    from pcrl.sweep import write_report

    paths = write_report(pool_sweep)
    assert [p.name for p in paths] == ["report.md", "summary.csv", "paired.csv", "runs.csv", "bars-fruit-tree-3d.png"]
    assert paths[-1].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    evals = {(m, s): _eval(pool_sweep / "runs" / f"fruit-tree-3d-{m}-s{s}") for m in ("preco", "ls") for s in (0, 1)}
    # ONR across the two methods of each seed, straight from the core.
    onr = {}
    for s in (0, 1):
        fronts = [np.asarray(evals[(m, s)]["values"]) for m in ("preco", "ls")]
        for m, value in zip(("preco", "ls"), pcrl_core.onr(fronts)):
            onr[(m, s)] = float(value)
    rows = {row["method"]: row for row in _csv_rows(pool_sweep / "report" / "summary.csv")}
    assert set(rows) == {"preco", "ls"}
    config = make_config(env="fruit-tree", reward_dim=3, depth=5)
    for m, row in rows.items():
        hv = [evals[(m, s)]["eval/hypervolume"] for s in (0, 1)]
        cs = [evals[(m, s)]["eval/cosine_similarity"] for s in (0, 1)]
        distinct = [evals[(m, s)]["eval/distinct_values"] for s in (0, 1)]
        assert (row["seeds"], row["seeds_expected"], row["agent"]) == ("2", "2", "final")
        assert float(row["hv_mean"]) == pytest.approx(np.mean(hv), rel=1e-12)
        assert float(row["hv_std"]) == pytest.approx(_std(hv), rel=1e-12)
        assert float(row["cs_mean"]) == pytest.approx(np.mean(cs), rel=1e-12)
        assert float(row["cs_std"]) == pytest.approx(_std(cs), rel=1e-12)
        best = config.profile.best_hypervolume(config)
        assert float(row["hv_fraction_mean"]) == pytest.approx(np.mean(hv) / best, rel=1e-12)
        assert float(row["onr_mean"]) == pytest.approx(np.mean([onr[(m, s)] for s in (0, 1)]), rel=1e-12, abs=1e-15)
        assert row["distinct_per_seed"] == "/".join(map(str, distinct))
        # The leaf maximum beside the row is the best HV the row's fraction divides by.
        assert float(row["leaf_max_hv"]) == pytest.approx(best, rel=1e-12)
        # A depth-5 tree is not the paper's (depth 6): no paper number beside it.
        assert row["paper_hypervolume"] == ""
    paired = {row["metric"]: row for row in _csv_rows(pool_sweep / "report" / "paired.csv")}
    for metric, key in (("hypervolume", "eval/hypervolume"), ("cosine_similarity", "eval/cosine_similarity")):
        a = [evals[("preco", s)][key] for s in (0, 1)]
        b = [evals[("ls", s)][key] for s in (0, 1)]
        diff = np.subtract(a, b)
        row = paired[metric]
        assert (row["method"], row["baseline"], row["n"]) == ("preco", "ls", "2")
        assert float(row["mean_diff"]) == pytest.approx(diff.mean(), rel=1e-12, abs=1e-15)
        assert int(row["ahead"]) == int(np.sum(diff > 0))
        if np.ptp(diff) > 0:
            assert float(row["t_p"]) == pytest.approx(stats.ttest_rel(a, b).pvalue, rel=1e-12)
        else:
            assert row["t_p"] == ""
        # Two seeds are too few for the Wilcoxon test.
        assert row["wilcoxon_p"] == ""
    report = (pool_sweep / "report" / "report.md").read_text()
    mean_hv = np.mean([evals[("preco", s)]["eval/hypervolume"] for s in (0, 1)])
    assert f"| preco | 2 of 2 | {mean_hv:.1f} ± " in report


def test_paired_tests_by_hand():
    from pcrl.sweep_report import paired_tests

    out = paired_tests([3.0, 5.0, 4.0, 8.0, 6.0, 7.0], [1.0, 2.0, 4.5, 3.0, 2.0, 1.0])
    diff = np.array([2.0, 3.0, -0.5, 5.0, 4.0, 6.0])
    assert out["n"] == 6 and out["ahead"] == 5
    assert out["mean_diff"] == pytest.approx(diff.mean()) and out["std_diff"] == pytest.approx(_std(diff))
    t = diff.mean() / (_std(diff) / np.sqrt(6))
    assert out["t_statistic"] == pytest.approx(t)
    # Exact two-sided Wilcoxon: W = the smaller rank sum (the -0.5 has rank 1), p = 2 * P(W <= 1) = 2 * 2 / 2^6.
    assert out["wilcoxon_statistic"] == 1.0 and out["wilcoxon_p"] == pytest.approx(4 / 64)
    few = paired_tests([1.0, 2.0], [1.0, 2.0])
    assert few["t_p"] is None and few["wilcoxon_p"] is None and few["ahead"] == 0


# ---- the paper's studies -----------------------------------------------------------------------------


def test_studies_scale_the_budget_to_whole_rounds():
    grid = study_grid("table1", 0.1)
    assert grid.envs == ["fruit-tree"] and grid.settings["num_preference_samples"] == [300]
    tasks = expand(grid)
    assert len(tasks) == 4 * 3 * 5 and all(t.error is None for t in tasks)
    assert {t.config["select_every"] for t in tasks} == {10}
    assert tasks[0].name == "fruit-tree-3d-preco-s0" and tasks[-1].name == "fruit-tree-6d-sdmgrad-s4"
    # The paper's full budget leaves the preset's value alone.
    full = expand(study_grid("table1"))[0]
    assert full.config["ppo"]["num_preference_samples"] == 3000
    # 0.1 x 600 MO-Reacher preference samples = 60 (6 rounds of 10 envs); a tiny budget keeps one round.
    assert study_grid("table11", 0.1).settings["num_preference_samples"] == [60]
    assert study_grid("table11", 1e-4).settings["num_preference_samples"] == [10]
    assert study_grid("table1", 0.1234).settings["num_preference_samples"] == [370]


def test_table6_is_a_sac_discrete_sweep_with_her_and_a_q_buffer():
    grid = study_grid("table6")
    tasks = expand(grid)
    assert len(tasks) == 2 * 3 and all(t.error is None for t in tasks)
    hp = {t.config["method"]: t.config["sac-discrete"] for t in tasks}
    assert {t.config["algo"] for t in tasks} == {"sac-discrete"} and set(hp) == {"preco", "ls"}
    assert all((h["her"], h["q_buffer"], h["total_steps"]) == (4, 5, 30_000) for h in hp.values())
    # The budget scales the study's own 30 000 steps, in whole rounds of 1200.
    assert study_grid("table6", 0.2).settings["total_steps"] == [6000]


def test_studies_pcrl_cannot_run_say_what_they_need():
    with pytest.raises(ValueError, match="study table2: it is not a sweep; pcrl.external.morl_baselines runs it"):
        study_grid("table2")
    line = next(line for line in describe_studies().splitlines() if line.startswith("table2: "))
    assert line.endswith("(not a sweep: pcrl.external.morl_baselines runs it)") and "not yet" not in line
    with pytest.raises(ValueError, match="study: expected one of table1, .*got 'table99'"):
        study_grid("table99")
    with pytest.raises(ValueError, match="budget: expected a number > 0, got 0"):
        study_grid("table1", 0)
    result = _pcrl("reproduce", "table2", "--budget", "0.1")
    assert result.returncode == 2 and "morl-baselines" in result.stderr
    assert set(STUDIES) >= {"table1", "table11", "table2", "table6", "table7", "table9"}


def test_two_objective_report_draws_every_runs_front(tmp_path):
    # A tiny TD3 sweep on MO-Hopper-2obj: the report adds the fronts figure (Fig. 7d / 8d) beside the bars,
    # and its markdown links it.
    out = tmp_path / "sweep"
    args = ["--total-steps", "400", "--start-steps", "200", "--steps-per-round", "200"]
    args += ["--eval-episodes", "1", "--max-episode-steps", "50"]
    result = _pcrl("sweep", "mo-hopper-2obj", "--method", "preco,ls", "--seed", "0", *args, "--out", str(out))
    assert result.returncode == 0, result.stdout + result.stderr
    front = out / "report" / "fronts-mo-hopper-2obj-2d.png"
    assert front.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "(fronts-mo-hopper-2obj-2d.png)" in (out / "report" / "report.md").read_text()
