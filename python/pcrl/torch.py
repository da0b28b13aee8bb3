"""Preference-controlled multi-objective updates for any PyTorch model (``pcrl.torch``).

App. E.2 of the paper: PreCo (and every other direction of pcrl's core) needs only the
gradients of the m objectives with respect to the model's *outputs* (logits, means, predictions),
an m x B matrix J with B = the number of output entries, never the m parameter-level gradients.
``backward`` is the whole step, called where ``loss.backward()`` would be::

    import pcrl.torch

    outputs = model(x)                                   # any tensor(s) the objectives use
    objectives = torch.stack([gain_1(outputs), gain_2(outputs)])   # m values to MAXIMIZE
    optimizer.zero_grad()
    pcrl.torch.backward(objectives, outputs, p=[0.3, 0.7], method="preco", lam=10.0)
    optimizer.step()                                     # the usual minimizing optimizer

What it does, in order:

1. **Jacobian.** J[i] = d objective_i / d outputs (flattened; several output tensors are
   concatenated in order) by reverse-mode autograd. ``jacobian_mode="auto"`` (the default)
   takes what ``bench/torch_api_compare.py`` measured faster: for m >= 3 all m rows in one
   vectorized backward (``torch.autograd.grad(..., is_grads_batched=True)``; level with one
   backward per objective at m = 3, 1.04-1.66x faster at m = 4-6), for m = 2 one backward per
   objective (1.1-1.2x faster there); it falls back to the loop where an operation has no
   batched backward. "batched" and "loop" force one way. ``torch.func.jacrev`` (which would
   need the objectives as a function of the outputs) was slower than the better of the two
   in 11 of 12 cases. Only the graph between the objectives and the outputs is
   differentiated here, not the model.
2. **Direction.** The core turns J into the coefficients c (one m-vector per preference) and
   the output-space ascent direction d = J^T c (``pcrl_core.direction`` for one preference,
   ``pcrl_core.group_directions`` for a batch mixing preferences), for every core method:
   ``METHODS``. J goes to the core without a copy when it is a C-contiguous float32/float64
   CPU tensor (one output tensor of that dtype); several output tensors are concatenated
   (one copy), float16/bfloat16 Jacobians are converted to float32 (one copy).
3. **Backpropagation.** ``outputs.backward(-d)``: the model's parameters receive the gradient
   of -(d . outputs), *accumulated* into ``.grad`` exactly like ``loss.backward()``, so the
   user's optimizer, gradient clipping, ``torch.amp.GradScaler`` (pass ``grad_scaler``) and
   gradient accumulation over micro-batches work unchanged.

Sign convention: objectives are **maximized** (pcrl's convention); the ``.grad`` written is the
gradient of a *loss* whose decrease increases the objectives along d, so a standard
minimizing optimizer (SGD, Adam, ...) moves the model to *increase* the objectives. To use
losses, pass gains such as ``c - loss`` or ``1 - loss / scale``: PreCo aligns the objective
vector with the ray of p from the origin (Definition 4.1), so the objectives should be
positive where the model is heading (``-loss`` would put the front in the negative orthant
and reverse what p means).

Preferences and values:

- ``p`` of shape (m,): one preference for the whole batch.
- ``p`` of shape (G, m) with ``groups`` (N,) in [0, G): sample n carries preference
  ``p[groups[n]]`` (a preference-conditioned model trained on several preferences at once);
  every output tensor's first dimension indexes the N samples. ``p`` of shape (N, m) without
  ``groups``: each sample its own preference, grouped by identical rows.
- ``v``: the current objective values (PreCo's Psi, EPO's and CAGrad's similarity gradient
  use them; LS, MGDA and SDMGrad do not). (m,) for one preference, (G, m) with ``groups``,
  (N, m) per sample for per-sample ``p`` (averaged over each group). Pass them when the
  objectives are surrogates (policy-gradient objectives, whose value is not the return).
- ``v=None``: a **running estimate** from the objectives themselves. For each preference the
  batch mean of its objective values (per-sample objectives (N, m) are averaged over the
  preference's samples) enters an exponential moving average, ``V <- momentum V + (1 -
  momentum) mean``, kept by a ``ValueEstimate`` per preference (keyed by its exact
  entries); a preference seen for the first time starts at its batch mean, so with a new
  random preference every step the estimate is simply the batch mean. ``value_estimate``
  picks the ``ValueEstimate`` (one per model you train); without it the module's shared
  ``default_value_estimate()`` is used.

Trust region (eq. 25 / 33): ``trust_region=eps`` with ``reference=`` the outputs at the
start of the update (e.g. the first of several epochs on one batch, ``outputs.detach()``)
backpropagates the gradient of clip(outputs, reference - eps, reference + eps) . d: entries
that have moved more than eps from the reference get no gradient, so the direction stops
pushing an output entry once it is eps away from where d was computed (the paper's
||outputs - reference|| <= sqrt(B) eps region, as far as the entries' shared parameters
allow, like PPO's clip). ``apply_direction`` backpropagates a direction kept from an earlier
step the same way (PPO-style epochs with a fixed d).

Tensors must live on the CPU (the core is a CPU library): other devices get a ValueError.
"""

