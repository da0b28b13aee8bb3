"""Speed of pcrl's MuJoCo envs beside MO-Gymnasium, raw MuJoCo and EnvPool, in one run.

    PYTHONPATH=build-mj:python python bench/mujoco_compare.py --bench-binary build-mj/mujoco_bench

Measures env steps per second (medians of --repeats runs):
  - pcrl through the Python vector API (pcrl.envs.make_vec, N envs, 1 and 2 threads);
  - pcrl through gymnasium.make in a Python loop (one env);
  - MO-Gymnasium 1.3.2 in a Python loop, run by the reference interpreter ($PCRL_REF_PYTHON,
    default .venv-ref/bin/python: mujoco 2.3.3 wheel);
  - EnvPool's Hopper-v4 (32 envs, 1 and 2 threads) with $PCRL_ENVPOOL_PYTHON (default
    /work/venv-envpool/bin/python), beside pcrl's hopper with the same batch and threads, one
    repetition of each in turn;
  - the C++ benchmark (raw MuJoCo 2.2.2, pcrl in C++), when --bench-binary is given.
Writes the figures as JSON to --out (atomically) and prints markdown tables.

    python bench/mujoco_compare.py --batching [--repeats 7] [--scale 1]

--batching runs only the one-thread batching table (issue 20 item 3): one env per step from
Python (gymnasium.make's loop, and the native pcrl_core.Env without the Gymnasium wrappers)
against a batch of N = 1 and 32 (pcrl.envs.make_vec, and the native VectorEnv's step alone),
each repetition of each measurement interleaved round-robin so load drift hits all alike, and
the Python cost per env step of each path over the native batch of 32.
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
for a in actions[:5]:
    env.step(a)
rates, cpus = [], []
for r in range(repeats):
    cpu, start = time.process_time(), time.perf_counter()
    for a in actions:
        env.step(a)
    wall = time.perf_counter() - start
    rates.append(batches * num_envs / wall)
    cpus.append((time.process_time() - cpu) / wall)
print(json.dumps({"rate": sorted(rates)[len(rates) // 2], "cpu": sorted(cpus)[len(cpus) // 2],
                  "envpool": envpool.__version__}))
"""


