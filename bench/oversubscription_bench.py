"""Threads on a busy machine: pcrl's parallel kernels with 0, 1 or 2 extra busy processes.

Each *variant* is a build of ``pcrl_core`` (a directory holding the module) plus optional
environment variables, e.g. the OpenMP build before pcrl's own pool with libgomp's default and
passive wait policies, and the pool build with several spin times::

    python bench/oversubscription_bench.py \\
        --variant omp-default=/tmp/pcrl-base/build \\
        --variant omp-passive=/tmp/pcrl-base/build,OMP_WAIT_POLICY=PASSIVE \\
        --variant pool=build-f1 --variant pool-spin0=build-f1,PCRL_SPIN_US=0 \\
        --loads 0 1 2 --repeats 5 --out /tmp/oversub.json

For every load (that many ``while True: pass`` processes run during the measurement) and
repeat, the variants run one after another in a fresh subprocess each (alternating, so they
share the machine's conditions), and each workload reports its rate; the table shows medians.
Workloads: the MO-Hopper vector env (N = 16, 1 and 2 threads, a Python action per step as in
training), the MO-Reacher vector env (N = 16, 2 threads: short steps), the Fruit-Tree vector env (N = 65536, 2
threads), the 5-D hypervolume (n = 300,
2 threads) and the Gram matrix of a (6, 2^20) float32 J (all threads).

Agreement: every workload also returns a checksum of its results (bits of the observations,
HV values, Gram entries); the script fails unless they are identical across variants, thread
counts and loads (pcrl's results do not depend on threads). ``--quick`` runs a tiny version
for CI (correctness only, no timing claims).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# Drops scikit-build-core's editable finder, so the variant's PYTHONPATH module is the one loaded.
SITECUSTOMIZE = "import sys\nsys.meta_path[:] = [f for f in sys.meta_path if 'ScikitBuild' not in type(f).__name__]\n"


def digest(*arrays) -> str:
    """A short hash of the arrays' bytes."""
    h = hashlib.sha256()
    for a in arrays:
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def worker(scale: float) -> dict:
    """Runs every workload once in this process; returns {name: (rate, checksum)}."""
    import numpy as np

    import pcrl_core

    out = {}
    rng = np.random.default_rng(0)
    # MO-Hopper vector env, a fresh float32 action batch per step (the training loop's pattern).
    steps = max(5, int(300 * scale))
    actions = rng.uniform(-1, 1, (steps, 16, 3)).astype(np.float32)
    for threads in (1, 2):
        vec = pcrl_core.VectorEnv("mo-hopper-v5", 16, 0, threads=threads)
        t0 = time.perf_counter()
        for t in range(steps):
            vec.step(actions[t])
        dt = time.perf_counter() - t0
        out[f"hopper N=16 threads={threads}"] = (16 * steps / dt, digest(vec.obs, vec.rewards))
    # MO-Reacher vector env: short steps, so the cost of waking the workers shows most.
    reacher_actions = rng.integers(0, 9, (steps, 16)).astype(np.float64)
    vec = pcrl_core.VectorEnv("mo-reacher-v5", 16, 0, threads=2)
    t0 = time.perf_counter()
    for t in range(steps):
        vec.step(reacher_actions[t])
    dt = time.perf_counter() - t0
    out["reacher N=16 threads=2"] = (16 * steps / dt, digest(vec.obs, vec.rewards))
    # Fruit-Tree vector env, large batch.
    vec = pcrl_core.VectorEnv("fruit-tree-v0", 65536, 0, threads=2)
    tree_steps = max(6, int(120 * scale))
    tree_actions = rng.integers(0, 2, (6, 65536)).astype(np.float64)
    t0 = time.perf_counter()
    for t in range(tree_steps):
        vec.step(tree_actions[t % 6])
    dt = time.perf_counter() - t0
    out["fruit-tree N=65536 threads=2"] = (65536 * tree_steps / dt, digest(vec.obs, vec.rewards))
    # 5-D hypervolume of a spherical front, two threads.
    pts = np.abs(rng.standard_normal((300, 5)))
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    ref = np.zeros(5)
    calls = max(2, int(40 * scale))
    t0 = time.perf_counter()
    values = [pcrl_core.hypervolume(pts, ref, threads=2) for _ in range(calls)]
    dt = time.perf_counter() - t0
    out["hypervolume d=5 n=300 threads=2"] = (calls / dt, digest(np.array(values)))
    # Gram matrix of a large float32 J (the pool's automatic thread count).
    J = rng.standard_normal((6, 1 << 20)).astype(np.float32)
    calls = max(2, int(40 * scale))
    t0 = time.perf_counter()
    for _ in range(calls):
        G = pcrl_core.gram(J)
    dt = time.perf_counter() - t0
    out["gram m=6 B=2^20 float32"] = (calls / dt, digest(G))
    return out