from __future__ import annotations

import math
import warnings
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

import pcrl_core

#: The direction methods of the core, in its registry's order.
METHODS: tuple[str, ...] = tuple(pcrl_core.methods())

#: Methods whose direction depends on the value estimate v.
VALUE_METHODS: tuple[str, ...] = tuple(name for name in METHODS if pcrl_core.method_info(name)["uses_values"])

#: Accepted ``jacobian_mode`` values.
JACOBIAN_MODES: tuple[str, ...] = ("auto", "batched", "loop")

#: Tolerance on the sum of a preference's entries (the core's).
SIMPLEX_TOL = 1e-6

#: One tensor or a sequence of tensors (outputs, references).
Tensors = torch.Tensor | Sequence[torch.Tensor]


@dataclass
class Update:
    """What one ``backward`` call computed (all detached from the graph)."""

    direction: torch.Tensor
    """(B,) output-space ascent direction d = J^T c, flattened over the output tensors in order."""
    coeffs: torch.Tensor
    """(G, m) float64 coefficients c of each preference (G = 1 for a single p)."""
    values: torch.Tensor
    """(G, m) float64 value estimate v the direction used for each preference."""
    preferences: torch.Tensor
    """(G, m) float64 preferences, one row per group."""
    groups: torch.Tensor | None
    """(N,) int64 group of each sample, or None for a single preference."""
    jacobian: torch.Tensor
    """(m, B) output-level Jacobian J (row i: gradient of objective i)."""
    clipped: float
    """Fraction of output entries the trust region cut off (0.0 without one)."""


class ValueEstimate:
    """A running estimate of the objective values v of each preference (an exponential moving average).

    ``update(P, means)`` folds one batch's mean objective values into the estimate of each
    preference (row of P) and returns the estimates. Preferences are keyed by their exact
    float64 entries; at most ``capacity`` are kept (the least recently updated go first).
    """

    def __init__(self, momentum: float = 0.9, capacity: int = 4096):
        """Creates an empty estimate; ``momentum`` in [0, 1) weighs the old estimate, 0 keeps the batch mean."""
        if not (isinstance(momentum, (int, float)) and 0.0 <= float(momentum) < 1.0):
            raise ValueError(f"momentum: expected a number in [0, 1), got {momentum!r}")
        if not (isinstance(capacity, int) and capacity >= 1):
            raise ValueError(f"capacity: expected an integer >= 1, got {capacity!r}")
        self.momentum = float(momentum)
        self.capacity = capacity
        self._values: OrderedDict[tuple, np.ndarray] = OrderedDict()

    def __len__(self) -> int:
        """The number of preferences with an estimate."""
        return len(self._values)

    def reset(self) -> None:
        """Forgets every estimate."""
        self._values.clear()

    def get(self, p: Sequence[float]) -> np.ndarray | None:
        """The current estimate (m,) for preference p, or None if p has none."""
        value = self._values.get(tuple(np.asarray(p, dtype=np.float64).tolist()))
        return None if value is None else value.copy()

    def update(self, P: np.ndarray, means: np.ndarray) -> np.ndarray:
        """Folds batch means (G, m) into the estimates of preferences P (G, m); returns the (G, m) estimates."""
        P = np.asarray(P, dtype=np.float64)
        means = np.asarray(means, dtype=np.float64)
        if P.ndim != 2 or means.shape != P.shape:
            raise ValueError(f"means: expected shape {P.shape} like P, got {means.shape}")
        out = np.empty_like(means)
        for g in range(P.shape[0]):
            # New preferences start at the batch mean; known ones move by (1 - momentum).
            key = tuple(P[g].tolist())
            old = self._values.pop(key, None)
            new = means[g].copy() if old is None else self.momentum * old + (1.0 - self.momentum) * means[g]
            self._values[key] = new
            out[g] = new
        # Drop the least recently updated preferences beyond capacity.
        while len(self._values) > self.capacity:
            self._values.popitem(last=False)
        return out


