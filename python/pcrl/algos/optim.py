"""The optimizer step and the float environment of pcrl's trainers.

``adam_step`` is ``torch.optim.Adam.step`` for the trainers' fused Adam with fewer Python round
trips: the same functional kernel on the optimizer's own state tensors, without the step wrapper's
hooks, profiler records and per-step state initialisation (bit for bit the same result; the tests
compare). ``flush_denormals`` is the scope in which a trainer runs its rounds (see its doc).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch
from torch.optim.adam import adam as _functional_adam


def adam_step(opt: torch.optim.Adam) -> None:
    """One step of a fused ``torch.optim.Adam`` (every parameter with a gradient), as ``opt.step()`` computes it.

    Before the optimizer has state for every parameter (its first step, or a parameter without a
    gradient) this is ``opt.step()`` itself.
    """
    for group in opt.param_groups:
        params = group["params"]
        states = [opt.state.get(p) for p in params]
        if (
            not group["fused"]
            or any(s is None or "exp_avg" not in s for s in states)
            or any(p.grad is None for p in params)
        ):
            opt.step()
            return
    for group in opt.param_groups:
        params = group["params"]
        states = [opt.state[p] for p in params]
        beta1, beta2 = group["betas"]
        _functional_adam(
            params,
            [p.grad for p in params],
            [s["exp_avg"] for s in states],
            [s["exp_avg_sq"] for s in states],
            [s["max_exp_avg_sq"] for s in states] if group["amsgrad"] else [],
            [s["step"] for s in states],
            fused=True,
            amsgrad=group["amsgrad"],
            beta1=beta1,
            beta2=beta2,
            lr=group["lr"],
            weight_decay=group["weight_decay"],
            eps=group["eps"],
            maximize=group["maximize"],
            decoupled_weight_decay=group["decoupled_weight_decay"],
        )


def denormals_flushed() -> bool:
    """Whether this thread's float unit flushes denormals to zero (a probe: 2 x 1e-39 in float32)."""
    return float(torch.tensor([1e-39], dtype=torch.float32).mul(2.0)[0]) == 0.0


@contextlib.contextmanager
def flush_denormals() -> Iterator[bool]:
    """Runs the block with denormal floats flushed to zero (``torch.set_flush_denormal(True)``), then restores.

    Adam's moment estimates of parameters whose gradient stays zero (dead ReLU units) decay
    geometrically into float32's denormal range (below 1.18e-38), where every element-wise op on
    them runs several times slower on x86; a long run then slows down round by round
    (bench/RESULTS.md, issue 20). Flushing makes such values zero: the update of those entries is
    then exactly zero instead of a denormal (below 1e-38 in a parameter update of size lr, so no
    result that is not already zero to float32's precision changes by more than a denormal).
    The caller's setting is read before and restored after, so code around pcrl's training keeps
    its own. The setting is per thread (the CPU's MXCSR register): it covers the calling thread,
    which runs every op of a one-thread run. Yields whether flushing is on (False where the CPU
    does not support it).
    """
    before = denormals_flushed()
    on = torch.set_flush_denormal(True)
    try:
        yield on
    finally:
        torch.set_flush_denormal(before)


__all__ = ["adam_step", "denormals_flushed", "flush_denormals"]
