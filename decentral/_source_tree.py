"""Map ``decentral.controllers``, ``decentral.learned``, ``decentral.studies`` and
``decentral.scenarios`` to the repository's top-level folders when ``decentral`` is
imported from a source tree.

The build maps those folders into the package (``pyproject.toml``, ``package-dir``). A
script run from the repository root after a plain (not editable) ``pip install .`` imports
the local ``decentral/`` folder instead of the installed package -- the script's folder
comes first on ``sys.path`` -- and that folder has no ``controllers/``. Imported first by
``decentral/__init__.py``, this module adds a finder that maps those names the way the
build does, so such scripts work as they do with an editable install.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
from pathlib import Path

PACKAGE = "decentral"
#: subpackages built from the repository's top-level folders of the same names
SUBPACKAGES = ("controllers", "learned", "studies", "scenarios")


class _SourceTreeFinder(importlib.abc.MetaPathFinder):
    """Finds ``decentral.controllers`` & co. in the source tree's sibling folders."""

    def __init__(self, names: set[str], root: Path) -> None:
        self.names, self.root = names, root

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in self.names:
            return None
        return importlib.machinery.PathFinder.find_spec(fullname, [str(self.root)])


def _map_source_tree() -> None:
    """If this file lies in a source checkout (``../pyproject.toml`` names decentral) whose
    sibling folders hold the plug-in packages, let ``decentral.<name>`` import from them.

    A finder placed last on ``sys.meta_path``, so an installed mapping (an editable
    install's) or a real subpackage always wins; it answers for those names only."""
    here = Path(__file__).resolve().parent  # decentral/
    root = here.parent
    try:
        project = (root / "pyproject.toml").read_text()
    except OSError:
        return
    if 'name = "decentral"' not in project:
        return
    names = {
        f"{PACKAGE}.{sub}"
        for sub in SUBPACKAGES
        if (root / sub / "__init__.py").is_file() and not (here / sub).exists()
    }
    if names and not any(isinstance(f, _SourceTreeFinder) for f in sys.meta_path):
        sys.meta_path.append(_SourceTreeFinder(names, root))


_map_source_tree()
