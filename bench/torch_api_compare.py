"""Time and memory of pcrl.torch.backward (output level) against parameter-level multi-objective updates.

One training step's gradient on a ~6.3M-parameter MLP (512 -> 2048 -> 2048 -> 512 -> m heads
of 8 outputs, batch 256) with m objectives (per-head gains 1 - ||y_hat - y||^2 / 8, to maximize):

- ``plain``: ``(-(p . objectives)).backward()``, one backward (the floor);
- ``pcrl.torch preco`` / ``pcrl.torch mgda``: ``pcrl.torch.backward`` (J of size m x (256*8m) at
  the outputs, the core's direction, one backward of -d through the model), with the vectorized
  Jacobian (default) and with one backward per objective (``jacobian_mode="loop"``);
- ``param-level mgda (core)`` / ``param-level preco (core)``: m backward passes to the
  parameters, the (m, |theta|) parameter Jacobian, the core's direction on it, written to .grad;
- ``torchjd mgda``: TorchJD's ``autojac.backward`` on the losses -objectives and
  ``jac_to_grad(params, MGDA())`` (only when ``import torchjd`` works: ``pip install torchjd``).

Times: median over ``--repeats`` steps (after warm-up) of each case, cases interleaved
round-robin in one process. Memory: each case in a fresh subprocess, peak resident memory
(VmHWM) of its steps minus the resident memory before them (model, data, forward-free), so
the forward's activations (common to every case) are included. The Jacobian-only table times
the m x B output-level Jacobian three ways (one vectorized backward, ``jacobian_mode="batched"``;
one backward per objective, ``"loop"``; ``torch.func.jacrev`` on the objectives as a function
of the outputs) on three objective graphs, for m in ``--jacobian-m``.

    python bench/torch_api_compare.py [--m 2 4] [--repeats 15] [--threads 1] [--quick]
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
import torch

import pcrl.torch
import pcrl_core

try:
    import torchjd
    from torchjd.aggregation import MGDA as TorchJDMGDA
    from torchjd.autojac import backward as torchjd_backward
    from torchjd.autojac import jac_to_grad
except ImportError:  # optional bench dependency
    torchjd = None

OUT_PER_HEAD = 8


def make_case(m: int, batch: int, seed: int = 0):
    """The model, a batch (x, y) and the preference of one benchmark setting."""
    torch.manual_seed(seed)
    model = torch.nn.Sequential(
        torch.nn.Linear(512, 2048),
        torch.nn.ReLU(),
        torch.nn.Linear(2048, 2048),
        torch.nn.ReLU(),
        torch.nn.Linear(2048, 512),
        torch.nn.ReLU(),
        torch.nn.Linear(512, m * OUT_PER_HEAD),
    )
    x = torch.randn(batch, 512)
    y = torch.randn(batch, m, OUT_PER_HEAD)
    p = np.full(m, 1.0 / m)
    p[0] += 0.1
    p[1] -= 0.1
    return model, x, y, p


def objectives_of(out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """(m,) batch-mean gains of the m heads."""
    pred = out.reshape(y.shape)
    return 1.0 - ((pred - y) ** 2).mean(dim=(0, 2))


def param_level(model, x, y, p, method: str) -> None:
    """m backward passes to the parameters, the core's direction on the (m, |theta|) Jacobian, into .grad."""
    params = [q for q in model.parameters()]
    obj = objectives_of(model(x), y)
    m = obj.shape[0]
    J = torch.empty(m, sum(q.numel() for q in params))
    for i in range(m):
        gs = torch.autograd.grad(obj[i], params, retain_graph=i + 1 < m)
        torch.cat([g.reshape(-1) for g in gs], out=J[i])
    v = obj.detach().double().numpy()
    if method == "mgda":
        d = pcrl_core.mgda_direction(J.numpy())
    else:
        d = pcrl_core.preco_direction(J.numpy(), p, 1.0, v)
    d = torch.from_numpy(d)
    offset = 0
    for q in params:
        g = -d[offset : offset + q.numel()].reshape(q.shape)
        q.grad = g if q.grad is None else q.grad + g
        offset += q.numel()


def run_case(name: str, model, x, y, p) -> None:
    """One gradient step of a case (gradients accumulated into .grad)."""
    if name == "plain":
        obj = objectives_of(model(x), y)
        (-(obj @ torch.as_tensor(p, dtype=obj.dtype))).backward()
    elif name.startswith("pcrl.torch"):
        _, method, mode = name.split()
        out = model(x)
        obj = objectives_of(out, y)
        pcrl.torch.backward(obj, out, p, method, lam=1.0, v=obj.detach().double().numpy(), jacobian_mode=mode)
    elif name.startswith("param-level"):
        param_level(model, x, y, p, name.split()[1])
    elif name == "torchjd mgda":
        losses = -objectives_of(model(x), y)
        torchjd_backward([losses[i] for i in range(losses.shape[0])])
        jac_to_grad(list(model.parameters()), TorchJDMGDA())
    else:
        raise ValueError(f"case: unknown {name!r}")


