"""The two re-implemented baselines of the paper's Table 2 / Table 4, named for what they are.

Neither is the original algorithm; both run inside pcrl's trainers (App. B.3) and are registered in
``pcrl.registry`` beside the core's directions:

- ``capql-style``: a CAPQL-*style* maximum-entropy linear scalarization. alpha times the
  policy entropy H(pi(.|s, p)) is added to every objective's reward, so the return R + E of
  eq. 20 enters both the advantages and the critic's targets (eq. 21); the direction is LS.
- ``pdmorl-style``: a PD-MORL-*style* update. The coefficients of the LS gradient get the
  cosine-similarity gradient added, c = p + beta * |v| * d cos(p, v) / dv (the |v| makes beta
  unit-free), with no conflict avoidance; d = J^T c per preference (``pcrl.registry``).
"""

from __future__ import annotations

import torch

from pcrl.registry import pdmorl_style_coefficients, pdmorl_style_direction


def entropy_augmented_rewards(rewards: torch.Tensor, probs: torch.Tensor, alpha: float) -> torch.Tensor:
    """capql-style: rewards (n, m) plus alpha * H(probs) (n,) on every objective (eq. 20)."""
    entropy = -(probs * torch.log(probs.clamp_min(1e-12))).sum(-1)
    return rewards + alpha * entropy.unsqueeze(-1)


__all__ = ["entropy_augmented_rewards", "pdmorl_style_coefficients", "pdmorl_style_direction"]
