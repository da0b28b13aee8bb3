"""The method registry: names from the core plus the Python baselines, their settings, one direction entry."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import pcrl_core
from pcrl import registry as methods
from pcrl.config import RunConfig, make_config


def test_registry_is_the_core_methods_then_the_baselines():
    assert methods.METHOD_NAMES == (*pcrl_core.methods(), "capql-style", "pdmorl-style")
    for name in pcrl_core.methods():
        spec = methods.get_method(name)
        assert spec.core == name and spec.uses_values == pcrl_core.method_info(name)["uses_values"]
    with pytest.raises(ValueError, match="method: expected one of preco, ls"):
        methods.get_method("adam")


def test_method_params_are_run_config_fields():
    names = {f.name for f in dataclasses.fields(RunConfig)}
    for spec in methods.METHODS.values():
        assert set(spec.params) <= names, spec.name
        assert spec.description
    assert methods.get_method("preco").params == ("lam_start", "lam_end", "psi_eta")
    assert methods.get_method("epo").params[0] == "epo_eps"


def test_cli_and_config_read_the_registry():
    from pcrl.config import SETTING_CHOICES

    assert SETTING_CHOICES["method"] == methods.METHOD_NAMES
    for name in methods.METHOD_NAMES:
        assert make_config(method=name).method == name


def _batch(seed, dtype):
    rng = np.random.default_rng(seed)
    m, B, G = 3, 40, 4
    J = np.ascontiguousarray(rng.normal(size=(m, B)).astype(dtype))
    groups = np.sort(rng.integers(0, G, size=B)).astype(np.int64)
    groups[:G] = np.arange(G)
    groups = np.sort(groups)
    P = rng.dirichlet(np.ones(m), size=G)
    V = rng.uniform(0.5, 5.0, size=(G, m))
    return J, groups, P, V


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("seed", range(3))
def test_direction_equals_the_core_for_every_core_method(seed, dtype):
    J, groups, P, V = _batch(seed, dtype)
    kw = dict(lam=2.0, eps=3e-4, c=0.2, eta=0.0)
    for name in pcrl_core.methods():
        d = methods.direction(name, J, groups, P, V, cos_weight=1.0, **kw)
        want, _ = pcrl_core.group_directions(name, J, groups, P, V, **kw)
        assert d.dtype == dtype
        np.testing.assert_array_equal(d, np.asarray(want), err_msg=f"{name} seed={seed}")
    # capql-style is LS on the (augmented) rewards.
    np.testing.assert_array_equal(
        methods.direction("capql-style", J, groups, P, V, cos_weight=1.0, **kw),
        methods.direction("ls", J, groups, P, V, cos_weight=1.0, **kw),
    )


@pytest.mark.parametrize("seed", range(3))
def test_pdmorl_style_direction_by_hand(seed):
    J, groups, P, V = _batch(seed, np.float64)
    d = methods.direction("pdmorl-style", J, groups, P, V, lam=1.0, eps=0.0, c=0.1, eta=0.0, cos_weight=0.7)
    for b in range(J.shape[1]):
        p, v = P[groups[b]], V[groups[b]]
        nv, np_ = np.linalg.norm(v), np.linalg.norm(p)
        cos_grad = p / (np_ * nv) - (p @ v) * v / (np_ * nv**3)
        assert d[b] == pytest.approx(J[:, b] @ (p + 0.7 * nv * cos_grad), rel=1e-10, abs=1e-12), f"seed={seed}"
