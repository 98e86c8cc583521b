"""Sphinx configuration: MyST markdown pages, MyST-NB text notebooks executed at build, and
the API reference (autodoc + autosummary, Google-style docstrings read by napoleon)."""

from __future__ import annotations

import ast
import builtins
import collections.abc
import importlib
import importlib.util
import inspect
import itertools
import os
import pkgutil
import re
import shutil
import sys
import types
import typing
from pathlib import Path
from types import ModuleType
from typing import Any

from sphinx import addnodes
from sphinx.util.nodes import make_refnode

ROOT = Path(__file__).resolve().parents[1]

# Prefer the installed package (`pip install -e .`); fall back to the checkout so the docs
# still build from a bare clone. The notebook kernels are subprocesses: they inherit
# PYTHONPATH, not sys.path.
try:
    _found = importlib.util.find_spec("decentral.teaching") is not None
except ImportError:  # the package itself fails to import: the tutorials will say why
    _found = False
if not _found:
    sys.path.insert(0, str(ROOT))
    os.environ["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p
    )

project = "decentral"
author = "decentral maintainers"
copyright = "2026, decentral maintainers"

# MathJax served from _static (sphinx-mathjax-offline), not a CDN: formulas render offline
# (scripts/build_docs.sh checks that no page loads a script or stylesheet from the network)
extensions = [
    "myst_nb",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
]
# .rst: the module pages autosummary writes under api/ (it writes reStructuredText only)
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb"}  # .rst first: autosummary picks it
exclude_patterns = ["_build", "jupyter_execute", "**.ipynb_checkpoints", "README.md"]

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# Every tutorial runs on every build; an exception in any cell fails the build.
nb_execution_mode = "force"
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_execution_timeout = 240
nb_merge_streams = True
nb_render_markdown_format = "myst"  # Markdown outputs (tables) are parsed as MyST
nb_kernel_rgx_aliases = {".*": "python3"}

# API reference (api.md): one page per module, written afresh at every build by
# _write_api_pages (below), outside the toctree so the site's navigation stays small.
autosummary_generate = False
autodoc_default_options = {
    "members": True,
    "undoc-members": True,  # a constant or a field without a docstring is still a link target
    "show-inheritance": True,
    "member-order": "bysource",
    "no-value": True,  # registries and tables are read in the code, not printed here
    # each object once, on the page of the module that defines it (a re-export in __all__
    # would be a second description of the same object)
    "ignore-module-all": True,
}
autodoc_typehints = "signature"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True
autoclass_content = "class"
python_use_unqualified_type_names = True
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True  # an "Attributes:" section must not describe a field a second time
napoleon_use_rtype = False
# Every cross-reference to decentral must resolve: a `:func:` that points nowhere is a warning
# (so an error). Names outside the package (numpy, torch, the standard library) have no
# inventory here (the build is offline) and are not checked: see _outside_the_package.
nitpicky = True

html_theme = "furo"
html_title = "decentral"
html_static_path: list[str] = []


def _tutorial_notebooks() -> str:
    """Every tutorial as an unexecuted ``.ipynb`` beside its page (``tutorials/NAME.ipynb``
    on the site), converted by MyST-NB's own reader so the cells are exactly the page's."""
    import nbformat
    from myst_nb.core.read import read_myst_markdown_notebook

    out = ROOT / "docs" / "_build" / "notebooks"
    (out / "tutorials").mkdir(parents=True, exist_ok=True)
    for page in sorted((ROOT / "docs" / "tutorials").glob("*.md")):
        text = page.read_text(encoding="utf-8")
        if not text.startswith("---\nfile_format: mystnb"):
            continue  # plain Markdown (the index), not a notebook
        nb = read_myst_markdown_notebook(text)
        nb.metadata.pop("file_format", None)
        nb.metadata["language_info"] = {"name": "python"}
        nbformat.write(nb, out / "tutorials" / f"{page.stem}.ipynb")
    return str(out)


