"""The import graph of every package pyproject builds: its rules, checked on the source.

What counts as an import: every ``import`` / ``from ... import`` statement and every
``importlib.import_module("literal")`` call, as written (``from a import b`` is an import of
``a.b`` when that is a module, else of ``a``), except under ``if TYPE_CHECKING:`` (never
run). Importing ``a.b.c`` from outside package ``a.b`` also runs ``a.b``'s ``__init__``:
that counts as an import of ``a.b``. Two graphs are read from them:

* **all imports**, lazy ones inside functions included: a lazy import only hides a cycle
  until someone moves it to the top of its file, and a plug-in imported in a function is
  still a plug-in the core depends on;
* **module-level imports**, those that run when the module is imported: the file's top level,
  including ``if`` / ``try`` / ``with`` blocks and class bodies, not function bodies. A lazy
  import inside a function is how a module that truly needs a heavy neighbour (a job that
  runs an episode imports the runner in the function that runs it) reaches it without
  loading it for every importer.

Rules:

1. the core (``decentral`` less its plug-in packages) never imports a plug-in, lazily or not;
2. no import cycle, in either graph, in any package (the core, teaching, controllers,
   learned, studies, scenarios);
3. ``import decentral`` and the modules of ``decentral/experiments/`` and
   ``decentral/analysis/`` never reach, through module-level imports, the simulators
   (``decentral.simulators``) or the robot's model loading (MuJoCo, Pinocchio, the composed
   URDF, the kinematic chain): reading results and reports needs no physics;
4. the policy side of learned (``learned/policy/``) never imports its training algorithms
   (``learned/algorithms/``), lazily or not: loading a policy needs no trainer.

``tests/core/test_light_imports.py`` checks rule 3 in fresh interpreters.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import tomllib

REPO = Path(__file__).resolve().parents[2]
PLUGINS = ("decentral.controllers", "decentral.learned", "decentral.studies")
MODEL_LOADING = tuple(
    f"decentral.robot.{m}"
    for m in ("mujoco_model", "pinocchio_model", "wheeled_model", "description", "chain")
)
HEAVY = ("decentral.simulators", *MODEL_LOADING)
LIGHT_ROOMS = ("decentral.experiments", "decentral.analysis")


def _modules() -> dict[str, Path]:
    """Every module of every package in pyproject's ``packages``, from its ``package-dir``."""
    setup = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    roots = setup["package-dir"]
    modules = {}
    for package in setup["packages"]:
        root = max((r for r in roots if package == r or package.startswith(r + ".")), key=len)
        folder = REPO / roots[root] / Path(*package[len(root) :].split(".")[1:])
        for path in folder.glob("*.py"):
            name = package if path.stem == "__init__" else f"{package}.{path.stem}"
            modules[name] = path
    return modules


MODULES = _modules()


def _within(name: str, packages: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in packages)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return getattr(test, "id", getattr(test, "attr", None)) == "TYPE_CHECKING"