def cases() -> list[str]:
    """The case names (TorchJD's only when it imports)."""
    names = [
        "plain",
        "pcrl.torch preco batched",
        "pcrl.torch mgda batched",
        "pcrl.torch mgda loop",
        "param-level mgda (core)",
        "param-level preco (core)",
    ]
    return names + (["torchjd mgda"] if torchjd is not None else [])


def core_name(name: str) -> str:
    """The run_case name of a displayed case."""
    return name.replace(" (core)", "")


def flat_grad(model) -> torch.Tensor:
    """All parameter gradients as one vector."""
    return torch.cat([q.grad.reshape(-1) for q in model.parameters()])


def time_cases(m: int, batch: int, repeats: int, warmup: int) -> dict[str, float]:
    """Median seconds per step of every case, interleaved round-robin."""
    model, x, y, p = make_case(m, batch)
    times: dict[str, list[float]] = {name: [] for name in cases()}
    for r in range(warmup + repeats):
        for name in cases():
            model.zero_grad(set_to_none=True)
            t = time.perf_counter()
            run_case(core_name(name), model, x, y, p)
            elapsed = time.perf_counter() - t
            if r >= warmup:
                times[name].append(elapsed)
    return {name: statistics.median(ts) for name, ts in times.items()}


def agreement(m: int, batch: int) -> dict[str, float]:
    """Cosines between the parameter gradients of the cases (same model, same batch)."""
    model, x, y, p = make_case(m, batch)
    grads = {}
    for name in cases():
        model.zero_grad(set_to_none=True)
        run_case(core_name(name), model, x, y, p)
        grads[name] = flat_grad(model).double()

    def cos(a, b):
        return float(a @ b / (a.norm() * b.norm()))

    out = {
        "pcrl.torch mgda batched vs loop": cos(grads["pcrl.torch mgda batched"], grads["pcrl.torch mgda loop"]),
        "pcrl.torch mgda vs param-level mgda": cos(grads["pcrl.torch mgda batched"], grads["param-level mgda (core)"]),
        "pcrl.torch preco vs param-level preco": cos(
            grads["pcrl.torch preco batched"], grads["param-level preco (core)"]
        ),
    }
    if torchjd is not None:
        out["torchjd mgda vs param-level mgda (core)"] = cos(grads["torchjd mgda"], grads["param-level mgda (core)"])
    return out


def rss_kib(field: str) -> int:
    """A VmRSS / VmHWM line of /proc/self/status in KiB."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"/proc/self/status has no {field}")


def reset_peak() -> None:
    """Resets VmHWM to the current RSS (Linux: write 5 to /proc/self/clear_refs)."""
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


def memory_of(name: str, m: int, batch: int, steps: int) -> dict[str, float]:
    """Peak extra resident memory (MiB) of a case's steps, run in this (fresh) process."""
    model, x, y, p = make_case(m, batch)
    # One warm-up step first: lazy initializations (thread pools, kernels) are not the case's memory.
    run_case(core_name(name), model, x, y, p)
    model.zero_grad(set_to_none=True)
    before = rss_kib("VmRSS")
    reset_peak()
    for _ in range(steps):
        model.zero_grad(set_to_none=True)
        run_case(core_name(name), model, x, y, p)
    return {"case": name, "extra_mib": (rss_kib("VmHWM") - before) / 1024.0}


def memory_cases(m: int, batch: int, steps: int) -> dict[str, float]:
    """memory_of every case, each in its own subprocess."""
    out = {}
    for name in cases():
        proc = subprocess.run(
            [
                sys.executable,
                __file__,
                "--memory-case",
                name,
                "--m",
                str(m),
                "--batch",
                str(batch),
                "--steps",
                str(steps),
                "--threads",
                str(torch.get_num_threads()),
            ],
            capture_output=True,
            text=True,
            check=True,
        )
        out[name] = json.loads(proc.stdout.strip().splitlines()[-1])["extra_mib"]
    return out