html_extra_path = [_tutorial_notebooks()]


def _canonical(name: str, obj: object) -> str:
    """Where ``decentral.NAME`` is defined: the page of the API reference that documents it."""
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if isinstance(module, str) and module.startswith("decentral.") and qualname == name:
        return f"{module}.{name}"
    for modname in sorted(m for m in sys.modules if m.startswith("decentral.")):
        mod = sys.modules[modname]
        if getattr(mod, name, None) is not obj or not getattr(mod, "__file__", None):
            continue
        tree = ast.parse(Path(mod.__file__).read_text(encoding="utf-8"))
        for node in tree.body:
            targets = node.targets if isinstance(node, ast.Assign) else [getattr(node, "target", 0)]
            if any(isinstance(t, ast.Name) and t.id == name for t in targets):
                return f"{modname}.{name}"
    raise RuntimeError(f"docs/conf.py: no module of decentral defines decentral.{name}")


def _has_docstring(name: str) -> bool:
    from sphinx.pycode import ModuleAnalyzer

    module, _, attr = name.rpartition(".")
    return ("", attr) in ModuleAnalyzer.for_module(module).find_attr_docs()


def _top_level_table() -> None:
    """Write ``api/toplevel.txt``: ``decentral.__all__`` as autosummary tables that link to
    each name's own module page (documenting a name twice would be a duplicate warning)."""
    api = ROOT / "docs" / "api"
    for stale in api.iterdir() if api.is_dir() else ():
        if stale.name != ".gitignore":  # pages of modules since removed must not linger
            shutil.rmtree(stale) if stale.is_dir() else stale.unlink()
    api.mkdir(exist_ok=True)
    decentral = importlib.import_module("decentral")
    groups: dict[str, list[str]] = {"Functions": [], "Classes": [], "Errors": [], "Data": []}
    for name in decentral.__all__:
        obj = getattr(decentral, name)
        if inspect.isclass(obj) and issubclass(obj, BaseException):
            group = "Errors"
        elif inspect.isclass(obj):
            group = "Classes"
        elif callable(obj):
            group = "Functions"
        else:
            group = "Data"
        groups[group].append(_canonical(name, obj))
    # a constant without a docstring has no entry to link to: it is named with its module
    plain = [n for n in groups["Data"] if not _has_docstring(n)]
    groups["Data"] = [n for n in groups["Data"] if n not in plain]
    lines = []
    for title, names in groups.items():
        if names or (title == "Data" and plain):
            lines += [f".. rubric:: {title}", ""]
        if names:
            lines += [".. autosummary::", ""] + [f"   ~{n}" for n in names] + [""]
    for name in plain:
        module, _, attr = name.rpartition(".")
        lines += [f"* ``{attr}`` (in :mod:`{module}`)"]
    (api / "toplevel.txt").write_text("\n".join(lines), encoding="utf-8")


def _listed_modules() -> list[str]:
    """The modules api.md lists in its autosummary tables, then every public submodule of
    each package among them."""
    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    names: list[str] = []
    for block in re.findall(r"\.\. autosummary::\n((?:   .*\n|\n)*)", text):
        names += [ln.strip() for ln in block.splitlines() if ln.strip().startswith("decentral.")]
    out: list[str] = []
    todo = list(names)
    while todo:
        name = todo.pop(0)
        if name in out:
            continue
        out.append(name)
        module = importlib.import_module(name)
        subs = [
            f"{name}.{info.name}"
            for info in pkgutil.iter_modules(getattr(module, "__path__", []))
            if not info.name.startswith("_")
        ]
        todo[:0] = subs
    return out


