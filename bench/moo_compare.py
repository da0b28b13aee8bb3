"""Times pcrl_core.preco_direction against a straightforward numpy PreCo in the same run.

The numpy version is what one would write without pcrl: G = J @ J.T, Frank-Wolfe with exact
line search on min_w ||J^T (w + lam u)||^2 over the simplex (the usual MGDA settings: stop at a
duality gap of 1e-8 relative or 250 iterations), then d = J.T @ c. Agreement is checked exactly
as far as Frank-Wolfe's inexactness allows: d is the min-norm point of a convex set, so for the
numpy point ||d_np - d||^2 <= ||d_np||^2 - ||d||^2 must hold, and pcrl's norm must not be larger.

    python bench/moo_compare.py [--quick]
    python bench/moo_compare.py --torch [--repeats 21]

--torch runs only the float32 comparison at large B (issue 20 item 4): pcrl's mgda_direction and
preco_direction on a float32 J (m, B = 1e6) against a plain torch ``G = J @ J.T`` plus ``d = w @ J``
(float32 GEMM/GEMV), each thread count in its own process (OMP_NUM_THREADS sets both pcrl's and
torch's threads), the two interleaved call by call, in wall time and in process CPU time (on a
loaded machine the CPU time is the steadier figure; with 2 threads it adds both threads' time); and
the error of G and d of both against a long-double reference.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

import pcrl_core as pc


def psi_grad_numpy(p, v):
    s = p > 0
    return np.max(v[s] / p[s]) * p - v


def frank_wolfe_numpy(G, b, tol=1e-8, max_iter=250):
    """min w^T G w + 2 b^T w on the simplex: Frank-Wolfe with exact line search."""
    m = len(G)
    w = np.full(m, 1.0 / m)
    scale = max(np.max(np.diag(G)), 1e-300)
    for _ in range(max_iter):
        q = G @ w + b
        j = int(np.argmin(q))
        gap = w @ q - q[j]
        if gap <= tol * scale:
            break
        s = np.zeros(m)
        s[j] = 1.0
        dvec = s - w
        curv = dvec @ G @ dvec
        step = 1.0 if curv <= 0 else min(1.0, gap / curv)
        w = w + step * dvec
    return w


def preco_numpy(J, p, lam, v):
    Jd = J.astype(np.float64, copy=False)
    G = Jd @ Jd.T
    u = psi_grad_numpy(p, v)
    w = frank_wolfe_numpy(G, lam * G @ u)
    c = w + lam * u
    return (Jd.T @ c).astype(J.dtype, copy=False), c


def median_time(f, reps, inner):
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(inner):
            f()
        times.append((time.perf_counter() - t0) / inner)
    return statistics.median(times)


def inner_for(f, target):
    t0 = time.perf_counter()
    f()
    one = time.perf_counter() - t0
    return max(1, int(target / max(one, 1e-9)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions and no B = 1e6")
    ap.add_argument("--torch", action="store_true", help="only the float32 comparison with torch at large B")
    ap.add_argument("--repeats", type=int, default=21, help="timed calls per case of --torch (median)")
    ap.add_argument("--torch-worker", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.torch_worker:
        return torch_worker(args.repeats)
    if args.torch:
        return torch_float32(args.repeats)
    sizes = [256, 10_000] if args.quick else [256, 10_000, 1_000_000]
    reps, target = (5, 0.02) if args.quick else (9, 0.1)
    print(
        f"{'dtype':7s} {'m':>2s} {'B':>8s}  {'pcrl_us':>10s}  {'numpy_us':>10s}  {'speedup':>7s}  "
        f"{'max|dd|/max|d|':>14s}"
    )
    worst = 0.0
    for m in (2, 4, 6):
        for B in sizes:
            for dtype in (np.float32, np.float64):
                rng = np.random.default_rng(m * 100 + B)
                J = (rng.normal(size=(m, B)) + rng.normal(size=(1, B))).astype(dtype)
                p = rng.dirichlet(np.ones(m))
                v = rng.normal(1.0, 1.0, m)
                lam = 1.0
                d_pc, c_pc = pc.preco_direction(J, p, lam, v, return_coeffs=True)
                d_np, c_np = preco_numpy(J, p, lam, v)
                assert d_pc.dtype == J.dtype
                # Agreement in double from the coefficients (d = J^T c exactly in both).
                Jd = J.astype(np.float64)
                x_pc, x_np = Jd.T @ c_pc, Jd.T @ c_np
                n_pc, n_np = x_pc @ x_pc, x_np @ x_np
                slack = 1e-9 * max(n_np, np.max(np.sum(Jd * Jd, axis=1)))
                assert n_pc <= n_np + slack, (m, B, dtype, n_pc, n_np)
                assert np.sum((x_np - x_pc) ** 2) <= n_np - n_pc + slack, (m, B, dtype)
                rtol = 1e-5 if dtype == np.float32 else 1e-12
                assert np.max(np.abs(d_pc - x_pc)) <= rtol * (1 + np.max(np.abs(x_pc)))
                err = float(np.max(np.abs(x_pc - x_np)) / np.max(np.abs(x_np)))
                worst = max(worst, err)
                f_pc = lambda: pc.preco_direction(J, p, lam, v)
                f_np = lambda: preco_numpy(J, p, lam, v)
                t_pc = median_time(f_pc, reps, inner_for(f_pc, target))
                t_np = median_time(f_np, reps, inner_for(f_np, target))
                name = "float32" if dtype == np.float32 else "float64"
                print(
                    f"{name:7s} {m:2d} {B:8d}  {t_pc * 1e6:10.2f}  {t_np * 1e6:10.2f}  {t_np / t_pc:7.1f}  {err:14.2e}",
                    flush=True,
                )
    print(f"# all directions agree within Frank-Wolfe's accuracy (worst max|dd|/max|d| {worst:.2e})")
    grouped(reps, target, args.quick)


def grouped(reps, target, quick):
    """The PPO loop's call: one batch mixing G preferences, fused versus a Python loop of per-group calls."""
    print()
    print(f"{'m':>2s} {'G':>4s} {'B':>8s}  {'fused_us':>10s}  {'loop_us':>10s}  {'speedup':>7s}")
    cases = [(4, 8, 2048), (4, 64, 16384)] if quick else [(4, 8, 2048), (4, 64, 16384), (6, 100, 1_000_000)]
    for m, ng, B in cases:
        rng = np.random.default_rng(B)
        J = rng.normal(size=(m, B)) + rng.normal(size=(1, B))
        groups = np.sort(rng.integers(0, ng, B))
        P = rng.dirichlet(np.ones(m), ng)
        V = rng.normal(1.0, 1.0, (ng, m))
        cols = [np.flatnonzero(groups == g) for g in range(ng)]

        def loop():
            d = np.empty(B)
            for g in range(ng):
                d[cols[g]] = pc.preco_direction(np.ascontiguousarray(J[:, cols[g]]), P[g], 1.0, V[g])
            return d

        fused = lambda: pc.group_directions("preco", J, groups, P, V, lam=1.0)[0]
        np.testing.assert_allclose(fused(), loop(), rtol=1e-12, atol=1e-12)
        t_f = median_time(fused, reps, inner_for(fused, target))
        t_l = median_time(loop, reps, inner_for(loop, target))
        print(f"{m:2d} {ng:4d} {B:8d}  {t_f * 1e6:10.1f}  {t_l * 1e6:10.1f}  {t_l / t_f:7.1f}", flush=True)


