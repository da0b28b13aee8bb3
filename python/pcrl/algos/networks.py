"""Preference-conditioned networks of PCRL-PPO and PCRL-TD3 and the observation scaling they read.

Every network takes the pair (s, p): the (scaled) observation concatenated with the
preference. PPO's actor outputs the logits of a categorical policy pi(a | s, p); its critic
outputs m values, one per objective (v(s, p) of eq. 27). For continuous actions (TD3) the
actor is a deterministic mu(s, p) squashed into the action bounds, the SAC-based baseline's
actor a tanh-squashed Gaussian, and the critic a pair of Q(s, a, p) networks with m outputs
each, evaluated together as one batched matmul per layer (``TwinCritic``). Paper default: 3
hidden layers of 256 ReLU units each (tables 8, 10, 12 and 13).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn


def mlp(in_dim: int, out_dim: int, hidden_layers: int, hidden_units: int) -> nn.Sequential:
    """A ReLU multi-layer perceptron with ``hidden_layers`` layers of ``hidden_units`` units."""
    layers: list[nn.Module] = []
    width = in_dim
    for _ in range(hidden_layers):
        layers += [nn.Linear(width, hidden_units), nn.ReLU()]
        width = hidden_units
    layers.append(nn.Linear(width, out_dim))
    return nn.Sequential(*layers)


class MLPLayers(list):
    """The (weight, bias) pairs of an ``mlp`` body, with ``transposed``: each weight's transposed view, made once.

    The views follow the parameters' in-place updates (Adam, ``load_state_dict``), so a list made
    once per round serves every forward pass of the round.
    """

    def __init__(self, pairs: list[tuple[torch.Tensor, torch.Tensor]]):
        super().__init__(pairs)
        #: weight.t() of each layer, in order.
        self.transposed = [weight.t() for weight, _ in pairs]


def mlp_layers(body: nn.Sequential) -> MLPLayers:
    """The (weight, bias) parameters of an ``mlp`` body's linear layers, in order (what the written-out passes read)."""
    return MLPLayers([(layer.weight, layer.bias) for layer in body if isinstance(layer, nn.Linear)])


def mlp_forward(
    layers: list[tuple[torch.Tensor, torch.Tensor]], x: torch.Tensor, keep: bool = False
) -> tuple[torch.Tensor, list[torch.Tensor]]:
    """Runs an ``mlp`` body, given as ``mlp_layers(body)``, on rows x (B, in) without autograd.

    Returns the output and, with ``keep``, each layer's input (x, then each ReLU output: what
    ``mlp_backward`` reads). One ``addmm`` per layer, what ``nn.Linear`` computes, with in-place
    ReLUs, so the output equals ``body(x)`` bit for bit.
    """
    if torch.is_grad_enabled():
        with torch.no_grad():
            return mlp_forward(layers, x, keep)
    inputs: list[torch.Tensor] = []
    h = x
    last = len(layers) - 1
    transposed = getattr(layers, "transposed", None) or [weight.t() for weight, _ in layers]
    for i, ((_, bias), weight_t) in enumerate(zip(layers, transposed)):
        if keep:
            inputs.append(h)
        h = torch.addmm(bias, h, weight_t)
        if i < last:
            h = h.clamp_min_(0.0)
    return h, inputs


def mlp_backward(
    layers: list[tuple[torch.Tensor, torch.Tensor]], inputs: list[torch.Tensor], grad_output: torch.Tensor
) -> None:
    """Sets the ``.grad`` of every parameter in ``layers`` from d loss / d output (B, out), without autograd.

    ``inputs`` are the layer inputs kept by ``mlp_forward(layers, x, keep=True)``. The gradients are
    those of autograd through the body (the tests compare): weight g^T h, bias the column sums of
    g, then g W through ReLU's derivative (``threshold_backward``: zero where the layer's output is
    zero) for the layer below; the first layer's input gradient is not formed. Gradient tensors
    already there (the previous step's) are written in place.
    """
    if torch.is_grad_enabled():
        with torch.no_grad():
            return mlp_backward(layers, inputs, grad_output)
    g = grad_output
    for i in range(len(layers) - 1, -1, -1):
        weight, bias = layers[i]
        if weight.grad is not None and bias.grad is not None:
            # The previous step's gradient tensors are overwritten in place (no new allocation).
            torch.mm(g.t(), inputs[i], out=weight.grad)
            torch.sum(g, 0, out=bias.grad)
        else:
            weight.grad = torch.mm(g.t(), inputs[i])
            bias.grad = g.sum(0)
        if i > 0:
            g = torch.mm(g, weight)
            # ReLU's derivative in place: zero where the layer's output is zero.
            g = torch.ops.aten.threshold_backward.grad_input(g, inputs[i], 0.0, grad_input=g)


