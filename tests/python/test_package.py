"""The pcrl package as a user meets it: re-exports and the typed stub."""

import ast
from pathlib import Path

import pcrl
import pcrl_core

STUB = Path(__file__).resolve().parents[2] / "python" / "pcrl_core.pyi"


def _public(module):
    return {name for name in dir(module) if not name.startswith("_")}


def _stub_names():
    tree = ast.parse(STUB.read_text())
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return names


def test_pcrl_reexports_every_public_name_of_the_core():
    missing = sorted(_public(pcrl_core) - set(pcrl.__all__))
    assert not missing, f"pcrl.__all__ lacks core names {missing}"
    for name in _public(pcrl_core):
        assert getattr(pcrl, name) is getattr(pcrl_core, name), name
    assert pcrl.__version__ == pcrl_core.__version__


def test_stub_declares_every_public_name_of_the_core():
    missing = sorted(_public(pcrl_core) - _stub_names())
    assert not missing, f"python/pcrl_core.pyi does not declare {missing}"
