"""``decentral run``: one episode, its metrics, and optionally its trace, plot and video."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from decentral.cli import root
from decentral.cli.options import _CONDITION_HELP, _positive
from decentral.cli.root import _say, app, console, err
from decentral.cli.tables import _fmt
from decentral.errors import ConfigError
from decentral.task.reach import CONTROL_DT, EPISODE_DURATION


@app.command()
def run(
    controller: Annotated[
        str, typer.Option("--controller", "-c", help="NAME, module:Class, or base=NAME,arm=NAME")
    ],
    target: Annotated[str, typer.Option("--target", "-t", help="p1|p2|p3 or x,y,z")] = "p1",
    condition: Annotated[str, typer.Option(help=_CONDITION_HELP)] = "nominal",
    seed: int = 0,
    duration: Annotated[float, typer.Option(help="episode length \\[s]")] = EPISODE_DURATION,
    control_dt: Annotated[float, typer.Option(help="control period \\[s]")] = CONTROL_DT,
    out: Annotated[Path | None, typer.Option(help="write trace CSV, result JSON, plot")] = None,
    video: Annotated[
        Path | None, typer.Option(help="write an MP4 (needs the video extra) or GIF")
    ] = None,
    video_size: Annotated[
        str, typer.Option(help="video resolution WIDTHxHEIGHT in pixels")
    ] = "320x240",
    video_camera: Annotated[
        str,
        typer.Option(
            help="azimuth,elevation \\[deg] of the camera following the robot "
            "(0 = looking along +x; negative elevation looks down)"
        ),
    ] = "145,-28",
    dynamics: Annotated[str, typer.Option(help="simulator: kinematic | wheeled")] = "kinematic",
) -> None:
    """Run one episode and print its metrics."""
    from decentral.analysis.plots import plot_distance
    from decentral.control.specs import build_team
    from decentral.episode.metrics import OPTIMUM_METRICS, unknown_optimum
    from decentral.episode.runner import run_episode
    from decentral.experiments.provenance import provenance
    from decentral.experiments.scenario import check_dynamics
    from decentral.experiments.storage import prepare_output_dir, write_json_atomic
    from decentral.faults.conditions import get_condition
    from decentral.task.targets import parse_target

    _positive(duration, "--duration")
    _positive(control_dt, "--control-dt")
    check_dynamics(dynamics, "--dynamics")
    get_condition(condition)  # a bad name is one line before any folder or controller
    label, xyz = parse_target(target)
    size, camera = _video_size(video_size), _video_camera(video_camera)
    folder = prepare_output_dir(out) if out else None
    team = build_team(controller)
    if video:
        from decentral.episode.video import record_episode

        result, _ = record_episode(
            team, xyz, condition, seed, duration, control_dt, path=video, size=size,
            camera=camera, dynamics=dynamics,
        )  # fmt: skip
    else:
        result = run_episode(
            team, xyz, condition, seed=seed, duration=duration, control_dt=control_dt,
            simulator=dynamics,
        )  # fmt: skip
    _say(console, f"{controller} | {result.condition} | {label} {result.target}")
    table = Table()
    table.add_column("metric", no_wrap=True)
    table.add_column("value", justify="right", no_wrap=True)
    table.add_row("status", result.status)
    unknown = unknown_optimum(result.metrics)
    for key, value in result.metrics.items():
        shown = "unknown" if unknown and key in ("optimum", *OPTIMUM_METRICS) else _fmt(value)
        table.add_row(key, shown)
    for key, value in result.controller_stats.items():
        table.add_row(key, _fmt(value, 1))
    table.add_row(
        "controller time / step (ms)", _fmt(result.timing["controller_time_mean"] * 1e3, 3)
    )
    console.print(table)
    if result.reason:
        _say(console, f"failed: {result.reason}")
    if folder:
        config = dict(
            controller=controller,
            condition=condition,
            target=result.target,
            seed=seed,
            duration=duration,
            control_dt=control_dt,
            dynamics=dynamics,
        )
        result.trace.to_csv(folder / "trace.csv")
        write_json_atomic(
            folder / "result.json", {**result.to_dict(), "provenance": provenance(**config)}
        )
        plot_distance(
            [(controller, result.trace.time, result.trace.distance)],
            folder / "distance.png",
            title=f"{controller} | {result.condition} | {label}",
            optimum=result.metrics["optimum"],
        )
        console.print(f"wrote {folder}/trace.csv, result.json, distance.png")
    if video:
        console.print(f"wrote {video}")
    if result.status != "ok":
        if root._DEBUG and result.traceback:
            _say(err, result.traceback.rstrip())
        raise typer.Exit(1)


def _video_size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match:
        raise ConfigError(f"--video-size {text!r}: expected WIDTHxHEIGHT, e.g. 640x480")
    width, height = int(match[1]), int(match[2])
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise ConfigError(f"--video-size {text!r}: width and height must be 16..4096 pixels")
    return width, height


def _video_camera(text: str) -> tuple[float, float]:
    try:
        azimuth, elevation = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(
            f"--video-camera {text!r}: expected AZIMUTH,ELEVATION in degrees, e.g. 145,-28"
        ) from None
    if not (math.isfinite(azimuth) and -90 < elevation < 90):
        raise ConfigError(
            f"--video-camera {text!r}: azimuth finite, elevation between -90 and 90 degrees"
        )
    return azimuth, elevation
