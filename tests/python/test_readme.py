"""The README's Python examples run as written, and the values its comments state hold.

Every ```python block of README.md runs, in order, in one namespace (as a user would paste them
into one session), from a scratch directory. What the blocks take from outside is prepared
first and said here: the main job's run ``runs/fruit-tree-6d-preco-s0`` (a tiny 6-objective run
in its place, calibrated, since the main job itself is CI's first step), and for the
``pcrl.torch`` block the model, data and optimizer its text leaves to the reader. A statement
whose comment is a number (``pcrl_core.hypervolume(...)  # 6.0``) must evaluate to it.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import numpy as np
import pytest
import torch

from pcrl import cli
from pcrl.config import make_config
from pcrl.run import train

README = Path(__file__).resolve().parents[2] / "README.md"


def _python_blocks() -> list[str]:
    """The ```python blocks of README.md, in order."""
    return re.findall(r"^```python\n(.*?)^```", README.read_text(encoding="utf-8"), flags=re.S | re.M)


def _number_comments(source: str) -> dict[int, float]:
    """Line -> the number a line's comment states, for comments that are just a number."""
    out = {}
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            text = token.string.lstrip("#").strip()
            try:
                value = ast.literal_eval(text)
            except (ValueError, SyntaxError):
                continue
            if isinstance(value, int | float) and not isinstance(value, bool):
                out[token.start[0]] = float(value)
    return out


def _run_block(source: str, namespace: dict, index: int) -> int:
    """Runs one block statement by statement; returns how many stated values it checked."""
    stated = _number_comments(source)
    checked = 0
    for node in ast.parse(source).body:
        code = compile(ast.Module([node], type_ignores=[]), f"README python block {index}", "exec")
        if isinstance(node, ast.Expr) and node.end_lineno in stated:
            value = eval(compile(ast.Expression(node.value), f"README python block {index}", "eval"), namespace)
            want = stated[node.end_lineno]
            assert float(value) == pytest.approx(want), (
                f"README python block {index}, line {node.end_lineno}: the comment says {want}, got {value}"
            )
            checked += 1
        else:
            exec(code, namespace)
    return checked


def _main_job_stand_in(root: Path) -> Path:
    """A tiny 6-objective PreCo run where the main job writes its run, calibrated as the README's block expects."""
    run = root / "runs" / "fruit-tree-6d-preco-s0"
    config = make_config(
        env="fruit-tree",
        reward_dim=6,
        method="preco",
        num_preference_samples=8,
        episodes_per_preference=2,
        num_envs=2,
        hidden_units=16,
        eval_resolution=0.5,
        progress=False,
    )
    train(config, run, plots=False)
    code = cli.main(["calibrate", str(run), "--samples", "6", "--candidate-samples", "6", "--no-plots"])
    assert code == 0
    return run


def test_the_readme_python_examples_run_as_written(tmp_path, monkeypatch):
    blocks = _python_blocks()
    assert len(blocks) >= 5, f"expected the README's python examples, found {len(blocks)} blocks"
    monkeypatch.chdir(tmp_path)
    _main_job_stand_in(tmp_path)
    namespace: dict = {"__name__": "__readme__"}
    checked = 0
    for index, source in enumerate(blocks):
        if "pcrl.torch.backward(" in source:
            # What the text leaves to the reader: a model, its inputs and targets, an optimizer.
            torch.manual_seed(0)
            model = torch.nn.Linear(3, 2)
            namespace.update(
                torch=torch,
                model=model,
                x=torch.randn(16, 3),
                y1=torch.randn(16),
                y2=torch.randn(16),
                opt=torch.optim.SGD(model.parameters(), lr=0.1),
            )
            before = model.weight.detach().clone()
            checked += _run_block(source, namespace, index)
            assert not torch.equal(model.weight, before), "the pcrl.torch example's optimizer step changed nothing"
            continue
        checked += _run_block(source, namespace, index)
    # The values the tour states (the hypervolume of its three points, say) were checked.
    assert checked >= 1
    # What the examples built is what their comments say.
    assert namespace["d"].shape == (256,)
    np.testing.assert_allclose(namespace["d"], namespace["J"].T @ namespace["c"], rtol=1e-10, atol=1e-12)
    assert namespace["value"].shape == (6,)
    assert (tmp_path / "runs" / "k3-preco-s1" / "result.json").exists()
