"""``import decentral``, experiments/, analysis/ and ``decentral report`` need no physics.

Checked in fresh interpreters, with example-robot-data's Panda hidden (its lookup pointed at
a folder that does not exist): importing ``decentral`` and every module of
``decentral/experiments/`` and ``decentral/analysis/`` loads neither MuJoCo nor Pinocchio nor
the simulators, and reads no URDF; the robot's limits, asked for then, fail with one line
naming what to install. ``decentral report`` on a results folder runs with MuJoCo and
Pinocchio unimportable. ``tests/core/test_architecture.py`` holds the same rule on the source.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
HEAVY = (
    "mujoco",
    "pinocchio",
    "decentral.simulators",
    "decentral.robot.mujoco_model",
    "decentral.robot.pinocchio_model",
    "decentral.robot.wheeled_model",
    "decentral.robot.description",
    "decentral.robot.chain",
)


def _light_modules() -> list[str]:
    names = []
    for room in ("experiments", "analysis"):
        for path in sorted((REPO / "decentral" / room).rglob("*.py")):
            parts = ("decentral", *path.relative_to(REPO / "decentral").with_suffix("").parts)
            names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


MODULES = ["decentral", *_light_modules()]

# no example-robot-data: the Panda lookup searches a folder that is nowhere
_HIDE_PANDA = """
from pathlib import Path
import decentral.robot.panda as panda
panda._RELATIVE = Path("share/no-such-example-robot-data")
"""

_IMPORT_EACH = (
    _HIDE_PANDA
    + """
import importlib, json, sys
heavy = {heavy!r}
found = {{}}
for name in {modules!r}:
    before = set(sys.modules)
    importlib.import_module(name)
    found[name] = sorted(m for m in set(sys.modules) - before
                         if any(m == h or m.startswith(h + ".") for h in heavy))
found["urdf read"] = panda.panda_description_dir.cache_info().misses > 0
try:
    import decentral.robot
    decentral.robot.LIMITS
except Exception as exc:
    found["limits"] = [type(exc).__name__, str(exc)]
print(json.dumps(found))
"""
)


@pytest.fixture(scope="module")
def imported() -> dict:
    """What importing each light module in turn, in one fresh interpreter, brought in."""
    script = _IMPORT_EACH.format(heavy=HEAVY, modules=MODULES)
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name", MODULES)
def test_importing_loads_no_physics(imported, name):
    # modules import in turn: the first that brings in MuJoCo is the one that fails
    assert imported[name] == [], f"importing {name} loaded {imported[name]}"


def test_importing_reads_no_urdf_and_the_limits_name_what_is_missing(imported):
    assert imported["urdf read"] is False
    kind, message = imported["limits"]
    assert kind == "ModelError"
    assert "\n" not in message and "pip install example-robot-data" in message


_BLOCK_PHYSICS = """
import sys

class _NoPhysics:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in ("mujoco", "pinocchio"):
            raise ImportError(f"{name} is blocked: decentral report must not need it")
        return None

sys.meta_path.insert(0, _NoPhysics())
"""

_REPORT = (
    _BLOCK_PHYSICS
    + _HIDE_PANDA
    + """
sys.argv = ["decentral", "report", sys.argv[1]]
from decentral.cli import main
try:
    main()
except SystemExit as exc:
    assert not exc.code, exc.code
print("heavy:", sorted(m for m in sys.modules if m.partition(".")[0] in ("mujoco", "pinocchio")))
"""
)

SCENARIO = """
name = "light"
controllers = ["plugins:DriveForward"]
conditions = ["nominal", "disabled_arm"]
targets = ["p1"]
repetitions = 2
duration = 1.0
"""


def test_report_runs_without_mujoco_or_pinocchio(tmp_path):
    from decentral.experiments.scenario import parse_scenario
    from decentral.experiments.sweep import run_sweep

    out = tmp_path / "results"
    run_sweep(parse_scenario(SCENARIO).episodes(), out=out, config={"scenario": "light"})
    done = subprocess.run(
        [sys.executable, "-c", _REPORT, str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip().splitlines()[-1] == "heavy: []"
    report = (out / "report.md").read_text()
    assert "| nominal | plugins:DriveForward | 2 |" in report


def test_public_names_resolve_on_first_use():
    import decentral
    import decentral.robot
    import decentral.robot.limits
    import decentral.robot.pinocchio_model  # the import system sets it on the package...

    assert callable(decentral.robot.pinocchio_model)  # ...which keeps the function
    assert decentral.robot.LIMITS is decentral.robot.limits.LIMITS
    for package in (decentral, decentral.robot):
        assert set(package.__all__) <= set(dir(package))
        for name in package.__all__:
            assert getattr(package, name) is not None
    assert decentral.World.__module__ == "decentral.episode.world"
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        decentral.nope  # noqa: B018
