"""Sphinx configuration: MyST markdown pages and MyST-NB text notebooks executed at build."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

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
extensions = ["myst_nb", "sphinx.ext.mathjax", "sphinx-mathjax-offline"]
source_suffix = {".md": "myst-nb"}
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