def _statements(tree: ast.Module, module_level: bool) -> list[ast.AST]:
    """The nodes of ``tree`` whose imports count: never those under ``if TYPE_CHECKING:``
    (they never run); with ``module_level``, not those in function bodies either."""
    found: list[ast.AST] = []

    def visit(node: ast.AST) -> None:
        found.append(node)
        if module_level and isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            for child in (*node.decorator_list, *node.args.defaults, *node.args.kw_defaults):
                if child is not None:
                    visit(child)
            return
        if module_level and isinstance(node, ast.Lambda):
            return
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def _imports(name: str, path: Path, module_level: bool) -> set[str]:
    """Every module ``name`` imports (see the module docstring for what counts)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in _statements(ast.parse(path.read_text(), str(path)), module_level):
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
                found.add(full if full in MODULES else base)
        elif (
            isinstance(node, ast.Call)
            and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            found.add(node.args[0].value)
    return found


ALL_IMPORTS = {name: _imports(name, path, False) for name, path in MODULES.items()}
AT_IMPORT = {name: _imports(name, path, True) for name, path in MODULES.items()}


def test_the_scan_sees_every_package():
    for name in ("decentral", "decentral.cli", "decentral.experiments.sweep",
                 "decentral.experiments.backends.local", "decentral.robot", "decentral.teaching",
                 "decentral.controllers.fdi", "decentral.controllers.mpc.controller",
                 "decentral.learned.policy.checkpoint", "decentral.learned.algorithms.ppo",
                 "decentral.studies.observability.results", "decentral.scenarios"):  # fmt: skip
        assert name in MODULES
    assert "decentral.experiments.jobs" in AT_IMPORT["decentral.experiments.backends.local"]
    # a function's import is in the full graph only
    results = "decentral.studies.observability.results"
    assert "decentral.analysis.statistics" in ALL_IMPORTS[results]
    assert "decentral.analysis.statistics" not in AT_IMPORT[results]


CORE = sorted(m for m in MODULES if not _within(m, PLUGINS))


@pytest.mark.parametrize("name", CORE)
def test_core_imports_no_plug_in(name):
    bad = sorted(m for m in ALL_IMPORTS[name] if _within(m, PLUGINS))
    assert not bad, f"{name} imports {bad}: plug-ins come in through entry points only"


def _parents(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for dep in sorted(graph[node] & graph.keys()):
            if dep == node:
                continue
            if state.get(dep) == 1:
                return [*path[path.index(dep) :], dep]
            if dep not in state and (found := visit(dep)):
                return found
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (found := visit(start)):
            return found
    return None


def _with_packages(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """``graph`` plus, for each import of ``a.b.c`` from outside package ``a.b``, one of
    ``a.b``: importing a module first runs its packages' ``__init__``."""
    return {
        name: deps
        | {p for d in deps for p in _parents(d) if p in MODULES and not _within(name, (p,))}
        for name, deps in graph.items()
    }


def test_no_import_cycle_at_import():
    cycle = _cycle(_with_packages(AT_IMPORT))
    assert cycle is None, "module-level import cycle: " + " -> ".join(cycle or [])


def test_no_import_cycle_even_through_lazy_imports():
    # a lazy import only hides a cycle until someone moves it to the top of its file
    cycle = _cycle(_with_packages(ALL_IMPORTS))
    assert cycle is None, "import cycle (lazy imports included): " + " -> ".join(cycle or [])


def _reached(start: str) -> dict[str, str]:
    """Every module importing ``start`` runs, each with the module that imported it."""
    seen: dict[str, str] = {start: ""}
    todo = [start]
    while todo:
        node = todo.pop()
        for dep in sorted((AT_IMPORT.get(node, set()) | set(_parents(node))) & MODULES.keys()):
            for module in (*_parents(dep), dep):
                if module in MODULES and module not in seen:
                    seen[module] = node
                    todo.append(module)
    return seen


def _chain(seen: dict[str, str], end: str) -> str:
    chain = [end]
    while seen[chain[-1]]:
        chain.append(seen[chain[-1]])
    return " -> ".join(reversed(chain))


LIGHT = sorted(m for m in MODULES if _within(m, LIGHT_ROOMS))


@pytest.mark.parametrize("name", ["decentral", *LIGHT])
def test_experiments_and_analysis_load_no_simulator_or_model(name):
    seen = _reached(name)
    bad = sorted(m for m in seen if _within(m, HEAVY))
    assert not bad, (
        f"{_chain(seen, bad[0])}: experiments/ and analysis/ reach the simulators and the robot's"
        " model loading only through a lazy import inside the function that needs them"
    )


POLICY = sorted(m for m in MODULES if _within(m, ("decentral.learned.policy",)))


def test_learned_policy_imports_no_training_algorithm():
    assert POLICY
    bad = {
        name: sorted(m for m in ALL_IMPORTS[name] if _within(m, ("decentral.learned.algorithms",)))
        for name in POLICY
    }
    bad = {name: found for name, found in bad.items() if found}
    assert not bad, f"{bad}: the policy side loads and runs a policy, it imports no trainer"
