"""A tiny preference-conditioned language model fine-tuned on two rewards with ``pcrl.torch``.

Synthetic setting: sequences of ``length`` tokens from a vocabulary of 8; reward 1 is the
fraction of tokens in {0, 1, 2}, reward 2 the fraction in {3, 4, 5} (tokens 6 and 7 earn
nothing), so the rewards conflict and the best sequences trade one for the other. A small
GRU language model is first pre-trained by maximum likelihood on sequences of a random
Markov chain over all 8 tokens (the "base" model), then fine-tuned with the preference p as
an extra input (its projection starts at zero, so fine-tuning starts from the base model).

Each fine-tuning step samples ``groups`` preferences, ``per_group`` sequences for each, and
forms the policy-gradient objectives of eq. 29-31 / 37 at the level of the model's outputs,
the logits: objective i of sample n is sum_t log pi(x_t) * A_i(n) / length with the advantage
A_i = R_i - (mean R_i of the sample's preference). ``pcrl.torch.backward`` gets these per-sample
objectives, one preference per sample, and v = the sampled rewards (the objectives are
surrogates, so v is passed rather than estimated). With ``epochs`` > 1 the later epochs
reuse the direction on the same sequences under the eq. 33 trust region
(``pcrl.torch.apply_direction``).

After fine-tuning, moving p moves the generated text along the trade-off: the held-out mean
rewards v(p) point along p (cosine similarity CS near 1), unlike the base model and a model
fine-tuned at the single preference (0.5, 0.5) ("fixed-p"). Run ``python
examples/preference_lm.py`` (seconds on a CPU); ``--help`` lists the settings.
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

#: Vocabulary size; token VOCAB is the begin-of-sequence symbol.
VOCAB = 8

#: The tokens each reward counts.
REWARD_TOKENS = ((0, 1, 2), (3, 4, 5))


@dataclass
class Settings:
    """Settings of the example (the defaults run in seconds)."""

    length: int = 8
    """Tokens per sequence."""
    hidden: int = 32
    """Embedding and GRU width."""
    pretrain_steps: int = 150
    """Maximum-likelihood steps of the base model."""
    steps: int = 250
    """Fine-tuning steps."""
    groups: int = 8
    """Preferences per fine-tuning batch."""
    per_group: int = 16
    """Sampled sequences per preference."""
    lr: float = 0.01
    """Adam learning rate (pre-training and fine-tuning)."""
    lam: float = 10.0
    """PreCo's lambda at the end of fine-tuning; it rises linearly from 0."""
    epochs: int = 1
    """Passes over each sampled batch; the later ones reuse d under the trust region."""
    trust_region: float = 0.5
    """Eq. 33's eps on the logits for epochs after the first."""
    eval_samples: int = 512
    """Sequences sampled per test preference."""
    seed: int = 0
    """Seed of the data, the models and the sampling."""


