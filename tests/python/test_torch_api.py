"""Tests of pcrl.torch: the output-level Jacobian, the core's directions, backprop into .grad, the examples.

References are computed here independently of pcrl.torch: Jacobians with
torch.autograd.functional.jacobian, directions with the core's own per-method functions on the
same J, parameter gradients with torch.autograd.grad of d . outputs and by central finite
differences in float64.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import pcrl.torch as pt
import pcrl_core

ROOT = Path(__file__).resolve().parents[2]
P2 = np.array([0.3, 0.7])


class Net(torch.nn.Module):
    """A small MLP with two output heads (N, 3) and (N, 2), plus a layer no output uses."""

    def __init__(self, dtype=torch.float32):
        """Seeded layers in the given dtype."""
        super().__init__()
        torch.manual_seed(0)
        self.body = torch.nn.Sequential(
            torch.nn.Linear(4, 16), torch.nn.Tanh(), torch.nn.Linear(16, 8), torch.nn.Tanh()
        )
        self.head_a = torch.nn.Linear(8, 3)
        self.head_b = torch.nn.Linear(8, 2)
        self.unused = torch.nn.Linear(4, 4)
        self.to(dtype)

    def forward(self, x):
        """The two heads' outputs."""
        h = self.body(x)
        return self.head_a(h), self.head_b(h)


def inputs(n=12, dtype=torch.float32, seed=1):
    """Seeded inputs (n, 4)."""
    return torch.randn(n, 4, generator=torch.Generator().manual_seed(seed)).to(dtype)


def objectives_of(a, b):
    """Three per-sample objectives (N, 3) to maximize, each depending on both heads."""
    return torch.stack(
        [
            torch.tanh(a).sum(1) - 0.1 * (b**2).sum(1),
            -((a - 1.0) ** 2).mean(1) + b[:, 0],
            torch.sin(a[:, 0] * b[:, 1]) + a[:, 2],
        ],
        dim=1,
    )


def reference_jacobian(x, net):
    """J (m, B) of the batch-mean objectives w.r.t. the concatenated flattened outputs, by functional.jacobian."""
    with torch.no_grad():
        a, b = net(x)

    def f(flat):
        aa = flat[: a.numel()].reshape(a.shape)
        bb = flat[a.numel() :].reshape(b.shape)
        return objectives_of(aa, bb).mean(0)

    return torch.autograd.functional.jacobian(f, torch.cat([a.reshape(-1), b.reshape(-1)]))


def core_direction(method, J, p, v):
    """The core's own per-method function on J (numpy), returning (d, c)."""
    J = np.ascontiguousarray(J)
    if method == "preco":
        return pcrl_core.preco_direction(J, p, 3.0, v, return_coeffs=True)
    if method == "ls":
        return pcrl_core.ls_direction(J, p, return_coeffs=True)
    if method == "mgda":
        return pcrl_core.mgda_direction(J, return_coeffs=True)
    if method == "sdmgrad":
        return pcrl_core.sdmgrad_direction(J, p, 3.0, return_coeffs=True)
    if method == "epo":
        return pcrl_core.epo_direction(J, p, v, 1e-4, return_coeffs=True)
    assert method == "cagrad"
    return pcrl_core.cagrad_direction(J, p, v, 0.5, return_coeffs=True)


def grads(net):
    """{name: grad clone or None} of every parameter."""
    return {n: None if q.grad is None else q.grad.clone() for n, q in net.named_parameters()}


# ---- the Jacobian ----------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["auto", "batched", "loop"])
def test_jacobian_equals_functional_reference(mode):
    net, x = Net(torch.float64), inputs(dtype=torch.float64)
    a, b = net(x)
    J = pt.jacobian(objectives_of(a, b), (a, b), mode=mode)
    assert J.shape == (3, a.numel() + b.numel()) and J.dtype == torch.float64 and J.is_contiguous()
    torch.testing.assert_close(J, reference_jacobian(x, net), rtol=1e-12, atol=1e-12)


