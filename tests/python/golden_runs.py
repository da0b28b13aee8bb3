"""Short training runs of every method whose results are pinned bit for bit (tests/python/data/golden_runs.json).

The cases were recorded with the PPO trainer as it stood before the run layer (issue 11) and must keep
giving identical results: the round records (returns, losses, lambda; wall time left out), every value of the
final evaluation, and the best agent's record where the run keeps one (test_golden_runs.py).
``python tests/python/golden_runs.py --record`` re-records them: only for a change that is meant to alter
results, said so in its commit.

Recorded with torch 2.13.0 (CPU) on x86-64; training runs single-threaded with deterministic algorithms.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

DATA = Path(__file__).resolve().parent / "data" / "golden_runs.json"

#: A small Fruit-Tree budget: 3 objectives, 4 envs x 3 rounds x 2 episodes, a small network.
_TREE = [
    "fruit-tree",
    "--reward-dim",
    "3",
    "--num-preference-samples",
    "12",
    "--episodes-per-preference",
    "2",
    "--num-envs",
    "4",
    "--timesteps-per-update",
    "12",
    "--hidden-units",
    "32",
    "--hidden-layers",
    "2",
    "--eval-resolution",
    "0.25",
    "--checkpoint-every",
    "2",
]

#: A small MO-Reacher budget: 2 envs x 1 round x 2 episodes of 20 steps, evaluated with 2 episodes on 5 preferences.
_REACHER = [
    "mo-reacher",
    "--num-preference-samples",
    "2",
    "--episodes-per-preference",
    "2",
    "--num-envs",
    "2",
    "--timesteps-per-update",
    "10",
    "--max-episode-steps",
    "20",
    "--hidden-units",
    "16",
    "--hidden-layers",
    "2",
    "--eval-resolution",
    "1.0",
    "--eval-episodes",
    "2",
    "--eval-envs",
    "8",
]

#: Case name -> the arguments of `pcrl train` (the run directory is added).
CASES: dict[str, list[str]] = {
    **{
        f"tree-{m}": [*_TREE, "--method", m, "--seed", "1"]
        for m in ("preco", "ls", "sdmgrad", "epo", "cagrad", "mgda", "capql-style", "pdmorl-style")
    },
    "tree-preco-eta-batch": [
        *_TREE,
        "--method",
        "preco",
        "--psi-eta",
        "0.1",
        "--direction-normalization",
        "batch",
        "--seed",
        "2",
    ],
    "tree-ls-none-warmup": [
        *_TREE,
        "--method",
        "ls",
        "--direction-normalization",
        "none",
        "--critic-warmup-rounds",
        "1",
        "--max-grad-norm",
        "0.5",
        "--seed",
        "2",
    ],
    "tree-preco-select-cs": [
        *_TREE,
        "--method",
        "preco",
        "--select-every",
        "2",
        "--select-metric",
        "cs",
        "--reward-dim",
        "4",
        "--seed",
        "3",
    ],
    "tree-sdmgrad-depth5": [*_TREE, "--method", "sdmgrad", "--depth", "5", "--seed", "4"],
    "tree6-preco-medium": [
        "fruit-tree",
        "--reward-dim",
        "6",
        "--num-preference-samples",
        "40",
        "--episodes-per-preference",
        "4",
        "--num-envs",
        "10",
        "--hidden-units",
        "64",
        "--eval-resolution",
        "0.2",
        "--method",
        "preco",
        "--seed",
        "0",
    ],
    "reacher-preco": [*_REACHER, "--method", "preco", "--seed", "0"],
    "reacher-cagrad-stochastic": [
        *_REACHER,
        "--method",
        "cagrad",
        "--select-every",
        "1",
        "--eval-stochastic",
        "--seed",
        "5",
    ],
}


def run_case(argv: list[str], run_dir: Path) -> dict:
    """Trains one case with the pcrl command into run_dir and returns what is pinned."""
    from pcrl import cli

    code = cli.main(["train", *argv, "--run-dir", str(run_dir), "--no-progress", "--no-plots"])
    if code != 0:
        raise RuntimeError(f"pcrl train {' '.join(argv)} exited with {code}")
    records = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    pinned = {
        "train": [{k: v for k, v in r.items() if k != "wall_s"} for r in records if "round" in r],
        "select": [r for r in records if "select/round" in r],
        "eval": json.loads((run_dir / "eval.json").read_text()),
    }
    best = run_dir / "best.json"
    if best.exists():
        pinned["best"] = json.loads(best.read_text())
    return pinned


def record() -> None:
    """Runs every case and writes the golden file."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, argv in CASES.items():
            out[name] = run_case(argv, Path(tmp) / name)
            print(name, out[name]["eval"]["eval/hypervolume"], file=sys.stderr)
    DATA.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python tests/python/golden_runs.py --record   (rewrites tests/python/data/golden_runs.json)")
    record()
