"""One PCRL-TD3 update's wall time against its FLOP floor, on one CPU thread.

The floor is the matmul FLOPs of one update (counted from the layer shapes below) divided by
the matmul rate this CPU reaches in the same run (a 256 x 256 by 256 x 256 float32 matmul,
torch, one thread). "One update" is what each env step costs on average: one critic update plus
1 / policy_delay of an actor update (with the J of eq. 26, the values of eq. 4 for methods that
read them, the core's direction and the target networks' Polyak step). The update is timed on a
replay buffer filled with random transitions of the env's shapes, through
``pcrl.algos.td3.Trainer.update`` itself.

For comparison the same update is also timed in a plain implementation: two separate
nn.Sequential critics, J by m autograd backward passes, a Python loop for the Polyak step, Adam
without foreach. Both compute the same quantities.

Timing: CPU time of the benchmark's thread, in blocks interleaved between the matmul and the
variants so that each sees the same background load; the medians are reported.

``--grouping RUN`` measures instead how well a preference group's direction estimates the
preference's direction under the two groupings of a replay batch (``grouping_fidelity``).

Usage:
    python bench/td3_bench.py [--env mo-hopper-2obj mo-ant-2obj] [--method preco ls] [--updates 20] [--repeats 15]
    python bench/td3_bench.py --grouping runs/td3/hopper2-preco-s0 --method preco mgda
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time
from typing import Any

import numpy as np
import torch
from torch import nn

from pcrl.algos import td3
from pcrl.algos.networks import mlp
from pcrl.config import build_config
from pcrl.registry import direction, get_method


def linear_flops(rows: int, widths: list[int]) -> int:
    """Forward matmul FLOPs of an MLP with layer widths ``widths`` on ``rows`` rows."""
    return sum(2 * rows * a * b for a, b in zip(widths, widths[1:]))


def backward_flops(rows: int, widths: list[int]) -> int:
    """Backward matmul FLOPs (weight gradients everywhere, input gradients above the first layer)."""
    pairs = list(zip(widths, widths[1:]))
    return sum(2 * rows * a * b for a, b in pairs) + sum(2 * rows * a * b for a, b in pairs[1:])


def update_flops(obs_dim: int, action_dim: int, m: int, hp: Any, uses_values: bool) -> dict[str, float]:
    """Matmul FLOPs of one critic update, one actor update, and of the average update (per env step)."""
    B, H, L = hp.batch_size, hp.hidden_units, hp.hidden_layers
    actor_w = [obs_dim + m] + [H] * L + [action_dim]
    critic_w = [obs_dim + action_dim + m] + [H] * L + [m]
    critic = (
        linear_flops(B, actor_w)  # target actor
        + 2 * linear_flops(B, critic_w)  # target twin critics
        + 2 * linear_flops(B, critic_w)  # twin critics
        + 2 * backward_flops(B, critic_w)
    )  # their backward pass
    # J: Q_1 forward, then m reverse passes through the hidden layers and the action columns.
    jac = linear_flops(B, critic_w) + sum(2 * m * B * H * H for _ in range(L - 1)) + 2 * m * B * H * action_dim
    actor = linear_flops(B, actor_w) + jac + backward_flops(B, actor_w)
    if uses_values:
        # One value per group; episode groups (K = 0) count as one group per sample (the most there can be).
        rows = hp.value_states * (hp.preference_groups or B)
        actor += linear_flops(rows, actor_w) + linear_flops(rows, critic_w)
    return {"critic": critic, "actor": actor, "per_step": critic + actor / hp.policy_delay}


def matmul_seconds() -> float:
    """Seconds of one 256 x 256 by 256 x 256 float32 matmul on this thread (the mean of a block of 200)."""
    a, b, out = _MATMUL
    start = time.thread_time()
    for _ in range(200):
        torch.mm(a, b, out=out)
    return (time.thread_time() - start) / 200


#: The matmul of the rate measurement: its operands and output, made once.
_MATMUL = (torch.randn(256, 256), torch.randn(256, 256), torch.empty(256, 256))


def filled_trainer(env: str, method: str, seed: int = 0, **settings: Any) -> td3.Trainer:
    """A Trainer whose replay buffer and start states hold random transitions of the env's shapes."""
    config = build_config(
        env, None, {"method": method, "seed": seed, "progress": False, "total_steps": 20000, **settings}
    )
    trainer = td3.Trainer(config)
    gen = torch.Generator().manual_seed(seed)
    n, m = 10000, config.reward_dim
    trainer.buffer.add(
        torch.randn(n, trainer.obs_dim, generator=gen),
        torch.rand(n, trainer.action_dim, generator=gen),
        torch.randn(n, m, generator=gen),
        torch.randn(n, trainer.obs_dim, generator=gen),
        (torch.rand(n, generator=gen) < 0.01).float(),
        td3.uniform_preferences(n, m, gen),
    )
    trainer.starts.add(torch.randn(100, trainer.obs_dim, generator=gen))
    return trainer


