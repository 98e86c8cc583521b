import plugins
import pytest

from decentral import (
    AGENT_NAMES,
    ConfigError,
    UnknownNameError,
    available_controllers,
    build_team,
    resolve_controllers,
    run_episode,
)
from decentral.control.specs import declared_agents, drives, variant_of


def test_builtin_controllers_register_through_entry_points():
    names = available_controllers()
    for name in ("ikpi-centralized", "ikpi-decentralized", "ikpi-base", "ikpi-arm"):
        assert name in names
    assert available_controllers()["ikpi-base"] == "decentral.controllers.ikpi:BaseIKPI"


def test_a_controller_entry_point_that_fails_to_load_is_one_line(monkeypatch, request):
    from importlib.metadata import EntryPoint, entry_points

    from decentral import registry
    from decentral.control.specs import CONTROLLERS

    group = registry.CONTROLLER_GROUP
    broken = EntryPoint("broken-controller", "no_such_module_here:Ctrl", group)
    found = [*entry_points(group=group), broken]
    monkeypatch.setattr(registry, "entry_points", lambda group: found)
    CONTROLLERS.rescan()
    request.addfinalizer(CONTROLLERS.rescan)  # the real group again after
    assert available_controllers()["broken-controller"] == "no_such_module_here:Ctrl"
    message = (
        r"^controller 'broken-controller' \(decentral.controllers = no_such_module_here:Ctrl\) "
        r"failed to load: ModuleNotFoundError: No module named 'no_such_module_here'$"
    )
    with pytest.raises(ConfigError, match=message):
        build_team("broken-controller")


def test_custom_controller_from_a_test_file_runs_through_module_class():
    team = build_team("plugins:DriveForward")
    result = run_episode(team, [3.0, 0.0, 1.0], duration=2.0)
    assert result.status == "ok"
    assert result.trace.base_pose[-1, 0] > 0.5  # it drove forward


def test_factories_with_parameters_and_per_agent_mixes():
    team = build_team("plugins:forward_factory", speed=0.2)
    assert team.act is not None and team.centralized
    mixed = build_team("base=ikpi-base,arm=plugins:ArmHold")
    assert [type(c).__name__ for c in mixed.controllers] == ["BaseIKPI", "ArmHold"]
    pair = build_team("base=ikpi-decentralized,arm=ikpi-decentralized")
    assert [type(c).__name__ for c in pair.controllers] == ["BaseIKPI", "ArmIKPI"]


@pytest.mark.parametrize(
    ("spec", "error", "message"),
    [
        ("nope", UnknownNameError, "unknown controller 'nope'; accepted: .*ikpi-centralized"),
        ("no_such_module:X", ConfigError, "cannot import module 'no_such_module'"),
        ("plugins:Missing", ConfigError, "has no 'Missing'"),
        ("wheel=ikpi-base", ConfigError, "bad per-agent spec"),
        ("base=ikpi-arm,arm=ikpi-arm", ConfigError, "does not drive agent 'base'"),
        ("", ConfigError, "empty controller spec"),
    ],
)
def test_bad_controller_specs(spec, error, message):
    with pytest.raises(error, match=message):
        build_team(spec)


def test_star_is_every_controller_that_drives_both_agents_as_each_declares():
    assert resolve_controllers(["*"]) == [
        "ikpi-centralized", "ikpi-decentralized", "ikpi-fdi", "marl-global", "marl-partial",
        "mpc-centralized", "mpc-decentralized", "mpc-fdi", "sarl",
    ]  # fmt: skip
    assert declared_agents("ikpi-base") == ("base",)  # a class: its agents attribute
    assert declared_agents("marl-partial-arm") == ("arm",)  # a factory: @drives
    assert declared_agents("mpc-decentralized") == ("base", "arm")
    assert declared_agents("plugins:forward_factory") == AGENT_NAMES  # declares nothing
    assert declared_agents("no_such_module:X") == AGENT_NAMES  # fails when it runs