TORCH_CASES = [(2, 1_000_000), (4, 1_000_000), (6, 1_000_000), (4, 10_000_000)]


def reference(J, c):
    """G = J J^T and d = J^T c in long double (80-bit on x86: exact products, 64-bit sums)."""
    Jl = J.astype(np.longdouble)
    G = Jl @ Jl.T
    d = c.astype(np.longdouble) @ Jl
    return G, d


def rel_err(x, ref):
    """max |x - ref| / max |ref|, in long double."""
    ref = np.asarray(ref, dtype=np.longdouble)
    return float(np.max(np.abs(np.asarray(x, dtype=np.longdouble) - ref)) / np.max(np.abs(ref)))


def interleaved(fns, repeats):
    """Median wall and process-CPU seconds per call of each function, called round-robin (one warm-up call each)."""
    for f in fns:
        f()
    wall = [[] for _ in fns]
    cpu = [[] for _ in fns]
    for _ in range(repeats):
        for k, f in enumerate(fns):
            c0, t0 = time.process_time(), time.perf_counter()
            f()
            wall[k].append(time.perf_counter() - t0)
            cpu[k].append(time.process_time() - c0)
    return [statistics.median(t) for t in wall], [statistics.median(t) for t in cpu]


def torch_worker(repeats):
    """One thread count (OMP_NUM_THREADS): times and errors of pcrl and torch, as JSON lines."""
    import torch

    for m, B in TORCH_CASES:
        rng = np.random.default_rng(m * 7 + B)
        J = (rng.normal(size=(m, B)) + rng.normal(size=(1, B))).astype(np.float32)
        Jt = torch.from_numpy(J)
        p = rng.dirichlet(np.ones(m))
        v = rng.normal(1.0, 1.0, m)
        # The weights both sides combine with: pcrl's MGDA coefficients (torch skips the solve).
        _, c = pc.mgda_direction(J, return_coeffs=True)
        wt = torch.from_numpy(c.astype(np.float32))

        def torch_direction():
            G = Jt @ Jt.T
            return G, wt @ Jt

        f_mgda = lambda: pc.mgda_direction(J)
        f_preco = lambda: pc.preco_direction(J, p, 1.0, v)
        f_gram = lambda: pc.gram(J)
        f_tgram = lambda: Jt @ Jt.T
        t, tc = interleaved([f_mgda, f_preco, torch_direction, f_gram, f_tgram], repeats)
        # Errors against long double: G, and d = J^T c with the same c on both sides.
        G_ref, d_ref = reference(J, c)
        G_t, d_t = torch_direction()
        row = {
            "m": m,
            "B": B,
            "threads": torch.get_num_threads(),
            "mgda_ms": t[0] * 1e3,
            "preco_ms": t[1] * 1e3,
            "torch_ms": t[2] * 1e3,
            "gram_ms": t[3] * 1e3,
            "torch_gram_ms": t[4] * 1e3,
            "mgda_cpu_ms": tc[0] * 1e3,
            "torch_cpu_ms": tc[2] * 1e3,
            "G_err_pcrl": rel_err(pc.gram(J), G_ref),
            "G_err_torch": rel_err(G_t.double().numpy(), G_ref),
            "d_err_pcrl": rel_err(pc.mgda_direction(J), d_ref),
            "d_err_torch": rel_err(d_t.double().numpy(), d_ref),
        }
        print(json.dumps(row), flush=True)
    return 0


