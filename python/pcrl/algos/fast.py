"""Small pieces of the trainers' hot loops, each equal bit for bit to the torch call it replaces.

``sample_categorical`` draws one action per row the way ``torch.multinomial(probs, 1)`` does on
the CPU (the exponential race: argmax of p / q with q ~ Exp(1) from the generator). It replaces
multinomial's four argument checks, each of which reads a value back (``.item()``), with one numpy
finiteness check. The draws and the generator's state afterwards are multinomial's (the tests
compare), so a run's bits do not change.
"""

from __future__ import annotations

import numpy as np
import torch


def sample_categorical(probs: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """One index per row of ``probs`` (B, A), drawn with probability probs[b, a]: ``torch.multinomial(probs, 1)[:, 0]``.

    ``probs`` must be a distribution per row (non-negative with a positive sum: a softmax
    output). Non-finite entries (a diverged policy) raise a ValueError, as multinomial does;
    negative entries and zero rows, which a softmax cannot give, are not checked.
    """
    values = probs.detach().numpy()
    if not np.isfinite(values).all():
        raise ValueError(
            f"probs: expected finite probabilities, got {int((~np.isfinite(values)).sum())} non-finite entries"
        )
    race = torch.empty_like(probs).exponential_(1.0, generator=generator)
    return torch.div(probs, race, out=race).argmax(-1)


__all__ = ["sample_categorical"]
