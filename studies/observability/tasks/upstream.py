"""The benchmark packages' environment modules, by the versions we have tested.

mpe2 and PettingZoo rename an environment whenever its arguments change (``simple_spread_v3``
became ``_v4`` in mpe2 1.2, ``pursuit_v5`` became ``_v6`` in PettingZoo 1.28, which then
refuses the old name). The tasks here are defined by their dynamics, rewards and resets, which
those renames left alone when called with the arguments below; each entry names the module
and the extra arguments that keep it the task the study describes. The tested package
ranges are the ``observability-study`` extra's bounds in ``pyproject.toml``;
``tests/studies/test_upstream.py`` checks that the installed versions lie inside them and
that the module found is one of ours.
"""

from __future__ import annotations

import importlib
import warnings
from types import MappingProxyType
from typing import Any, NamedTuple

from decentral.errors import ConfigError


class EnvModule(NamedTuple):
    """One package environment module and the arguments that make it our task."""

    #: the importable module, e.g. ``"mpe2.simple_spread_v4"``
    name: str
    #: keyword arguments added to every ``parallel_env`` call (the version's new options,
    #: set to the behaviour of the version before)
    fixed_kwargs: MappingProxyType


_NONE: MappingProxyType = MappingProxyType({})

#: newest first; the first importable one is used
SPREAD_MODULES: tuple[EnvModule, ...] = (
    # v4 (mpe2 1.2): success can end an episode (off unless asked) and observations can be
    # radius-filtered (off unless asked); rendering-only `dynamic_rescaling` is pinned so
    # a render looks the same on every version.
    EnvModule(
        "mpe2.simple_spread_v4",
        MappingProxyType(
            {"terminate_on_success": False, "curriculum": False, "dynamic_rescaling": False}
        ),
    ),
    EnvModule(
        "mpe2.simple_spread_v3",
        MappingProxyType({"curriculum": False, "dynamic_rescaling": False}),
    ),
)

#: newest first; v6 (PettingZoo 1.28) adds ``center_box_size``, whose default ``None`` is
#: v5's obstacle
PURSUIT_MODULES: tuple[EnvModule, ...] = (
    EnvModule("pettingzoo.sisl.pursuit_v6", MappingProxyType({"center_box_size": None})),
    EnvModule("pettingzoo.sisl.pursuit_v5", _NONE),
)


def find_env_module(candidates: tuple[EnvModule, ...]) -> tuple[Any, EnvModule]:
    """The first of ``candidates`` that imports, with its entry.

    Raises:
        ConfigError: none of them imports (the package is missing or has moved past the
            versions tested here).
    """
    for entry in candidates:
        try:
            # a real submodule import: PettingZoo's stub for a renamed env is only an
            # attribute, which imports "fine" and raises DeprecatedEnv when called
            with warnings.catch_warnings():
                # PettingZoo 1.27+ prefers its registry (`make`); 1.24-1.26 have none
                warnings.filterwarnings("ignore", "The old environment creation API")
                return importlib.import_module(entry.name), entry
        except ImportError:
            continue
    names = ", ".join(e.name for e in candidates)
    raise ConfigError(
        f"none of {names} could be imported; install the tested versions with pip install "
        "'decentral[observability-study]' (or -c constraints/ci.txt for the exact ones)"
    )


def make_parallel_env(candidates: tuple[EnvModule, ...], **kwargs: Any) -> Any:
    """``parallel_env(**kwargs)`` of the first importable module of ``candidates``, with
    that version's fixed arguments."""
    module, entry = find_env_module(candidates)
    return module.parallel_env(**entry.fixed_kwargs, **kwargs)
