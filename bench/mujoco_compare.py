"""Speed of pcrl's MuJoCo envs beside MO-Gymnasium, raw MuJoCo and EnvPool, in one run.

    PYTHONPATH=build-mj:python python bench/mujoco_compare.py --bench-binary build-mj/mujoco_bench

Measures env steps per second (medians of --repeats runs):
  - pcrl through the Python vector API (pcrl.envs.make_vec, N envs, 1 and 2 threads);
  - pcrl through gymnasium.make in a Python loop (one env);
  - MO-Gymnasium 1.3.2 in a Python loop, run by the reference interpreter ($PCRL_REF_PYTHON,
    default .venv-ref/bin/python: mujoco 2.3.3 wheel);
  - EnvPool's Hopper-v4 (32 envs, 2 threads) with $PCRL_ENVPOOL_PYTHON (default
    /work/venv-envpool/bin/python), beside pcrl's hopper with the same batch and threads;
  - the C++ benchmark (raw MuJoCo 2.2.2, pcrl in C++), when --bench-binary is given.
Writes the figures as JSON to --out (atomically) and prints markdown tables.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
IDS = ["mo-reacher-v5", "mo-hopper-v5", "mo-ant-v5"]
STEPS = {"mo-reacher-v5": 12000, "mo-hopper-v5": 6000, "mo-ant-v5": 2000}

# Timing loop of MO-Gymnasium (run by the reference interpreter).
MO_GYM_SNIPPET = r"""
import json, sys, time, warnings
import numpy as np
warnings.simplefilter("ignore")
import mo_gymnasium as mo_gym, mujoco
env_id, steps, repeats = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
env = mo_gym.make(env_id)
env.action_space.seed(0)
actions = [env.action_space.sample() for _ in range(steps)]
rates = []
for r in range(repeats):
    env.reset(seed=r)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    rates.append(steps / (time.perf_counter() - start))
