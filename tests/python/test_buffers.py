"""pcrl.algos.buffers: RolloutBuffer's numpy writes and its written-out critic passes."""

from __future__ import annotations

import numpy as np
import torch

from pcrl.algos.buffers import RolloutBuffer
from pcrl.algos.networks import Critic, ObsTransform


class _ModuleOnly(torch.nn.Module):
    """A critic seen only through its forward (no ``body``/``inputs``): the buffer's module-call path."""

    def __init__(self, critic: Critic):
        super().__init__()
        self.critic = critic

    def forward(self, obs: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.critic(obs, p)


def _filled(steps: int, n: int, from_numpy: bool, seed: int = 0) -> RolloutBuffer:
    """A buffer filled with random steps of Fruit-Tree-like nodes, given as tensors or as numpy arrays."""
    gen = np.random.default_rng(seed)
    buffer = RolloutBuffer(steps, n, 2, 3)
    for _ in range(steps):
        rows = gen.integers(0, 7, n)
        obs = np.stack((rows, gen.integers(0, 2**rows)), axis=1).astype(np.float32)
        step = (
            obs,
            gen.random((n, 3)).astype(np.float32),
            gen.integers(0, 2, n),
            gen.random(n).astype(np.float32),
            gen.standard_normal((n, 3)).astype(np.float32),
            obs,
            gen.random(n) < 0.2,
            gen.random(n) < 0.4,
            gen.random(n) < 0.9,
        )
        buffer.add(*(step if from_numpy else [torch.as_tensor(v) for v in step]))
    return buffer


def test_rollout_buffer_stores_numpy_and_tensor_steps_alike():
    """A step given as numpy arrays is stored as the same step given as tensors; a full buffer refuses more."""
    a, b = _filled(5, 4, from_numpy=True), _filled(5, 4, from_numpy=False)
    for name in ("obs", "next_obs", "prefs", "actions", "probs", "rewards", "terminated", "ended", "valid"):
        assert torch.equal(getattr(a, name), getattr(b, name)), name
    assert a.actions.dtype == torch.int64 and a.valid.dtype == torch.bool
    try:
        a.add(*[None] * 9)
    except RuntimeError as err:
        assert "full" in str(err)
    else:
        raise AssertionError("a full buffer took another step")


def test_rollout_batch_with_a_critic_equals_the_module_call_path():
    """batch() with a pcrl Critic (written-out passes) equals batch() through the critic's forward, bit for bit."""
    torch.manual_seed(3)
    critic = Critic(2, 3, hidden_layers=2, hidden_units=32, transform=ObsTransform("fruit-tree-path", depth=6))
    buffer = _filled(6, 5, from_numpy=True, seed=1)
    got, want = buffer.batch(critic, 0.99, 0.95), buffer.batch(_ModuleOnly(critic), 0.99, 0.95)
    for name in ("obs", "prefs", "actions", "probs_old", "J", "returns", "env_index"):
        assert torch.equal(getattr(got, name), getattr(want, name)), name
    assert got.obs.shape[0] == int(buffer.valid.sum()) > 0
