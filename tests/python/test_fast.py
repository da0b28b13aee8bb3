"""pcrl.algos.fast: the hot-loop helpers equal the torch calls they replace, bit for bit."""

from __future__ import annotations

import pytest
import torch

from pcrl.algos.fast import sample_categorical


@pytest.mark.parametrize("rows,actions", [(1, 2), (10, 2), (10, 4), (7, 9), (64, 3)])
def test_sample_categorical_draws_multinomials_samples_and_leaves_the_same_generator_state(rows, actions):
    """The draws equal torch.multinomial(probs, 1) for the same generator, and so does the generator after."""
    mine, ref = torch.Generator().manual_seed(rows * 100 + actions), torch.Generator().manual_seed(rows * 100 + actions)
    logits_gen = torch.Generator().manual_seed(actions)
    for _ in range(20):
        probs = torch.softmax(3.0 * torch.randn(rows, actions, generator=logits_gen), dim=-1)
        got = sample_categorical(probs, mine)
        want = torch.multinomial(probs, 1, generator=ref).squeeze(-1)
        assert got.dtype == torch.int64 and got.shape == (rows,)
        assert torch.equal(got, want)
    assert torch.equal(mine.get_state(), ref.get_state())


def test_sample_categorical_follows_the_probabilities():
    """A zero-probability action is never drawn; the frequencies match the probabilities."""
    gen = torch.Generator().manual_seed(0)
    probs = torch.tensor([[0.0, 0.25, 0.75]]).expand(20000, 3).contiguous()
    draws = sample_categorical(probs, gen)
    counts = torch.bincount(draws, minlength=3).double() / draws.numel()
    assert counts[0] == 0.0
    assert abs(float(counts[1]) - 0.25) < 0.02 and abs(float(counts[2]) - 0.75) < 0.02


def test_sample_categorical_refuses_non_finite_probabilities():
    """A NaN or infinite entry (a diverged policy) is a ValueError naming probs, as multinomial refuses it."""
    gen = torch.Generator().manual_seed(0)
    for bad in (float("nan"), float("inf")):
        probs = torch.tensor([[0.5, 0.5], [bad, 0.5]])
        with pytest.raises(ValueError, match="probs: expected finite probabilities, got 1 non-finite"):
            sample_categorical(probs, gen)
