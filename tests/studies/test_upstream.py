"""The declared dependency ranges hold for what is installed, the exact CI set lies inside
them, and the benchmark tasks find the package module of the installed version."""

from __future__ import annotations

import re
import sys
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.version import Version

from decentral.studies.observability.tasks import upstream

ROOT = Path(__file__).resolve().parents[2]
CONSTRAINTS = ROOT / "constraints" / "ci.txt"
# packages that renamed or re-versioned an API we call: each needs an upper bound
API_MOVERS = {
    "numpy", "pin", "mujoco", "mink", "qpsolvers", "casadi", "gymnasium", "pettingzoo",
    "typer", "control", "example-robot-data", "mpe2", "ray", "stable-baselines3",
}  # fmt: skip


def _requirements() -> list[Requirement]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        tomllib = pytest.importorskip("tomli")
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    texts = list(project["dependencies"])
    for name, extra in project["optional-dependencies"].items():
        texts += [t for t in extra if not t.startswith("decentral[") and name != "test"]
    return [Requirement(t) for t in texts]


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def test_every_api_mover_has_an_upper_bound():
    for req in _requirements():
        if _canonical(req.name) in API_MOVERS:
            assert any(s.operator in ("<", "<=", "~=", "==") for s in req.specifier), (
                f"{req} has no upper bound; its API moves between releases"
            )


def test_the_installed_versions_lie_in_the_declared_ranges():
    for req in _requirements():
        try:
            installed = metadata.version(req.name)
        except metadata.PackageNotFoundError:
            continue  # an extra that is not installed here
        assert req.specifier.contains(installed, prereleases=True), (
            f"{req.name} {installed} is outside the declared {req.specifier}"
        )


def _pins() -> dict[str, str]:
    pins = {}
    for line in CONSTRAINTS.read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, _, version = line.partition("==")
            assert version, f"{CONSTRAINTS.name}: {line!r} is not NAME==VERSION"
            pins[_canonical(name)] = version.split("+")[0]
    return pins


def test_the_ci_constraints_pin_every_dependency_inside_its_range():
    pins = _pins()
    for req in _requirements():
        name = _canonical(req.name)
        assert name in pins, f"{CONSTRAINTS.name} does not pin {req.name}"
        assert req.specifier.contains(pins[name], prereleases=True), (
            f"{CONSTRAINTS.name} pins {req.name}=={pins[name]}, outside {req.specifier}"
        )


@pytest.mark.parametrize(
    ("candidates", "package", "newest_from"),
    [
        (upstream.SPREAD_MODULES, "mpe2", "1.2"),
        (upstream.PURSUIT_MODULES, "pettingzoo", "1.28"),
    ],
)
def test_the_task_uses_the_installed_versions_module(candidates, package, newest_from):
    pytest.importorskip("mpe2" if package == "mpe2" else "pettingzoo.sisl")
    if package == "pettingzoo":
        pytest.importorskip("pygame")
    _, entry = upstream.find_env_module(candidates)
    newest = Version(metadata.version(package)) >= Version(newest_from)
    assert entry == (candidates[0] if newest else candidates[1])


def test_a_package_past_the_tested_versions_is_a_one_line_error():
    from decentral.errors import ConfigError

    missing = (upstream.EnvModule("mpe2.simple_spread_v99", upstream._NONE),)
    with pytest.raises(ConfigError, match="could be imported") as info:
        upstream.find_env_module(missing)
    assert "\n" not in str(info.value)