class PlainUpdate:
    """The same update written plainly: separate critics, autograd J, Python-loop Polyak, Adam without foreach."""

    def __init__(self, trainer: td3.Trainer):
        cfg, hp = trainer.config, trainer.hp
        self.t = trainer
        m, width = cfg.reward_dim, trainer.obs_dim + trainer.action_dim + cfg.reward_dim
        self.q = nn.ModuleList([mlp(width, m, hp.hidden_layers, hp.hidden_units) for _ in range(2)])
        self.q_target = copy.deepcopy(self.q)
        self.actor = copy.deepcopy(trainer.actor)
        self.actor_target = copy.deepcopy(self.actor)
        self.q_opt = torch.optim.Adam(self.q.parameters(), lr=hp.lr, foreach=False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=hp.lr, foreach=False)
        self.count = 0

    def __call__(self, gen: torch.Generator) -> None:
        t, hp, cfg = self.t, self.t.hp, self.t.config
        obs, actions, rewards, next_obs, term, prefs = t.buffer.sample(hp.batch_size, gen)
        prefs, group_prefs, row_groups = t._batch_preferences(prefs, gen)
        with torch.no_grad():
            noise = (torch.randn(actions.shape, generator=gen) * hp.policy_noise).clamp(-hp.noise_clip, hp.noise_clip)
            next_a = (self.actor_target(next_obs, prefs) + noise).clamp(-1.0, 1.0)
            x = torch.cat((next_obs, next_a, prefs), -1)
            q_next = torch.minimum(self.q_target[0](x), self.q_target[1](x))
            y = rewards + hp.gamma * (1 - term).unsqueeze(-1) * q_next
        x = torch.cat((obs, actions, prefs), -1)
        loss = sum(((q(x) - y) ** 2).sum(-1).mean() for q in self.q)
        self.q_opt.zero_grad()
        loss.backward()
        self.q_opt.step()
        self.count += 1
        if self.count % hp.policy_delay:
            return
        a = self.actor(obs, prefs)
        a_in = a.detach().requires_grad_(True)
        q1 = self.q[0](torch.cat((obs, a_in, prefs), -1))
        jac = torch.stack(
            [torch.autograd.grad(q1[:, i].sum(), a_in, retain_graph=True)[0] for i in range(cfg.reward_dim)]
        )
        J = jac.reshape(cfg.reward_dim, -1).contiguous().numpy()
        V = np.zeros((group_prefs.shape[0], cfg.reward_dim))
        if get_method(cfg.method).uses_values:
            starts = t.starts.sample(hp.value_states, gen)
            s0 = starts.repeat(group_prefs.shape[0], 1)
            p0 = group_prefs.repeat_interleave(hp.value_states, 0)
            with torch.no_grad():
                v = self.q[0](torch.cat((s0, self.actor(s0, p0), p0), -1))
            V = v.reshape(group_prefs.shape[0], hp.value_states, -1).mean(1).double().numpy()
        d = direction(
            cfg.method,
            J,
            row_groups.repeat_interleave(t.action_dim).numpy(),
            group_prefs.double().numpy(),
            V,
            lam=cfg.lam_start,
            eps=cfg.epo_eps,
            c=cfg.cagrad_c,
            eta=cfg.psi_eta,
            cos_weight=cfg.cos_weight,
        )
        d = torch.as_tensor(d, dtype=torch.float32).reshape(a.shape)
        self.actor_opt.zero_grad()
        (-(a * d).sum() / a.shape[0]).backward()
        self.actor_opt.step()
        with torch.no_grad():
            for target, online in ((self.q_target, self.q), (self.actor_target, self.actor)):
                for pt, po in zip(target.parameters(), online.parameters()):
                    pt.mul_(1 - hp.tau).add_(po, alpha=hp.tau)


def interleaved_medians(steps: dict[str, Any], updates: int, repeats: int, gen: torch.Generator) -> dict[str, float]:
    """Median seconds per call of each step (and of the reference matmul), timed in interleaved blocks.

    Each repeat times one block of the matmul, then ``updates`` calls of each step in turn, so
    every variant sees the same background load; CPU time of this thread (``time.thread_time``)
    leaves out the time other processes hold the core.
    """
    for step in steps.values():
        for _ in range(10):
            step(gen)
    times: dict[str, list[float]] = {"matmul": [], **{name: [] for name in steps}}
    for _ in range(repeats):
        times["matmul"].append(matmul_seconds())
        for name, step in steps.items():
            start = time.thread_time()
            for _ in range(updates):
                step(gen)
            times[name].append((time.thread_time() - start) / updates)
    return {name: statistics.median(values) for name, values in times.items()}