def _write_api_pages() -> None:
    """One page per module under ``api/`` (not in the toctree: api.md's tables and each
    package's list of modules link to them)."""
    api = ROOT / "docs" / "api"
    for module in _listed_modules():
        subs = [
            f"{module}.{info.name}"
            for info in pkgutil.iter_modules(getattr(sys.modules[module], "__path__", []))
            if not info.name.startswith("_")
        ]
        title = module.replace("_", r"\_")
        lines = [":orphan:", "", title, "=" * len(title), "", f".. automodule:: {module}", ""]
        if subs:
            lines += [".. rubric:: Modules", "", ".. autosummary::", ""]
            lines += [f"   {sub.rpartition('.')[2]}" for sub in subs] + [""]  # relative
        (api / f"{module}.rst").write_text("\n".join(lines), encoding="utf-8")


_top_level_table()
_write_api_pages()

# abbreviations the code's type hints use for modules imported under another name
_MODULE_ALIASES = {"np", "npt", "pd", "nn", "th"}


def _outside_the_package(app, domain, node) -> bool | None:
    """Silence a missing Python reference to a name outside decentral (no inventory offline);
    a name of decentral, or an unqualified name that is no builtin, still warns."""
    if domain is None or domain.name != "py":
        return None
    target = node.get("reftarget", "").lstrip("~.")
    head = target.split(".")[0]
    if head == "decentral":
        return True if _in_signature(node) and _unlisted(target) else None
    if "." not in target:  # a builtin, a typing name, a module such as ``difflib``, or a
        # name the referring module imports from elsewhere (``Path``)
        known = any(hasattr(m, target) for m in (builtins, typing, types, collections.abc))
        here = getattr(sys.modules.get(node.get("py:module") or ""), target, None)
        typed = inspect.isclass(here) or inspect.isroutine(here) or isinstance(here, ModuleType)
        imported = typed and not _of_decentral(here)
        if known or imported or (node.get("reftype") == "mod" and _importable(target)):
            return True
        return None
    if head in _MODULE_ALIASES or _importable(head):
        return True
    return None


def _of_decentral(obj: Any) -> bool:
    module = obj.__name__ if isinstance(obj, ModuleType) else getattr(obj, "__module__", None)
    return isinstance(module, str) and module.split(".")[0] == "decentral"


def _in_signature(node) -> bool:
    while node is not None:
        if isinstance(node, addnodes.desc_signature):
            return True
        node = node.parent
    return False


def _unlisted(target: str) -> bool:
    """A type in a signature the reference cannot list: a private class or a TypeVar."""
    if any(part.startswith("_") for part in target.split(".")):
        return True
    module, _, attr = target.rpartition(".")
    return isinstance(getattr(sys.modules.get(module), attr, None), typing.TypeVar)