def time_vector(env_id: str, num_envs: int, threads: int, steps: int, repeats: int) -> float:
    """Env steps per second of pcrl.envs.make_vec (all envs together)."""
    import pcrl.envs

    venv = pcrl.envs.make_vec(f"pcrl/{env_id}", num_envs=num_envs, seed=0, threads=threads)
    venv.action_space.seed(0)
    batches = max(10, steps // num_envs)
    actions = [venv.action_space.sample() for _ in range(batches)]
    venv.reset(seed=0)
    for a in actions[:5]:
        venv.step(a)  # warm-up
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        for a in actions:
            venv.step(a)
        rates.append(batches * num_envs / (time.perf_counter() - start))
    return float(np.median(rates))


def time_vector_cpu(env_id: str, num_envs: int, threads: int, steps: int) -> tuple[float, float]:
    """One repetition of make_vec: (env steps per second, process CPU seconds per wall second)."""
    import pcrl.envs

    venv = pcrl.envs.make_vec(f"pcrl/{env_id}", num_envs=num_envs, seed=0, threads=threads)
    venv.action_space.seed(0)
    batches = max(10, steps // num_envs)
    actions = [venv.action_space.sample() for _ in range(batches)]
    venv.reset(seed=0)
    for a in actions[:5]:
        venv.step(a)  # warm-up
    cpu, start = time.process_time(), time.perf_counter()
    for a in actions:
        venv.step(a)
    wall = time.perf_counter() - start
    return batches * num_envs / wall, (time.process_time() - cpu) / wall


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


def batching_rates(env_id: str, steps: int, repeats: int) -> dict:
    """One thread: env steps per second of the per-env and batched paths, medians of round-robin repetitions."""
    import gymnasium as gym

    import pcrl.envs
    import pcrl_core

    single = gym.make(f"pcrl/{env_id}")
    single.action_space.seed(0)
    acts1 = [single.action_space.sample() for _ in range(steps)]
    acts1_rows = [np.asarray([a]) for a in acts1]
    n32 = 32
    batches = max(10, steps // n32)
    native = pcrl_core.make_env(env_id)
    vec1 = pcrl.envs.make_vec(f"pcrl/{env_id}", num_envs=1, seed=0, threads=1)
    vec32 = pcrl.envs.make_vec(f"pcrl/{env_id}", num_envs=n32, seed=0, threads=1)
    core32 = pcrl_core.VectorEnv(env_id, n32, 0, threads=1)
    vec32.action_space.seed(0)
    acts32 = [vec32.action_space.sample() for _ in range(batches)]

    def gym_loop():
        single.reset(seed=0)
        for a in acts1:
            _, _, terminated, truncated, _ = single.step(a)
            if terminated or truncated:
                single.reset()
        return steps

    def native_loop():
        native.seed(0)
        native.reset()
        for a in acts1:
            _, _, terminated, truncated = native.step(a)
            if terminated or truncated:
                native.reset()
        return steps

    def make_vec_1():
        vec1.reset(seed=0)
        for a in acts1_rows:
            vec1.step(a)
        return steps

    def make_vec_32():
        vec32.reset(seed=0)
        for a in acts32:
            vec32.step(a)
        return batches * n32

    def native_vec_32():
        core32.reset()
        for a in acts32:
            core32.step(a)
        return batches * n32

    cases = {
        "gym.make loop": gym_loop,
        "native Env loop": native_loop,
        "make_vec N=1": make_vec_1,
        "make_vec N=32": make_vec_32,
        "native VectorEnv N=32": native_vec_32,
    }
    rates: dict[str, list[float]] = {k: [] for k in cases}
    cpu_us: dict[str, list[float]] = {k: [] for k in cases}
    for f in cases.values():
        f()  # warm-up
    for _ in range(repeats):
        for name, f in cases.items():
            cpu, start = time.process_time(), time.perf_counter()
            n = f()
            rates[name].append(n / (time.perf_counter() - start))
            cpu_us[name].append((time.process_time() - cpu) / n * 1e6)
    return {k: (float(np.median(rates[k])), float(np.median(cpu_us[k]))) for k in cases}


def batching_table(args) -> int:
    """Prints the one-thread batching table for every env."""
    print(f"load average at start: {os.getloadavg()}")
    names = None
    for env_id in IDS:
        steps = max(640, int(STEPS[env_id] * args.scale))
        r = batching_rates(env_id, steps, args.repeats)
        if names is None:
            names = list(r)
            print("\nEnv steps per second (wall), then CPU microseconds per env step (process CPU time):")
            print("\n| env | " + " | ".join(names) + " | make_vec N=32 / gym.make loop |")
            print("|---|" + "---|" * (len(names) + 1))
        cells = " | ".join(f"{r[k][0]:.0f} / {r[k][1]:.1f} us" for k in names)
        ratio = r["make_vec N=32"][0] / r["gym.make loop"][0]
        cpu_ratio = r["gym.make loop"][1] / r["make_vec N=32"][1]
        print(f"| {env_id} | {cells} | {ratio:.2f} (CPU per step: {cpu_ratio:.2f}) |", flush=True)
    print(f"load average at end: {os.getloadavg()}")
    return 0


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
    parser.add_argument("--batching", action="store_true", help="only the one-thread batching table")
    parser.add_argument("--envpool-only", action="store_true", help="only the hopper comparison with EnvPool")
    args = parser.parse_args(argv)
    if args.batching:
        return batching_table(args)
    results: dict = {"load_average_start": os.getloadavg()}

    # The C++ side first: raw MuJoCo 2.2.2 and pcrl in C++.
    if args.bench_binary:
        proc = subprocess.run([args.bench_binary, str(args.scale)], capture_output=True, text=True, check=True)
        results["cpp_table"] = proc.stdout
        print(proc.stdout)

    ref_python = os.environ.get("PCRL_REF_PYTHON", str(REPO / ".venv-ref" / "bin" / "python"))
    envpool_python = os.environ.get("PCRL_ENVPOOL_PYTHON", "/work/venv-envpool/bin/python")
    rows = []
    for env_id in [] if args.envpool_only else IDS:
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

    # EnvPool's hopper beside pcrl's with the same batch and threads, one repetition of each in turn.
    batches = max(20, int(200 * args.scale))
    # CPU seconds per wall second are recorded too: on a loaded machine (Linux autogroup scheduling
    # shares CPU between sessions, not threads) a second thread may get no extra CPU, and env steps
    # per CPU second is the per-thread rate.
    for threads in (1, 2):
        ep_rates, ep_cpu, pc_rates, pc_cpu = [], [], [], []
        for _ in range(args.repeats):
            try:
                ep = run_json(envpool_python, ENVPOOL_SNIPPET, ["32", str(threads), str(batches), "1"])
                ep_rates.append(ep["rate"])
                ep_cpu.append(ep["cpu"])
                results["envpool_version"] = ep["envpool"]
            except (OSError, RuntimeError) as err:
                results["envpool_error"] = f"EnvPool not available: {err}"
            rate, cpu = time_vector_cpu("mo-hopper-v5", 32, threads, 32 * batches)
            pc_rates.append(rate)
            pc_cpu.append(cpu)
        if ep_rates:
            results[f"envpool_hopper_v4_32envs_{threads}threads"] = float(np.median(ep_rates))
            results[f"envpool_cpu_{threads}threads"] = float(np.median(ep_cpu))
            results[f"envpool_per_cpu_s_{threads}threads"] = float(np.median(np.array(ep_rates) / np.array(ep_cpu)))
        results[f"pcrl_hopper_32envs_{threads}threads"] = float(np.median(pc_rates))
        results[f"pcrl_cpu_{threads}threads"] = float(np.median(pc_cpu))
        results[f"pcrl_per_cpu_s_{threads}threads"] = float(np.median(np.array(pc_rates) / np.array(pc_cpu)))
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
    for threads in (1, 2):
        ep = results.get(f"envpool_hopper_v4_32envs_{threads}threads")
        pc = results[f"pcrl_hopper_32envs_{threads}threads"]
        line = (
            f"hopper, 32 envs, {threads} thread(s): pcrl {pc:.0f} steps/s "
            f"(CPU/wall {results[f'pcrl_cpu_{threads}threads']:.2f}, "
            f"{results[f'pcrl_per_cpu_s_{threads}threads']:.0f} steps per CPU second)"
        )
        if ep:
            line += (
                f", EnvPool {results['envpool_version']} Hopper-v4 {ep:.0f} steps/s "
                f"(CPU/wall {results[f'envpool_cpu_{threads}threads']:.2f}, "
                f"{results[f'envpool_per_cpu_s_{threads}threads']:.0f} per CPU second); pcrl / EnvPool "
                f"{pc / ep:.2f} in steps/s, "
                f"{results[f'pcrl_per_cpu_s_{threads}threads'] / results[f'envpool_per_cpu_s_{threads}threads']:.2f}"
                " per CPU second"
            )
        else:
            line += ", " + results.get("envpool_error", "")
        print(line)
    print(f"load average: start {results['load_average_start']}, end {results['load_average_end']}")
    if args.out:
        tmp = args.out + ".tmp"
        with open(tmp, "w") as f:
            json.dump(results, f, indent=1)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