def grouping_fidelity(run_dir: str, method: str, draws: int, seed: int = 0) -> None:
    """How well one preference group's direction estimates that preference's direction, per grouping.

    From a run's checkpoint (its networks, replay buffer and start states), for ``draws`` random
    preferences p: a reference direction from 4096 buffer samples relabelled with p and v from 64
    start states; then the direction training would use for a group of that p, from the columns
    and start states one group has (relabelling with K = 8: 32 samples and 8 start states;
    episode groups: about 1 sample and 1 start state). Each group direction is compared on its
    own columns with the reference coefficients applied to the same columns (cosine), so the
    number says how much of the group's update points where the preference's full-batch
    direction points.
    """
    import pcrl_core
    from pcrl import io as pio
    from pcrl.loading import read_config

    config = read_config(run_dir)
    trainer = td3.Trainer(config)
    trainer.load_state_dict(pio.load_torch(f"{run_dir}/checkpoint.pt")["trainer"])
    cfg, m = trainer.config, trainer.config.reward_dim
    gen = torch.Generator().manual_seed(seed)
    lam = cfg.lam_end
    kwargs = {"lam": lam, "eps": cfg.epo_eps, "c": cfg.cagrad_c, "eta": cfg.psi_eta}

    def coefficients(p: torch.Tensor, samples: int, starts: int) -> tuple[np.ndarray, torch.Tensor]:
        # The coefficients of p's direction from `samples` buffer states and `starts` start states.
        obs = trainer.buffer.sample(samples, gen)[0]
        prefs = p.expand(samples, m)
        with torch.no_grad():
            actions = trainer.actor(obs, prefs)
        _, J = td3.action_jacobian(trainer.critic, obs, actions, prefs)
        V = td3.group_values(trainer.actor, trainer.critic, trainer.starts.sample(starts, gen), p.unsqueeze(0))
        _, c = pcrl_core.direction(method, J, p.double().numpy(), V[0], return_coeffs=True, **kwargs)
        return np.asarray(c), obs

    print(f"{run_dir}: {method}, lambda {lam}, {draws} preferences")
    print("grouping                 samples  starts  mean cos  median cos  cos < 0")
    results: dict[str, list[float]] = {"relabel K=8": [], "episode groups": []}
    for _ in range(draws):
        p = td3.uniform_preferences(1, m, gen)[0]
        c_ref, _ = coefficients(p, 4096, 64)
        for name, samples, starts in (("relabel K=8", 32, 8), ("episode groups", 1, 1)):
            c_group, obs = coefficients(p, samples, starts)
            prefs = p.expand(samples, m)
            with torch.no_grad():
                actions = trainer.actor(obs, prefs)
            _, J = td3.action_jacobian(trainer.critic, obs, actions, prefs)
            d_group, d_ref = J.T.astype(np.float64) @ c_group, J.T.astype(np.float64) @ c_ref
            denom = np.linalg.norm(d_group) * np.linalg.norm(d_ref)
            results[name].append(float(d_group @ d_ref / denom) if denom > 0 else 0.0)
    for name, samples, starts in (("relabel K=8", 32, 8), ("episode groups", 1, 1)):
        cos = np.asarray(results[name])
        print(
            f"{name:24s} {samples:7d}  {starts:6d}  {cos.mean():8.3f}  {np.median(cos):10.3f}  {(cos < 0).mean():7.2f}"
        )
    trainer.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", nargs="+", default=["mo-hopper-2obj", "mo-ant-2obj"], help="env profiles")
    parser.add_argument("--method", nargs="+", default=["preco", "ls"], help="update methods")
    parser.add_argument("--updates", type=int, default=20, help="updates per timed block (even)")
    parser.add_argument("--repeats", type=int, default=15, help="timed blocks per variant (the median is reported)")
    parser.add_argument("--no-plain", action="store_true", help="skip the plain implementation")
    parser.add_argument("--preference-groups", type=int, default=8, help="K (0: episode groups)")
    parser.add_argument("--value-states", type=int, default=8, help="start states per group for v")
    parser.add_argument("--grouping", metavar="RUN", help="instead: the grouping fidelity of RUN's checkpoint")
    parser.add_argument("--draws", type=int, default=200, help="preferences drawn by --grouping")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    if args.grouping:
        for method in args.method:
            grouping_fidelity(args.grouping, method, args.draws)
        return 0
    print(f"torch {torch.__version__}, 1 thread")
    print("env              method  batch  GFLOP/update  matmul GFLOP/s  floor ms  pcrl ms  ratio  plain ms  ratio")
    for env in args.env:
        for method in args.method:
            trainer = filled_trainer(
                env, method, preference_groups=args.preference_groups, value_states=args.value_states
            )
            hp = trainer.hp
            flops = update_flops(
                trainer.obs_dim, trainer.action_dim, trainer.config.reward_dim, hp, get_method(method).uses_values
            )["per_step"]
            steps: dict[str, Any] = {"pcrl": trainer.update}
            if not args.no_plain:
                steps["plain"] = PlainUpdate(trainer)
            seconds = interleaved_medians(steps, args.updates, args.repeats, torch.Generator().manual_seed(1))
            rate = 2 * 256**3 / seconds["matmul"]
            floor = flops / rate
            plain = seconds.get("plain", float("nan"))
            print(
                f"{env:16s} {method:7s} {hp.batch_size:5d}  {flops / 1e9:12.3f}  {rate / 1e9:14.1f}  "
                f"{floor * 1e3:8.2f}  {seconds['pcrl'] * 1e3:7.2f}  {seconds['pcrl'] / floor:5.2f}  "
                f"{plain * 1e3:8.2f}  {plain / floor:5.2f}"
            )
            trainer.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
