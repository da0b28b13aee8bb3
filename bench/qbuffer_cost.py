"""The cost of HER and of the Q-buffer per update: milliseconds (median of repeats) and snapshot memory (issue 16).

For each case a trainer is built, one round fills its replay buffer, the Q-buffer (when on) is
filled to capacity, and then ``--updates`` updates are timed, ``--repeats`` times; the table gives
the median ms per update, its ratio to the same algorithm's no-trick case, and the bytes the
snapshots hold. One torch thread (the run layer's default).

    python bench/qbuffer_cost.py [--updates 50] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from pcrl.algos import sac_discrete, td3
from pcrl.config import make_config

#: (label, algorithm module, base settings): Fruit-Tree 6 with sac-discrete, MO-Hopper-2obj with td3, paper networks.
BASES = [
    (
        "sac-discrete fruit-tree k=6",
        sac_discrete,
        dict(env="fruit-tree", algo="sac-discrete", steps_per_round=1200, start_steps=300),
    ),
    (
        "td3 mo-hopper-2obj",
        td3,
        dict(env="mo-hopper-2obj", steps_per_round=1000, start_steps=300, preference_groups=0),
    ),
]

#: (label, trick settings).
TRICKS = [
    ("none", dict(her=1, q_buffer=0)),
    ("her 4", dict(her=4, q_buffer=0)),
    ("q-buffer 5", dict(her=1, q_buffer=5)),
    ("her 4 + q-buffer 5", dict(her=4, q_buffer=5)),
]


def time_case(module, settings: dict, updates: int, repeats: int) -> tuple[float, int]:
    """Median ms per update and the snapshots' bytes of one configuration."""
    config = make_config(**settings, progress=False)
    trainer = module.Trainer(config)
    trainer.run_round(0)
    trainer.close()
    if trainer.q_buffer is not None:
        while len(trainer.q_buffer) < trainer.q_buffer.capacity:
            trainer.q_buffer.take(trainer.critic)
    gen = torch.Generator().manual_seed(0)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(updates):
            trainer.update(gen)
        times.append((time.perf_counter() - start) / updates * 1e3)
    return statistics.median(times), 0 if trainer.q_buffer is None else trainer.q_buffer.nbytes()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"{'case':30s} {'tricks':20s} {'ms/update':>10s} {'ratio':>6s} {'snapshots':>12s}")
    for label, module, base in BASES:
        reference = None
        for trick, settings in TRICKS:
            ms, nbytes = time_case(module, {**base, **settings}, args.updates, args.repeats)
            reference = reference or ms
            print(f"{label:30s} {trick:20s} {ms:10.2f} {ms / reference:6.2f} {nbytes / 2**20:9.2f} MiB")


if __name__ == "__main__":
    main()
