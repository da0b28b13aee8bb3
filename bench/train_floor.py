"""Training throughput against its FLOP floor: PCRL-PPO and PCRL-TD3 runs, wall / floor (issues 20 and 13).

For a trainer config the bench trains the run (the trainer's own ``run_round`` loop, no
evaluation, no run directory) several times and reports its time against a floor:

- Counting pass (untimed). The run is trained once under a torch dispatch mode that records every
  matrix product torch executes (``mm``, ``addmm``, ``bmm``, ``baddbmm``: the forward layers,
  autograd's backward products and the hand-written passes of ``TwinCritic``) with its shapes, so
  the FLOPs are those of the actual layer shapes: 2 per weight per sample forward, and 2x that
  backward where a backward pass computes both the weight and the input gradient. Products are
  split by phase: the updates (``Trainer._update`` of PPO, ``Trainer.update`` of TD3) and the
  rest (PPO's rollout forwards, TD3's exploration forwards).
- Rate. Each recorded shape is timed on its own in the same process (random float32 operands,
  one thread), between the timed repeats, so the floor is the time this core needs for exactly
  those products: floor = sum over shapes of (count x seconds per product), the median rate.
- Timed repeats. The run is trained ``--repeats`` times from scratch (same seed: the same work
  each time); the CPU time of the process (``time.process_time``) and the wall time of the whole
  run and of its updates are recorded, and their medians are reported. On a busy machine the CPU
  time is the one to read (wall time includes the time other processes hold the core).

The ratio wall / floor (here: CPU time / floor) is 1 for a run that does nothing but its
network products at the rate the core reaches on them; the rest is element-wise ops, the
optimizer, autograd's bookkeeping, Python, the env steps and the MOO core.

Cases (``--quick`` shrinks each to a few seconds for a check):
    fruit-tree     PPO, ``pcrl train fruit-tree --preset quick`` (1000 preferences; quick: 100)
    mo-reacher     PPO, MO-Reacher Table 12 networks, 40 preferences x 2 episodes x 250 steps (quick: 4 x 1)
    hopper-td3     TD3, ``pcrl train mo-hopper-2obj --preset quick`` with 3000 steps: 2000 updates (quick: 300)

``--minibatch`` times one PPO minibatch step in the variants the changes went through
(``minibatch_variants``). ``--compile`` times ``torch.compile`` against eager on TD3's TD pass and
PPO's minibatch step, with the compile time and whether the bits stay (``compile_check``).
``--denormals RUN`` measures instead what denormal floats in Adam's state cost: an element-wise
op on denormal and normal floats, then a (shortened) round continued from RUN's PPO checkpoint
with flush-to-zero off and on (``denormal_effect``).

Usage:
    python bench/train_floor.py [--case fruit-tree mo-reacher hopper-td3] [--repeats 3] [--threads 1] [--quick]
    python bench/train_floor.py --denormals runs/mo-reacher-4d-preco-s0 [--repeats 3] [--denormal-steps 100]
    python bench/train_floor.py --minibatch [--repeats 9]
    python bench/train_floor.py --compile [--repeats 3]
"""

from __future__ import annotations

import argparse
import collections
import copy
import os
import statistics
import time
from typing import Any

import torch
from torch.utils._python_dispatch import TorchDispatchMode

from pcrl.algos import algo_module
from pcrl.config import build_config

#: The matrix products recorded, by aten overload packet.
_MATMULS = {
    torch.ops.aten.mm: "mm",
    torch.ops.aten.addmm: "mm",
    torch.ops.aten.bmm: "bmm",
    torch.ops.aten.baddbmm: "bmm",
}

#: Case name -> (env, preset, settings, quick settings).
CASES: dict[str, tuple[str, str, dict[str, Any], dict[str, Any]]] = {
    "fruit-tree": ("fruit-tree", "quick", {}, {"num_preference_samples": 100}),
    "mo-reacher": (
        "mo-reacher",
        "quick",
        {"num_preference_samples": 40, "episodes_per_preference": 2},
        {"num_preference_samples": 10, "episodes_per_preference": 1, "max_episode_steps": 100},
    ),
    "hopper-td3": ("mo-hopper-2obj", "quick", {"total_steps": 3000}, {"total_steps": 1300}),
}


