"""Small pieces of the trainers' hot loops, each equal bit for bit to the torch call it replaces.

``sample_categorical`` draws one action per row the way ``torch.multinomial(probs, 1)`` does on
the CPU (the exponential race: argmax of p / q with q ~ Exp(1) from the generator), without
multinomial's argument checks, each of which reads a value back (``.item()``). The draws and the
generator's state afterwards are multinomial's (the tests compare), so a run's bits do not change.
"""

from __future__ import annotations

import torch


def sample_categorical(probs: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """One index per row of ``probs`` (B, A), drawn with probability probs[b, a]: ``torch.multinomial(probs, 1)[:, 0]``.

    ``probs`` must be a valid distribution per row (finite, non-negative, a positive sum: a
    softmax output); unlike ``torch.multinomial`` this is not checked.
    """
    race = torch.empty_like(probs).exponential_(1.0, generator=generator)
    return torch.div(probs, race, out=race).argmax(-1)


__all__ = ["sample_categorical"]
