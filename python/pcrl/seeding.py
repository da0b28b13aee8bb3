"""Seeds of a run: every random stream is derived from the run seed and integer keys.

A trainer derives the generators of round r from (seed, r, stream) rather than drawing them from
one global generator, so a run resumed at a round boundary repeats the uninterrupted run, and an
evaluation draws from streams of its own without changing what training sees.

Streams in use (the last key): 1 the training envs, 2 a round's env resets, 3 a round's action
sampler and minibatch order, 4 a round's preferences, 5 the evaluation envs (round key 1 << 20),
6 the figures' rollouts (round key 1 << 21).
"""

from __future__ import annotations

import numpy as np

#: The round key of the evaluation's env seed (with stream 5).
EVAL_KEY = 1 << 20

#: The round key of the figures' rollouts (with stream 6).
PLOT_KEY = 1 << 21


def derive_seed(seed: int, *keys: int) -> int:
    """A 31-bit seed derived from the run seed and integer keys (round index, stream id)."""
    state = np.random.SeedSequence([int(seed), *[int(k) for k in keys]]).generate_state(1)
    return int(state[0] & 0x7FFFFFFF)


__all__ = ["EVAL_KEY", "PLOT_KEY", "derive_seed"]