class MatmulRecorder(TorchDispatchMode):
    """Counts the matrix products torch executes, keyed by (phase, kind, batch, M, K, N)."""

    def __init__(self) -> None:
        super().__init__()
        self.counts: collections.Counter = collections.Counter()
        self.phase = "other"

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        # Record the shapes of a product, then run the op unchanged.
        kind = _MATMULS.get(func._overloadpacket)
        if kind is not None:
            a, b = (args[0], args[1]) if func._overloadpacket in (torch.ops.aten.mm, torch.ops.aten.bmm) else args[1:3]
            if kind == "mm":
                key = (self.phase, "mm", 1, a.shape[0], a.shape[1], b.shape[1])
            else:
                key = (self.phase, "bmm", a.shape[0], a.shape[1], a.shape[2], b.shape[2])
            self.counts[key] += 1
        return func(*args, **(kwargs or {}))


def make_trainer(case: str, quick: bool, seed: int = 0) -> Any:
    """The case's trainer, built from its config as ``pcrl train`` would."""
    env, preset, settings, quick_settings = CASES[case]
    overrides = {"seed": seed, "progress": False, **settings, **(quick_settings if quick else {})}
    config = build_config(env, preset, overrides)
    return algo_module(config.algo).Trainer(config)


def update_method(trainer: Any) -> str:
    """The name of the trainer's update method (the phase timed as "update")."""
    return "_update" if trainer.config.algo == "ppo" else "update"


def train(trainer: Any, recorder: MatmulRecorder | None = None) -> dict[str, float]:
    """Trains every round; returns the CPU and wall seconds of the run and of its updates."""
    name = update_method(trainer)
    inner = getattr(trainer, name)
    spent = {"update_cpu": 0.0, "update_wall": 0.0}

    def timed(*args: Any, **kwargs: Any) -> Any:
        # The update, timed, and labelled for the recorder.
        if recorder is not None:
            recorder.phase = "update"
        cpu, wall = time.process_time(), time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            spent["update_cpu"] += time.process_time() - cpu
            spent["update_wall"] += time.perf_counter() - wall
            if recorder is not None:
                recorder.phase = "other"

    setattr(trainer, name, timed)
    cpu, wall = time.process_time(), time.perf_counter()
    for r in range(trainer.num_rounds):
        trainer.run_round(r)
    spent["cpu"] = time.process_time() - cpu
    spent["wall"] = time.perf_counter() - wall
    trainer.close()
    return spent


def product_seconds(key: tuple, target: float = 0.02) -> float:
    """CPU seconds of one product of the key's shapes (random float32 operands, mean of a block)."""
    _, kind, batch, m, k, n = key
    if kind == "mm":
        a, b, out = torch.randn(m, k), torch.randn(k, n), torch.empty(m, n)
        op = lambda: torch.mm(a, b, out=out)  # noqa: E731
    else:
        a, b, out = torch.randn(batch, m, k), torch.randn(batch, k, n), torch.empty(batch, m, n)
        op = lambda: torch.bmm(a, b, out=out)  # noqa: E731
    for _ in range(3):
        op()
    # Enough calls for the block to take about `target` seconds.
    start = time.process_time()
    op()
    one = max(time.process_time() - start, 1e-7)
    calls = max(5, min(20000, int(target / one)))
    start = time.process_time()
    for _ in range(calls):
        op()
    return (time.process_time() - start) / calls


def flops_of(key: tuple) -> int:
    """FLOPs of one product (2 per multiply-add)."""
    _, _, batch, m, k, n = key
    return 2 * batch * m * k * n


