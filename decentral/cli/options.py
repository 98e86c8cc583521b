"""Options several commands share (their help, their parsing) and the checks of their values."""

from __future__ import annotations

from typing import Annotated

import typer

from decentral.errors import ConfigError
from decentral.experiments.backends import BACKENDS
from decentral.registry import CONDITION_GROUP


def _positive(value: float, name: str) -> float:
    if not value > 0 or value != value or value == float("inf"):
        raise ConfigError(f"{name} must be a positive finite number, got {value}")
    return value


#: ``--backend``'s help: the backends' names
_BACKEND_HELP = " | ".join(BACKENDS.names())
_CONDITION_HELP = (
    f"condition: a name from `decentral list` (entry points '{CONDITION_GROUP}' included) "
    "or package.module:NAME naming a Condition (./module.py is found too); compose with '+', "
    "e.g. nominal+mymod:speed_cap; a severity NAME(S) and a window NAME@ON or NAME@ON-OFF "
    "[s], e.g. 'weak_arm(0.5)@3', 'disabled_base@1-4' (docs/conditions_metrics.md)"
)


def _specs(values: list[str] | None) -> list[str] | None:
    from decentral.control.specs import split_controllers

    return split_controllers(values)


def _names(values: list[str] | None) -> list[str] | None:
    if not values:
        return None
    names = [v.strip() for value in values for v in value.replace(";", ",").split(",")]
    return [n for n in names if n] or None


_ADDRESS_HELP = (
    "with --backend ray: the cluster to run on (ray://HEAD:10001, HEAD:6379, auto); its "
    "nodes need only Python and Ray: decentral and the plug-ins go there through Ray's "
    "runtime_env (default: a local Ray)"
)
_RAY_PIP_HELP = (
    "with --address: install decentral's requirements on the cluster, pinned to this "
    "machine's versions, through Ray's runtime_env pip (--no-ray-pip: the nodes have them)"
)

_CONTROLLERS_HELP = (
    "controllers: repeat the option or separate with ',' or ';'; a per-agent mix "
    "base=A,arm=B counts as one (default: the scenario's)"
)


def _check_overrides(duration: float | None, reps: int | None) -> None:
    """A sweep's ``--duration`` and ``--reps``, checked as the API checks them."""
    from decentral.api import check_duration, check_repetitions

    if duration is not None:
        check_duration(duration, "--duration")
    if reps is not None:
        check_repetitions(reps, "--reps")


#: the benchmarks' controller option (one declaration for every bench command that takes it)
_BenchControllers = Annotated[
    list[str] | None,
    typer.Option(
        "--controllers",
        "--controller",
        "-c",
        help="controllers, repeated or ','/';'-separated (default: all registered)",
    ),
]