print(json.dumps({"rate": sorted(rates)[len(rates) // 2], "mujoco": mujoco.__version__}))
"""

# Timing loop of EnvPool (run by the EnvPool interpreter).
ENVPOOL_SNIPPET = r"""
import json, sys, time
import numpy as np
import envpool
num_envs, threads, batches, repeats = (int(x) for x in sys.argv[1:5])
env = envpool.make("Hopper-v4", env_type="gymnasium", num_envs=num_envs, num_threads=threads,
                   batch_size=num_envs, seed=0)
env.reset()
rng = np.random.default_rng(0)
actions = rng.uniform(-1, 1, (batches, num_envs, 3)).astype(np.float32)
rates = []
for r in range(repeats):
    start = time.perf_counter()
    for a in actions:
        env.step(a)
    rates.append(batches * num_envs / (time.perf_counter() - start))
print(json.dumps({"rate": sorted(rates)[len(rates) // 2], "envpool": envpool.__version__}))
"""


def time_vector(env_id: str, num_envs: int, threads: int, steps: int, repeats: int) -> float:
    """Env steps per second of pcrl.envs.make_vec (all envs together)."""
    import pcrl.envs

    venv = pcrl.envs.make_vec(f"pcrl/{env_id}", num_envs=num_envs, seed=0, threads=threads)
    venv.action_space.seed(0)
    batches = max(10, steps // num_envs)
    actions = [venv.action_space.sample() for _ in range(batches)]
    venv.reset(seed=0)
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        for a in actions:
            venv.step(a)
        rates.append(batches * num_envs / (time.perf_counter() - start))
    return float(np.median(rates))


def time_gym_loop(env_id: str, steps: int, repeats: int) -> float:
    """Env steps per second of one pcrl env through gymnasium.make in a Python loop."""
    import gymnasium as gym

    import pcrl.envs  # noqa: F401

    env = gym.make(f"pcrl/{env_id}")
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    rates = []
    for r in range(repeats):
        env.reset(seed=r)
        start = time.perf_counter()
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        rates.append(steps / (time.perf_counter() - start))
    return float(np.median(rates))


def run_json(python: str, snippet: str, args: list[str]) -> dict:
    """Runs a timing snippet in another interpreter and returns its JSON line."""
    proc = subprocess.run([python, "-c", snippet, *args], capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr.strip().splitlines()[-1] if proc.stderr else "failed")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num-envs", type=int, default=16, help="envs per batch for the vector API")
    parser.add_argument("--repeats", type=int, default=3, help="timing repetitions (the median is reported)")
    parser.add_argument("--scale", type=float, default=1.0, help="multiplies the step counts")
    parser.add_argument("--bench-binary", default=None, help="path of the C++ mujoco_bench to run first")
    parser.add_argument("--out", default=None, help="write the figures as JSON here")
    args = parser.parse_args(argv)
    results: dict = {"load_average_start": os.getloadavg()}

    # The C++ side first: raw MuJoCo 2.2.2 and pcrl in C++.
    if args.bench_binary:
        proc = subprocess.run([args.bench_binary, str(args.scale)], capture_output=True, text=True, check=True)
        results["cpp_table"] = proc.stdout
        print(proc.stdout)

    ref_python = os.environ.get("PCRL_REF_PYTHON", str(REPO / ".venv-ref" / "bin" / "python"))
    envpool_python = os.environ.get("PCRL_ENVPOOL_PYTHON", "/work/venv-envpool/bin/python")
    rows = []
    for env_id in IDS:
        steps = max(200, int(STEPS[env_id] * args.scale))
        row = {"id": env_id}
        row["vector_1_thread"] = time_vector(env_id, args.num_envs, 1, steps, args.repeats)
        row["vector_2_threads"] = time_vector(env_id, args.num_envs, 2, steps, args.repeats)
        row["gym_loop"] = time_gym_loop(env_id, steps // 2, args.repeats)
        try:
            ref = run_json(ref_python, MO_GYM_SNIPPET, [env_id, str(steps // 2), str(args.repeats)])
            row["mo_gymnasium_loop"], row["mo_gymnasium_mujoco"] = ref["rate"], ref["mujoco"]
        except (OSError, RuntimeError) as err:
            row["mo_gymnasium_loop"], row["mo_gymnasium_error"] = None, str(err)
        rows.append(row)
        print(json.dumps(row), flush=True)
    results["python"] = rows

    # EnvPool's hopper beside pcrl's with the same batch and threads.
    batches = max(20, int(200 * args.scale))
    try:
        ep = run_json(envpool_python, ENVPOOL_SNIPPET, ["32", "2", str(batches), str(args.repeats)])
        results["envpool_hopper_v4_32envs_2threads"] = ep["rate"]
        results["envpool_version"] = ep["envpool"]
    except (OSError, RuntimeError) as err:
        results["envpool_error"] = f"EnvPool not available: {err}"
    results["pcrl_hopper_32envs_2threads"] = time_vector("mo-hopper-v5", 32, 2, 32 * batches, args.repeats)
    results["load_average_end"] = os.getloadavg()

    # Markdown summary.
    print(f"\n| env | pcrl make_vec N={args.num_envs}, 1 thread | 2 threads | pcrl gym.make loop | MO-Gymnasium loop |")
    print("|---|---|---|---|---|")
    for row in rows:
        mo = row["mo_gymnasium_loop"]
        print(
            f"| {row['id']} | {row['vector_1_thread']:.0f} | {row['vector_2_threads']:.0f} | "
            f"{row['gym_loop']:.0f} | {mo:.0f} |"
            if mo
            else f"| {row['id']} | ... | {row.get('mo_gymnasium_error')} |"
        )
    ep = results.get("envpool_hopper_v4_32envs_2threads")
    print(
        f"\nhopper, 32 envs, 2 threads: pcrl {results['pcrl_hopper_32envs_2threads']:.0f} steps/s, "
        + (
            f"EnvPool {results['envpool_version']} Hopper-v4 {ep:.0f} steps/s"
            if ep
            else results.get("envpool_error", "")
        )
    )
    print(f"load average: start {results['load_average_start']}, end {results['load_average_end']}")
    if args.out:
        tmp = args.out + ".tmp"
        with open(tmp, "w") as f:
            json.dump(results, f, indent=1)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