def floors(counts: collections.Counter) -> dict[str, tuple[float, float]]:
    """Per phase and in all: (FLOPs, floor seconds) of the recorded products, each shape timed now."""
    out: dict[str, list[float]] = {"update": [0.0, 0.0], "other": [0.0, 0.0], "all": [0.0, 0.0]}
    for key, count in counts.items():
        seconds = product_seconds(key)
        for phase in (key[0], "all"):
            out[phase][0] += count * flops_of(key)
            out[phase][1] += count * seconds
    return {phase: (v[0], v[1]) for phase, v in out.items()}


def run_case(case: str, repeats: int, quick: bool) -> dict[str, Any]:
    """Counts the case's products, then times its repeats with a floor measurement after each."""
    recorder = MatmulRecorder()
    with recorder:
        train(make_trainer(case, quick), recorder)
    times: list[dict[str, float]] = []
    floor_runs: list[dict[str, tuple[float, float]]] = []
    for _ in range(repeats):
        times.append(train(make_trainer(case, quick)))
        floor_runs.append(floors(recorder.counts))
    med = {k: statistics.median(t[k] for t in times) for k in times[0]}
    floor = {p: statistics.median(f[p][1] for f in floor_runs) for p in ("update", "other", "all")}
    flops = {p: floor_runs[0][p][0] for p in ("update", "other", "all")}
    return {"case": case, "times": med, "floor": floor, "flops": flops, "shapes": len(recorder.counts)}


def denormal_fraction(trainer: Any) -> float:
    """The fraction of the trainer's Adam moment entries that are denormal floats."""
    tiny = torch.finfo(torch.float32).tiny
    total = denormal = 0
    for opt in (trainer.actor_opt, trainer.critic_opt):
        for state in opt.state.values():
            for name in ("exp_avg", "exp_avg_sq"):
                t = state[name]
                total += t.numel()
                denormal += int(((t != 0) & (t.abs() < tiny)).sum())
    return denormal / max(total, 1)


def elementwise_seconds(denormal: bool, flush: bool, n: int = 1 << 17, calls: int = 400) -> float:
    """CPU seconds of one in-place multiply-add (Adam's moment update) on n floats, all denormal or all normal."""
    value = 1e-39 if denormal else 1e-3
    x, g = torch.full((n,), value), torch.zeros(n)
    torch.set_flush_denormal(flush)
    try:
        start = time.process_time()
        for _ in range(calls):
            # Multiplying by 1 and adding 0 keeps the values where they are (denormal stays denormal).
            x.mul_(1.0).add_(g)
        return (time.process_time() - start) / calls
    finally:
        torch.set_flush_denormal(False)


def denormal_effect(run_dir: str, repeats: int, steps: int) -> None:
    """Denormals before/after: element-wise ops, then a round continued from a real run's checkpoint, flush off and on.

    The run's config and trainer state are loaded; the round is shortened to one episode of
    ``steps`` steps per env (the same networks, optimizers and their state). Each repeat reloads
    the checkpoint, so both variants start from the same denormal-laden Adam state.
    """
    from pcrl import io as pio
    from pcrl.loading import read_config

    print("element-wise x.mul_(1).add_(0) on 2^17 floats (us per call):")
    for denormal in (False, True):
        cells = [elementwise_seconds(denormal, flush) * 1e6 for flush in (False, True)]
        print(f"  {'denormal' if denormal else 'normal  '}: flush off {cells[0]:7.1f}  flush on {cells[1]:7.1f}")
    config = read_config(run_dir)
    config.algo_config.episodes_per_preference = 1
    config.max_episode_steps = steps
    state = pio.load_torch(f"{run_dir}/checkpoint.pt")["trainer"]
    times: dict[bool, list[float]] = {False: [], True: []}
    fractions: dict[bool, float] = {}
    for _ in range(repeats):
        for flush in (False, True):
            trainer = algo_module(config.algo).Trainer(config)
            # A deep copy: the optimizers adopt the loaded state tensors and update them in place.
            trainer.load_state_dict(copy.deepcopy(state))
            before = denormal_fraction(trainer)
            torch.set_flush_denormal(flush)
            try:
                start = time.process_time()
                trainer._run_round(10**6)
                times[flush].append(time.process_time() - start)
            finally:
                torch.set_flush_denormal(False)
            fractions[flush] = denormal_fraction(trainer)
            trainer.close()
    off, on = statistics.median(times[False]), statistics.median(times[True])
    print(f"{run_dir}: Adam state {before:.1%} denormal at the checkpoint")
    print(
        f"  round of {steps} steps x {config.algo_config.num_envs} envs, CPU s (median of {repeats}): "
        f"flush off {off:.2f} (denormal after {fractions[False]:.1%}), flush on {on:.2f} "
        f"(after {fractions[True]:.1%}); off / on {off / on:.2f}"
    )


