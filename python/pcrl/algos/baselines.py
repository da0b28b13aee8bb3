"""The two re-implemented baselines of the paper's Table 2 / Table 4, named for what they are.

Neither is the original algorithm; both run inside pcrl's PPO loop (App. B.3):

- ``capql-style``: a CAPQL-*style* maximum-entropy linear scalarization. alpha times the
  policy entropy H(pi(.|s, p)) is added to every objective's reward, so the return R + E of
  eq. 20 enters both the advantages and the critic's targets (eq. 21); the direction is LS.
- ``pdmorl-style``: a PD-MORL-*style* update. The coefficients of the LS gradient get the
  cosine-similarity gradient added, c = p + beta * |v| * d cos(p, v) / dv (the |v| makes beta
  unit-free), with no conflict avoidance; d = J^T c per preference.
"""

from __future__ import annotations

import numpy as np
import torch

import pcrl_core


def entropy_augmented_rewards(rewards: torch.Tensor, probs: torch.Tensor, alpha: float) -> torch.Tensor:
    """capql-style: rewards (n, m) plus alpha * H(probs) (n,) on every objective (eq. 20)."""
    entropy = -(probs * torch.log(probs.clamp_min(1e-12))).sum(-1)
    return rewards + alpha * entropy.unsqueeze(-1)


def pdmorl_style_coefficients(P: np.ndarray, V: np.ndarray, weight: float) -> np.ndarray:
    """pdmorl-style: c_g = p_g + weight * |v_g| * cos_grad(p_g, v_g) for each group (G, m)."""
    coeffs = np.empty_like(P, dtype=np.float64)
    for g in range(P.shape[0]):
        scale = weight * float(np.linalg.norm(V[g]))
        coeffs[g] = P[g] + scale * np.asarray(pcrl_core.cosine_similarity_grad(P[g], V[g]))
    return coeffs


def pdmorl_style_direction(J: np.ndarray, groups: np.ndarray, P: np.ndarray, V: np.ndarray,
                           weight: float) -> np.ndarray:
    """pdmorl-style direction d (B,): column b of J times the coefficients of its group."""
    coeffs = pdmorl_style_coefficients(P, V, weight)
    return np.einsum("mb,bm->b", J, coeffs[groups])


__all__ = ["entropy_augmented_rewards", "pdmorl_style_coefficients", "pdmorl_style_direction"]
