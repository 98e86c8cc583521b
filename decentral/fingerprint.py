"""A stable fingerprint of data: the same value gives the same digest in any process, on any
machine (nothing from ``id()`` or the salted ``hash()`` of a string).

:func:`canonical` turns a value into plain JSON data: a dataclass becomes its type's
qualified name and its fields, a class or function its qualified name, a set its sorted
items, an array its dtype, shape and values. :func:`fingerprint` hashes that data.

It describes data, not code: two faults of the same class with the same fields have the
same fingerprint even if the class's methods changed in between.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import hashlib
import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from decentral.errors import ConfigError

_MAX_DEPTH = 32


def qualified_name(obj: Any) -> str:
    """``module.QualName`` of a class or function; a script's classes read as ``__main__``
    in a spawned worker too (where that module is ``__mp_main__``)."""
    module = getattr(obj, "__module__", None) or "?"
    if module == "__mp_main__":
        module = "__main__"
    return f"{module}.{getattr(obj, '__qualname__', getattr(obj, '__name__', '?'))}"


def _dumps(data: Any) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def canonical(value: Any, _depth: int = 0) -> Any:
    """``value`` as JSON data that is the same wherever the same value is built."""
    if _depth > _MAX_DEPTH:
        raise ConfigError(
            f"cannot fingerprint a {qualified_name(type(value))}: nested deeper than "
            f"{_MAX_DEPTH} levels (does it refer to itself?)"
        )
    deeper = functools.partial(canonical, _depth=_depth + 1)
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else {"float": repr(value)}
    if isinstance(value, np.generic):
        return deeper(value.item())
    if isinstance(value, np.ndarray):
        return {
            "ndarray": str(value.dtype),
            "shape": list(value.shape),
            "data": deeper(value.tolist()),
        }
    if isinstance(value, enum.Enum):
        return {"enum": qualified_name(type(value)), "name": value.name}
    if isinstance(value, type) or (callable(value) and hasattr(value, "__qualname__")):
        return {"callable": qualified_name(value)}  # functions and classes by name
    if isinstance(value, functools.partial):
        return {
            "partial": deeper(value.func),
            "args": deeper(value.args),
            "kw": deeper(value.keywords),
        }
    if dataclasses.is_dataclass(value):
        fields = {f.name: deeper(getattr(value, f.name)) for f in dataclasses.fields(value)}
        return {"type": qualified_name(type(value)), "fields": fields}
    if isinstance(value, Mapping):
        return {"mapping": sorted(([deeper(k), deeper(v)] for k, v in value.items()), key=_dumps)}
    if isinstance(value, (list, tuple)):
        return [deeper(v) for v in value]
    if isinstance(value, (set, frozenset)):
        return {"set": sorted((deeper(v) for v in value), key=_dumps)}
    if hasattr(value, "__dict__"):
        return {"type": qualified_name(type(value)), "fields": deeper(vars(value))}
    text = repr(value)  # a default repr holds the address: the type is all that is stable
    return {"type": qualified_name(type(value)), **({} if " at 0x" in text else {"repr": text})}


def fingerprint(value: Any) -> str:
    """A 16-hex-digit digest of :func:`canonical` ``(value)``."""
    return hashlib.sha256(_dumps(canonical(value)).encode()).hexdigest()[:16]


__all__ = ["canonical", "fingerprint", "qualified_name"]