def parse_variant(text: str) -> tuple[str, Path, dict]:
    """'name=dir[,KEY=VALUE...]' -> (name, dir, env)."""
    name, _, rest = text.partition("=")
    parts = rest.split(",")
    env = dict(p.split("=", 1) for p in parts[1:])
    return name, Path(parts[0]).resolve(), env


def run_variant(path: Path, env_extra: dict, scale: float, site_dir: str) -> dict:
    """Runs the worker in a subprocess that loads pcrl_core from `path`."""
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "PCRL_SPIN_US", "GOMP_SPINCOUNT")}
    env.update(env_extra)
    env["PYTHONPATH"] = os.pathsep.join([site_dir, str(path), str(REPO / "python")])
    proc = subprocess.run(
        [sys.executable, __file__, "--worker", str(scale)], env=env, capture_output=True, text=True, timeout=600
    )
    if proc.returncode != 0:
        raise RuntimeError(f"worker for {path} failed:\n{proc.stdout}\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variant", action="append", default=[], help="name=dir[,KEY=VALUE...] (repeatable)")
    parser.add_argument("--loads", type=int, nargs="+", default=[0, 1, 2], help="extra busy processes")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--scale", type=float, default=1.0, help="workload size factor")
    parser.add_argument("--quick", action="store_true", help="tiny CI run: agreement checks only")
    parser.add_argument("--out", type=Path, help="write all measurements as JSON")
    parser.add_argument("--worker", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        print(json.dumps(worker(args.worker)))
        return 0
    if args.quick:
        args.loads, args.repeats, args.scale = [0, 1], 1, 0.05
    variants = [parse_variant(v) for v in args.variant]
    if not variants:
        # Default: the module the running interpreter imports, as it is.
        import pcrl_core

        variants = [("current", Path(pcrl_core.__file__).resolve().parent, {})]
    results: dict = {}
    with tempfile.TemporaryDirectory() as site_dir:
        Path(site_dir, "sitecustomize.py").write_text(SITECUSTOMIZE)
        for load in args.loads:
            # Busy processes for this load level.
            busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(load)]
            try:
                time.sleep(0.2)
                for _ in range(args.repeats):
                    for name, path, env_extra in variants:
                        for workload, (rate, check) in run_variant(path, env_extra, args.scale, site_dir).items():
                            results.setdefault(workload, {}).setdefault(name, {}).setdefault(load, []).append(
                                (rate, check)
                            )
            finally:
                for p in busy:
                    p.kill()
                    p.wait()
    # Agreement: one checksum per workload, whatever the variant, threads or load.
    failures = []
    for workload, by_variant in results.items():
        checks = {c for per_load in by_variant.values() for runs in per_load.values() for _, c in runs}
        base = workload.split(" threads=")[0]
        if len(checks) != 1:
            failures.append(f"{workload}: {len(checks)} different results {sorted(checks)}")
        results[workload]["_check"] = sorted(checks)
        results[workload]["_base"] = base
    hopper = {c for w, v in results.items() if w.startswith("hopper") for c in v["_check"]}
    if len(hopper) != 1:
        failures.append(f"hopper: 1 and 2 threads differ ({sorted(hopper)})")
    # The table: median rate per variant and load.
    names = [v[0] for v in variants]
    header = f"{'workload':34s} {'load':>4s} " + " ".join(f"{n:>14s}" for n in names)
    print(header)
    for workload, by_variant in results.items():
        for load in args.loads:
            row = [statistics.median(r for r, _ in by_variant[n][load]) for n in names]
            print(f"{workload:34s} {load:4d} " + " ".join(f"{x:14.1f}" for x in row))
    if args.out:
        args.out.write_text(
            json.dumps(
                {"loads": args.loads, "repeats": args.repeats, "scale": args.scale, "results": results},
                indent=1,
                default=str,
            )
        )
    if failures:
        print("AGREEMENT FAILED:\n  " + "\n  ".join(failures), file=sys.stderr)
        return 1
    print("agreement: every workload gave identical results for every variant, thread count and load")
    return 0


if __name__ == "__main__":
    sys.exit(main())