def minibatch_variants(repeats: int, calls: int = 50) -> None:
    """One PPO minibatch step (Fruit-Tree quick's networks, 100 rows) in four variants, interleaved, with its floor.

    before: autograd through ``actor_objective`` and the critic loss, two backward passes, Adam's
    per-parameter loop (``foreach=False``, the old default path); +fused: the same with fused Adam;
    +one backward: both losses in one backward pass; written out: ``mlp_forward`` /
    ``mlp_backward`` / ``actor_objective_grad`` and ``adam_step`` (what ``Trainer._update`` runs).
    The floor is the step's recorded products, each shape timed alone (as for the runs).
    """
    from pcrl.algos import ppo
    from pcrl.algos.networks import mlp_backward, mlp_forward, mlp_layers
    from pcrl.algos.optim import adam_step

    trainer = make_trainer("fruit-tree", quick=True)
    gen = torch.Generator().manual_seed(0)
    obs = torch.stack((torch.randint(0, 7, (100,)).float(), torch.zeros(100)), -1)
    prefs = torch.full((100, trainer.config.reward_dim), 1.0 / trainer.config.reward_dim)
    actions = torch.randint(0, trainer.num_actions, (100,), generator=gen)
    probs_old = torch.full((100,), 0.5)
    d, returns = torch.randn(100, generator=gen), torch.randn(100, trainer.config.reward_dim, generator=gen)
    hp = trainer.hp
    actor, critic = trainer.actor, trainer.critic
    x_a, x_c = actor.inputs(obs, prefs), critic.inputs(obs, prefs)
    opts = {
        "loop": [torch.optim.Adam(n.parameters(), lr=hp.lr, foreach=False) for n in (actor, critic)],
        "fused": [torch.optim.Adam(n.parameters(), lr=hp.lr, fused=True) for n in (actor, critic)],
    }

    def autograd_step(kind: str, one_backward: bool) -> None:
        # The pre-change minibatch step (actor first, then the critic), or with one backward pass.
        objective, _ = ppo.actor_objective(actor, x_a, actions, probs_old, d, hp.clip_eps, hp.entropy_coef)
        a_opt, c_opt = opts[kind]
        if not one_backward:
            a_opt.zero_grad(set_to_none=True)
            (-objective).backward()
            a_opt.step()
        loss = hp.value_coef * ((critic.body(x_c) - returns) ** 2).sum(-1).mean()
        c_opt.zero_grad(set_to_none=True)
        if one_backward:
            a_opt.zero_grad(set_to_none=True)
            (loss - objective).backward()
            a_opt.step()
        else:
            loss.backward()
        c_opt.step()

    def written_step() -> None:
        # The step as Trainer._update runs it.
        a_layers, c_layers = mlp_layers(actor.body), mlp_layers(critic.body)
        logits, a_in = mlp_forward(a_layers, x_a, keep=True)
        _, _, grad = ppo.actor_objective_grad(logits, actions, probs_old, d, hp.clip_eps, hp.entropy_coef)
        values, c_in = mlp_forward(c_layers, x_c, keep=True)
        error = values - returns
        mlp_backward(c_layers, c_in, error.mul_(2.0 * hp.value_coef / error.shape[0]))
        mlp_backward(a_layers, a_in, grad.neg_())
        adam_step(opts["fused"][0])
        adam_step(opts["fused"][1])

    variants = {
        "before": lambda: autograd_step("loop", False),
        "+fused": lambda: autograd_step("fused", False),
        "+one backward": lambda: autograd_step("fused", True),
        "written out": written_step,
    }
    recorder = MatmulRecorder()
    with recorder:
        written_step()
    times: dict[str, list[float]] = {name: [] for name in variants}
    floor_s: list[float] = []
    for _ in range(repeats):
        for name, step in variants.items():
            step()
            start = time.process_time()
            for _ in range(calls):
                step()
            times[name].append((time.process_time() - start) / calls)
        floor_s.append(floors(recorder.counts)["all"][1])
    trainer.close()
    floor = statistics.median(floor_s)
    print(f"PPO minibatch step, 100 rows, 3 x 256 networks: floor {floor * 1e3:.3f} ms (median of {repeats})")
    for name, values in times.items():
        med = statistics.median(values)
        print(f"  {name:14s} {med * 1e3:7.3f} ms  {med / floor:5.2f} x floor")


