"""``decentral export``: the robot model (URDF, MJCF) and what exporter plug-ins export."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from decentral.cli.root import app, console
from decentral.errors import ConfigError
from decentral.registry import EXPORT_GROUP, Registry


def _urdf(path: Path) -> None:
    from decentral.robot import export_urdf

    export_urdf(path)


def _mjcf(path: Path) -> None:
    from decentral.robot import export_mjcf

    export_mjcf(path)


#: export kinds: the robot model's formats (``FILE``), then the ``decentral.exporters``
#: entry points, each ``function(source, path)`` returning what to print (``SOURCE FILE``)
EXPORTERS: Registry[Callable[..., str | None]] = Registry("export kind", EXPORT_GROUP)
EXPORTERS.register("urdf", _urdf)
EXPORTERS.register("mjcf", _mjcf)
_MODEL_FORMATS = ("urdf", "mjcf")


@app.command()
def export(
    kind: Annotated[str, typer.Argument(help="urdf | mjcf | a plug-in kind (onnx: POLICY FILE)")],
    args: Annotated[
        list[str], typer.Argument(metavar="[SOURCE] FILE", help="what to export (plug-ins), file")
    ],
) -> None:
    """Export the composed Husky + Panda model (urdf FILE, mjcf FILE), or what a plug-in
    of the decentral.exporters entry points exports (onnx POLICY FILE: a learned policy)."""
    if kind not in EXPORTERS:
        raise EXPORTERS.unknown(kind)
    usage = "FILE" if kind in _MODEL_FORMATS else "SOURCE FILE"
    if len(args) != len(usage.split()):
        raise ConfigError(f"export {kind} takes {usage}, got {len(args)} argument(s)")
    exporter = EXPORTERS.get(kind)
    if kind not in _MODEL_FORMATS:
        message = exporter(args[0], Path(args[1]))
        console.print(message or f"wrote {args[1]}", markup=False, highlight=False, soft_wrap=True)
        return
    path = Path(args[0])
    try:
        exporter(path)
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror}") from None
    console.print(f"wrote {path}")
