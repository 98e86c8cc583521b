"""A results folder on disk: the one module that reads and writes it.

::

    out/provenance.json          where the results came from (versions, machine, config)
    out/episodes/<key>.json      one finished episode: bit-reproducible from its seed
    out/timing/<key>.json        its wall-clock figures, kept apart (they vary run to run)
    out/episodes.csv|.parquet    optional: one row per episode (``decentral report --csv``)
    out/superseded/episodes|timing/<key>.json   episodes run again under a changed condition

Every file is written atomically, so a finished episode is complete or absent; a sweep
resumes by skipping the keys already in ``episodes/`` (the rule of
:class:`~decentral.experiments.store.ResultStore`). A key holds the fingerprint of the
episode's condition: when a condition is redefined, its episodes get new keys, and the
files of the old definition move to ``superseded/`` (:func:`supersede`), so the folder
counts each episode once.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from decentral.errors import ConfigError
from decentral.experiments.provenance import condition_records, provenance
from decentral.experiments.scenario import EpisodeSpec
from decentral.experiments.storage import prepare_output_dir, read_json, write_json_atomic

EPISODES, TIMING, PROVENANCE = "episodes", "timing", "provenance.json"
SUPERSEDED = "superseded"


def open_results(out: str | Path) -> Path:
    """The results folder ``out``, created if needed and checked writable."""
    return prepare_output_dir(out)


def has_episodes(out: str | Path) -> bool:
    """Whether ``out`` looks like a results folder (it has an ``episodes/`` folder)."""
    return (Path(out) / EPISODES).is_dir()


def episode_path(out: str | Path, spec: EpisodeSpec | str) -> Path:
    """The file of one episode, by spec or by key."""
    key = spec if isinstance(spec, str) else spec.key
    return Path(out) / EPISODES / f"{key}.json"


def load_rows(out: str | Path) -> list[dict[str, Any]]:
    """Every finished episode in a results folder (partial files are never there)."""
    folder = Path(out) / EPISODES
    return [read_json(p) for p in sorted(folder.glob("*.json"))] if folder.is_dir() else []


def finished_keys(out: str | Path) -> set[str]:
    """Keys of the episodes already in ``out``."""
    folder = Path(out) / EPISODES
    return {p.stem for p in folder.glob("*.json")} if folder.is_dir() else set()


def episode_seconds(out: str | Path) -> float | None:
    """The episodes' own wall times summed [s] (``timing/``; None: no timing there)."""
    files = sorted((Path(out) / TIMING).glob("*.json"))
    if not files:
        return None
    return sum(read_json(p).get("timing", {}).get("wall_time", 0.0) for p in files)


def _slot(identity: dict[str, Any]) -> str:
    """An episode's identity but its condition's fingerprint, as JSON text (a file's
    ``"spec"`` and a spec's :meth:`~EpisodeSpec.identity` give the same text)."""
    rest = {k: v for k, v in identity.items() if k != "condition_fingerprint"}
    return json.dumps(rest, sort_keys=True)


def supersede(out: str | Path, specs: Sequence[EpisodeSpec]) -> int:
    """Move the episodes in ``out`` that ``specs`` replace to ``superseded/``: the same
    episode under another definition of its condition (or from before keys held one).
    Returns how many; the others are left alone."""
    folder = Path(out)
    on_disk = finished_keys(folder)
    # only files whose key starts as a spec's to run (controller__condition__...) are read
    slots: dict[str, set[str]] = {}
    for spec in specs:
        if spec.key not in on_disk:
            slots.setdefault(spec.key.rpartition("__")[0], set()).add(_slot(spec.identity()))
    moved = 0
    for key in sorted(on_disk - {s.key for s in specs}):
        wanted = slots.get(key.rpartition("__")[0])
        if not wanted:
            continue
        if _slot(read_json(episode_path(folder, key)).get("spec") or {}) not in wanted:
            continue
        for part in (TIMING, EPISODES):  # the episode file last, as write_episode
            source = folder / part / f"{key}.json"
            if source.is_file():
                (folder / SUPERSEDED / part).mkdir(parents=True, exist_ok=True)
                source.replace(folder / SUPERSEDED / part / source.name)
        moved += 1
    return moved


def write_episode(out: str | Path, row: dict[str, Any]) -> None:
    """Write one row: its ``timing`` to ``timing/<key>.json``, the rest (bit-reproducible)
    to ``episodes/<key>.json`` -- last, so an episode file implies its timing file."""
    folder = Path(out)
    timing = {k: v for k, v in row.items() if k == "timing"}
    result = {k: v for k, v in row.items() if k != "timing"}
    write_json_atomic(folder / TIMING / f"{row['key']}.json", timing)
    write_json_atomic(episode_path(folder, row["key"]), result)


