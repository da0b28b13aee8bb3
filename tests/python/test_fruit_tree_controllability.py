"""bench/fruit_tree_controllability.py: trained runs' greedy (and calibrated) scores against issue 15's targets."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from tiny_configs import TINY_TREE

import pcrl_core
from pcrl.config import make_config
from pcrl.oracles import fruit_tree_ceilings, oracle_leaves, score_choice
from pcrl.run import train

_PATH = Path(__file__).resolve().parents[2] / "bench" / "fruit_tree_controllability.py"
_SPEC = importlib.util.spec_from_file_location("fruit_tree_controllability", _PATH)
bench = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(bench)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("controllability")
    out = []
    for seed in (0, 1):
        path = root / f"s{seed}"
        train(make_config(**TINY_TREE, seed=seed), path, plots=False)
        out.append(path)
    return out


#: The tiny config's lambda schedule (the default one).
TINY_DEFAULT_LAM = (make_config(**TINY_TREE).lam_start, make_config(**TINY_TREE).lam_end)


def _eval_file(path: Path, kind: str) -> dict:
    # An evaluation file whose values are a perfect policy's leaves on the 3-objective 0.1 grid.
    leaves = bench.leaf_values(3, 6, 1.0)
    prefs = np.asarray(pcrl_core.preference_grid(3, 0.1))
    chosen = oracle_leaves(leaves, prefs, (kind,))[kind]
    scores = score_choice(leaves, prefs, chosen, np.zeros(3))
    data = {f"eval/{name}": value for name, value in scores.items()}
    data["values"] = leaves[chosen].tolist()
    path.write_text(json.dumps(data))
    return scores


def test_one_setting_over_seeds_is_the_mean_of_its_runs(runs):
    rows = bench.table(runs)
    assert [(r["k"], r["method"], r["protocol"], len(r["runs"])) for r in rows] == [(3, "preco", "greedy", 2)]
    per_run = [json.loads((run / "eval.json").read_text()) for run in runs]
    hv = [r["eval/hypervolume"] for r in per_run]
    assert rows[0]["mean"]["hypervolume"] == pytest.approx(np.mean(hv))
    assert rows[0]["std"]["hypervolume"] == pytest.approx(np.std(hv, ddof=1))
    ceil = fruit_tree_ceilings(3, kinds=("ls", "aligned", "supported"))
    expect_hv = np.mean(hv) > ceil["ls"]["hypervolume"]
    assert rows[0]["targets"]["hv"] == expect_hv
    assert rows[0]["setting"] == {}


def test_perfect_policies_pass_or_fail_as_their_ceilings_say(runs, tmp_path):
    verdicts = {}
    for kind in ("aligned", "ls"):
        run = tmp_path / kind
        shutil.copytree(runs[0], run)
        scores = _eval_file(run / "eval.json", kind)
        (row,) = bench.table([run])
        assert row["mean"]["hypervolume"] == pytest.approx(scores["hypervolume"])
        assert row["mean"]["distinct_values"] == scores["distinct_values"]
        verdicts[kind] = row["targets"]
        if kind == "aligned":
            # All of the aligned policy's leaves are non-dominated.
            assert row["mean"]["nondominated_distinct"] == scores["distinct_values"]
    assert verdicts["aligned"] == {"hv": True, "cs": True, "distinct": True, "distinct_nd": True}
    # The perfect LS policy equals its own ceiling: not above it, and 9 leaves of the aligned policy's 23.
    assert verdicts["ls"] == {"hv": False, "cs": False, "distinct": False, "distinct_nd": False}


def test_a_dominated_leaf_counts_as_distinct_but_not_as_non_dominated(runs, tmp_path):
    run = tmp_path / "dominated"
    shutil.copytree(runs[0], run)
    leaves = bench.leaf_values(3, 6, 1.0)
    front = set(np.asarray(pcrl_core.non_dominated(leaves)).tolist())
    dominated = next(j for j in range(len(leaves)) if j not in front)
    data = json.loads((run / "eval.json").read_text())
    data["values"] = [leaves[dominated].tolist(), leaves[next(iter(front))].tolist()]
    (run / "eval.json").write_text(json.dumps(data))
    values = bench.read_eval(run / "eval.json", leaves)
    assert values["nondominated_distinct"] == 1


def test_settings_split_and_the_calibrated_row_follows(runs, tmp_path):
    # Copies, so that the shared runs stay uncalibrated for the other tests.
    copies = [shutil.copytree(run, tmp_path / run.name) for run in runs]
    other = tmp_path / "lam"
    train(make_config(**TINY_TREE, seed=0, lam_start=2.0, lam_end=4.0), other, plots=False)
    rows = bench.table([*copies, other], do_calibrate=True)
    assert sorted((r["protocol"], len(r["runs"])) for r in rows) == [
        ("calibrated", 1),
        ("calibrated", 2),
        ("greedy", 1),
        ("greedy", 2),
    ]
    assert {json.dumps(r["setting"], sort_keys=True) for r in rows} == {
        json.dumps({"lam_end": 4.0, "lam_start": 2.0}),
        json.dumps({"lam_end": TINY_DEFAULT_LAM[1], "lam_start": TINY_DEFAULT_LAM[0]}),
    }
    for run in [*copies, other]:
        assert (run / "eval-calibrated.json").exists()


def test_a_run_of_another_env_is_named(runs, tmp_path):
    run = tmp_path / "other"
    shutil.copytree(runs[0], run)
    config = json.loads((run / "config.json").read_text())
    config["env"] = "mo-reacher"
    (run / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="expected a fruit-tree run, got env 'mo-reacher'"):
        bench.table([run])


def test_the_command_line_rejects_an_unfinished_run(tmp_path, capsys):
    with pytest.raises(SystemExit):
        bench.main([str(tmp_path)])
    assert "expected finished run directories (with eval.json)" in capsys.readouterr().err
