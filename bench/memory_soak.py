"""Memory soak: long runs of every env, direction and hypervolume call hold a flat RSS.

For each workload the script records the process's resident set size (VmRSS from
/proc/self/status) and thread count after a warm-up (the first 10 % of the iterations) and at
the end, and fails when the RSS grew by more than --max-growth-mib or the thread count changed.

Full run (the numbers in bench/RESULTS.md)::

    python bench/memory_soak.py            # 1e5 resets and 1e6 steps per env, 1e5 direction / HV calls

Quick run for CI (1e3 resets, 5e3 steps, 1e3 calls; the same checks)::

    python bench/memory_soak.py --quick

Workloads: per env, single-env resets and single-env steps through ``pcrl_core.Env`` (new
arrays every call) and steps of a 16-env ``pcrl_core.VectorEnv`` with 2 threads (autoreset
inside), together reaching the step count; every direction method in turn on a (3, 256)
float32 J; hypervolume, hv_contributions and non_dominated on small fronts of 2 to 6
objectives.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

import pcrl_core

ENVS = ["fruit-tree-v0", "mo-reacher-v5", "mo-hopper-v5", "mo-hopper-2obj-v5", "mo-ant-v5", "mo-ant-2obj-v5"]


def rss_mib() -> float:
    """The resident set size in MiB."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def thread_count() -> int:
    """The number of threads of this process."""
    return len(os.listdir("/proc/self/task"))


def soak(name: str, iterations: int, body, max_growth: float, rows: list) -> bool:
    """Runs body(i) for i < iterations; records RSS after 10 % and at the end."""
    warm = max(1, iterations // 10)
    t0 = time.perf_counter()
    for i in range(warm):
        body(i)
    before, threads_before = rss_mib(), thread_count()
    for i in range(warm, iterations):
        body(i)
    after, threads_after = rss_mib(), thread_count()
    ok = after - before <= max_growth and threads_after == threads_before
    print(f"  {name}: {iterations} iterations, RSS {before:.1f} -> {after:.1f} MiB", flush=True)
    rows.append(
        (
            name,
            iterations,
            before,
            after,
            after - before,
            threads_before,
            threads_after,
            time.perf_counter() - t0,
            "ok" if ok else "GREW",
        )
    )
    return ok


def env_workloads(env_id: str, resets: int, steps: int, rng: np.random.Generator):
    """(name, iterations, body) for one env: single resets, single steps, vector steps."""
    env = pcrl_core.make_env(env_id)
    spec = env.spec
    env.reset()

    def action(i: int):
        if spec.is_discrete:
            return float(i % spec.num_actions)
        return np.sin(np.arange(spec.action_dim) + i).astype(np.float32 if i % 2 else np.float64)

    def reset_body(i: int) -> None:
        env.seed(i)
        env.reset()

    single = pcrl_core.make_env(env_id)
    single.reset()

    def step_body(i: int) -> None:
        _, _, terminated, truncated = single.step(action(i))
        if terminated or truncated:
            single.reset()

    n = 16
    vec = pcrl_core.VectorEnv(env_id, n, 0, threads=2)
    if spec.is_discrete:
        batch = rng.integers(0, spec.num_actions, (64, n)).astype(np.float64)
    else:
        batch = rng.uniform(-1, 1, (64, n, spec.action_dim)).astype(np.float32)

    def vec_body(i: int) -> None:
        vec.step(batch[i % 64])

    single_steps = steps // 10
    return [
        (f"{env_id} reset", resets, reset_body),
        (f"{env_id} Env.step", single_steps, step_body),
        (f"{env_id} VectorEnv.step x16", (steps - single_steps) // n, vec_body),
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="short CI run")
    parser.add_argument("--resets", type=int, default=100_000)
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--calls", type=int, default=100_000)
    parser.add_argument("--max-growth-mib", type=float, default=4.0)
    parser.add_argument("--envs", nargs="+", default=ENVS)
    args = parser.parse_args()
    if args.quick:
        args.resets, args.steps, args.calls = 1_000, 5_000, 1_000
    rng = np.random.default_rng(0)
    rows: list = []
    ok = True
    # The envs.
    for env_id in args.envs:
        for name, iterations, body in env_workloads(env_id, args.resets, args.steps, rng):
            ok &= soak(name, iterations, body, args.max_growth_mib, rows)
    # Every direction method in turn.
    J = rng.standard_normal((3, 256)).astype(np.float32)
    p = np.array([0.2, 0.3, 0.5])
    v = np.array([1.0, 2.0, 0.5])
    methods = pcrl_core.methods()

    def direction_body(i: int) -> None:
        pcrl_core.direction(methods[i % len(methods)], J, p, v, return_coeffs=True)

    ok &= soak("direction (all methods)", args.calls, direction_body, args.max_growth_mib, rows)
    # Hypervolume, contributions and the non-dominated filter on 2- to 6-objective fronts.
    fronts = []
    for d in range(2, 7):
        pts = np.abs(rng.standard_normal((40, d)))
        fronts.append(pts / np.linalg.norm(pts, axis=1, keepdims=True))

    def hv_body(i: int) -> None:
        pts = fronts[i % len(fronts)]
        ref = np.zeros(pts.shape[1])
        pcrl_core.hypervolume(pts, ref, threads=1 + i % 2)
        pcrl_core.non_dominated(pts)
        if i % 10 == 0:
            pcrl_core.hv_contributions(pts, ref)

    ok &= soak("hypervolume + non_dominated", args.calls, hv_body, args.max_growth_mib, rows)
    # The table.
    print(
        f"{'workload':34s} {'iterations':>10s} {'RSS MiB':>9s} {'end MiB':>9s} {'growth':>7s} {'threads':>9s} {'s':>6s}"
    )
    for name, it, before, after, growth, tb, ta, seconds, verdict in rows:
        print(
            f"{name:34s} {it:10d} {before:9.1f} {after:9.1f} {growth:7.2f} {tb:4d}->{ta:<4d} {seconds:6.1f} {verdict}"
        )
    print("memory: flat" if ok else f"memory: RSS grew by more than {args.max_growth_mib} MiB somewhere")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
