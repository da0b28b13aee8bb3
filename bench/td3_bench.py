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

Usage:
    python bench/td3_bench.py [--env mo-hopper-2obj] [--method preco] [--updates 200] [--repeats 7]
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
    critic = (linear_flops(B, actor_w)               # target actor
              + 2 * linear_flops(B, critic_w)        # target twin critics
              + 2 * linear_flops(B, critic_w)        # twin critics
              + 2 * backward_flops(B, critic_w))     # their backward pass
    # J: Q_1 forward, then m reverse passes through the hidden layers and the action columns.
    jac = linear_flops(B, critic_w) + sum(2 * m * B * H * H for _ in range(L - 1)) + 2 * m * B * H * action_dim
    actor = linear_flops(B, actor_w) + jac + backward_flops(B, actor_w)
    if uses_values:
        rows = hp.value_states * max(hp.preference_groups, 1)
        actor += linear_flops(rows, actor_w) + linear_flops(rows, critic_w)
    return {"critic": critic, "actor": actor, "per_step": critic + actor / hp.policy_delay}


def matmul_rate(repeats: int) -> float:
    """FLOP/s of a 256 x 256 x 256 float32 matmul on this thread (median of ``repeats``)."""
    a, b, out = torch.randn(256, 256), torch.randn(256, 256), torch.empty(256, 256)
    for _ in range(50):
        torch.mm(a, b, out=out)
    times = []
    for _ in range(repeats):
        start = time.thread_time()
        for _ in range(200):
            torch.mm(a, b, out=out)
        times.append((time.thread_time() - start) / 200)
    return 2 * 256 ** 3 / statistics.median(times)


def filled_trainer(env: str, method: str, seed: int = 0) -> td3.Trainer:
    """A Trainer whose replay buffer and start states hold random transitions of the env's shapes."""
    config = build_config(env, None, {"method": method, "seed": seed, "progress": False, "total_steps": 20000})
    trainer = td3.Trainer(config)
    gen = torch.Generator().manual_seed(seed)
    n, m = 10000, config.reward_dim
    trainer.buffer.add(torch.randn(n, trainer.obs_dim, generator=gen), torch.rand(n, trainer.action_dim, generator=gen),
                       torch.randn(n, m, generator=gen), torch.randn(n, trainer.obs_dim, generator=gen),
                       (torch.rand(n, generator=gen) < 0.01).float(), td3.uniform_preferences(n, m, gen))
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
        jac = torch.stack([torch.autograd.grad(q1[:, i].sum(), a_in, retain_graph=True)[0]
                           for i in range(cfg.reward_dim)])
        J = jac.reshape(cfg.reward_dim, -1).contiguous().numpy()
        V = np.zeros((group_prefs.shape[0], cfg.reward_dim))
        if get_method(cfg.method).uses_values:
            starts = t.starts.sample(hp.value_states, gen)
            s0 = starts.repeat(group_prefs.shape[0], 1)
            p0 = group_prefs.repeat_interleave(hp.value_states, 0)
            with torch.no_grad():
                v = self.q[0](torch.cat((s0, self.actor(s0, p0), p0), -1))
            V = v.reshape(group_prefs.shape[0], hp.value_states, -1).mean(1).double().numpy()
        d = direction(cfg.method, J, row_groups.repeat_interleave(t.action_dim).numpy(), group_prefs.double().numpy(),
                      V, lam=cfg.lam_start, eps=cfg.epo_eps, c=cfg.cagrad_c, eta=cfg.psi_eta, cos_weight=cfg.cos_weight)
        d = torch.as_tensor(d, dtype=torch.float32).reshape(a.shape)
        self.actor_opt.zero_grad()
        (-(a * d).sum() / a.shape[0]).backward()
        self.actor_opt.step()
        with torch.no_grad():
            for target, online in ((self.q_target, self.q), (self.actor_target, self.actor)):
                for pt, po in zip(target.parameters(), online.parameters()):
                    pt.mul_(1 - hp.tau).add_(po, alpha=hp.tau)


def time_updates(step: Any, updates: int, repeats: int, gen: torch.Generator) -> float:
    """Median seconds per update over ``repeats`` runs of ``updates`` updates (after a warm-up)."""
    for _ in range(20):
        step(gen)
    times = []
    for _ in range(repeats):
        start = time.thread_time()
        for _ in range(updates):
            step(gen)
        times.append((time.thread_time() - start) / updates)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", nargs="+", default=["mo-hopper-2obj", "mo-ant-2obj"], help="env profiles")
    parser.add_argument("--method", nargs="+", default=["preco", "ls"], help="update methods")
    parser.add_argument("--updates", type=int, default=100, help="updates per timed repeat (even)")
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats (the median is reported)")
    parser.add_argument("--no-plain", action="store_true", help="skip the plain implementation")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    print(f"torch {torch.__version__}, 1 thread")
    print("env              method  batch  GFLOP/update  matmul GFLOP/s  floor ms  pcrl ms  ratio  plain ms  ratio")
    for env in args.env:
        for method in args.method:
            trainer = filled_trainer(env, method)
            hp = trainer.hp
            flops = update_flops(trainer.obs_dim, trainer.action_dim, trainer.config.reward_dim, hp,
                                 get_method(method).uses_values)["per_step"]
            gen = torch.Generator().manual_seed(1)
            rate_before = matmul_rate(args.repeats)
            pcrl_s = time_updates(trainer.update, args.updates, args.repeats, gen)
            plain_s = float("nan") if args.no_plain else time_updates(PlainUpdate(trainer), args.updates,
                                                                      args.repeats, gen)
            rate = max(rate_before, matmul_rate(args.repeats))
            floor = flops / rate
            print(f"{env:16s} {method:7s} {hp.batch_size:5d}  {flops / 1e9:12.3f}  {rate / 1e9:14.1f}  "
                  f"{floor * 1e3:8.2f}  {pcrl_s * 1e3:7.2f}  {pcrl_s / floor:5.2f}  {plain_s * 1e3:8.2f}  "
                  f"{plain_s / floor:5.2f}")
            trainer.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
