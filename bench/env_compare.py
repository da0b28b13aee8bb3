"""Env steps per second: pcrl's native Fruit-Tree against MO-Gymnasium's fruit-tree-v0.

Measures, in one run and on one machine:
  * MO-Gymnasium ``fruit-tree-v0`` stepped in a Python loop (reset at every leaf),
  * pcrl's ``gym.make("pcrl/fruit-tree-v0")`` stepped in the same Python loop,
  * pcrl's vector API ``pcrl.envs.make_vec`` at N = 1, 64, 1024 (one call steps N envs),
and prints each median (of ``--repeats`` timed runs) with its ratio to MO-Gymnasium.

Usage:  python bench/env_compare.py [--seconds 0.5] [--repeats 5] [--depth 6] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np

import pcrl.envs


def time_loop(step_once, steps_per_call: int, seconds: float) -> float:
    """Calls ``step_once`` in blocks of 64 for about ``seconds``; returns env steps per second."""
    calls = 0
    start = time.perf_counter()
    while True:
        for _ in range(64):
            step_once()
        calls += 64
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return calls * steps_per_call / elapsed


def single_env_loop(env: gym.Env, depth: int, rng: np.random.Generator):
    """A Python loop over one env: step with random actions, reset at every leaf."""
    actions = rng.integers(0, 2, size=4096).tolist()
    state = {"t": 0, "i": 0}
    env.reset(seed=0)

    def step_once():
        env.step(actions[state["i"] & 4095])
        state["i"] += 1
        state["t"] += 1
        if state["t"] == depth:
            env.reset()
            state["t"] = 0

    return step_once


def vector_loop(num_envs: int, depth: int, rng: np.random.Generator, threads, final_obs: str = "object"):
    """The batched API: one step() call steps every env (autoreset inside)."""
    venv = pcrl.envs.make_vec(
        "pcrl/fruit-tree-v0", num_envs=num_envs, seed=0, threads=threads, depth=depth, final_obs=final_obs
    )
    venv.reset(seed=0)
    actions = rng.integers(0, 2, size=(16, num_envs))
    state = {"i": 0}

    def step_once():
        venv.step(actions[state["i"] & 15])
        state["i"] += 1

    return step_once, venv


def write_json_atomically(path: str, payload: dict) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".env_compare.", suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump(payload, f, indent=2)
    os.replace(tmp, path)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=0.5, help="length of one timed run")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per case (the median is reported)")
    parser.add_argument("--depth", type=int, default=6, choices=(5, 6, 7), help="tree depth")
    parser.add_argument("--threads", type=int, default=None, help="OpenMP threads of the vector env (default: auto)")
    parser.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    d = args.depth

    # Build every case first, then time them round-robin so that load drift on a shared
    # machine hits all cases alike.
    cases = [
        ("MO-Gymnasium fruit-tree-v0, Python loop", 1, single_env_loop(mo_gym.make("fruit-tree-v0", depth=d), d, rng)),
        ("pcrl gym.make, Python loop", 1, single_env_loop(gym.make("pcrl/fruit-tree-v0", depth=d), d, rng)),
    ]
    for n, final_obs in ((1, "object"), (64, "object"), (1024, "object"), (1024, "array")):
        step_once, venv = vector_loop(n, d, rng, args.threads, final_obs)
        cases.append((f"pcrl make_vec N={n} threads {venv.threads} final_obs={final_obs}", n, step_once))
    runs = [[] for _ in cases]
    for _ in range(args.repeats):
        for k, (_, n, step_once) in enumerate(cases):
            runs[k].append(time_loop(step_once, n, args.seconds))
    rows = [(name, n, statistics.median(r)) for (name, n, _), r in zip(cases, runs)]
    mo = rows[0][2]

    print(
        f"Fruit-Tree depth {d}, median of {args.repeats} round-robin runs of {args.seconds:.2f} s; "
        f"{platform.machine()} {os.cpu_count()} CPUs"
    )
    print(f"{'case':<58} {'steps/s':>14} {'x MO-Gym':>9}")
    for name, _, rate in rows:
        print(f"{name:<58} {rate:>14,.0f} {rate / mo:>9.1f}")
    if args.json:
        write_json_atomically(
            args.json,
            {
                "depth": d,
                "seconds": args.seconds,
                "repeats": args.repeats,
                "cases": [
                    {"case": name, "num_envs": n, "steps_per_second": rate, "ratio_to_mo_gymnasium": rate / mo}
                    for name, n, rate in rows
                ],
            },
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