def torch_float32(repeats):
    """Runs torch_worker with 1 and 2 threads and prints one table."""
    print(f"# load average {os.getloadavg()}")
    print(
        f"{'thr':>3s} {'m':>2s} {'B':>8s}  {'mgda_ms':>8s} {'preco_ms':>8s} {'torch_ms':>8s} {'torch/mgda':>10s}  "
        f"{'gram_ms':>8s} {'tgram_ms':>8s}  {'G_err pcrl':>10s} {'G_err torch':>11s}  {'d_err pcrl':>10s} "
        f"{'d_err torch':>11s}  {'mgda_cpu':>8s} {'torch_cpu':>9s} {'cpu ratio':>9s}"
    )
    for threads in (1, 2):
        env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
        cmd = [sys.executable, __file__, "--torch-worker", str(threads), "--repeats", str(repeats)]
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            r = json.loads(line)
            print(
                f"{r['threads']:3d} {r['m']:2d} {r['B']:8d}  {r['mgda_ms']:8.3f} {r['preco_ms']:8.3f} "
                f"{r['torch_ms']:8.3f} {r['torch_ms'] / r['mgda_ms']:10.2f}  {r['gram_ms']:8.3f} "
                f"{r['torch_gram_ms']:8.3f}  {r['G_err_pcrl']:10.1e} {r['G_err_torch']:11.1e}  "
                f"{r['d_err_pcrl']:10.1e} {r['d_err_torch']:11.1e}  {r['mgda_cpu_ms']:8.3f} {r['torch_cpu_ms']:9.3f} "
                f"{r['torch_cpu_ms'] / r['mgda_cpu_ms']:9.2f}",
                flush=True,
            )
    print(f"# load average {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    main()
