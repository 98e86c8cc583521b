"""Where a result came from: versions, machine, git commit, time."""

from __future__ import annotations

import contextlib
import functools
import platform
import subprocess
from datetime import datetime, timezone
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

_PACKAGES = (
    "decentral",
    "numpy",
    "scipy",
    "mujoco",
    "pin",
    "mink",
    "qpsolvers",
    "daqp",
    "casadi",
    "torch",
    "example-robot-data",
)


@functools.cache
def _static() -> dict:
    versions = {}
    for name in _PACKAGES:
        with contextlib.suppress(PackageNotFoundError):
            versions[name] = version(name)
    return {
        "versions": versions,
        "python": platform.python_version(),
        "machine": f"{platform.system()} {platform.machine()} ({platform.processor() or 'cpu'})",
        "git_commit": _git_commit(),
    }


def _git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def provenance(**config) -> dict:
    """Versions, machine and git commit, plus the given configuration (seeds, files...)."""
    data = dict(_static())
    data["created"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    data["config"] = config
    return data
