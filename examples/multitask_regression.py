"""Multi-task regression with a preference: two conflicting targets, one shared bottleneck.

A network with a shared trunk that ends in a single unit and one head per target predicts two
targets y1 = sin(w1 . x) and y2 = sin(w2 . x) with orthogonal w1, w2: one unit cannot carry
both projections, so fitting one target costs the other. The objectives are the explained
variances (R^2, to maximize) of the two heads, and ``pcrl.torch.backward`` trains one model
per preference p. Moving p moves the trained model along the trade-off: PreCo lands where
the held-out (R^2_1, R^2_2) points along p (cosine similarity CS near 1), where linear
scalarization (LS) and a model trained once at p = (0.5, 0.5) for every p ("fixed-p") do not.

Run ``python examples/multitask_regression.py`` (a few seconds on a CPU); ``--help`` lists
the settings. It prints one row per (method, p) and the mean CS of each method.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass

import numpy as np
import torch

import pcrl.torch
import pcrl_core


@dataclass
class Settings:
    """Settings of the example (the defaults run in a few seconds)."""

    dim: int = 8
    """Input dimension of x."""
    train_size: int = 2048
    """Training samples."""
    test_size: int = 2048
    """Held-out samples for the reported values."""
    noise: float = 0.05
    """Std of the Gaussian noise on the training targets."""
    hidden: int = 32
    """Hidden units of the trunk and of each head."""
    steps: int = 600
    """Adam steps per model."""
    batch: int = 256
    """Minibatch size."""
    lr: float = 0.01
    """Adam learning rate."""
    lam: float = 20.0
    """PreCo's lambda at the end of training; it rises linearly from 0 (as in App. G)."""
    seed: int = 0
    """Seed of the data and of every model's initialization."""


class TwoHeadNet(torch.nn.Module):
    """A trunk ending in one unit (the bottleneck) and one head per target."""

    def __init__(self, dim: int, hidden: int):
        """Creates the layers; every model of a run starts from the same seeded weights."""
        super().__init__()
        self.trunk = torch.nn.Sequential(torch.nn.Linear(dim, hidden), torch.nn.Tanh(), torch.nn.Linear(hidden, 1))
        self.heads = torch.nn.ModuleList(
            torch.nn.Sequential(torch.nn.Linear(1, hidden), torch.nn.Tanh(), torch.nn.Linear(hidden, 1))
            for _ in range(2)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N, 2) predictions of the two targets."""
        z = self.trunk(x)
        return torch.cat([head(z) for head in self.heads], dim=1)


def make_data(s: Settings) -> dict[str, torch.Tensor]:
    """Training and held-out (x, y) with y = (sin(w1 . x), sin(w2 . x)), w1 orthogonal to w2."""
    gen = torch.Generator().manual_seed(s.seed)
    w = torch.linalg.qr(torch.randn(s.dim, 2, generator=gen))[0].T  # two orthonormal rows
    x_train = torch.randn(s.train_size, s.dim, generator=gen)
    x_test = torch.randn(s.test_size, s.dim, generator=gen)
    y_train = torch.sin(x_train @ w.T) + s.noise * torch.randn(s.train_size, 2, generator=gen)
    y_test = torch.sin(x_test @ w.T)
    return {"x_train": x_train, "y_train": y_train, "x_test": x_test, "y_test": y_test}


def gains(pred: torch.Tensor, y: torch.Tensor, var: torch.Tensor) -> torch.Tensor:
    """Per-sample gains (N, 2) whose batch mean is the R^2 of each head: 1 - (pred - y)^2 / Var(y)."""
    return 1.0 - (pred - y) ** 2 / var


def evaluate(model: TwoHeadNet, data: dict[str, torch.Tensor]) -> np.ndarray:
    """Held-out (R^2_1, R^2_2) of a model."""
    with torch.no_grad():
        var = data["y_test"].var(dim=0, correction=0)
        return gains(model(data["x_test"]), data["y_test"], var).mean(dim=0).double().numpy()


def train(p: np.ndarray, method: str, data: dict[str, torch.Tensor], s: Settings) -> TwoHeadNet:
    """One model trained for preference p with ``pcrl.torch.backward`` (v: the running estimate)."""
    torch.manual_seed(s.seed)
    model = TwoHeadNet(s.dim, s.hidden)
    opt = torch.optim.Adam(model.parameters(), lr=s.lr)
    values = pcrl.torch.ValueEstimate(momentum=0.9)
    var = data["y_train"].var(dim=0, correction=0)
    gen = torch.Generator().manual_seed(s.seed + 1)
    for step in range(s.steps):
        idx = torch.randint(0, data["x_train"].shape[0], (s.batch,), generator=gen)
        pred = model(data["x_train"][idx])
        objectives = gains(pred, data["y_train"][idx], var)  # (N, 2), to maximize
        lam = s.lam * (step + 1) / s.steps
        opt.zero_grad(set_to_none=True)
        pcrl.torch.backward(objectives, pred, p, method, lam=lam, value_estimate=values)
        opt.step()
    return model


def run(s: Settings, prefs: np.ndarray, methods: tuple[str, ...] = ("preco", "ls")) -> dict[str, dict]:
    """Held-out values and CS per method and preference, plus the fixed-p baseline.

    Returns {method: {"values": (K, 2), "cs": (K,)}} with "fixed-p" the PreCo model trained at
    p = (0.5, 0.5) and evaluated against every p.
    """
    data = make_data(s)
    out: dict[str, dict] = {}
    for method in methods:
        values = np.array([evaluate(train(p, method, data, s), data) for p in prefs])
        out[method] = {
            "values": values,
            "cs": np.array([pcrl_core.cosine_similarity(p, v) for p, v in zip(prefs, values)]),
        }
    middle = evaluate(train(np.array([0.5, 0.5]), "preco", data, s), data)
    out["fixed-p"] = {
        "values": np.tile(middle, (len(prefs), 1)),
        "cs": np.array([pcrl_core.cosine_similarity(p, middle) for p in prefs]),
    }
    return out


def main(argv: list[str] | None = None) -> int:
    """Command line: trains every (method, p), prints the table, optionally writes JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name, value in asdict(Settings()).items():
        parser.add_argument("--" + name.replace("_", "-"), type=type(value), default=value)
    parser.add_argument("--prefs", type=int, default=5, help="number of preferences p1 = 0.1 .. 0.9")
    parser.add_argument("--methods", default="preco,ls", help="comma-separated pcrl.torch.METHODS")
    parser.add_argument("--json", default=None, help="write the results to this file")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (the models are tiny: 1 is fastest)")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    s = Settings(**{k: getattr(args, k) for k in asdict(Settings())})
    p1 = np.linspace(0.1, 0.9, args.prefs)
    prefs = np.column_stack([p1, 1.0 - p1])
    results = run(s, prefs, tuple(args.methods.split(",")))
    # One row per (method, p), then the means.
    print(f"{'method':>8} {'p1':>5} {'R2_1':>7} {'R2_2':>7} {'CS':>7}")
    for method, r in results.items():
        for p, v, cs in zip(prefs, r["values"], r["cs"]):
            print(f"{method:>8} {p[0]:5.2f} {v[0]:7.3f} {v[1]:7.3f} {cs:7.4f}")
    for method, r in results.items():
        print(f"mean CS {method}: {r['cs'].mean():.4f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "settings": asdict(s),
                    "prefs": prefs.tolist(),
                    "results": {k: {kk: vv.tolist() for kk, vv in r.items()} for k, r in results.items()},
                },
                f,
                indent=1,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
