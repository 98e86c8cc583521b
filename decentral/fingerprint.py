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

#: The module each of decentral's modules was first published as. A type's fingerprint names
#: that module, so a results folder's episode keys and a shipped table's recipe stay the same
#: when code moves between modules (resume keeps working on folders written before the move).
PUBLISHED_MODULES = {
    "decentral.analysis.claims": "decentral.claims",
    "decentral.analysis.fragility": "decentral.report_fragility",
    "decentral.analysis.plots": "decentral.plots",
    "decentral.analysis.report": "decentral.report",
    "decentral.analysis.runs": "decentral.report_runs",
    "decentral.analysis.statistics": "decentral.statistics",
    "decentral.analysis.tables": "decentral.tables",
    "decentral.control.agents": "decentral.agents",
    "decentral.control.interface": "decentral.interface",
    "decentral.control.observability": "decentral.observability",
    "decentral.episode.actuation": "decentral.actuation",
    "decentral.episode.metrics": "decentral.metrics",
    "decentral.episode.runner": "decentral.runner",
    "decentral.episode.trace": "decentral.trace",
    "decentral.episode.video": "decentral.video",
    "decentral.episode.world": "decentral.world",
    "decentral.experiments.backends": "decentral.backends",
    "decentral.experiments.interrupts": "decentral.interrupts",
    "decentral.experiments.jobs": "decentral.jobs",
    "decentral.experiments.provenance": "decentral.provenance",
    "decentral.experiments.results": "decentral.results",
    "decentral.experiments.scenario": "decentral.scenario",
    "decentral.experiments.shipped": "decentral.shipped",
    "decentral.experiments.storage": "decentral.storage",
    "decentral.experiments.sweep": "decentral.sweep",
    "decentral.faults.base": "decentral.fault_base",
    "decentral.faults.conditions": "decentral.conditions",
    "decentral.faults.reachable": "decentral.reach",
    "decentral.faults.syntax": "decentral.fault_syntax",
    "decentral.faults.timed": "decentral.timed_faults",
    "decentral.learned.algorithms.curves": "decentral.learned.curves",
    "decentral.learned.algorithms.ppo": "decentral.learned.ppo",
    "decentral.learned.algorithms.seeds": "decentral.learned.seeds",
    "decentral.learned.algorithms.train": "decentral.learned.train",
    "decentral.learned.benchmarks.policy_speed": "decentral.learned.policy_speed",
    "decentral.learned.benchmarks.race": "decentral.learned.race",
    "decentral.learned.model.batched": "decentral.learned.batched",
    "decentral.learned.model.envs": "decentral.learned.envs",
    "decentral.learned.policy.checkpoint": "decentral.learned.checkpoint",
    "decentral.learned.policy.controller": "decentral.learned.policy",
    "decentral.learned.policy.evaluate": "decentral.learned.evaluate",
    "decentral.learned.policy.export": "decentral.learned.export",
    "decentral.studies.observability.mappo": "decentral.learned.mappo",
    "decentral.studies.observability.results": "decentral.learned.obs_results",
    "decentral.studies.observability.sweep": "decentral.learned.obs_sweep",
    "decentral.studies.observability.tasks": "decentral.learned.tasks",
    "decentral.task.optimum": "decentral.optimum",
    "decentral.task.reach": "decentral.task",
    "decentral.task.targets": "decentral.targets",
}


def _published_module(module: str) -> str:
    """The module name a fingerprint uses for ``module`` (a package prefix maps its children)."""
    best = max((m for m in PUBLISHED_MODULES if module == m or module.startswith(m + ".")),
               key=len, default=None)  # fmt: skip
    return module if best is None else PUBLISHED_MODULES[best] + module[len(best) :]


def qualified_name(obj: Any) -> str:
    """``module.QualName`` of a class or function; a script's classes read as ``__main__``
    in a spawned worker too (where that module is ``__mp_main__``)."""
    module = getattr(obj, "__module__", None) or "?"
    if module == "__mp_main__":
        module = "__main__"
    return f"{module}.{getattr(obj, '__qualname__', getattr(obj, '__name__', '?'))}"


def _fingerprint_name(obj: Any) -> str:
    """:func:`qualified_name` with the module as first published (``PUBLISHED_MODULES``)."""
    module = getattr(obj, "__module__", None) or "?"
    if module == "__mp_main__":
        module = "__main__"
    name = getattr(obj, "__qualname__", getattr(obj, "__name__", "?"))
    return f"{_published_module(module)}.{name}"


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
        return {"enum": _fingerprint_name(type(value)), "name": value.name}
    if isinstance(value, type) or (callable(value) and hasattr(value, "__qualname__")):
        return {"callable": _fingerprint_name(value)}  # functions and classes by name
    if isinstance(value, functools.partial):
        return {
            "partial": deeper(value.func),
            "args": deeper(value.args),
            "kw": deeper(value.keywords),
        }
    if dataclasses.is_dataclass(value):
        fields = {f.name: deeper(getattr(value, f.name)) for f in dataclasses.fields(value)}
        return {"type": _fingerprint_name(type(value)), "fields": fields}
    if isinstance(value, Mapping):
        return {"mapping": sorted(([deeper(k), deeper(v)] for k, v in value.items()), key=_dumps)}
    if isinstance(value, (list, tuple)):
        return [deeper(v) for v in value]
    if isinstance(value, (set, frozenset)):
        return {"set": sorted((deeper(v) for v in value), key=_dumps)}
    if hasattr(value, "__dict__"):
        return {"type": _fingerprint_name(type(value)), "fields": deeper(vars(value))}
    text = repr(value)  # a default repr holds the address: the type is all that is stable
    return {"type": _fingerprint_name(type(value)), **({} if " at 0x" in text else {"repr": text})}


def fingerprint(value: Any) -> str:
    """A 16-hex-digit digest of :func:`canonical` ``(value)``."""
    return hashlib.sha256(_dumps(canonical(value)).encode()).hexdigest()[:16]


__all__ = ["canonical", "fingerprint", "qualified_name"]