_DEFAULT_ESTIMATE = ValueEstimate()


def default_value_estimate() -> ValueEstimate:
    """The module's shared ``ValueEstimate``, used by ``backward(v=None)`` without ``value_estimate``.

    It is shared by every model of the process: give each model its own ``ValueEstimate``
    when you train several, or ``reset()`` this one between runs.
    """
    return _DEFAULT_ESTIMATE


# ---- argument checks ------------------------------------------------------------------


def _as_tensor_list(outputs: Tensors) -> list[torch.Tensor]:
    """The output tensor(s) as a non-empty list, each a CPU float tensor that requires grad."""
    items = [outputs] if isinstance(outputs, torch.Tensor) else list(outputs)
    if not items:
        raise ValueError("outputs: expected a tensor or a non-empty sequence of tensors, got an empty sequence")
    for k, t in enumerate(items):
        name = "outputs" if isinstance(outputs, torch.Tensor) else f"outputs[{k}]"
        if not isinstance(t, torch.Tensor):
            raise ValueError(f"{name}: expected a torch.Tensor, got {type(t).__name__}")
        if t.device.type != "cpu":
            raise ValueError(f"{name}: expected a CPU tensor (pcrl's core runs on the CPU), got a tensor on {t.device}")
        if not t.is_floating_point():
            raise ValueError(f"{name}: expected a floating-point tensor, got dtype {t.dtype}")
        if not t.requires_grad:
            raise ValueError(
                f"{name}: expected a tensor that requires grad (the model's output), got one that does not"
            )
        if t.numel() == 0:
            raise ValueError(f"{name}: expected a non-empty tensor, got shape {tuple(t.shape)}")
    return items


def _objective_tensor(objectives: Tensors) -> tuple[torch.Tensor, bool]:
    """The objectives as one tensor (m,) or per sample (N, m), and whether they came as a sequence."""
    if isinstance(objectives, torch.Tensor):
        obj, from_sequence = objectives, False
    else:
        items = list(objectives)
        if not items or not all(isinstance(o, torch.Tensor) for o in items):
            raise ValueError(
                "objectives: expected a tensor (m,) or (N, m), or a sequence of m tensors, got "
                f"{type(objectives).__name__} of {[type(o).__name__ for o in items]}"
            )
        shapes = {tuple(o.shape) for o in items}
        if len(shapes) != 1 or len(next(iter(shapes))) > 1:
            raise ValueError(
                "objectives: expected m scalars or m per-sample tensors (N,) of one shape, got shapes "
                f"{[tuple(o.shape) for o in items]}"
            )
        obj = torch.stack(items, dim=-1)
        from_sequence = True
    if obj.dim() not in (1, 2):
        raise ValueError(f"objectives: expected shape (m,) or per sample (N, m), got {tuple(obj.shape)}")
    if obj.shape[-1] < 2:
        raise ValueError(f"objectives: expected m >= 2 objectives (last dimension), got shape {tuple(obj.shape)}")
    if obj.dim() == 2 and obj.shape[0] < 1:
        raise ValueError(f"objectives: expected N >= 1 samples, got shape {tuple(obj.shape)}")
    if obj.device.type != "cpu":
        raise ValueError(
            f"objectives: expected CPU tensors (pcrl's core runs on the CPU), got a tensor on {obj.device}"
        )
    if not obj.is_floating_point():
        raise ValueError(f"objectives: expected floating-point values, got dtype {obj.dtype}")
    if not obj.requires_grad:
        raise ValueError(
            "objectives: expected values computed from the outputs (requiring grad), got tensors that do "
            "not require grad (computed under no_grad or detached?)"
        )
    if not bool(torch.isfinite(obj.detach()).all()):
        raise ValueError(f"objectives: expected finite values, got {obj.detach().tolist()}")
    return obj, from_sequence