def test_jacobian_forms_of_objectives_agree():
    net, x = Net(), inputs()
    a, b = net(x)
    obj = objectives_of(a, b)
    as_tensor = pt.jacobian(obj, (a, b))
    as_means = pt.jacobian(obj.mean(0), (a, b))
    as_scalars = pt.jacobian([obj[:, i].mean() for i in range(3)], (a, b))
    as_columns = pt.jacobian([obj[:, i] for i in range(3)], (a, b))
    for J in (as_means, as_scalars, as_columns):
        torch.testing.assert_close(J, as_tensor)


def test_jacobian_dtypes():
    # Half-precision outputs give a float32 J; a float64 output makes J float64.
    z16 = torch.randn(6, 3).to(torch.bfloat16).requires_grad_()
    J = pt.jacobian(torch.stack([z16.float().sum(), (z16.float() ** 2).sum()]), z16)
    assert J.dtype == torch.float32
    z64 = torch.randn(6, dtype=torch.float64, requires_grad=True)
    z32 = torch.randn(6, requires_grad=True)
    J = pt.jacobian(torch.stack([z64.sum() + z32.double().sum(), z64.prod()]), (z32, z64))
    assert J.dtype == torch.float64 and J.shape == (2, 12)
    torch.testing.assert_close(J[0], torch.ones(12, dtype=torch.float64))


def test_core_gets_j_without_a_copy():
    # A C-contiguous float32/float64 CPU tensor reaches the core as a view of the same memory.
    for dtype in (torch.float32, torch.float64):
        J = torch.randn(3, 50, dtype=dtype)
        view = pt._core_array(J)
        assert view.ctypes.data == J.data_ptr() and view.dtype == J.numpy().dtype
        d, _ = pt.direction(J, [0.2, 0.3, 0.5], "ls")
        assert d.dtype == dtype


# ---- results equal the core's functions on the same J --------------------------------------------


