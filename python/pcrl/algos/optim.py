"""The optimizer step and the float environment of pcrl's trainers.

``adam_step`` is ``torch.optim.Adam.step`` for the trainers' fused Adam with fewer Python round
trips: the fused kernel called directly on the optimizer's own state tensors, without the step
wrapper's hooks, profiler records, per-step state initialisation and device grouping (bit for bit
the same result; the tests compare). ``adam_steps`` steps several optimizers (PPO's actor and
critic) in one kernel call. ``flush_denormals`` is the scope in which a trainer runs its rounds (see its doc).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch


def _fused_group_lists(opt: torch.optim.Adam) -> list[tuple[dict, list[torch.Tensor], list[dict]]] | None:
    """Each param group of ``opt`` with its parameters and their states, or None where ``opt.step()`` must run.

    None: the optimizer is not fused, uses amsgrad or decoupled weight decay, has no state yet for
    a parameter (its first step), or a parameter has no gradient.
    """
    groups = []
    for group in opt.param_groups:
        params = group["params"]
        if not group["fused"] or group["amsgrad"] or group["decoupled_weight_decay"]:
            return None
        states = [opt.state.get(p) for p in params]
        if any(s is None or "exp_avg" not in s for s in states) or any(p.grad is None for p in params):
            return None
        groups.append((group, params, states))
    return groups


def adam_steps(*opts: torch.optim.Adam) -> None:
    """One step of each fused ``torch.optim.Adam`` in ``opts``, as their ``opt.step()`` compute it, in one kernel call.

    Param groups with equal hyper-parameters (lr, betas, eps, weight decay, maximize) across the
    optimizers share one ``torch._fused_adam_`` call (and one step-counter increment): the kernel
    updates every element on its own, so the result is each ``opt.step()``'s bit for bit (the
    tests compare). An optimizer that cannot take this path (see ``_fused_group_lists``) runs
    ``opt.step()`` itself.
    """
    # Param groups keyed by their hyper-parameters; each key becomes one kernel call.
    calls: dict[tuple, tuple[list, list, list, list, list]] = {}
    for opt in opts:
        groups = _fused_group_lists(opt)
        if groups is None:
            opt.step()
            continue
        for group, params, states in groups:
            beta1, beta2 = group["betas"]
            key = (
                float(group["lr"]),
                float(beta1),
                float(beta2),
                group["eps"],
                group["weight_decay"],
                group["maximize"],
            )
            lists = calls.setdefault(key, ([], [], [], [], []))
            lists[0].extend(params)
            lists[1].extend(p.grad for p in params)
            lists[2].extend(s["exp_avg"] for s in states)
            lists[3].extend(s["exp_avg_sq"] for s in states)
            lists[4].extend(s["step"] for s in states)
    for (lr, beta1, beta2, eps, weight_decay, maximize), (params, grads, avgs, avg_sqs, steps) in calls.items():
        torch._foreach_add_(steps, 1)
        torch._fused_adam_(
            params,
            grads,
            avgs,
            avg_sqs,
            [],
            steps,
            amsgrad=False,
            lr=lr,
            beta1=beta1,
            beta2=beta2,
            weight_decay=weight_decay,
            eps=eps,
            maximize=maximize,
            grad_scale=None,
            found_inf=None,
        )


def adam_step(opt: torch.optim.Adam) -> None:
    """One step of a fused ``torch.optim.Adam`` (every parameter with a gradient), as ``opt.step()`` computes it.

    Before the optimizer has state for every parameter (its first step, or a parameter without a
    gradient) this is ``opt.step()`` itself. ``adam_steps(opt)``.
    """
    adam_steps(opt)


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


__all__ = ["adam_step", "adam_steps", "denormals_flushed", "flush_denormals"]