def conditioned_inputs(transform: nn.Module, obs: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """A preference-conditioned network's input rows [transform(s), p] (..., in), float32."""
    return torch.cat((transform(obs), p.to(torch.float32)), dim=-1)


class ObsTransform(nn.Module):
    """Turns raw observations into network inputs; no parameters, the same at train and test time.

    ``kind="fruit-tree-path"`` (the Fruit-Tree default): the node [row, col] becomes its path
    from the root, ``depth + 1`` numbers: row / depth, then for each level j < depth the
    action taken there as -1 (left) / +1 (right), or 0 below the node's row. Action j is bit
    (row - 1 - j) of col. Nearby-looking [row, col] pairs of different subtrees get clearly
    different inputs, which a 2-number input cannot give a small MLP.
    ``kind="fruit-tree"``: the 2 numbers [row / depth, (col + 0.5) / 2^row] (the depth fraction
    and the centre of the node's interval in [0, 1]).
    ``kind="identity"``: the observation is passed through (MO-Reacher's cos/sin/0.1·velocity
    entries are already of order one).
    """

    KINDS = ("identity", "fruit-tree", "fruit-tree-path")

    def __init__(self, kind: str = "identity", depth: int = 6, obs_dim: int = 2):
        super().__init__()
        if kind not in self.KINDS:
            raise ValueError(f"kind: expected one of {self.KINDS}, got {kind!r}")
        self.kind = kind
        self.depth = int(depth)
        self.in_dim = int(obs_dim)
        self.register_buffer("levels", torch.arange(self.depth, dtype=torch.float32), persistent=False)
        #: fruit-tree-path: every node's [row, col] (float32) and its transformed row, for the lookup in ``forward``.
        self._nodes: np.ndarray | None = None
        self._table: np.ndarray | None = None
        if self.kind == "fruit-tree-path" and self.depth <= self.TABLE_MAX_DEPTH:
            rows = np.concatenate([np.full(1 << r, r) for r in range(self.depth + 1)])
            cols = np.concatenate([np.arange(1 << r) for r in range(self.depth + 1)])
            nodes = torch.as_tensor(np.stack((rows, cols), axis=1), dtype=torch.float32)
            self._nodes = nodes.numpy()
            self._table = self._formula(nodes).numpy()

    @property
    def out_dim(self) -> int:
        """Length of the transformed observation."""
        return {"identity": self.in_dim, "fruit-tree": 2, "fruit-tree-path": self.depth + 1}[self.kind]

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Returns the transformed observation batch (float32, same leading shape).

        fruit-tree-path on a batch of tree nodes (CPU, no autograd) reads each node's row from a
        table the formula computed once for every node (the same bits, a few numpy calls instead
        of about twenty tensor ops); any other batch goes through the formula.
        """
        if self.kind == "identity":
            return obs.to(torch.float32)
        if self._table is not None and obs.device.type == "cpu" and not obs.requires_grad and obs.shape[-1] == 2:
            found = self._lookup(obs.to(torch.float32).numpy())
            if found is not None:
                return torch.from_numpy(found)
        return self._formula(obs)

    def numpy_rows(self, obs: np.ndarray) -> np.ndarray:
        """``forward`` of raw observations (..., obs_dim) given as numpy: float32 rows (..., out_dim), the same bits."""
        obs = np.asarray(obs).astype(np.float32)
        if self.kind == "identity":
            return obs
        if self._table is not None and obs.shape[-1] == 2:
            found = self._lookup(obs)
            if found is not None:
                return found
        return self._formula(torch.from_numpy(obs)).numpy()

    #: Deepest tree whose nodes (2^(depth+1) - 1 rows) the fruit-tree-path lookup table holds.
    TABLE_MAX_DEPTH = 12

    def _lookup(self, obs: np.ndarray) -> np.ndarray | None:
        """The table rows of float32 nodes [row, col] (..., 2), or None if any entry is not a node of the tree."""
        # Node (row, col) is table row 2^row - 1 + col; the stored node there must equal the input.
        # fmax / fmin drop NaN and bound infinities (such an input then fails the comparison, not the cast).
        with np.errstate(over="ignore", invalid="ignore"):
            index = np.fmin(np.fmax(np.exp2(obs[..., 0]) + obs[..., 1] - 1.0, 0.0), self._table.shape[0] - 1)
        index = index.astype(np.int64)
        if not (self._nodes.take(index, axis=0) == obs).all():
            return None
        return self._table.take(index, axis=0)

    def _formula(self, obs: torch.Tensor) -> torch.Tensor:
        """The transform computed from [row, col] with tensor ops (any obs; ``forward`` without the lookup)."""
        obs = obs.to(torch.float32)
        if self.kind == "identity":
            return obs
        row, col = obs[..., 0], obs[..., 1]
        if self.kind == "fruit-tree":
            centre = (col + 0.5) / torch.exp2(row)
            return torch.stack((row / self.depth, centre), dim=-1)
        # Level j's action is bit (row - 1 - j) of col, for the levels above the node.
        shift = (row.unsqueeze(-1) - 1.0 - self.levels).clamp(min=0.0)
        bits = torch.remainder(torch.floor(col.unsqueeze(-1) / torch.exp2(shift)), 2.0)
        above = (self.levels < row.unsqueeze(-1)).to(torch.float32)
        return torch.cat(((row / self.depth).unsqueeze(-1), above * (2.0 * bits - 1.0)), dim=-1)


class ConditionedMLP(nn.Module):
    """An MLP from [scaled s, p] to ``out_dim`` outputs: the body of the PPO actor and critic."""

    def __init__(
        self,
        obs_dim: int,
        reward_dim: int,
        out_dim: int,
        hidden_layers: int = 3,
        hidden_units: int = 256,
        transform: ObsTransform | None = None,
    ):
        super().__init__()
        self.transform = transform if transform is not None else ObsTransform(obs_dim=obs_dim)
        self.body = mlp(self.transform.out_dim + reward_dim, out_dim, hidden_layers, hidden_units)

    def inputs(self, obs: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """The network's input rows [scaled s, p] (..., in); ``body(inputs(s, p))`` is ``forward(s, p)``."""
        return conditioned_inputs(self.transform, obs, p)

    def forward(self, obs: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """Returns the outputs (..., out_dim) for observations and preferences."""
        return self.body(self.inputs(obs, p))


class Actor(ConditionedMLP):
    """Categorical policy pi(a | s, p): an MLP from [scaled s, p] to the action logits."""

    def __init__(
        self,
        obs_dim: int,
        reward_dim: int,
        num_actions: int,
        hidden_layers: int = 3,
        hidden_units: int = 256,
        transform: ObsTransform | None = None,
    ):
        super().__init__(obs_dim, reward_dim, num_actions, hidden_layers, hidden_units, transform)


class Critic(ConditionedMLP):
    """Multi-objective value v(s, p): an MLP from [scaled s, p] to m values."""

    def __init__(
        self,
        obs_dim: int,
        reward_dim: int,
        hidden_layers: int = 3,
        hidden_units: int = 256,
        transform: ObsTransform | None = None,
    ):
        super().__init__(obs_dim, reward_dim, reward_dim, hidden_layers, hidden_units, transform)


class SquashedActionScale(nn.Module):
    """Maps tanh outputs in [-1, 1] onto the action box [low, high] (buffers, no parameters)."""

    def __init__(self, low: torch.Tensor, high: torch.Tensor):
        super().__init__()
        low = torch.as_tensor(low, dtype=torch.float32).reshape(-1)
        high = torch.as_tensor(high, dtype=torch.float32).reshape(-1)
        if low.shape != high.shape or not bool(torch.all(torch.isfinite(low) & torch.isfinite(high) & (high > low))):
            raise ValueError(
                f"action bounds: expected finite low < high of one shape, got {low.tolist()} and {high.tolist()}"
            )
        self.register_buffer("scale", (high - low) / 2.0)
        self.register_buffer("centre", (high + low) / 2.0)

    def forward(self, squashed: torch.Tensor) -> torch.Tensor:
        """Returns centre + scale * squashed."""
        return self.centre + self.scale * squashed


class BoxActor(ConditionedMLP):
    """A policy over an action box: an MLP from [scaled s, p] to ``outputs_per_action`` values per action dimension
    (a subclass's class attribute), with the box's ``bounds`` (``SquashedActionScale``) mapping tanh outputs onto
    [low, high]."""

    #: Network outputs per action dimension (1: the action itself; 2: a mean and a log std).
    outputs_per_action = 1

    def __init__(
        self,
        obs_dim: int,
        reward_dim: int,
        low: torch.Tensor,
        high: torch.Tensor,
        hidden_layers: int = 3,
        hidden_units: int = 256,
        transform: ObsTransform | None = None,
    ):
        action_dim = int(torch.as_tensor(low).numel())
        outputs = self.outputs_per_action * action_dim
        super().__init__(obs_dim, reward_dim, outputs, hidden_layers, hidden_units, transform)
        self.bounds = SquashedActionScale(low, high)
        self.action_dim = action_dim


class DeterministicActor(BoxActor):
    """TD3's deterministic policy mu(s, p): an MLP from [scaled s, p] to tanh-squashed actions in the box."""

    outputs_per_action = 1

    def forward(self, obs: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """Returns the actions (..., action_dim), inside [low, high]."""
        return self.bounds(torch.tanh(self.body(self.inputs(obs, p))))

    @torch.no_grad()
    def act(self, obs: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """``forward`` without autograd and module calls (the same values bit for bit), for rows (B, obs_dim)."""
        return self.bounds(torch.tanh(mlp_forward(mlp_layers(self.body), self.inputs(obs, p))[0]))

    @torch.no_grad()
    def act_kept(self, obs: torch.Tensor, p: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor], torch.Tensor]:
        """``act`` plus what ``backward_actions`` reads: (actions, the body's layer inputs, the tanh outputs)."""
        z, kept = mlp_forward(mlp_layers(self.body), self.inputs(obs, p), keep=True)
        squashed = torch.tanh(z)
        return self.bounds(squashed), kept, squashed

    @torch.no_grad()
    def backward_actions(self, kept: list[torch.Tensor], squashed: torch.Tensor, grad_actions: torch.Tensor) -> None:
        """Sets the body's ``.grad`` from d loss / d actions (B, action_dim) of an ``act_kept`` pass, without autograd.

        Through the box's scale and tanh (derivative 1 - tanh^2), then ``mlp_backward``; autograd's
        gradients through ``forward`` (the tests compare).
        """
        grad = grad_actions * self.bounds.scale * (1.0 - squashed * squashed)
        mlp_backward(mlp_layers(self.body), kept, grad)


#: Bounds of the Gaussian actor's log standard deviation (the usual SAC range).
LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class GaussianActor(BoxActor):
    """A tanh-squashed Gaussian policy pi(a | s, p) (SAC): an MLP from [scaled s, p] to mean and log std."""

    outputs_per_action = 2

    def distribution(self, obs: torch.Tensor, p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Returns the pre-squash mean and log std (..., action_dim); the log std lies in [LOG_STD_MIN, LOG_STD_MAX]."""
        out = self.body(conditioned_inputs(self.transform, obs, p))
        mean, raw = out.split(self.action_dim, dim=-1)
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(raw) + 1.0)
        return mean, log_std

    def forward(self, obs: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """Returns the deterministic action: the squashed mean, inside [low, high]."""
        mean, _ = self.distribution(obs, p)
        return self.bounds(torch.tanh(mean))

    def sample(
        self, obs: torch.Tensor, p: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Returns a reparameterized action sample and its log density log pi(a | s, p) (...,).

        a = centre + scale * tanh(mean + std * eps) with eps ~ N(0, I) drawn from ``generator``; the
        density includes the tanh and scale Jacobians.
        """
        mean, log_std = self.distribution(obs, p)
        eps = torch.randn(mean.shape, generator=generator, dtype=mean.dtype)
        u = mean + log_std.exp() * eps
        squashed = torch.tanh(u)
        # Gaussian log density of u, minus log |d a / d u| = log scale + log (1 - tanh^2 u).
        log_prob = (-0.5 * eps.pow(2) - log_std - 0.5 * math.log(2.0 * math.pi)).sum(-1)
        log_prob = log_prob - (2.0 * (math.log(2.0) - u - nn.functional.softplus(-2.0 * u))).sum(-1)
        log_prob = log_prob - torch.log(self.bounds.scale).sum()
        return self.bounds(squashed), log_prob


def stacked_twin_layers(widths: list[int]) -> tuple[nn.ParameterList, nn.ParameterList]:
    """Two MLPs' layers stacked: weights (2, in, out) and biases (2, 1, out) for each consecutive pair of widths.

    The initialization is ``nn.Linear``'s (uniform in +-1/sqrt(in)), drawn for critic 1 then critic 2,
    weights then biases, layer by layer, from torch's global generator.
    """
    weights, biases = nn.ParameterList(), nn.ParameterList()
    for width_in, width_out in zip(widths, widths[1:]):
        bound = 1.0 / math.sqrt(width_in)
        weights.append(nn.Parameter(torch.empty(2, width_in, width_out).uniform_(-bound, bound)))
        biases.append(nn.Parameter(torch.empty(2, 1, width_out).uniform_(-bound, bound)))
    return weights, biases


def stacked_twin_forward(
    layers: list[tuple[torch.Tensor, torch.Tensor]], x: torch.Tensor, inplace: bool
) -> torch.Tensor:
    """Both stacked MLPs on the same rows x (B, in): (2, B, out), one batched matmul per layer, ReLU between.

    ``inplace`` clamps each hidden output in place (no autograd graph through it); otherwise ``torch.relu``.
    """
    h = x.unsqueeze(0).expand(2, *x.shape)
    last = len(layers) - 1
    for i, (w, b) in enumerate(layers):
        h = torch.baddbmm(b, h, w)
        if i < last:
            h = h.clamp_min_(0.0) if inplace else torch.relu(h)
    return h


class TwinCritic(nn.Module):
    """TD3's twin critics Q_1, Q_2 (s, a, p), each with m outputs, as one stacked network.

    Layer l holds the weights of both critics as one (2, in, out) tensor, so both are evaluated
    with one batched matmul per layer (``torch.baddbmm``) instead of two passes. Initialization
    is ``nn.Linear``'s (weights and biases uniform in +-1/sqrt(in)), independently for each critic.
    ``q1_with_action_jacobian`` gives Q_1 and its action Jacobian d Q_1i / d a (eq. 26) without
    autograd, by one reverse pass over the m objectives stacked as rows.
    """

    def __init__(
        self,
        obs_dim: int,
        reward_dim: int,
        action_dim: int,
        hidden_layers: int = 3,
        hidden_units: int = 256,
        transform: ObsTransform | None = None,
    ):
        super().__init__()
        self.transform = transform if transform is not None else ObsTransform(obs_dim=obs_dim)
        self.reward_dim = int(reward_dim)
        self.action_dim = int(action_dim)
        self.obs_width = self.transform.out_dim
        widths = [self.obs_width + self.action_dim + self.reward_dim] + [hidden_units] * hidden_layers + [reward_dim]
        self.weights, self.biases = stacked_twin_layers(widths)

    def inputs(self, obs: torch.Tensor, a: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """The critics' input rows [scaled s, a, p] (B, in)."""
        return torch.cat((self.transform(obs), a.to(torch.float32), p.to(torch.float32)), dim=-1)

    def layers(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """The (weights, biases) of each layer, (2, in, out) and (2, 1, out), in order (one ParameterList walk)."""
        return list(zip(self.weights, self.biases))

    def forward(self, obs: torch.Tensor, a: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """Returns both critics' values (2, B, m) for a batch of (s, a, p)."""
        return stacked_twin_forward(self.layers(), self.inputs(obs, a, p), inplace=True)

    def q1(self, obs: torch.Tensor, a: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """Returns the first critic's values (B, m)."""
        h = self.inputs(obs, a, p)
        layers = self.layers()
        last = len(layers) - 1
        for i, (w, b) in enumerate(layers):
            h = torch.addmm(b[0], h, w[0])
            if i < last:
                h = h.clamp_min_(0.0)
        return h

    @torch.no_grad()
    def squared_error_backward(
        self, obs: torch.Tensor, a: torch.Tensor, p: torch.Tensor, target: torch.Tensor
    ) -> torch.Tensor:
        """Sets each parameter's ``.grad`` to that of the TD loss and returns the loss (a 0-d tensor).

        The loss is sum over both critics and the m objectives of the batch mean of
        (Q_k(s, a, p) - target)^2, target (B, m) held fixed. Forward and backward are written out
        (one batched matmul per layer and pass, in-place ReLUs) instead of going through autograd;
        the gradients are autograd's (the tests compare).
        """
        x = self.inputs(obs, a, p)
        batch = x.shape[0]
        layers = self.layers()
        count = len(layers)
        # Forward pass, keeping each layer's input (the ReLU outputs).
        inputs = [x.unsqueeze(0).expand(2, *x.shape)]
        h = inputs[0]
        for i, (w, b) in enumerate(layers):
            h = torch.baddbmm(b, h, w)
            if i < count - 1:
                h = h.clamp_min_(0.0)
                inputs.append(h)
        error = h - target
        loss = error.pow(2).sum() / batch
        # Backward pass: g is d loss / d (layer output); ReLU passes it where its output is positive.
        g = error.mul_(2.0 / batch)
        for i in range(count - 1, -1, -1):
            w, b = layers[i]
            if w.grad is not None and b.grad is not None:
                # The previous step's gradient tensors are overwritten in place (no new allocation).
                torch.bmm(inputs[i].transpose(1, 2), g, out=w.grad)
                torch.sum(g, 1, keepdim=True, out=b.grad)
            else:
                w.grad = torch.bmm(inputs[i].transpose(1, 2), g)
                b.grad = g.sum(1, keepdim=True)
            if i > 0:
                g = torch.bmm(g, w.transpose(1, 2))
                g = torch.ops.aten.threshold_backward.grad_input(g, inputs[i], 0.0, grad_input=g)
        return loss

    @torch.no_grad()
    def q1_with_action_jacobian(
        self, obs: torch.Tensor, a: torch.Tensor, p: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Returns Q_1 (B, m) and its action Jacobian (m, B, action_dim): [i, b, j] = d Q_1i(s_b, a_b, p_b) / d a_bj.

        The Jacobian is laid out objective-major, so ``jac.reshape(m, B * action_dim)`` is eq. 26's
        J (row i: objective i, column b * action_dim + j) without a copy. The reverse pass starts
        from the last layer's weights (every objective at once, m * B rows) and goes back through
        the ReLUs of the forward pass (zero where a unit's output is zero); no graph is built.
        """
        h = self.inputs(obs, a, p)
        layers = [(w[0], b[0]) for w, b in self.layers()]
        outputs = []
        last = len(layers) - 1
        # Forward pass of Q_1, keeping each hidden layer's ReLU output.
        for i, (w, b) in enumerate(layers):
            h = torch.addmm(b, h, w)
            if i < last:
                h = h.clamp_min_(0.0)
                outputs.append(h)
        batch, m = h.shape
        width = outputs[-1].shape[1]
        # Row (i, b) of g is d Q_1i / d (hidden layer) for sample b, starting at the last hidden layer.
        g = torch.ops.aten.threshold_backward(
            layers[last][0].t().unsqueeze(1).expand(m, batch, width), outputs[-1].unsqueeze(0), 0.0
        )
        for layer in range(last - 1, 0, -1):
            g = torch.ops.aten.threshold_backward(
                (g.reshape(m * batch, -1) @ layers[layer][0].t()).reshape(m, batch, -1), outputs[layer - 1], 0.0
            )
        # The first layer's action columns give d Q_1i / d a.
        w_action = layers[0][0][self.obs_width : self.obs_width + self.action_dim]
        jac = (g.reshape(m * batch, -1) @ w_action.t()).reshape(m, batch, self.action_dim)
        return h, jac


__all__ = [
    "mlp",
    "MLPLayers",
    "mlp_layers",
    "mlp_forward",
    "mlp_backward",
    "conditioned_inputs",
    "ObsTransform",
    "ConditionedMLP",
    "Actor",
    "Critic",
    "SquashedActionScale",
    "BoxActor",
    "DeterministicActor",
    "LOG_STD_MIN",
    "LOG_STD_MAX",
    "GaussianActor",
    "stacked_twin_layers",
    "stacked_twin_forward",
    "TwinCritic",
]