class PreferenceLM(torch.nn.Module):
    """A GRU language model whose every step also sees the preference p."""

    def __init__(self, hidden: int, m: int = 2):
        """Creates the layers; the preference projection starts at zero (the model ignores p at first)."""
        super().__init__()
        self.embed = torch.nn.Embedding(VOCAB + 1, hidden)
        self.pref = torch.nn.Linear(m, hidden)
        torch.nn.init.zeros_(self.pref.weight)
        torch.nn.init.zeros_(self.pref.bias)
        self.cell = torch.nn.GRUCell(hidden, hidden)
        self.head = torch.nn.Linear(hidden, VOCAB)

    def step(self, token: torch.Tensor, h: torch.Tensor, p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Logits of the next token (N, VOCAB) and the new state, after the previous token."""
        h = self.cell(self.embed(token) + self.pref(p), h)
        return self.head(h), h

    def forward(self, tokens: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """Teacher-forced logits (N, T, VOCAB) of sequences tokens (N, T) under preferences p (N, m)."""
        n, length = tokens.shape
        h = torch.zeros(n, self.cell.hidden_size)
        prev = torch.full((n,), VOCAB, dtype=torch.long)
        logits = []
        for t in range(length):
            out, h = self.step(prev, h, p)
            logits.append(out)
            prev = tokens[:, t]
        return torch.stack(logits, dim=1)

    def sample(self, p: torch.Tensor, length: int, gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """Samples sequences (N, T) under preferences p (N, m); returns (tokens, logits (N, T, VOCAB) in the graph)."""
        n = p.shape[0]
        h = torch.zeros(n, self.cell.hidden_size)
        prev = torch.full((n,), VOCAB, dtype=torch.long)
        tokens, logits = [], []
        for _ in range(length):
            out, h = self.step(prev, h, p)
            prev = torch.multinomial(torch.softmax(out.detach(), dim=-1), 1, generator=gen).squeeze(1)
            tokens.append(prev)
            logits.append(out)
        return torch.stack(tokens, dim=1), torch.stack(logits, dim=1)


def rewards(tokens: torch.Tensor) -> torch.Tensor:
    """(N, 2) float64 rewards: the fraction of each sequence's tokens in each reward's set."""
    cols = [torch.isin(tokens, torch.tensor(toks)).double().mean(dim=1) for toks in REWARD_TOKENS]
    return torch.stack(cols, dim=1)


def markov_data(n: int, length: int, gen: torch.Generator) -> torch.Tensor:
    """(n, length) sequences of a random Markov chain over all tokens (the pre-training corpus)."""
    transition = torch.softmax(2.0 * torch.randn(VOCAB, VOCAB, generator=gen), dim=1)
    seqs = torch.empty(n, length, dtype=torch.long)
    seqs[:, 0] = torch.randint(0, VOCAB, (n,), generator=gen)
    for t in range(1, length):
        seqs[:, t] = torch.multinomial(transition[seqs[:, t - 1]], 1, generator=gen).squeeze(1)
    return seqs


def pretrain(s: Settings) -> PreferenceLM:
    """The base model: maximum likelihood on the Markov corpus (p fixed at the centre, ignored)."""
    torch.manual_seed(s.seed)
    gen = torch.Generator().manual_seed(s.seed)
    model = PreferenceLM(s.hidden)
    data = markov_data(2048, s.length, gen)
    centre = torch.full((1, 2), 0.5)
    opt = torch.optim.Adam([q for name, q in model.named_parameters() if not name.startswith("pref.")], lr=s.lr)
    for _ in range(s.pretrain_steps):
        batch = data[torch.randint(0, data.shape[0], (128,), generator=gen)]
        logits = model(batch, centre.expand(batch.shape[0], 2))
        loss = torch.nn.functional.cross_entropy(logits.reshape(-1, VOCAB), batch.reshape(-1))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return model


def finetune(base: PreferenceLM, s: Settings, method: str = "preco", fixed_p: bool = False) -> PreferenceLM:
    """Fine-tunes a copy of the base model with ``pcrl.torch`` (fixed_p: every sample gets p = (0.5, 0.5))."""
    model = PreferenceLM(s.hidden)
    model.load_state_dict(base.state_dict())
    opt = torch.optim.Adam(model.parameters(), lr=s.lr)
    gen = torch.Generator().manual_seed(s.seed + 1)
    for step in range(s.steps):
        # One batch: G preferences, per_group sequences each.
        if fixed_p:
            prefs = torch.full((s.groups, 2), 0.5, dtype=torch.float64)
        else:
            prefs = torch.as_tensor(pcrl_core.sample_preferences(s.groups, 2, s.seed * 100003 + step))
        p = prefs.repeat_interleave(s.per_group, dim=0)
        tokens, logits = model.sample(p.float(), s.length, gen)
        r = rewards(tokens)
        # Policy-gradient objectives at the logits, one per sample and reward (eq. 29-31).
        group_mean = r.reshape(s.groups, s.per_group, 2).mean(dim=1).repeat_interleave(s.per_group, dim=0)
        advantage = (r - group_mean).float()
        log_pi = torch.log_softmax(logits, dim=-1).gather(-1, tokens.unsqueeze(-1)).squeeze(-1)
        objectives = log_pi.mean(dim=1, keepdim=True) * advantage  # (N, 2)
        lam = s.lam * (step + 1) / s.steps
        opt.zero_grad(set_to_none=True)
        update = pcrl.torch.backward(objectives, logits, p, method, lam=lam, v=r)
        opt.step()
        # Later epochs: the same direction, kept within the trust region of the sampled logits.
        for _ in range(1, s.epochs):
            opt.zero_grad(set_to_none=True)
            pcrl.torch.apply_direction(
                model(tokens, p.float()), update.direction, trust_region=s.trust_region, reference=logits.detach()
            )
            opt.step()
    return model


def evaluate(model: PreferenceLM, prefs: np.ndarray, s: Settings, fixed_input: bool = False) -> np.ndarray:
    """Held-out mean rewards (K, 2) per test preference (fixed_input: the model is fed p = (0.5, 0.5))."""
    gen = torch.Generator().manual_seed(s.seed + 7)
    values = []
    with torch.no_grad():
        for p in prefs:
            fed = np.array([0.5, 0.5]) if fixed_input else p
            tokens, _ = model.sample(torch.tensor(fed, dtype=torch.float32).expand(s.eval_samples, 2), s.length, gen)
            values.append(rewards(tokens).mean(dim=0).numpy())
    return np.array(values)


def run(s: Settings, prefs: np.ndarray, methods: tuple[str, ...] = ("preco", "ls")) -> dict[str, dict]:
    """Held-out values and CS per method and test preference, plus the base and fixed-p baselines."""
    base = pretrain(s)
    models = {"base": (base, False), "fixed-p": (finetune(base, s, "preco", fixed_p=True), True)}
    for method in methods:
        models[method] = (finetune(base, s, method), False)
    out = {}
    for name, (model, fixed_input) in models.items():
        values = evaluate(model, prefs, s, fixed_input)
        out[name] = {
            "values": values,
            "cs": np.array([pcrl_core.cosine_similarity(p, v) for p, v in zip(prefs, values)]),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    """Command line: pre-trains, fine-tunes every method, prints the table, optionally writes JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name, value in asdict(Settings()).items():
        parser.add_argument("--" + name.replace("_", "-"), type=type(value), default=value)
    parser.add_argument("--prefs", type=int, default=5, help="number of test preferences p1 = 0.1 .. 0.9")
    parser.add_argument("--methods", default="preco,ls", help="comma-separated pcrl.torch.METHODS")
    parser.add_argument("--json", default=None, help="write the results to this file")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (the models are tiny: 1 is fastest)")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    s = Settings(**{k: getattr(args, k) for k in asdict(Settings())})
    p1 = np.linspace(0.1, 0.9, args.prefs)
    prefs = np.column_stack([p1, 1.0 - p1])
    results = run(s, prefs, tuple(args.methods.split(",")))
    # One row per (model, p), then the means.
    print(f"{'model':>8} {'p1':>5} {'R_1':>7} {'R_2':>7} {'CS':>7}")
    for name, r in results.items():
        for p, v, cs in zip(prefs, r["values"], r["cs"]):
            print(f"{name:>8} {p[0]:5.2f} {v[0]:7.3f} {v[1]:7.3f} {cs:7.4f}")
    for name, r in results.items():
        print(f"mean CS {name}: {r['cs'].mean():.4f}")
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
