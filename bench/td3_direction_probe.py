"""How PCRL-TD3's update direction weighs the preference groups of a batch, read from a run's checkpoint.

    python bench/td3_direction_probe.py RUN [RUN ...] [--batches 20] [--methods preco,ls] [--seed 0]

For each run: the trainer is rebuilt from RUN/config.json, its checkpoint (RUN/checkpoint.pt) is
loaded, and ``--batches`` replay batches are drawn exactly as an actor update draws them (the
batch, its K relabelled preference groups, J = grad_a Q_1 at a = mu(s, p), the groups' values v_g
from the start states, lambda at the checkpoint's actor update). For each method the MOO core's
coefficients c_g (d = J^T c per group) and each group's share of d are reported:

- |c_g|: the size of a group's coefficient vector (LS: |p|, at most 1; PreCo: w* + lambda u with
  u = psi_grad(p, v), of the order of |v| / min_i p_i);
- |d_g| / |d_LS,g|: a group's direction against its LS direction J^T p;
- the largest group's share of |d|^2: how much of the actor's step one preference takes.

Nothing is trained or written; the checkpoint is read only.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import numpy as np
import torch

import pcrl_core
from pcrl import io as pio
from pcrl.algos import algo_module
from pcrl.algos.td3 import action_jacobian, group_values, lam_at_update
from pcrl.loading import read_config


def probe(run: Path, batches: int, methods: list[str], seed: int) -> dict[str, dict[str, float]]:
    """Per method: medians over batches of the group statistics (see the module docstring)."""
    config = read_config(run)
    trainer = algo_module(config.algo).Trainer(config)
    state = pio.load_torch(run / "checkpoint.pt")
    trainer.load_state_dict(state["trainer"])
    hp = trainer.hp
    lam = lam_at_update(config, trainer.actor_updates, trainer.planned_actor_updates)
    gen = torch.Generator().manual_seed(seed)
    rows: dict[str, dict[str, list[float]]] = {m: {"c": [], "ratio": [], "top": [], "spread": []} for m in methods}
    with torch.no_grad():
        for _ in range(batches):
            obs, _, _, _, _, stored = trainer.buffer.sample(hp.batch_size, gen)
            prefs, group_prefs, row_groups = trainer._batch_preferences(stored, gen)
            actions = trainer.actor.act(obs, prefs)
            _, J = action_jacobian(trainer.critic, obs, actions, prefs)
            starts = trainer.starts.sample(hp.value_states, gen)
            V = group_values(trainer.actor, trainer.critic, starts, group_prefs)
            columns = row_groups.repeat_interleave(trainer.action_dim).numpy()
            P = group_prefs.double().numpy()
            groups = group_prefs.shape[0]
            norms, sizes = {}, {}
            for method in dict.fromkeys(methods + ["ls"]):
                d, C = pcrl_core.group_directions(
                    method, J, columns, P, V, lam=lam, eps=config.epo_eps, c=config.cagrad_c, eta=config.psi_eta
                )
                norms[method] = np.sqrt(np.bincount(columns, weights=np.asarray(d, np.float64) ** 2, minlength=groups))
                sizes[method] = np.linalg.norm(np.asarray(C), axis=1)
            for method in methods:
                share = norms[method] ** 2
                rows[method]["c"].append(float(np.median(sizes[method])))
                rows[method]["spread"].append(float(sizes[method].max() / max(sizes[method].min(), 1e-30)))
                rows[method]["ratio"].append(float(np.median(norms[method] / np.maximum(norms["ls"], 1e-30))))
                rows[method]["top"].append(float(share.max() / max(share.sum(), 1e-30)))
    out = {}
    for method, stats in rows.items():
        out[method] = {k: statistics.median(v) for k, v in stats.items()}
    out["_"] = {"lam": lam, "actor_updates": trainer.actor_updates, "steps": trainer.total_steps}
    trainer.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--batches", type=int, default=20)
    parser.add_argument("--methods", default="preco,ls")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    methods = [m for m in args.methods.split(",") if m]
    print(
        "| run | steps | lambda | method | median abs(c_g) | max/min abs(c_g) | median abs(d_g)/abs(d_LS,g) "
        "| top group's share of abs(d)^2 |"
    )
    print("|---|---:|---:|---|---:|---:|---:|---:|")
    for run in args.runs:
        res = probe(run, args.batches, methods, args.seed)
        info = res.pop("_")
        for method, s in res.items():
            print(
                f"| {run.name} | {info['steps']} | {info['lam']:.2f} | {method} | {s['c']:.3g} | {s['spread']:.3g} "
                f"| {s['ratio']:.3g} | {s['top']:.2f} |"
            )


if __name__ == "__main__":
    main()
