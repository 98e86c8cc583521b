"""Many episodes: a local process pool, one atomic JSON file per finished episode, resumable.

``out/episodes/<key>.json`` holds one episode (metrics, distance trace, reason if failed).
Re-running the same sweep skips every key already on disk; an interrupted sweep loses only
the episodes still running. One failing episode is recorded with its reason and never stops
the others.
"""

from __future__ import annotations

import multiprocessing
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from decentral.errors import ConfigError, DecentralError
from decentral.provenance import provenance
from decentral.registry import build_team
from decentral.runner import run_episode
from decentral.scenario import EpisodeSpec
from decentral.storage import prepare_output_dir, read_json, write_json_atomic

Progress = Callable[[dict[str, Any]], None]


def spec_row(spec: EpisodeSpec) -> dict[str, Any]:
    """The identifying fields every row of ``spec`` starts with."""
    return {
        "key": spec.key,
        "controller": spec.controller,
        "condition": spec.condition,
        "target_label": spec.target_label,
        "repetition": spec.repetition,
        "spec": spec.__dict__.copy(),
    }


def failed_row(spec: EpisodeSpec, reason: str) -> dict[str, Any]:
    """A row for an episode that produced no result (it could not start, or its worker died)."""
    return {**spec_row(spec), "status": "failed", "reason": reason, "metrics": None}


def run_spec(spec: EpisodeSpec) -> dict[str, Any]:
    """Run one episode spec; never raises -- failures come back as a failed row."""
    row = spec_row(spec)
    started = time.perf_counter()
    try:
        team = build_team(spec.controller)
        result = run_episode(
            team,
            spec.target,
            spec.condition,
            seed=spec.seed,
            duration=spec.duration,
            control_dt=spec.control_dt,
            success_tol=spec.success_tol,
        )
        row.update(result.to_dict())
        row["controller"] = spec.controller
    except DecentralError as exc:
        row.update(status="failed", reason=str(exc), metrics=None)
    except Exception as exc:  # a plug-in's bug must not stop the sweep
        last = traceback.extract_tb(exc.__traceback__)[-1]
        row.update(
            status="failed",
            reason=f"{type(exc).__name__}: {exc} ({Path(last.filename).name}:{last.lineno})",
            metrics=None,
        )
    row.setdefault("timing", {})["wall_time"] = time.perf_counter() - started
    return row


def episode_path(out: Path, spec: EpisodeSpec) -> Path:
    return out / "episodes" / f"{spec.key}.json"


def load_rows(out: str | Path) -> list[dict[str, Any]]:
    """Every finished episode in a results folder (partial files are never there)."""
    folder = Path(out) / "episodes"
    return [read_json(p) for p in sorted(folder.glob("*.json"))] if folder.is_dir() else []


def run_sweep(
    specs: Sequence[EpisodeSpec],
    out: str | Path | None = None,
    workers: int = 1,
    progress: Progress | None = None,
    config: dict[str, Any] | None = None,
    backend: str = "local",
) -> list[dict[str, Any]]:
    """Run ``specs`` (skipping finished ones in ``out``) and return all their rows.

    ``backend="local"`` uses a process pool of ``workers``; ``"ray"`` runs the same specs as
    Ray tasks (a local Ray is started for the run unless ``RAY_ADDRESS`` is set).
    """
    if backend not in ("local", "ray"):
        raise ConfigError(f"unknown backend {backend!r}; accepted: local, ray")
    folder = prepare_output_dir(out) if out is not None else None
    rows: dict[str, dict[str, Any]] = {}
    todo: list[EpisodeSpec] = []
    for spec in specs:
        path = episode_path(folder, spec) if folder else None
        if path is not None and path.is_file():
            rows[spec.key] = read_json(path)
        else:
            todo.append(spec)
    if folder is not None:
        write_json_atomic(folder / "provenance.json", provenance(**(config or {})))

    def finish(row: dict[str, Any]) -> None:
        rows[row["key"]] = row
        if folder is not None:
            # timing varies run to run; keep it out of the (bit-reproducible) episode file
            timing = {k: v for k, v in row.items() if k == "timing"}
            result = {k: v for k, v in row.items() if k != "timing"}
            write_json_atomic(folder / "timing" / f"{row['key']}.json", timing)
            write_json_atomic(folder / "episodes" / f"{row['key']}.json", result)
        if progress:
            progress(row)

    if progress:
        progress({"skipped": len(specs) - len(todo), "total": len(specs)})
    if backend == "ray":
        from decentral.ray_backend import run_specs_ray

        run_specs_ray(todo, finish, workers=workers)
    elif workers <= 1 or len(todo) <= 1:
        for spec in todo:
            finish(run_spec(spec))
    else:
        context = multiprocessing.get_context("spawn")  # safe with torch / threads
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            pending = {pool.submit(run_spec, s): s for s in todo}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    spec = pending.pop(future)
                    try:
                        finish(future.result())
                    except Exception as exc:  # a worker died (e.g. killed)
                        finish(failed_row(spec, f"worker crashed: {type(exc).__name__}: {exc}"))
    return [rows[s.key] for s in specs]
