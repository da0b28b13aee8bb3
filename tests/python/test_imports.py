"""The Python layer's imports: no cycles (imports inside functions count too), layers flow top to bottom."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "pcrl"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _graph() -> dict[str, set[str]]:
    # Every pcrl module and the pcrl modules it imports anywhere in its source.
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text())):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(
                        package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else [])
                    )
                # `from pkg import sub` imports the module pkg.sub; `from mod import name` imports mod.
                targets = [
                    f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base for alias in node.names
                ]
            for target in targets:
                if target in modules and target != name:
                    graph[name].add(target)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_the_checker_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_python_layer_has_no_import_cycle():
    graph = _graph()
    assert {"pcrl.run", "pcrl.algos.ppo", "pcrl.evaluate", "pcrl.agent"} <= set(graph)
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


@pytest.mark.parametrize(
    "low,high",
    [
        ("pcrl.envs.profiles", "pcrl.config"),
        ("pcrl.registry", "pcrl.algos.ppo"),
        ("pcrl.evaluate", "pcrl.run"),
        ("pcrl.agent", "pcrl.algos.ppo"),
        ("pcrl.config", "pcrl.run"),
        ("pcrl.algos.ppo", "pcrl.run"),
        ("pcrl.seeding", "pcrl.algos.ppo"),
        ("pcrl.plots", "pcrl.cli"),
    ],
)
def test_lower_layers_do_not_import_higher_ones(low, high):
    graph = _graph()
    reach, todo = set(), [low]
    while todo:
        for nxt in graph[todo.pop()]:
            if nxt not in reach:
                reach.add(nxt)
                todo.append(nxt)
    assert high not in reach, f"{low} reaches {high}"


def _env_name_comparisons(path: Path) -> list[str]:
    # `x.env == "fruit-tree"`, `env != "mo-reacher"`, `env in ("fruit-tree", ...)`: branches on an env's name.
    from pcrl.envs.profiles import PROFILES

    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Compare):
            continue
        operands = [node.left, *node.comparators]
        names = [
            o
            for o in operands
            if (
                isinstance(o, (ast.Name, ast.Attribute))
                and (o.id if isinstance(o, ast.Name) else o.attr).endswith("env")
            )
            or (
                isinstance(o, ast.Call)
                and getattr(o.func, "id", "") == "getattr"
                and len(o.args) > 1
                and getattr(o.args[1], "value", None) == "env"
            )
        ]
        consts = [
            c.value
            for o in operands
            for c in ([o] if isinstance(o, ast.Constant) else getattr(o, "elts", []))
            if isinstance(c, ast.Constant)
        ]
        if names and any(value in PROFILES for value in consts):
            found.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno}")
    return found


def test_no_env_name_branches_outside_the_profiles():
    # Env facts live in the env profiles (pcrl.envs.profiles): code elsewhere asks the profile, never the name.
    found = [
        hit
        for path in sorted(PACKAGE.rglob("*.py"))
        if path.name != "profiles.py"
        for hit in _env_name_comparisons(path)
    ]
    assert not found, "branches on an env name (put the fact in its EnvProfile instead): " + ", ".join(found)


def test_the_env_name_check_finds_a_branch(tmp_path):
    bad = PACKAGE / "_probe_env_branch.py"
    try:
        bad.write_text(
            'def f(config, env):\n    return (config.env == "fruit-tree" or env in ("mo-reacher",)\n'
            '            or getattr(config, "env", None) != "mo-ant")\n'
        )
        assert len(_env_name_comparisons(bad)) == 3
    finally:
        bad.unlink()
