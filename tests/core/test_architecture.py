"""The core's import graph: it never imports a plug-in package and has no cycles.

Every ``import`` statement counts, lazy ones inside functions included: a lazy import only
hides a cycle until someone moves it to the top of the file.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2] / "decentral"
CORE_PACKAGES = ("robot", "backends", "teaching", "simulators")
PLUGINS = ("decentral.controllers", "decentral.learned")


def _core_modules() -> dict[str, Path]:
    files = list(ROOT.glob("*.py"))
    for package in CORE_PACKAGES:
        files += list((ROOT / package).rglob("*.py"))
    modules = {}
    for path in files:
        parts = ("decentral", *path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


MODULES = _core_modules()


def _imports(name: str, path: Path) -> set[str]:
    """Every module ``name`` imports (as written: ``from a import b`` gives ``a.b`` if that is
    a module, else ``a``)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            for alias in node.names:
                full = f"{base}.{alias.name}"
                found.add(full if full in MODULES or full in PLUGINS else base)
        elif (
            isinstance(node, ast.Call)
            and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            found.add(node.args[0].value)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def test_the_scan_sees_the_core():
    for name in ("decentral.cli", "decentral.experiments.sweep", "decentral.experiments.jobs",
                 "decentral.experiments.results", "decentral.experiments.backends",
                 "decentral.experiments.backends.local", "decentral.robot"):  # fmt: skip
        assert name in MODULES
    assert "decentral.experiments.jobs" in GRAPH["decentral.experiments.backends.local"]


@pytest.mark.parametrize("name", sorted(MODULES))
def test_core_imports_no_plug_in(name):
    bad = sorted(m for m in GRAPH[name] if m == "decentral.controllers" or m.startswith(PLUGINS))
    assert not bad, f"{name} imports {bad}: plug-ins come in through entry points only"


def _cycle() -> list[str] | None:
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for dep in sorted(GRAPH[node] & MODULES.keys()):
            if dep == node:
                continue
            if state.get(dep) == 1:
                return [*path[path.index(dep) :], dep]
            if dep not in state and (found := visit(dep)):
                return found
        path.pop()
        state[node] = 2
        return None

    for start in sorted(MODULES):
        if start not in state and (found := visit(start)):
            return found
    return None


def test_core_import_graph_has_no_cycle():
    cycle = _cycle()
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])
