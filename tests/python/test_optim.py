"""pcrl.algos.optim: the trainers' fused Adam step, alone and over several optimizers at once."""

from __future__ import annotations

import copy

import torch

from pcrl.algos.networks import Actor, Critic
from pcrl.algos.optim import adam_step, adam_steps


def _nets_and_grads(seed: int) -> tuple[list[torch.nn.Module], torch.Generator]:
    """Two small networks of different shapes and a generator for their gradients."""
    torch.manual_seed(seed)
    return [Actor(2, 2, 3, hidden_layers=2, hidden_units=16), Critic(2, 2, hidden_layers=1, hidden_units=8)], (
        torch.Generator().manual_seed(seed)
    )


def _set_grads(nets: list[torch.nn.Module], grads: list[torch.Tensor]) -> None:
    """Copies the gradients into the networks' parameters, in parameter order."""
    params = [p for net in nets for p in net.parameters()]
    for p, g in zip(params, grads):
        p.grad = g.clone()


def test_adam_steps_over_two_optimizers_equals_each_optimizers_step():
    """One adam_steps call over an actor's and a critic's optimizers gives their own steps bit for bit."""
    ref_nets, gen = _nets_and_grads(5)
    nets = copy.deepcopy(ref_nets)
    ref_opts = [torch.optim.Adam(n.parameters(), lr=1e-2, fused=True) for n in ref_nets]
    opts = [torch.optim.Adam(n.parameters(), lr=1e-2, fused=True) for n in nets]
    params = [p for net in ref_nets for p in net.parameters()]
    for step in range(10):
        grads = [torch.randn(p.shape, generator=gen) for p in params]
        _set_grads(ref_nets, grads)
        _set_grads(nets, grads)
        for opt in ref_opts:
            opt.step()
        adam_steps(*opts)
        if step == 4:
            # A reload replaces the state tensors; the next call reads the new ones.
            for opt, ref in zip(opts, ref_opts):
                opt.load_state_dict(copy.deepcopy(ref.state_dict()))
    for ref, net in zip(ref_nets, nets):
        for a, b in zip(ref.parameters(), net.parameters()):
            assert torch.equal(a, b)
    for ref, opt in zip(ref_opts, opts):
        for p_ref, p in zip(
            (p for g in ref.param_groups for p in g["params"]), (p for g in opt.param_groups for p in g["params"])
        ):
            for key in ("exp_avg", "exp_avg_sq", "step"):
                assert torch.equal(ref.state[p_ref][key], opt.state[p][key])
    assert not torch.equal(next(nets[0].parameters()), next(_nets_and_grads(5)[0][0].parameters()))


def test_adam_steps_with_different_learning_rates_and_a_non_fused_optimizer():
    """Optimizers with other hyper-parameters get their own kernel call; a non-fused one runs its own step."""
    ref_nets, gen = _nets_and_grads(6)
    nets = copy.deepcopy(ref_nets)
    ref_opts = [
        torch.optim.Adam(ref_nets[0].parameters(), lr=1e-2, fused=True),
        torch.optim.Adam(ref_nets[1].parameters(), lr=3e-3, fused=False, foreach=False),
    ]
    opts = [
        torch.optim.Adam(nets[0].parameters(), lr=1e-2, fused=True),
        torch.optim.Adam(nets[1].parameters(), lr=3e-3, fused=False, foreach=False),
    ]
    params = [p for net in ref_nets for p in net.parameters()]
    for _ in range(4):
        grads = [torch.randn(p.shape, generator=gen) for p in params]
        _set_grads(ref_nets, grads)
        _set_grads(nets, grads)
        for opt in ref_opts:
            opt.step()
        adam_steps(*opts)
    for ref, net in zip(ref_nets, nets):
        for a, b in zip(ref.parameters(), net.parameters()):
            assert torch.equal(a, b)
    # A first step (no state yet) and a missing gradient both go through opt.step().
    net = Actor(2, 2, 3, hidden_layers=1, hidden_units=4)
    opt = torch.optim.Adam(net.parameters(), lr=1e-2, fused=True)
    next(net.parameters()).grad = torch.ones_like(next(net.parameters()))
    adam_step(opt)
    assert len(opt.state) == 1
