"""A user's object by ``module:attr``, with the current directory searched first.

Controllers (:mod:`decentral.control.specs`) and conditions (:mod:`decentral.faults.conditions`)
load their ``module:attr`` specs through :func:`load_attribute`, so ``mymodule:NAME`` finds
``./mymodule.py`` from the ``decentral`` console script too, as ``python -m`` would (the
directory is on ``sys.path`` only for that import).
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
from typing import Any

from decentral.errors import ConfigError


def import_from_cwd(module_name: str) -> Any:
    """``importlib.import_module`` with the current directory searched first, as with
    ``python -m`` (a console script has its own folder on ``sys.path``, not the cwd)."""
    cwd = os.getcwd()
    on_path = {os.path.abspath(p or os.curdir) for p in sys.path}
    if cwd in on_path:
        return importlib.import_module(module_name)
    sys.path.insert(0, cwd)
    try:
        return importlib.import_module(module_name)
    finally:
        with contextlib.suppress(ValueError):
            sys.path.remove(cwd)


def load_attribute(spec: str, kind: str) -> Any:
    """The object ``module:attr`` names; a :class:`ConfigError` saying what was wrong (no
    such module, no such attribute) and naming ``kind`` ("controller", "condition")."""
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ConfigError(f"bad {kind} {spec!r}; expected package.module:NAME")
    try:
        module = import_from_cwd(module_name)
    except ImportError as exc:
        raise ConfigError(
            f"cannot import module {module_name!r} for {kind} {spec!r}: {exc}"
        ) from None
    try:
        return getattr(module, attr)
    except AttributeError:
        raise ConfigError(f"module {module_name!r} has no {attr!r} ({kind} {spec!r})") from None


__all__ = ["import_from_cwd", "load_attribute"]