def write_provenance(
    out: str | Path, config: dict[str, Any] | None = None, specs: Sequence[EpisodeSpec] = ()
) -> None:
    """``provenance.json``: versions, machine, git commit, time and ``config``, where each
    controller's code came from (``"plugins"``) and each condition's definition
    (``"conditions"``: those ``specs`` run, else those ``config`` names); both kept from
    earlier runs into the same folder for the names this run does not give."""
    data = provenance(**(config or {}))
    defined = {s.condition: s.condition_def for s in specs if s.condition_def is not None}
    if defined:
        data["conditions"] = condition_records(list(defined.values()))
    earlier = load_provenance(out)
    for part in ("plugins", "conditions"):
        if earlier.get(part):
            data[part] = {**earlier[part], **data.get(part, {})}
    write_json_atomic(Path(out) / PROVENANCE, data)


#: the identifying fields of a row that become columns of :func:`load_frame`
_ROW_COLUMNS = ("key", "controller", "condition", "target_label", "repetition", "seed")


def episode_records(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One flat record per row: identity, status, reason, every metric and controller
    statistic as its own column (the distance trace and the traceback left out)."""
    records = []
    for row in rows:
        spec = row.get("spec") or {}
        record: dict[str, Any] = {name: row.get(name, spec.get(name)) for name in _ROW_COLUMNS}
        target = row.get("target") or spec.get("target") or [None] * 3
        record.update(target_x=target[0], target_y=target[1], target_z=target[2])
        for name in ("duration", "control_dt", "success_tol"):
            record[name] = spec.get(name)
        record["status"] = row.get("status")
        record["reason"] = row.get("reason") or ""
        record.update(row.get("metrics") or {})
        record.update(row.get("controller_stats") or {})
        records.append(record)
    return records


def load_frame(out: str | Path) -> Any:
    """The episodes of a results folder as a :class:`pandas.DataFrame`, one row each
    (columns: see :func:`episode_records`)."""
    import pandas as pd

    frame = pd.DataFrame.from_records(episode_records(load_rows(out)))
    if frame.empty:
        frame = pd.DataFrame(columns=[*_ROW_COLUMNS, "status", "reason"])
    return frame


def export_table(out: str | Path, kind: str) -> Path:
    """Write ``out/episodes.csv`` (``kind="csv"``) or ``out/episodes.parquet``
    (``"parquet"``, needs pyarrow: ``pip install 'decentral[parquet]'``); return its path."""
    import importlib.util

    if kind not in ("csv", "parquet"):
        raise ConfigError(f"unknown export format {kind!r}; accepted: csv, parquet")
    if kind == "parquet" and importlib.util.find_spec("pyarrow") is None:
        raise ConfigError(
            "writing parquet needs pyarrow: pip install 'decentral[parquet]' (or use --csv)"
        )
    frame = load_frame(out)
    path = Path(out) / f"episodes.{kind}"
    tmp = path.with_name(f".{path.name}.tmp")
    if kind == "csv":
        frame.to_csv(tmp, index=False)
    else:
        frame.to_parquet(tmp, index=False)
    tmp.replace(path)
    return path


def load_provenance(out: str | Path) -> dict[str, Any]:
    """The folder's provenance, or ``{}`` if it has none (or an unreadable one)."""
    path = Path(out) / PROVENANCE
    try:
        return json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, ValueError):
        return {}


def check_results(out: str | Path) -> Path:
    """``out`` as a :class:`Path` if it is a results folder (it holds an ``episodes/``
    folder), else a one-line :class:`ConfigError` saying what it is not.

    Args:
        out: the folder a sweep wrote (``decentral sweep --out``, ``dc.sweep(out=...)``).

    Returns:
        ``Path(out)``.
    """
    path = Path(out)
    if not path.exists():
        raise ConfigError(f"results folder {str(path)!r} does not exist")
    if not has_episodes(path):
        raise ConfigError(f"{str(path)!r} holds no episodes/ folder; is it a results folder?")
    return path


__all__ = [
    "check_results",
    "episode_path",
    "episode_records",
    "export_table",
    "finished_keys",
    "has_episodes",
    "load_frame",
    "load_provenance",
    "load_rows",
    "open_results",
    "supersede",
    "write_episode",
    "write_provenance",
]