def _check_preference(row: np.ndarray, name: str) -> None:
    """Raises ValueError unless row is a finite point of the simplex."""
    if not np.all(np.isfinite(row)) or np.any(row < 0):
        raise ValueError(f"{name}: expected a preference on the simplex (finite entries >= 0), got {row.tolist()}")
    if abs(float(row.sum()) - 1.0) > SIMPLEX_TOL:
        raise ValueError(
            f"{name}: expected a preference on the simplex (entries summing to 1 within {SIMPLEX_TOL}), "
            f"got sum {float(row.sum())!r} for {row.tolist()}"
        )


def _as_float64(x, name: str) -> np.ndarray:
    """x (array-like, CPU tensor) as a float64 numpy array."""
    if isinstance(x, torch.Tensor):
        if x.device.type != "cpu":
            raise ValueError(f"{name}: expected a CPU tensor or an array, got a tensor on {x.device}")
        x = x.detach().numpy()
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: expected an array of numbers, got {type(x).__name__} ({e})") from None


def _preferences(p, groups, m: int, n_samples: int | None) -> tuple[np.ndarray, np.ndarray | None, str]:
    """Checked (P (G, m), sample groups (N,) or None, form) from the user's p and groups.

    form is "single" (p (m,)), "grouped" (p (G, m) with groups) or "per-sample" (p (N, m)).
    """
    P = _as_float64(p, "p")
    if P.ndim == 1:
        if groups is not None:
            raise ValueError(
                f"groups: expected None with a single preference p of shape ({m},); pass p as (G, {m}) "
                "rows to use groups"
            )
        if P.shape[0] != m:
            raise ValueError(f"p: expected {m} entries (one per objective), got shape {P.shape}")
        _check_preference(P, "p")
        return P.reshape(1, m), None, "single"
    if P.ndim != 2 or P.shape[1] != m or P.shape[0] < 1:
        raise ValueError(f"p: expected shape ({m},), (G, {m}) with groups, or (N, {m}) per sample, got {P.shape}")
    for g in range(P.shape[0]):
        _check_preference(P[g], f"p[{g}]")
    if groups is None:
        # One preference per sample: group identical rows.
        if n_samples is not None and P.shape[0] != n_samples:
            raise ValueError(
                f"p: expected one row per sample, shape ({n_samples}, {m}) "
                "(the outputs' first dimension), "
                f"got {P.shape}; pass groups to give (G, {m}) rows"
            )
        unique, inverse = np.unique(P, axis=0, return_inverse=True)
        return np.ascontiguousarray(unique), inverse.reshape(-1).astype(np.int64), "per-sample"
    g = groups.detach().numpy() if isinstance(groups, torch.Tensor) else np.asarray(groups)
    if g.dtype.kind not in "iu":
        raise ValueError(f"groups: expected integer group ids, got dtype {g.dtype}")
    if g.ndim != 1 or (n_samples is not None and g.shape[0] != n_samples):
        raise ValueError(
            f"groups: expected shape ({n_samples},) (one id per sample, the outputs' first dimension), got {g.shape}"
        )
    if g.size and (g.min() < 0 or g.max() >= P.shape[0]):
        raise ValueError(f"groups: expected ids in [0, {P.shape[0]}) (rows of p), got ids from {g.min()} to {g.max()}")
    return np.ascontiguousarray(P), g.astype(np.int64), "grouped"


# ---- 1. the output-level Jacobian -------------------------------------------------------


def _batched_grad(obj: torch.Tensor, outs: list[torch.Tensor]) -> tuple[torch.Tensor, ...]:
    """All m rows in one vectorized backward (grad_outputs = the identity)."""
    m = obj.shape[0]
    eye = torch.eye(m, dtype=obj.dtype)
    return torch.autograd.grad(
        obj, outs, grad_outputs=eye, retain_graph=True, is_grads_batched=True, allow_unused=True, materialize_grads=True
    )


def _loop_grad(obj: torch.Tensor, outs: list[torch.Tensor]) -> tuple[torch.Tensor, ...]:
    """One backward per objective, stacked into (m, *shape) per output tensor."""
    rows = [
        torch.autograd.grad(obj[i], outs, retain_graph=True, allow_unused=True, materialize_grads=True)
        for i in range(obj.shape[0])
    ]
    return tuple(torch.stack([r[k] for r in rows]) for k in range(len(outs)))


