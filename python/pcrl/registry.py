"""The method registry (``pcrl.registry``): every update method of the PCRL scheme, by name, and one entry
to compute it.

The MOO core's directions (``pcrl_core.methods()``: PreCo, LS, SDMGrad, EPO, CAGrad, MGDA) are read
from the core; the two re-implemented baselines (``capql-style``, ``pdmorl-style``, see
``pcrl.algos.baselines``) register beside them. The config, the CLI, the toy and the trainers read
``METHODS``; ``direction(...)`` gives the update direction of a batch mixing several preferences for
any of them.

Each method lists the run-config fields it reads (``params``), so that a config can say which
settings matter for it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

import pcrl_core

#: Run-config field(s) behind each scalar parameter of the core's directions.
_CORE_PARAM_FIELDS = {"lam": ("lam_start", "lam_end"), "eps": ("epo_eps",), "c": ("cagrad_c",), "eta": ("psi_eta",)}

#: One line per core method, for help texts (the names themselves come from the core).
_CORE_DESCRIPTIONS = {
    "preco": "PreCo (eq. 6-7): min-norm over the objective gradients plus lambda times the similarity gradient",
    "ls": "linear scalarization: d = J^T p",
    "sdmgrad": "SDMGrad (eq. 14-15): min-norm pulled toward the LS direction with weight lambda",
    "epo": "EPO (App. B.2, eq. 16-17): descends on the similarity until it is within epsilon, then MGDA",
    "cagrad": "CAGrad (App. B.2, eq. 19): the best worst-case improvement within a ball of radius c around LS",
    "mgda": "MGDA: the min-norm point of the objective gradients (ignores p)",
}


@dataclass(frozen=True)
class Method:
    """One update method: where its direction comes from and which settings it reads."""

    name: str
    """The name used by ``--method`` and in run names."""
    description: str
    """One line for help texts."""
    core: str | None
    """The core direction that computes d (``ls`` for capql-style); None for a Python direction."""
    uses_values: bool
    """Whether the direction reads the value estimate v of each preference."""
    params: tuple[str, ...]
    """The run-config fields the method reads."""
    augments_reward: bool = False
    """Whether the trainer adds alpha times the policy entropy to every objective's reward (capql-style)."""


def _core_method(name: str) -> Method:
    info = pcrl_core.method_info(name)
    fields: list[str] = []
    for param in info["params"]:
        fields.extend(_CORE_PARAM_FIELDS[param])
    return Method(
        name=name,
        description=_CORE_DESCRIPTIONS[name],
        core=name,
        uses_values=bool(info["uses_values"]),
        params=tuple(fields),
    )


#: Every method, core first (in the core's order), then the Python baselines.
METHODS: dict[str, Method] = {name: _core_method(name) for name in pcrl_core.methods()}
METHODS["capql-style"] = Method(
    name="capql-style",
    core="ls",
    uses_values=False,
    params=("entropy_alpha",),
    augments_reward=True,
    description="a CAPQL-style maximum-entropy LS: alpha times the policy entropy joins every objective's reward",
)
METHODS["pdmorl-style"] = Method(
    name="pdmorl-style",
    core=None,
    uses_values=True,
    params=("cos_weight",),
    description="a PD-MORL-style update: LS plus the cosine-similarity gradient, no conflict avoidance",
)

#: The method names, in registry order.
METHOD_NAMES: tuple[str, ...] = tuple(METHODS)


def get_method(name: str) -> Method:
    """The registered method of a name; ValueError listing the names otherwise."""
    if name not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHOD_NAMES)}, got {name!r}")
    return METHODS[name]


def direction(
    method: str,
    J: np.ndarray,
    groups: np.ndarray,
    P: np.ndarray,
    V: np.ndarray,
    *,
    lam: float,
    eps: float,
    c: float,
    eta: float,
    cos_weight: float,
) -> np.ndarray:
    """The update direction d (B,) of a batch mixing several preferences, for any registered method.

    ``J`` is the (m, B) policy-level gradient (float32 or float64, C-contiguous: no copy is made),
    ``groups`` (B,) int64 the preference group of each column, ``P`` and ``V`` (G, m) float64 the
    preference and the value estimate of each group. d has J's dtype for core methods and is float64
    for pdmorl-style.
    """
    spec = get_method(method)
    if spec.core is not None:
        d, _ = pcrl_core.group_directions(spec.core, J, groups, P, V, lam=lam, eps=eps, c=c, eta=eta)
        return np.asarray(d)
    return pdmorl_style_direction(J, groups, P, V, cos_weight)


def config_direction(
    config: Any, J: np.ndarray, groups: np.ndarray, P: np.ndarray, V: np.ndarray, lam: float
) -> np.ndarray:
    """``direction`` for the run's method with the settings its config holds (epo_eps, cagrad_c, psi_eta, cos_weight).

    ``config`` is a ``pcrl.config.RunConfig``; lambda is the caller's (each trainer has its own schedule).
    """
    return direction(
        config.method,
        J,
        groups,
        P,
        V,
        lam=lam,
        eps=config.epo_eps,
        c=config.cagrad_c,
        eta=config.psi_eta,
        cos_weight=config.cos_weight,
    )


def pdmorl_style_coefficients(P: np.ndarray, V: np.ndarray, weight: float) -> np.ndarray:
    """pdmorl-style: c_g = p_g + weight * |v_g| * dcos(p_g, v_g)/dv for each group (G, m).

    The |v| makes the weight unit-free; there is no conflict avoidance (App. B.3).
    """
    coeffs = np.empty_like(P, dtype=np.float64)
    for g in range(P.shape[0]):
        scale = weight * float(np.linalg.norm(V[g]))
        coeffs[g] = P[g] + scale * np.asarray(pcrl_core.cosine_similarity_grad(P[g], V[g]))
    return coeffs


def pdmorl_style_direction(
    J: np.ndarray, groups: np.ndarray, P: np.ndarray, V: np.ndarray, weight: float
) -> np.ndarray:
    """pdmorl-style direction d (B,): column b of J times the coefficients of its group."""
    coeffs = pdmorl_style_coefficients(P, V, weight)
    return np.einsum("mb,bm->b", J, coeffs[groups])


__all__ = [
    "Method",
    "METHODS",
    "METHOD_NAMES",
    "get_method",
    "direction",
    "config_direction",
    "pdmorl_style_coefficients",
    "pdmorl_style_direction",
]