def _td_pass(weights: list, biases: list, x: torch.Tensor, target: torch.Tensor) -> tuple:
    """TwinCritic.squared_error_backward's products and element-wise ops as a pure function (what compile sees)."""
    batch = x.shape[0]
    h = x.unsqueeze(0).expand(2, *x.shape)
    inputs = [h]
    for i, (w, b) in enumerate(zip(weights, biases)):
        h = torch.baddbmm(b, h, w)
        if i < len(weights) - 1:
            h = torch.relu(h)
            inputs.append(h)
    error = h - target
    g = error * (2.0 / batch)
    grads = []
    for i in range(len(weights) - 1, -1, -1):
        grads += [torch.bmm(inputs[i].transpose(1, 2), g), g.sum(1, keepdim=True)]
        if i > 0:
            g = torch.ops.aten.threshold_backward(torch.bmm(g, weights[i].transpose(1, 2)), inputs[i], 0.0)
    return (error.pow(2).sum() / batch, *grads)


def _ppo_step(actor_layers: list, critic_layers: list, x: torch.Tensor, batch: tuple) -> tuple:
    """PPO's written-out minibatch step without Adam (forwards, objective gradient, both backwards), pure."""
    from pcrl.algos.networks import mlp_forward
    from pcrl.algos.ppo import actor_objective_grad

    actions, probs_old, d, returns = batch

    def grads_of(layers: list, kept: list, g: torch.Tensor) -> list:
        # mlp_backward's products, returned instead of stored.
        out = []
        for i in range(len(layers) - 1, -1, -1):
            out += [g.t() @ kept[i], g.sum(0)]
            if i > 0:
                g = torch.ops.aten.threshold_backward(g @ layers[i][0], kept[i], 0.0)
        return out

    logits, actor_in = mlp_forward(actor_layers, x, keep=True)
    _, _, grad_logits = actor_objective_grad(logits, actions, probs_old, d, 0.001, 0.3)
    values, critic_in = mlp_forward(critic_layers, x, keep=True)
    error = values - returns
    return (
        *grads_of(critic_layers, critic_in, error * (2.0 / x.shape[0])),
        *grads_of(actor_layers, actor_in, -grad_logits),
    )