def jacobian(objectives: Tensors, outputs: Tensors, *, mode: str = "auto") -> torch.Tensor:
    """The output-level Jacobian J (m, B): row i is the gradient of objective i with respect to the outputs.

    ``objectives``: a tensor (m,), a per-sample tensor (N, m) (objective i is the mean of
    column i), or a sequence of m scalars or of m per-sample tensors (N,). ``outputs``: a tensor
    or a sequence of tensors; B is their total number of entries, in order. ``mode``: "batched"
    (one vectorized backward), "loop" (one backward per objective) or "auto" (the loop for m = 2,
    batched for m >= 3, falling back to the loop where an operation has no batched backward:
    the faster of the two in ``bench/torch_api_compare.py``). The graph is kept (the model
    part is not touched), so the outputs can be backpropagated afterwards. J has the outputs'
    dtype (float32 for float16/bfloat16 outputs, float64 if any output is float64) and is
    C-contiguous, ready for the core without a copy: for one output tensor and the vectorized
    backward it is autograd's result itself; the loop stacks its m rows (one copy of m x B).

    Raises ValueError for non-finite objectives or gradients and for objectives that do not
    depend on the outputs.
    """
    if mode not in JACOBIAN_MODES:
        raise ValueError(f"mode: expected one of {', '.join(JACOBIAN_MODES)}, got {mode!r}")
    outs = _as_tensor_list(outputs)
    obj, from_sequence = _objective_tensor(objectives)
    if obj.dim() == 2:
        obj = obj.mean(dim=0)
    m = obj.shape[0]
    # Differentiate only objectives -> outputs: one backward per row for m = 2, else all at once.
    try:
        if mode == "loop" or (mode == "auto" and m == 2):
            grads = _loop_grad(obj, outs)
        else:
            try:
                with warnings.catch_warnings():
                    warnings.filterwarnings("ignore", message=".*performance drop.*")
                    grads = _batched_grad(obj, outs)
            except RuntimeError:
                if mode == "batched":
                    raise
                grads = _loop_grad(obj, outs)
    except RuntimeError as e:
        if "does not require grad" in str(e) or "not have been used" in str(e):
            raise ValueError(
                f"objectives: expected values computed from the outputs, got ones autograd cannot "
                f"differentiate with respect to them ({e})"
            ) from None
        raise
    # One (m, B) matrix in one dtype the core takes.
    dtype = torch.float64 if any(t.dtype == torch.float64 for t in outs) else torch.float32
    flat = [g.reshape(m, -1) for g in grads]
    J = flat[0] if len(flat) == 1 else torch.cat(flat, dim=1)
    if J.dtype != dtype:
        J = J.to(dtype)
    if not J.is_contiguous():
        J = J.contiguous()
    _check_dependence(J, obj, outs, objectives if from_sequence else None)
    if not bool(torch.isfinite(J).all()):
        bad = sorted({int(i) for i in torch.nonzero(~torch.isfinite(J))[:, 0]})
        raise ValueError(
            "objectives: expected finite gradients with respect to the outputs, got non-finite entries in "
            f"the gradient of objective(s) {bad}"
        )
    return J


def _reaches(root: torch.Tensor, outs: list[torch.Tensor]) -> bool:
    """Whether the autograd graph of root leads to any of the outputs (a walk over grad_fn nodes)."""
    targets = {t.grad_fn for t in outs if t.grad_fn is not None}
    leaves = {id(t) for t in outs if t.grad_fn is None}
    stack, seen = [root.grad_fn], set()
    while stack:
        node = stack.pop()
        if node is None or node in seen:
            continue
        seen.add(node)
        if node in targets or id(getattr(node, "variable", None)) in leaves:
            return True
        stack.extend(fn for fn, _ in node.next_functions)
    return False


def _check_dependence(J: torch.Tensor, obj: torch.Tensor, outs: list[torch.Tensor], items) -> None:
    """Raises ValueError for objectives that do not depend on the outputs.

    A zero row of J is a legitimate gradient (a flat point, an advantage that is zero on the
    batch), so the check walks the graph: of each objective given separately, or of the
    objective tensor as a whole when they came as one tensor.
    """
    zero = [i for i in range(J.shape[0]) if not bool(J[i].any())]
    if not zero:
        return
    if items is not None:
        missing = [i for i in zero if not items[i].requires_grad or not _reaches(items[i], outs)]
    else:
        missing = zero if not _reaches(obj, outs) else []
    if missing:
        raise ValueError(
            f"objectives: expected every objective to depend on the outputs, got objective(s) {missing} "
            "whose autograd graph does not reach them"
        )


# ---- 2. the direction --------------------------------------------------------------------