def jacobian_graphs(m: int, gen: torch.Generator):
    """Three objective graphs over fresh outputs: (name, objective function of the outputs, outputs)."""
    logits = torch.randn(64, 8, 8, generator=gen)
    tokens = torch.randint(0, 8, (64, 8), generator=gen)
    adv = torch.randn(64, m, generator=gen)
    heads = torch.randn(256, m * OUT_PER_HEAD, generator=gen)
    y = torch.randn(256, m, OUT_PER_HEAD, generator=gen)
    mixed = torch.randn(256, 16, generator=gen)
    W = torch.randn(m, 16, generator=gen)

    def policy_gradient(o):  # the LM example's per-sample surrogates (eq. 29-31)
        log_pi = torch.log_softmax(o, -1).gather(-1, tokens.unsqueeze(-1)).squeeze(-1)
        return (log_pi.mean(1, keepdim=True) * adv).mean(0)

    def regression(o):  # this bench's per-head gains
        return objectives_of(o, y)

    def mixing(o):  # every objective reads every output
        return torch.stack([torch.tanh(o @ W[i]).mean() - 0.01 * i * (o**2).mean() for i in range(m)])

    return [
        ("policy-gradient (64x8x8 logits)", policy_gradient, logits),
        (f"per-head regression (256x{m * OUT_PER_HEAD})", regression, heads),
        ("mixing (256x16)", mixing, mixed),
    ]


def time_jacobian(ms: list[int], repeats: int) -> list[tuple[str, int, dict[str, float]]]:
    """Median seconds of the output-level Jacobian alone, three ways, on three objective graphs."""
    rows = []
    for m in ms:
        for name, fn, base in jacobian_graphs(m, torch.Generator().manual_seed(m)):
            results: dict[str, list[float]] = {"vectorized": [], "loop": [], "jacrev": []}
            for r in range(repeats + 2):
                for how in results:
                    out = base.clone().requires_grad_()
                    t = time.perf_counter()
                    if how == "jacrev":
                        torch.func.jacrev(fn)(out.detach())
                    else:
                        pcrl.torch.jacobian(fn(out), out, mode="batched" if how == "vectorized" else "loop")
                    if r >= 2:
                        results[how].append(time.perf_counter() - t)
            rows.append((name, m, {how: statistics.median(ts) for how, ts in results.items()}))
    return rows


def main() -> int:
    """Prints the tables (markdown)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--m", type=int, nargs="+", default=[2, 4], help="numbers of objectives")
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument(
        "--jacobian-m",
        type=int,
        nargs="+",
        default=[2, 3, 4, 6],
        help="numbers of objectives of the Jacobian-only table",
    )
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--steps", type=int, default=3, help="steps per memory measurement")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1: steadier on a shared machine)")
    parser.add_argument("--quick", action="store_true", help="3 repeats, m = 2 only")
    parser.add_argument("--memory-case", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.memory_case:
        print(json.dumps(memory_of(args.memory_case, args.m[0], args.batch, args.steps)))
        return 0
    if args.quick:
        args.repeats, args.m, args.jacobian_m = 3, [2], [2]
    n_params = sum(q.numel() for q in make_case(2, args.batch)[0].parameters())
    print(
        f"torch {torch.__version__}, threads {torch.get_num_threads()}, "
        f"torchjd {getattr(torchjd, '__version__', 'installed') if torchjd else 'not installed'}, "
        f"load average {os.getloadavg()[0]:.1f}, batch {args.batch}, ~{n_params / 1e6:.2f}M parameters"
    )
    for m in args.m:
        times = time_cases(m, args.batch, args.repeats, warmup=2)
        memory = memory_cases(m, args.batch, args.steps)
        B = args.batch * m * OUT_PER_HEAD
        n_m = sum(q.numel() for q in make_case(m, args.batch)[0].parameters())
        print(
            f"\nm = {m}: output-level J {m} x {B} ({m * B * 4 / 2**10:.0f} KiB float32), "
            f"parameter-level J {m} x {n_m} ({m * n_m * 4 / 2**20:.0f} MiB float32)\n"
        )
        print("| case | median ms / step | x plain | peak extra MiB |")
        print("|---|---:|---:|---:|")
        for name in cases():
            print(f"| {name} | {times[name] * 1e3:.1f} | {times[name] / times['plain']:.2f} | {memory[name]:.0f} |")
        print("\n| gradients compared | cosine |")
        print("|---|---:|")
        for name, value in agreement(m, args.batch).items():
            print(f"| {name} | {value:.6f} |")
    # The Jacobian alone: one vectorized backward, one backward per objective, torch.func.jacrev.
    print("\n| objectives | m | vectorized us | loop us | jacrev us | loop / vectorized |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, m, t in time_jacobian(args.jacobian_m, 4 * args.repeats):
        print(
            f"| {name} | {m} | {t['vectorized'] * 1e6:.0f} | {t['loop'] * 1e6:.0f} | {t['jacrev'] * 1e6:.0f} | "
            f"{t['loop'] / t['vectorized']:.2f} |"
        )
    print(f"\nload average at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