def test_teaching_variants_are_named_not_swept():
    assert variant_of("ikpi-centralized-legacy") == "ikpi-centralized"
    assert variant_of("mpc-decentralized-height") == "mpc-decentralized"
    assert variant_of("ikpi-centralized") is None and variant_of("no_such_module:X") is None
    assert resolve_controllers(["*", "ikpi-decentralized-height"])[-1] == (
        "ikpi-decentralized-height"
    )


def test_drives_declares_a_factorys_agents():
    @drives("arm")
    def factory():
        return plugins.ArmHold()

    assert factory.agents == ("arm",) and isinstance(factory(), plugins.ArmHold)
    with pytest.raises(ConfigError, match="drives"):
        drives("wheel")


CREEP = """
import numpy as np
from decentral import Controller


class CreepForward(Controller):
    agents = ("base",)
    observation_set = "local"

    def act(self, obs):
        return {"base": np.array([0.1, 0.0])}
"""


def test_module_class_specs_resolve_from_the_current_directory(tmp_path, monkeypatch):
    # as the console script sees it: neither "" nor the cwd on sys.path
    import sys

    (tmp_path / "creep_module_in_cwd.py").write_text(CREEP)
    monkeypatch.chdir(tmp_path)
    cwd = str(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", ".", cwd)])
    before = list(sys.path)
    team = build_team("base=creep_module_in_cwd:CreepForward,arm=ikpi-arm")
    assert [type(c).__name__ for c in team.controllers] == ["CreepForward", "ArmIKPI"]
    assert sys.path == before  # the cwd was on the path for that import only


@pytest.mark.parametrize(
    "spec",
    [
        "ikpi-centralized",
        " ikpi-decentralized ",
        "plugins:DriveForward",
        "base=ikpi-base,arm=plugins:ArmHold",
        "base=mpc-decentralized,arm=ikpi-decentralized",
    ],
)
def test_check_spec_accepts_what_build_team_builds(spec):
    from decentral.control.specs import check_spec

    assert check_spec(spec) == spec.strip()


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (
            "ikpi-centralised",
            r"unknown controller 'ikpi-centralised'; did you mean 'ikpi-centralized'\? "
            "accepted: ikpi-arm",
        ),
        ("no_such_module:X", "cannot import module 'no_such_module'"),
        ("plugins:Missing", "has no 'Missing'"),
        ("base=ikpi-base", "gives no controller for arm"),
        ("base=ikpi-arm,arm=ikpi-arm", "'ikpi-arm' does not drive agent 'base'"),
        ("base=ikpi-base,arm=ikpi-armm", "unknown controller 'ikpi-armm'"),
        ("wheel=ikpi-base,arm=ikpi-arm", "bad per-agent spec 'wheel=ikpi-base'"),
        ("", "empty controller spec"),
    ],
)
def test_check_spec_refuses_without_building(spec, message, monkeypatch):
    from decentral.control import specs

    def no_building(spec, params):  # pragma: no cover - must not be called
        raise AssertionError("check_spec built a controller")

    monkeypatch.setattr(specs, "_instances", no_building)
    with pytest.raises(ConfigError, match=message):
        specs.check_spec(spec)


@pytest.mark.parametrize(
    ("values", "specs"),
    [
        ("a,b", ["a", "b"]),
        ("a;base=x,arm=y;b", ["a", "base=x,arm=y", "b"]),
        ("a,base=x,arm=y,b", ["a", "base=x,arm=y", "b"]),
        ("base=x,arm=y,base=z,arm=w", ["base=x,arm=y", "base=z,arm=w"]),
        (["a", "base=x, arm=y", "a"], ["a", "base=x,arm=y"]),
        (None, None),
        (" , ;", None),
    ],
)
def test_split_controllers_reads_per_agent_mixes_among_names(values, specs):
    from decentral.control.specs import split_controllers

    assert split_controllers(values) == specs
