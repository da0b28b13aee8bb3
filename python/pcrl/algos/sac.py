"""The SAC pieces of pcrl's capql-style baseline for continuous actions (inside PCRL-TD3's loop).

CAPQL (Lu et al., 2023) is a preference-conditioned SAC: the policy entropy is a concave
augmentation added to every objective's reward, and the actor maximizes the linear
scalarization p^T Q plus the entropy. pcrl's ``capql-style`` method on continuous actions is a
re-implementation of that idea, not the authors' code, and it runs inside PCRL-TD3's trainer
(``pcrl.algos.td3``: the same replay buffer, rounds, relabelled preference groups, checkpoints
and evaluation), with these SAC parts:

- the actor is a tanh-squashed Gaussian pi(a | s, p) (``networks.GaussianActor``); it explores
  by sampling, and acts with its squashed mean when deterministic;
- the critics' target is r + gamma (1 - done) (min_k Q'_k(s', a', p) - alpha log pi(a' | s', p))
  with a' ~ pi(. | s', p): alpha times the entropy joins every objective (eq. 20-21 of the paper
  for PPO, here in soft Q-learning form), the minimum taken per objective over the twin targets;
- the actor minimizes E[alpha log pi(a | s, p) - a . d] over reparameterized samples a, with
  d = J^T p the LS direction of the MOO core on J = grad_a Q_1 (so the a . d term is
  -p^T Q_1's gradient; TD3's Q_1, where SAC implementations often take the twins' minimum);
- alpha is the run config's ``entropy_alpha``, fixed (no automatic temperature tuning), and
  there is no target actor.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from pcrl.algos.networks import GaussianActor, TwinCritic


def soft_target_values(
    actor: GaussianActor,
    target_critic: TwinCritic,
    next_obs: torch.Tensor,
    prefs: torch.Tensor,
    alpha: float,
    generator: torch.Generator,
    q_fn: Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor] | None = None,
) -> torch.Tensor:
    """min_k Q'_k(s', a', p) - alpha log pi(a' | s', p) per objective (B, m), a' sampled from the current actor.

    ``q_fn(s', a', p)`` (B, m), when given, replaces min_k Q'_k (the Q-buffer's best value).
    """
    with torch.no_grad():
        next_actions, next_log_prob = actor.sample(next_obs, prefs, generator)
        if q_fn is None:
            q_next = target_critic(next_obs, next_actions, prefs).amin(0)
        else:
            q_next = q_fn(next_obs, next_actions, prefs)
        return q_next - alpha * next_log_prob.unsqueeze(-1)


def soft_actor_objective(actions: torch.Tensor, log_prob: torch.Tensor, d: torch.Tensor, alpha: float) -> torch.Tensor:
    """The loss E[alpha log pi(a | s, p) - a . d] of reparameterized actions (B, A) with directions d (B, A)."""
    return alpha * log_prob.mean() - (actions * d).sum() / actions.shape[0]


__all__ = ["soft_target_values", "soft_actor_objective"]