@pytest.mark.parametrize("method", list(pt.METHODS))
def test_backward_direction_equals_core_on_same_j(method):
    net, x = Net(torch.float64), inputs(dtype=torch.float64)
    a, b = net(x)
    p, v = np.array([0.2, 0.3, 0.5]), np.array([0.4, -0.2, 0.3])
    update = pt.backward(objectives_of(a, b), (a, b), p, method, lam=3.0, v=v)
    torch.testing.assert_close(update.jacobian, reference_jacobian(x, net), rtol=1e-12, atol=1e-12)
    d_ref, c_ref = core_direction(method, update.jacobian.numpy(), p, v)
    np.testing.assert_allclose(update.direction.numpy(), d_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(update.coeffs.numpy()[0], c_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(update.direction.numpy(), update.jacobian.numpy().T @ c_ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("method", list(pt.METHODS))
def test_grouped_direction_equals_core_group_directions(method):
    net, x = Net(torch.float64), inputs(n=12, dtype=torch.float64)
    a, b = net(x)
    P = np.array([[0.2, 0.3, 0.5], [0.6, 0.2, 0.2], [1 / 3, 1 / 3, 1 / 3]])
    V = np.array([[0.4, 0.1, 0.3], [0.2, 0.5, 0.1], [0.3, 0.3, 0.2]])
    groups = np.array([0, 1, 2, 0, 1, 2, 2, 2, 1, 0, 0, 1])
    update = pt.backward(objectives_of(a, b), (a, b), P, method, lam=3.0, v=V, groups=groups)
    # Columns: every entry of a's row n, then of b's row n, belongs to sample n's group.
    columns = np.concatenate([np.repeat(groups, 3), np.repeat(groups, 2)])
    d_ref, C_ref = pcrl_core.group_directions(method, update.jacobian.numpy(), columns, P, V, lam=3.0)
    np.testing.assert_allclose(update.direction.numpy(), d_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(update.coeffs.numpy(), C_ref, rtol=1e-12, atol=1e-14)
    # Each group's coefficients are the core's single-preference ones on that group's columns.
    if method in ("preco", "ls", "mgda"):
        for g in range(3):
            _, c_g = core_direction(method, update.jacobian.numpy()[:, columns == g], P[g], V[g])
            np.testing.assert_allclose(update.coeffs.numpy()[g], c_g, rtol=1e-8, atol=1e-10)


def test_per_sample_preferences_group_identical_rows():
    net, x = Net(torch.float64), inputs(n=8, dtype=torch.float64)
    rows = np.array([[0.2, 0.3, 0.5], [0.6, 0.2, 0.2]])
    groups = np.array([1, 0, 0, 1, 1, 0, 1, 1])
    per_sample_v = np.random.default_rng(0).uniform(0.1, 1.0, (8, 3))
    a, b = net(x)
    per_sample = pt.backward(objectives_of(a, b), (a, b), rows[groups], "preco", lam=2.0, v=per_sample_v)
    g_per_sample = grads(net)
    net.zero_grad()
    a, b = net(x)
    group_v = np.array([per_sample_v[groups == g].mean(0) for g in range(2)])
    explicit = pt.backward(objectives_of(a, b), (a, b), rows, "preco", lam=2.0, v=group_v, groups=groups)
    # Unique rows come sorted, which here is the order of `rows`.
    np.testing.assert_array_equal(per_sample.preferences.numpy(), rows)
    np.testing.assert_array_equal(per_sample.groups.numpy(), groups)
    np.testing.assert_allclose(per_sample.values.numpy(), group_v, rtol=1e-14)
    torch.testing.assert_close(per_sample.direction, explicit.direction)
    for name, g in grads(net).items():
        torch.testing.assert_close(g, g_per_sample[name], msg=name)


# ---- backpropagation ---------------------------------------------------------------------------


def test_ls_backward_equals_loss_backward():
    # LS's d = J^T p, so the parameters get exactly the gradient of -(p . objectives).
    net, x = Net(torch.float64), inputs(dtype=torch.float64)
    p = np.array([0.2, 0.3, 0.5])
    a, b = net(x)
    pt.backward(objectives_of(a, b), (a, b), p, "ls")
    got = grads(net)
    net.zero_grad()
    a, b = net(x)
    (-(objectives_of(a, b).mean(0) @ torch.as_tensor(p))).backward()
    for name, g in grads(net).items():
        if g is None:
            assert got[name] is None, name
        else:
            torch.testing.assert_close(got[name], g, rtol=1e-12, atol=1e-14, msg=name)


def test_gradients_reach_every_parameter_the_outputs_depend_on():
    net, x = Net(), inputs()
    a, b = net(x)
    pt.backward(objectives_of(a, b), (a, b), [0.2, 0.3, 0.5], "preco", lam=2.0, v=[0.5, 0.4, 0.3])
    for name, q in net.named_parameters():
        if name.startswith("unused."):
            assert q.grad is None, name
        else:
            assert q.grad is not None and bool(q.grad.abs().sum() > 0) and bool(torch.isfinite(q.grad).all()), name


def test_backpropagated_direction_matches_autograd_and_finite_differences():
    net, x = Net(torch.float64), inputs(dtype=torch.float64)
    params = [q for n, q in net.named_parameters() if not n.startswith("unused.")]
    a, b = net(x)
    update = pt.backward(objectives_of(a, b), (a, b), [0.2, 0.3, 0.5], "preco", lam=2.0, v=[0.5, 0.4, 0.3])
    d = update.direction.detach()

    def d_dot_outputs():
        aa, bb = net(x)
        return d @ torch.cat([aa.reshape(-1), bb.reshape(-1)])

    # Autograd reference: .grad is the gradient of -(d . outputs).
    reference = torch.autograd.grad(-d_dot_outputs(), params)
    for q, r in zip(params, reference):
        torch.testing.assert_close(q.grad, r, rtol=1e-12, atol=1e-14)
    # Finite differences of d . outputs along a random parameter direction.
    rng = torch.Generator().manual_seed(5)
    e = [torch.randn(q.shape, generator=rng, dtype=torch.float64) for q in params]
    h = 1e-6
    with torch.no_grad():
        for q, eq in zip(params, e):
            q.add_(h * eq)
        plus = d_dot_outputs()
        for q, eq in zip(params, e):
            q.sub_(2 * h * eq)
        minus = d_dot_outputs()
        for q, eq in zip(params, e):
            q.add_(h * eq)
    fd = float((plus - minus) / (2 * h))
    analytic = -sum(float((q.grad * eq).sum()) for q, eq in zip(params, e))
    assert abs(fd - analytic) <= 1e-6 * max(1.0, abs(fd)), (fd, analytic)


def test_gradients_accumulate_like_loss_backward():
    net, x = Net(torch.float64), inputs(dtype=torch.float64)
    a, b = net(x)
    pt.backward(objectives_of(a, b), (a, b), [0.2, 0.3, 0.5], "mgda")
    once = grads(net)
    a, b = net(x)
    pt.backward(objectives_of(a, b), (a, b), [0.2, 0.3, 0.5], "mgda")
    for name, g in grads(net).items():
        if g is not None:
            torch.testing.assert_close(g, 2 * once[name], msg=name)


def test_minimizing_optimizer_step_increases_the_objectives():
    # MGDA's d is a common ascent direction: one small SGD step raises every objective.
    net, x = Net(torch.float64), inputs(dtype=torch.float64)
    opt = torch.optim.SGD(net.parameters(), lr=1e-3)
    with torch.no_grad():
        before = objectives_of(*net(x)).mean(0)
    a, b = net(x)
    pt.backward(objectives_of(a, b), (a, b), [0.2, 0.3, 0.5], "mgda")
    opt.step()
    with torch.no_grad():
        after = objectives_of(*net(x)).mean(0)
    assert bool((after > before).all()), (before, after)


def test_inputs_restrict_accumulation_and_retain_graph():
    net, x = Net(), inputs()
    a, b = net(x)
    pt.backward(
        objectives_of(a, b), (a, b), [0.2, 0.3, 0.5], "ls", inputs=list(net.head_a.parameters()), retain_graph=True
    )
    assert net.head_a.weight.grad is not None and net.head_b.weight.grad is None and net.body[0].weight.grad is None
    # The retained graph takes a second backward.
    (a.sum() + b.sum()).backward()
    assert net.body[0].weight.grad is not None


def test_grad_scaler_scales_the_backpropagated_gradient():
    net, x = Net(), inputs()
    a, b = net(x)
    pt.backward(objectives_of(a, b), (a, b), [0.2, 0.3, 0.5], "ls")
    plain = grads(net)
    net.zero_grad()
    scaler = torch.amp.GradScaler("cpu", init_scale=256.0)
    opt = torch.optim.SGD(net.parameters(), lr=0.1)
    a, b = net(x)
    pt.backward(objectives_of(a, b), (a, b), [0.2, 0.3, 0.5], "ls", grad_scaler=scaler)
    torch.testing.assert_close(net.head_a.weight.grad, 256.0 * plain["head_a.weight"])
    scaler.unscale_(opt)
    for name, g in grads(net).items():
        if g is not None:
            torch.testing.assert_close(g, plain[name], msg=name)


def test_trust_region_cuts_entries_that_left_the_band():
    z = torch.randn(5, 4, dtype=torch.float64, requires_grad=True)
    out = z * 1.0
    shift = torch.zeros(5, 4, dtype=torch.float64)
    shift[0, :] = 0.3
    shift[2, 1] = -0.25
    shift[3, 3] = 0.05
    reference = z.detach() + shift
    objectives = torch.stack([(out * torch.arange(20.0, dtype=torch.float64).reshape(5, 4)).sum(), -(out**2).sum()])
    update = pt.backward(objectives, out, [0.5, 0.5], "ls", trust_region=0.1, reference=reference)
    inside = shift.abs() <= 0.1
    torch.testing.assert_close(z.grad, -update.direction.reshape(5, 4) * inside)
    assert update.clipped == pytest.approx(5 / 20)
    assert bool((z.grad[~inside] == 0).all()) and bool((z.grad[inside] != 0).all())


def test_apply_direction_reuses_a_direction():
    net, x = Net(torch.float64), inputs(dtype=torch.float64)
    a, b = net(x)
    update = pt.backward(objectives_of(a, b), (a, b), [0.2, 0.3, 0.5], "preco", lam=2.0, v=[0.5, 0.4, 0.3])
    first = grads(net)
    net.zero_grad()
    a2, b2 = net(x)
    clipped = pt.apply_direction((a2, b2), update.direction, trust_region=1.0, reference=(a.detach(), b.detach()))
    assert clipped == 0.0
    for name, g in grads(net).items():
        if g is not None:
            torch.testing.assert_close(g, first[name], msg=name)


# ---- the running value estimate ----------------------------------------------------------------


def test_running_value_estimate_is_an_ema_per_preference():
    est = pt.ValueEstimate(momentum=0.75)
    z = torch.randn(10, 2, dtype=torch.float64, requires_grad=True)
    obj1 = torch.stack([z[:, 0], -(z[:, 1] ** 2)], dim=1)
    first = pt.backward(obj1, z, P2, "preco", value_estimate=est).values.numpy()[0]
    np.testing.assert_allclose(first, obj1.detach().mean(0).numpy(), rtol=1e-14)
    obj2 = obj1 * 2.0
    second = pt.backward(obj2, z, P2, "preco", value_estimate=est).values.numpy()[0]
    np.testing.assert_allclose(second, 0.75 * first + 0.25 * obj2.detach().mean(0).numpy(), rtol=1e-14)
    # Another preference starts from its own batch mean.
    third = pt.backward(obj1 * 3.0, z, [0.5, 0.5], "preco", value_estimate=est).values.numpy()[0]
    np.testing.assert_allclose(third, 3.0 * first, rtol=1e-14)
    assert len(est) == 2
    np.testing.assert_allclose(est.get(P2), second)


def test_running_estimate_per_group_and_default():
    z = torch.randn(6, 2, dtype=torch.float64, requires_grad=True)
    obj = torch.stack([z[:, 0] + 2.0, z[:, 1] ** 2], dim=1)
    P = np.array([[0.2, 0.8], [0.7, 0.3]])
    groups = np.array([0, 1, 1, 0, 0, 1])
    default = pt.default_value_estimate()
    default.reset()
    update = pt.backward(obj, z, P, "preco", groups=groups)
    expected = np.array([obj.detach().numpy()[groups == g].mean(0) for g in range(2)])
    np.testing.assert_allclose(update.values.numpy(), expected, rtol=1e-14)
    assert len(default) == 2
    default.reset()
    assert len(default) == 0


def test_value_estimate_capacity_and_checks():
    est = pt.ValueEstimate(momentum=0.0, capacity=2)
    prefs = [[0.1, 0.9], [0.2, 0.8], [0.25, 0.75]]
    for k, p in enumerate(prefs):
        est.update(np.array([p]), np.array([[k, k]]))
    # The least recently updated preference went first; keys are the exact entries.
    assert len(est) == 2 and est.get(prefs[0]) is None
    np.testing.assert_array_equal(est.get(prefs[2]), [2.0, 2.0])
    with pytest.raises(ValueError, match="momentum"):
        pt.ValueEstimate(momentum=1.0)
    with pytest.raises(ValueError, match="capacity"):
        pt.ValueEstimate(capacity=0)
    with pytest.raises(ValueError, match="means"):
        est.update(np.array([[0.5, 0.5]]), np.array([1.0, 2.0]))


# ---- bad inputs --------------------------------------------------------------------------------


def fresh(n=6):
    """A leaf (n, 2) and two per-sample objectives of it."""
    z = torch.randn(n, 2, requires_grad=True)
    return z, torch.stack([z[:, 0], -(z[:, 1] ** 2)], dim=1)


@pytest.mark.parametrize(
    "p, match",
    [
        ([0.6, 0.6], "p: expected a preference on the simplex .*sum"),
        ([-0.1, 1.1], "p: expected a preference on the simplex .*>= 0"),
        ([float("nan"), 1.0], "p: expected a preference on the simplex"),
        ([0.2, 0.3, 0.5], "p: expected 2 entries"),
        ([[0.5, 0.5], [0.9, 0.2]], r"p\[1\]: expected a preference on the simplex"),
    ],
)
def test_bad_preferences(p, match):
    z, obj = fresh()
    with pytest.raises(ValueError, match=match):
        pt.backward(obj, z, p, "preco", v=[1.0, 1.0] if np.ndim(p) == 1 else None)


def test_mismatched_shapes():
    z, obj = fresh(6)
    with pytest.raises(ValueError, match=r"v: expected shape \(2,\)"):
        pt.backward(obj, z, P2, "preco", v=[1.0, 2.0, 3.0])
    z, obj = fresh(6)
    with pytest.raises(ValueError, match=r"groups: expected shape \(6,\)"):
        pt.backward(obj, z, [[0.5, 0.5]], "ls", groups=[0, 0, 0])
    z, obj = fresh(6)
    with pytest.raises(ValueError, match=r"groups: expected ids in \[0, 1\)"):
        pt.backward(obj, z, [[0.5, 0.5]], "ls", groups=[0, 0, 0, 1, 0, 0])
    z, obj = fresh(6)
    with pytest.raises(ValueError, match=r"p: expected one row per sample"):
        pt.backward(obj, z, [[0.5, 0.5]] * 4, "ls")
    z, obj = fresh(6)
    with pytest.raises(ValueError, match=r"v: expected shape \(1, 2\)"):
        pt.backward(obj, z, [[0.5, 0.5]], "preco", groups=[0] * 6, v=np.ones((6, 2)))
    z, obj = fresh(6)
    w = torch.randn(4, requires_grad=True)
    with pytest.raises(ValueError, match=r"outputs\[1\]: expected the samples along the first dimension"):
        pt.backward(torch.stack([obj[:, 0].mean(), w.sum()]), (z, w), [[0.5, 0.5]] * 6, "ls")
    z, obj = fresh(6)
    with pytest.raises(ValueError, match=r"reference: expected shape \(6, 2\)"):
        pt.backward(obj, z, P2, "ls", trust_region=0.1, reference=torch.zeros(6, 3))
    z, obj = fresh(6)
    with pytest.raises(ValueError, match=r"objectives: expected m >= 2"):
        pt.backward(obj[:, :1], z, [1.0], "ls")
    z, _ = fresh(6)
    with pytest.raises(ValueError, match=r"objectives: expected m scalars or m per-sample tensors"):
        pt.backward([z[:, 0].sum(), z[:, 1]], z, P2, "ls")
    with pytest.raises(ValueError, match=r"d: expected shape \(12,\)"):
        pt.apply_direction(z * 1.0, torch.zeros(5))


def test_objectives_that_do_not_depend_on_the_outputs():
    z, _ = fresh()
    other = torch.randn(3, requires_grad=True)
    with pytest.raises(ValueError, match=r"objective\(s\) \[1\] whose autograd graph does not reach them"):
        pt.backward([z.sum(), other.sum()], z, P2, "ls")
    z, _ = fresh()
    with pytest.raises(ValueError, match=r"objective\(s\) \[1\]"):
        pt.backward([z.sum(), z.detach().sum()], z, P2, "ls")
    z, _ = fresh()
    with pytest.raises(ValueError, match=r"objective\(s\) \[0, 1\] whose autograd graph does not reach them"):
        pt.backward(torch.stack([other.sum(), other.prod()]), z, P2, "ls")
    z, _ = fresh()
    with pytest.raises(ValueError, match="do not require grad"):
        pt.backward(torch.tensor([1.0, 2.0]), z, P2, "ls")
    # A zero gradient from an objective that does depend on the outputs is accepted.
    z, _ = fresh()
    update = pt.backward([z.sum(), (z * 0.0).sum()], z, P2, "ls")
    assert not bool(update.jacobian[1].any())


def test_non_finite_values():
    z, obj = fresh()
    with pytest.raises(ValueError, match="objectives: expected finite values"):
        pt.backward(obj / 0.0, z, P2, "ls")
    z = torch.zeros(4, 2, requires_grad=True)
    with pytest.raises(ValueError, match=r"objectives: expected finite gradients with respect to the outputs"):
        pt.backward(torch.stack([z.abs().sqrt().sum(), z.sum()]), z, P2, "ls")
    z, obj = fresh()
    with pytest.raises(ValueError, match="v: expected finite values"):
        pt.backward(obj, z, P2, "preco", v=[1.0, float("inf")])
    z, obj = fresh()
    with pytest.raises(ValueError, match="d: expected finite entries"):
        pt.apply_direction(z * 1.0, torch.full((12,), float("nan")))


def test_other_bad_arguments():
    z, obj = fresh()
    with pytest.raises(ValueError, match="method: expected one of preco"):
        pt.backward(obj, z, P2, "adam")
    with pytest.raises(ValueError, match="mode: expected one of auto"):
        pt.jacobian(obj, z, mode="forward")
    with pytest.raises(ValueError, match="outputs: expected a tensor that requires grad"):
        pt.backward(obj, z.detach(), P2, "ls")
    meta = torch.randn(6, 2, device="meta", requires_grad=True)
    with pytest.raises(ValueError, match="outputs: expected a CPU tensor .* on meta"):
        pt.backward(obj, meta, P2, "ls")
    with pytest.raises(ValueError, match="reference: expected the outputs at the start"):
        pt.backward(obj, z, P2, "ls", trust_region=0.1)
    z, obj = fresh()
    with pytest.raises(ValueError, match="trust_region: expected eps > 0 when a reference is given"):
        pt.backward(obj, z, P2, "ls", reference=z.detach())
    z, obj = fresh()
    with pytest.raises(ValueError, match="trust_region: expected a finite eps > 0"):
        pt.backward(obj, z, P2, "ls", trust_region=0.0, reference=z.detach())
    z, obj = fresh()
    with pytest.raises(ValueError, match="objectives: expected per-sample values"):
        pt.backward(obj.mean(0), z, [[0.5, 0.5]], "preco", groups=[0] * 6)
    with pytest.raises(ValueError, match="v: expected the value estimate"):
        pt.direction(torch.randn(2, 5), P2, "preco")
    with pytest.raises(ValueError, match="lam: expected a finite weight >= 0"):
        z, obj = fresh()
        pt.backward(obj, z, P2, "preco", lam=-1.0, v=[1.0, 1.0])


# ---- the worked examples -----------------------------------------------------------------------


def load_example(name):
    """Imports examples/<name>.py as a module."""
    spec = importlib.util.spec_from_file_location(f"pcrl_example_{name}", ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve annotations through it
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def one_thread():
    """Runs a test with one torch thread (tiny models; the machine is shared)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def assert_follows_preferences(prefs, result, baselines, margin):
    """Objective 1 rises and objective 2 falls with p1, and the mean CS beats each baseline's by margin."""
    values = result["values"]
    assert np.all(np.diff(values[:, 0]) > 0) and np.all(np.diff(values[:, 1]) < 0), values
    assert values[-1, 0] - values[0, 0] > 0.4, values
    for name, base in baselines.items():
        assert result["cs"].mean() > base["cs"].mean() + margin, (name, result["cs"], base["cs"])


def test_multitask_regression_example_follows_p(one_thread):
    ex = load_example("multitask_regression")
    prefs = np.array([[0.2, 0.8], [0.5, 0.5], [0.8, 0.2]])
    s = ex.Settings(steps=300, train_size=1024, test_size=1024)
    results = ex.run(s, prefs, ("preco",))
    assert_follows_preferences(prefs, results["preco"], {"fixed-p": results["fixed-p"]}, margin=0.05)
    assert results["preco"]["cs"].min() > 0.95, results["preco"]["cs"]


def test_preference_lm_example_follows_p(one_thread):
    ex = load_example("preference_lm")
    prefs = np.array([[0.2, 0.8], [0.5, 0.5], [0.8, 0.2]])
    s = ex.Settings(pretrain_steps=80, steps=150, groups=6, per_group=8, eval_samples=256)
    results = ex.run(s, prefs, ("preco",))
    assert_follows_preferences(
        prefs, results["preco"], {"base": results["base"], "fixed-p": results["fixed-p"]}, margin=0.05
    )
    assert results["preco"]["cs"].min() > 0.95, results["preco"]["cs"]


@pytest.mark.parametrize(
    "name, extra",
    [
        ("multitask_regression", []),
        ("preference_lm", ["--pretrain-steps", "5", "--epochs", "2", "--eval-samples", "32"]),
    ],
)
def test_example_command_lines(name, extra, tmp_path, capsys, one_thread):
    # The scripts' main() as `python examples/<name>.py ...` runs it, in this process to save start-up.
    out = tmp_path / "result.json"
    assert (
        load_example(name).main(["--steps", "5", "--prefs", "2", "--methods", "preco", "--json", str(out), *extra]) == 0
    )
    printed = capsys.readouterr().out
    assert "mean CS preco:" in printed and "mean CS fixed-p:" in printed
    data = json.loads(out.read_text())
    assert len(data["results"]["preco"]["cs"]) == 2 and data["settings"]["steps"] == 5
