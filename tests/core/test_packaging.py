"""Every package folder is listed in pyproject's explicit ``packages`` (a missing one works
in an editable install and breaks ``pip install .``)."""

from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[2]


def test_every_package_folder_is_in_the_build():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = set()
    for name, folder in config["package-dir"].items():
        for init in (ROOT / folder).rglob("__init__.py"):
            parts = init.parent.relative_to(ROOT / folder).parts
            if "__pycache__" not in parts and not any(p.startswith(".") for p in parts):
                found.add(".".join((name, *parts)))
    # subpackages of a mapped folder that another mapping owns are counted once
    assert found - listed == set(), f"add to [tool.setuptools] packages: {sorted(found - listed)}"
