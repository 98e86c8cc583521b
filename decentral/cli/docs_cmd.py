"""``decentral docs``: build the documentation of the source checkout."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from decentral.cli.root import app, console
from decentral.errors import ConfigError, DecentralError


def _docs_script() -> Path:
    """``scripts/build_docs.sh`` of the source checkout this package was imported from, else
    (after a plain ``pip install .``) of the checkout holding the current folder; the first
    of those paths when neither has one."""
    here = Path(__file__).resolve().parents[2]
    for root in (here, Path.cwd(), *Path.cwd().parents):
        script = root / "scripts" / "build_docs.sh"
        try:
            project = (root / "pyproject.toml").read_text()
        except OSError:
            continue
        if 'name = "decentral"' in project and script.is_file():
            return script
    return here / "scripts" / "build_docs.sh"


@app.command()
def docs(
    out: Annotated[
        Path | None, typer.Option(help="HTML folder (default: docs/_build/html of the checkout)")
    ] = None,
    open_: Annotated[bool, typer.Option("--open", help="open index.html in a browser")] = False,
) -> None:
    """Build the documentation, executing every tutorial; print the path of index.html.

    Run it inside a source checkout (any install of the package will do), after
    pip install -r docs/requirements.txt; takes minutes."""
    import os
    import subprocess
    import webbrowser

    script = _docs_script()
    if not script.is_file():
        raise ConfigError(
            "decentral docs builds from a source checkout: run it inside a clone of the "
            "repository (pip install -r docs/requirements.txt there first)"
        )
    folder = (out or script.parents[1] / "docs" / "_build" / "html").resolve()
    env = {**os.environ, "PYTHON": sys.executable}
    done = subprocess.run(["bash", str(script), str(folder)], env=env, check=False)
    if done.returncode == 2:
        raise ConfigError(f"{script.name} found missing docs dependencies (see above)")
    if done.returncode != 0:
        raise DecentralError(f"the docs build failed (exit code {done.returncode}); see above")
    index = folder / "index.html"
    console.print(str(index))
    if open_:
        webbrowser.open(index.as_uri())