def compile_check(repeats: int, calls: int = 200) -> None:
    """torch.compile against eager on the two fixed-shape hot spots: compile seconds, ms per call, same bits?

    TD3: the twin critics' TD pass (Hopper: 256 rows, 3 x 256). PPO: the minibatch step of Fruit-Tree
    quick's networks (100 rows). Both without Adam. The break-even is the number of calls whose saving
    pays for the compile time.
    """
    from pcrl.algos.networks import Actor, Critic, ObsTransform, TwinCritic, mlp_layers

    torch.manual_seed(0)
    critic = TwinCritic(11, 2, 3, 3, 256)
    td_args = (
        [w.detach() for w in critic.weights],
        [b.detach() for b in critic.biases],
        critic.inputs(torch.randn(256, 11), torch.randn(256, 3), torch.rand(256, 2)),
        torch.randn(256, 2),
    )
    transform = ObsTransform("fruit-tree-path", depth=6)
    actor, value = Actor(2, 6, 2, 3, 256, transform), Critic(2, 6, 3, 256, transform)
    detached = [[(w.detach(), b.detach()) for w, b in mlp_layers(net.body)] for net in (actor, value)]
    ppo_args = (
        *detached,
        torch.randn(100, actor.body[0].in_features),
        (torch.randint(0, 2, (100,)), torch.full((100,), 0.5), torch.randn(100), torch.randn(100, 6)),
    )
    for name, fn, args in (("td3 TD pass", _td_pass, td_args), ("ppo minibatch step", _ppo_step, ppo_args)):
        with torch.no_grad():
            start = time.perf_counter()
            compiled = torch.compile(fn, fullgraph=True, dynamic=False)
            compiled(*args)
            compile_s = time.perf_counter() - start
            same = all(torch.equal(a, b) for a, b in zip(fn(*args), compiled(*args)))
            times: dict[str, list[float]] = {"eager": [], "compiled": []}
            for _ in range(repeats):
                for variant, call in (("eager", fn), ("compiled", compiled)):
                    start = time.process_time()
                    for _ in range(calls):
                        call(*args)
                    times[variant].append((time.process_time() - start) / calls)
        eager, comp = (statistics.median(times[v]) for v in ("eager", "compiled"))
        gain = eager - comp
        even = f"{compile_s / gain:.0f} calls" if gain > 0 else "never"
        print(
            f"{name:19s} compile {compile_s:5.1f} s  eager {eager * 1e3:6.3f} ms  compiled {comp * 1e3:6.3f} ms  "
            f"same bits {same}  break-even {even}",
            flush=True,
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", nargs="+", default=list(CASES), choices=list(CASES), help="cases to run")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per case (medians reported)")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    parser.add_argument("--quick", action="store_true", help="small budgets (a check, seconds per case)")
    parser.add_argument("--denormals", metavar="RUN", help="instead: the denormal effect from RUN's PPO checkpoint")
    parser.add_argument("--denormal-steps", type=int, default=100, help="steps per env of the --denormals round")
    parser.add_argument("--minibatch", action="store_true", help="instead: one PPO minibatch step, four variants")
    parser.add_argument("--compile", action="store_true", help="instead: torch.compile against eager, two hot spots")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.use_deterministic_algorithms(True)
    if args.denormals:
        denormal_effect(args.denormals, args.repeats, args.denormal_steps)
        return 0
    if args.minibatch:
        minibatch_variants(max(args.repeats, 5))
        return 0
    if args.compile:
        compile_check(args.repeats)
        return 0
    load = os.getloadavg()[0]
    print(f"torch {torch.__version__}, {args.threads} thread(s), load {load:.2f}, repeats {args.repeats}")
    print(
        "case         GFLOP  floor s  rate GF/s |  cpu s  wall s  cpu/floor wall/floor | "
        "upd floor  upd cpu  upd wall  cpu/floor wall/floor"
    )
    for case in args.case:
        res = run_case(case, args.repeats, args.quick)
        t, f, fl = res["times"], res["floor"], res["flops"]
        print(
            f"{case:11s} {fl['all'] / 1e9:6.1f}  {f['all']:7.2f}  {fl['all'] / f['all'] / 1e9:9.1f} | "
            f"{t['cpu']:6.2f}  {t['wall']:6.2f}  {t['cpu'] / f['all']:9.2f} {t['wall'] / f['all']:10.2f} | "
            f"{f['update']:9.2f}  {t['update_cpu']:7.2f}  {t['update_wall']:8.2f}  "
            f"{t['update_cpu'] / f['update']:9.2f} {t['update_wall'] / f['update']:10.2f}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