def _core_array(J: torch.Tensor) -> np.ndarray:
    """A numpy view of J (no copy for a C-contiguous float32/float64 CPU tensor)."""
    if not isinstance(J, torch.Tensor):
        return np.asarray(J)
    if J.device.type != "cpu":
        raise ValueError(f"J: expected a CPU tensor (pcrl's core runs on the CPU), got a tensor on {J.device}")
    J = J.detach()
    if J.dtype not in (torch.float32, torch.float64):
        J = J.to(torch.float32)
    return J.contiguous().numpy()


def direction(
    J,
    p,
    method: str = "preco",
    *,
    v=None,
    groups=None,
    lam: float = 1.0,
    eps: float = 1e-4,
    c: float = 0.5,
    eta: float = 0.0,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The core's ascent direction d (B,) and coefficients (G, m) of a Jacobian J (m, B).

    ``p`` (m,) with ``groups=None``, or (G, m) with ``groups`` (B,) giving each *column* of J
    its row of p (``pcrl_core.group_directions``). ``v`` (m,) or (G, m) like p; required by
    preco, epo and cagrad. ``lam`` (PreCo, SDMGrad), ``eps`` (EPO), ``c`` (CAGrad) and ``eta``
    (> 0: the eq. 38 similarity gradient) are the core's. d is a tensor sharing memory with
    the core's result, in J's dtype (float32 or float64); the coefficients are float64.
    """
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    Jn = _core_array(J)
    if Jn.ndim != 2:
        raise ValueError(f"J: expected a 2-D array (m, B), got shape {Jn.shape}")
    m, B = Jn.shape
    P = _as_float64(p, "p")
    V = None if v is None else _as_float64(v, "v")
    if method in VALUE_METHODS and V is None:
        raise ValueError(f"v: expected the value estimate ({m} entries per preference) for method {method!r}, got None")
    if groups is None:
        if P.shape != (m,):
            raise ValueError(f"p: expected shape ({m},) (one entry per row of J), got {P.shape}")
        _check_preference(P, "p")
        if V is not None and V.shape != (m,):
            raise ValueError(f"v: expected shape ({m},) like p, got {V.shape}")
        if V is not None and not np.all(np.isfinite(V)):
            raise ValueError(f"v: expected finite values, got {V.tolist()}")
        d, coeffs = pcrl_core.direction(method, Jn, P, V, lam=lam, eps=eps, c=c, eta=eta, return_coeffs=True)
        return torch.from_numpy(d), torch.from_numpy(coeffs).reshape(1, m)
    if P.ndim != 2 or P.shape[1] != m:
        raise ValueError(f"p: expected shape (G, {m}) with groups, got {P.shape}")
    for g in range(P.shape[0]):
        _check_preference(P[g], f"p[{g}]")
    if V is not None:
        if V.shape != P.shape:
            raise ValueError(f"v: expected shape {P.shape} like p, got {V.shape}")
        if not np.all(np.isfinite(V)):
            raise ValueError(f"v: expected finite values, got {V.tolist()}")
    gid = groups.detach().numpy() if isinstance(groups, torch.Tensor) else np.asarray(groups)
    if gid.shape != (B,):
        raise ValueError(f"groups: expected shape ({B},) (one id per column of J), got {gid.shape}")
    d, C = pcrl_core.group_directions(method, Jn, gid, P, V, lam=lam, eps=eps, c=c, eta=eta)
    return torch.from_numpy(d), torch.from_numpy(C)


# ---- 3. backpropagation ------------------------------------------------------------------


def _as_reference(reference: Tensors, outs: list[torch.Tensor]) -> list[torch.Tensor]:
    """The trust region's reference tensors, checked against the outputs."""
    refs = [reference] if isinstance(reference, torch.Tensor) else list(reference)
    if len(refs) != len(outs) or not all(isinstance(r, torch.Tensor) for r in refs):
        raise ValueError(
            f"reference: expected {len(outs)} tensor(s) like outputs, got {[type(r).__name__ for r in refs]}"
        )
    for k, (r, t) in enumerate(zip(refs, outs)):
        if r.shape != t.shape:
            raise ValueError(f"reference: expected shape {tuple(t.shape)} like outputs[{k}], got {tuple(r.shape)}")
        if r.device.type != "cpu":
            raise ValueError(f"reference: expected CPU tensors, got a tensor on {r.device}")
    return [r.detach() for r in refs]


def apply_direction(
    outputs: Tensors,
    d: torch.Tensor,
    *,
    trust_region: float | None = None,
    reference: Tensors | None = None,
    grad_scaler=None,
    inputs=None,
    retain_graph: bool = False,
) -> float:
    """Backpropagates the ascent direction d (B,) through the model; returns the trust region's clipped fraction.

    Accumulates the gradient of -(d . outputs) into the ``.grad`` of the parameters (or of
    ``inputs``), like ``loss.backward()``: a minimizing optimizer step then *increases* the
    objectives along d. ``trust_region`` (eps > 0) with ``reference`` (tensor(s) like the
    outputs) is eq. 25 / 33: entries with |outputs - reference| > eps get no gradient.
    ``grad_scaler`` (a ``torch.amp.GradScaler``) multiplies the gradient by its scale, as
    ``scaler.scale(loss).backward()`` would.
    """
    outs = _as_tensor_list(outputs)
    sizes = [t.numel() for t in outs]
    if not isinstance(d, torch.Tensor):
        d = torch.as_tensor(np.asarray(d))
    if d.dim() != 1 or d.shape[0] != sum(sizes):
        raise ValueError(f"d: expected shape ({sum(sizes)},) (one entry per output entry), got {tuple(d.shape)}")
    if not bool(torch.isfinite(d).all()):
        raise ValueError("d: expected finite entries, got non-finite ones")
    grads = [(-piece).reshape(t.shape).to(t.dtype) for piece, t in zip(torch.split(d, sizes), outs)]
    clipped = 0.0
    if trust_region is not None:
        if not (isinstance(trust_region, (int, float)) and math.isfinite(trust_region) and trust_region > 0):
            raise ValueError(f"trust_region: expected a finite eps > 0, got {trust_region!r}")
        if reference is None:
            raise ValueError(
                "reference: expected the outputs at the start of the update (tensor(s) like outputs) with "
                "trust_region, got None"
            )
        refs = _as_reference(reference, outs)
        # Eq. 25 / 33: clip(x, ref - eps, ref + eps) has zero gradient outside the band.
        masks = [((t.detach() - r).abs() <= trust_region) for t, r in zip(outs, refs)]
        grads = [g * mask for g, mask in zip(grads, masks)]
        clipped = 1.0 - sum(int(mask.sum()) for mask in masks) / sum(sizes)
    elif reference is not None:
        raise ValueError("trust_region: expected eps > 0 when a reference is given, got None")
    if grad_scaler is not None:
        grads = [grad_scaler.scale(g) for g in grads]
    torch.autograd.backward(outs, grads, retain_graph=retain_graph, inputs=inputs)
    return clipped


# ---- the whole step ----------------------------------------------------------------------


def _group_means(values: torch.Tensor, groups: np.ndarray | None, n_groups: int, name: str) -> np.ndarray:
    """(G, m) float64 means of per-sample rows (N, m) over each group (or of one (m,) row)."""
    if isinstance(values, torch.Tensor):
        x = values.detach().to(torch.float64).numpy()
    else:
        x = np.asarray(values, np.float64)
    if x.ndim == 1:
        return x.reshape(1, -1)
    if groups is None:
        return x.mean(axis=0, keepdims=True)
    if x.shape[0] != groups.shape[0]:
        raise ValueError(f"{name}: expected one row per sample, ({groups.shape[0]}, {x.shape[1]}), got {x.shape}")
    sums = np.zeros((n_groups, x.shape[1]))
    np.add.at(sums, groups, x)
    counts = np.bincount(groups, minlength=n_groups).astype(np.float64)
    return sums / np.maximum(counts, 1.0)[:, None]


def backward(
    objectives: Tensors,
    outputs: Tensors,
    p,
    method: str = "preco",
    *,
    lam: float = 1.0,
    v=None,
    groups=None,
    eps: float = 1e-4,
    c: float = 0.5,
    eta: float = 0.0,
    trust_region: float | None = None,
    reference: Tensors | None = None,
    value_estimate: ValueEstimate | None = None,
    grad_scaler=None,
    inputs=None,
    retain_graph: bool = False,
    jacobian_mode: str = "auto",
) -> Update:
    """One preference-controlled update: output-level Jacobian, the core's direction, backprop into ``.grad``.

    ``objectives`` (to MAXIMIZE): a tensor (m,) of batch values, a per-sample tensor (N, m), or
    a sequence of m scalars or m per-sample tensors (N,), computed from ``outputs`` (a tensor
    or a sequence of tensors whose first dimension is the N samples when preferences vary per
    sample). ``p``: (m,), (G, m) with ``groups`` (N,), or (N, m) per sample (see the module
    docs). ``method``: one of ``METHODS``; ``lam``, ``eps``, ``c``, ``eta`` are the core's.
    ``v``: the value estimate ((m,), (G, m) or (N, m) like p), or None for the running
    estimate kept in ``value_estimate`` (default: ``default_value_estimate()``).
    ``trust_region``, ``reference``, ``grad_scaler``, ``inputs``, ``retain_graph``: see
    ``apply_direction``; ``jacobian_mode``: see ``jacobian``.

    The parameters' ``.grad`` receive (accumulate) the gradient of -(d . outputs): call
    ``optimizer.step()`` after it, and the minimizing optimizer moves the model to *increase*
    the objectives along the direction d. Returns an ``Update`` with d, the coefficients, the
    values used and J. Raises ValueError for mismatched shapes, p off the simplex, objectives
    that do not depend on the outputs and non-finite values.
    """
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    outs = _as_tensor_list(outputs)
    obj, _ = _objective_tensor(objectives)
    m = obj.shape[-1]
    # Preferences: one, or one group per sample set.
    varying = not (groups is None and _as_float64(p, "p").ndim == 1)
    n_samples = None
    if varying:
        n_samples = outs[0].shape[0] if outs[0].dim() > 0 else None
        for k, t in enumerate(outs):
            if t.dim() == 0 or t.shape[0] != n_samples:
                raise ValueError(
                    f"outputs[{k}]: expected the samples along the first dimension, "
                    f"shape ({n_samples}, ...) "
                    f"like outputs[0], got {tuple(t.shape)}"
                )
    P, sample_groups, form = _preferences(p, groups, m, n_samples)
    n_groups = P.shape[0]
    if varying and obj.dim() == 2 and obj.shape[0] != n_samples:
        raise ValueError(f"objectives: expected one row per sample, ({n_samples}, {m}), got {tuple(obj.shape)}")
    J = jacobian(objectives, outs, mode=jacobian_mode)
    # Values: given, or the running estimate from the objectives' own values.
    if v is not None:
        V = _as_float64(v, "v")
        expected = {"single": (m,), "grouped": P.shape, "per-sample": (n_samples, m)}[form]
        if V.shape != expected:
            raise ValueError(f"v: expected shape {expected} ({form} preferences), got {V.shape}")
        if not np.all(np.isfinite(V)):
            raise ValueError(f"v: expected finite values, got {V.tolist()}")
        V = _group_means(V, sample_groups, n_groups, "v") if form == "per-sample" else V.reshape(n_groups, m)
    else:
        if varying and obj.dim() != 2:
            raise ValueError(
                f"objectives: expected per-sample values (N, {m}) to estimate v for each preference "
                f"(v=None with several preferences), got shape {tuple(obj.shape)}; pass v instead"
            )
        means = _group_means(obj, sample_groups, n_groups, "objectives")
        V = (value_estimate if value_estimate is not None else _DEFAULT_ESTIMATE).update(P, means)
    # The core's direction: one preference, or one coefficient vector per group of columns.
    if sample_groups is None:
        d, C = direction(J, P[0], method, v=V[0], lam=lam, eps=eps, c=c, eta=eta)
    else:
        per_sample = [t.numel() // n_samples for t in outs]
        column_groups = np.concatenate([np.repeat(sample_groups, k) for k in per_sample])
        d, C = direction(J, P, method, v=V, groups=column_groups, lam=lam, eps=eps, c=c, eta=eta)
    clipped = apply_direction(
        outs,
        d,
        trust_region=trust_region,
        reference=reference,
        grad_scaler=grad_scaler,
        inputs=inputs,
        retain_graph=retain_graph,
    )
    return Update(
        direction=d,
        coeffs=C,
        values=torch.from_numpy(np.ascontiguousarray(V)),
        preferences=torch.from_numpy(P),
        groups=None if sample_groups is None else torch.from_numpy(sample_groups),
        jacobian=J.detach(),
        clipped=clipped,
    )


__all__ = [
    "METHODS",
    "VALUE_METHODS",
    "JACOBIAN_MODES",
    "Update",
    "ValueEstimate",
    "default_value_estimate",
    "jacobian",
    "direction",
    "apply_direction",
    "backward",
]