def _importable(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


# napoleon reads an attribute's first line "text: more" as "type: description"; the package's
# attribute, constant and property docstrings are prose, so they skip napoleon.
_PROSE = {"attribute", "data", "property"}
_kept: dict[str, list[str]] = {}


def _keep_prose(app, what, name, obj, options, lines) -> None:
    if what in _PROSE:
        _kept[name] = list(lines)


def _restore_prose(app, what, name, obj, options, lines) -> None:
    if what in _PROSE and name in _kept:
        lines[:] = _kept.pop(name)


def _no_factory_defaults(app, what, name, obj, options, signature, return_annotation):
    """A dataclass field's ``default_factory`` shows as ``<factory>``, which no signature
    parser reads; show ``...`` instead."""
    if signature and "<factory>" in signature:
        signature = signature.replace("<factory>", "...")
    return signature, return_annotation


def _public_bases(app, name, obj, options, bases: list) -> None:
    """Show a private base class as the public classes it derives from; ``object`` goes
    without saying."""
    out: list = []
    todo = list(bases)
    while todo:
        base = todo.pop(0)
        if getattr(base, "__name__", "").startswith("_"):
            todo[:0] = [b for b in base.__bases__ if b is not object]
        elif base not in out and base is not object:
            out.append(base)
    bases[:] = out


def _resolve(app, env, node, contnode):
    """Resolve what Sphinx's own lookup misses, in this order:

    * a re-exported path (``decentral.faults.conditions.Fault``): the object where it is
      defined;
    * a short name (``:class:`ConfigError``` in a module that imports it): the one documented
      object of that name or, among several, the one nearest the referring module (the
      longest shared dotted prefix, then the longest shared name); a tie stays unresolved
      and warns;
    * a module's constant that has no docstring (so no entry of its own): its module's page.
    """
    if node.get("refdomain") != "py":
        return None
    py = env.get_domain("py")
    module = node.get("py:module") or ""
    target = node["reftarget"]

    def link(name: str, entry) -> Any:
        return make_refnode(
            app.builder, node["refdoc"], entry.docname, entry.node_id, contnode, name
        )

    for name in (target, f"{module}.{target}"):
        obj = _imported(name)
        canonical = f"{getattr(obj, '__module__', '')}.{getattr(obj, '__qualname__', '')}"
        if canonical in py.objects:
            return link(canonical, py.objects[canonical])

    found = py.find_obj(env, module, node.get("py:class"), target, node["reftype"], 1)
    if found:

        def shared(name: str) -> tuple[int, int]:
            """Dotted parts in common with the referring module, then characters (a sibling
            ``pursuit`` is nearer to ``pursuit_twin`` than ``simple_spread`` is)."""
            pairs = zip(name.split("."), module.split("."), strict=False)
            parts = sum(1 for _ in itertools.takewhile(lambda p: p[0] == p[1], pairs))
            same = itertools.takewhile(lambda c: c[0] == c[1], zip(name, module, strict=False))
            chars = sum(1 for _ in same)
            return parts, chars

        best = max(shared(name) for name, _ in found)
        nearest = [(name, obj) for name, obj in found if shared(name) == best]
        return link(*nearest[0]) if len(nearest) == 1 else None

    if node["reftype"] in ("data", "obj", "const"):
        for name in (target, f"{module}.{target}"):
            owner, _, attr = name.rpartition(".")
            if owner in py.modules and hasattr(sys.modules.get(owner), attr):
                entry = py.modules[owner]
                return make_refnode(
                    app.builder, node["refdoc"], entry.docname, entry.node_id, contnode, name
                )
    return None


def _imported(name: str) -> Any:
    """The object a dotted ``decentral`` name points to, or None."""
    if not name.startswith("decentral."):
        return None
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        obj = sys.modules.get(".".join(parts[:i]))
        if obj is None:
            continue
        for part in parts[i:]:
            obj = getattr(obj, part, None)
        return obj
    return None


def _no_foreign_docstrings(app, what, name, obj, options, lines) -> None:
    """Drop a docstring a method inherits from outside decentral (gymnasium's ``Env.step``):
    it describes the base class, in its own markup."""
    if what != "method" or getattr(obj, "__doc__", "") is not None:
        return
    module, _, attr = name.rpartition(".")
    path = module.split(".")
    owner = next(
        (
            sys.modules[".".join(path[:i])]
            for i in range(len(path), 0, -1)
            if ".".join(path[:i]) in sys.modules
        ),
        None,
    )
    for part in path[len(owner.__name__.split(".")) :] if owner else ():
        owner = getattr(owner, part, None)
    for base in getattr(owner, "__mro__", ())[1:]:
        doc = getattr(base.__dict__.get(attr), "__doc__", None)
        if doc:
            if not base.__module__.startswith("decentral"):
                lines[:] = []
            return


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _no_foreign_docstrings, priority=950)
    app.connect("missing-reference", _resolve)
    app.connect("autodoc-process-signature", _no_factory_defaults)
    app.connect("autodoc-process-bases", _public_bases)
    app.connect("warn-missing-reference", _outside_the_package)
    app.connect("autodoc-process-docstring", _keep_prose, priority=100)  # before napoleon (500)
    app.connect("autodoc-process-docstring", _restore_prose, priority=900)
