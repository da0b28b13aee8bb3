"""The pcrl package as a user meets it: re-exports, the typed stub, the import-time setup."""

import ast
import os
import subprocess
import sys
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


def _policy_after_import(env):
    code = "import os, pcrl; print(os.environ['OMP_WAIT_POLICY'])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_import_sets_a_passive_openmp_wait_policy_unless_the_user_chose_one():
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    assert _policy_after_import(env) == "PASSIVE"
    assert _policy_after_import({**env, "OMP_WAIT_POLICY": "ACTIVE"}) == "ACTIVE"
