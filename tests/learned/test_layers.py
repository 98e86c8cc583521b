"""The learned plug-in's layers: the model and the policies never import a trainer, and
nothing in ``learned/`` imports the studies.

Every ``import`` statement counts, lazy ones inside functions included (as in
``tests/core/test_architecture.py``): a policy that imports a trainer only when it runs
still ties deployment to training code.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

LEARNED = Path(__file__).resolve().parents[2] / "learned"
#: layer -> the module prefixes it must not import
FORBIDDEN = {
    "model": ("decentral.learned.algorithms", "decentral.learned.policy"),
    "policy": ("decentral.learned.algorithms",),
}


def _imports(path: Path) -> set[str]:
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def _modules(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


def test_the_scan_sees_the_layers():
    assert "decentral.learned.model.networks" in _imports(LEARNED / "algorithms" / "ppo.py")
    for layer in FORBIDDEN:
        assert _modules(LEARNED / layer)


@pytest.mark.parametrize(
    "path",
    [p for layer in FORBIDDEN for p in _modules(LEARNED / layer)],
    ids=lambda p: str(p.relative_to(LEARNED)),
)
def test_a_layer_imports_no_layer_above_it(path):
    layer = path.relative_to(LEARNED).parts[0]
    bad = sorted(m for m in _imports(path) if m.startswith(FORBIDDEN[layer]))
    assert not bad, f"learned/{path.relative_to(LEARNED)} imports {bad}"


@pytest.mark.parametrize("path", _modules(LEARNED), ids=lambda p: str(p.relative_to(LEARNED)))
def test_learned_imports_no_study(path):
    bad = sorted(m for m in _imports(path) if m.startswith("decentral.studies"))
    assert not bad, f"learned/{path.relative_to(LEARNED)} imports {bad}: a study plugs in itself"
