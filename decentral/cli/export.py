"""``decentral export``: the robot model (URDF, MJCF) and what exporter plug-ins export."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from decentral.cli.root import EXPORT_GROUP, _entry_points, app, console
from decentral.errors import ConfigError


@app.command()
def export(
    kind: Annotated[str, typer.Argument(help="urdf | mjcf | a plug-in kind (onnx: POLICY FILE)")],
    args: Annotated[
        list[str], typer.Argument(metavar="[SOURCE] FILE", help="what to export (plug-ins), file")
    ],
) -> None:
    """Export the composed Husky + Panda model (urdf FILE, mjcf FILE), or what a plug-in
    of the decentral.exporters entry points exports (onnx POLICY FILE: a learned policy)."""
    from decentral.robot import export_mjcf, export_urdf

    writers = {"urdf": export_urdf, "mjcf": export_mjcf}
    plugins = {ep.name: ep for ep in _entry_points(EXPORT_GROUP) if ep.name not in writers}
    if kind not in writers and kind not in plugins:
        raise ConfigError(
            f"unknown export kind {kind!r}; accepted: {', '.join([*writers, *plugins])}"
        )
    usage = "FILE" if kind in writers else "SOURCE FILE"
    if len(args) != len(usage.split()):
        raise ConfigError(f"export {kind} takes {usage}, got {len(args)} argument(s)")
    if kind in plugins:
        message = plugins[kind].load()(args[0], Path(args[1]))
        console.print(message or f"wrote {args[1]}", markup=False, highlight=False, soft_wrap=True)
        return
    path = Path(args[0])
    try:
        writers[kind](path)
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror}") from None
    console.print(f"wrote {path}")
