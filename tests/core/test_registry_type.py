"""The one registry type: register, get with a did-you-mean, names, and a lazily read
entry-point group whose failures are one line naming the entry point."""

import pickle
import re
import warnings
from importlib.metadata import EntryPoint

import pytest

from decentral import registry
from decentral.errors import ConfigError, UnknownNameError
from decentral.registry import Registry

GROUPS = [name for name in registry.__all__ if name.endswith("_GROUP")]


@pytest.fixture
def group(monkeypatch):
    """Install fake entry points for the group ``test.group``."""
    found: list[EntryPoint] = []
    scans: list[str] = []

    def fake(group: str) -> list[EntryPoint]:
        scans.append(group)
        return list(found) if group == "test.group" else []

    monkeypatch.setattr(registry, "entry_points", fake)

    def install(*points: tuple[str, str]) -> list[str]:
        found.extend(EntryPoint(name, value, "test.group") for name, value in points)
        return scans

    return install


def test_register_get_names_contains():
    fruit: Registry[int] = Registry("fruit")
    assert fruit.register("apple", 1) == 1 and fruit.register("pear", 2) == 2
    assert fruit.get("apple") == 1 and fruit.names() == ["apple", "pear"]
    assert "pear" in fruit and "plum" not in fruit and 3 not in fruit
    assert list(fruit) == ["apple", "pear"] and len(fruit) == 2
    assert fruit.registered == {"apple": 1, "pear": 2}


def test_a_duplicate_is_one_line_unless_replaced():
    fruit: Registry[object] = Registry("fruit")
    one = object()
    fruit.register("apple", one)
    fruit.register("apple", one)  # the same object again: nothing to refuse
    with pytest.raises(ConfigError, match="fruit 'apple' is registered already") as caught:
        fruit.register("apple", object())
    assert "\n" not in str(caught.value)
    other = fruit.register("apple", object(), replace=True)
    assert fruit.get("apple") is other
    with pytest.raises(ConfigError, match="a fruit name is a non-empty string"):
        fruit.register(" ", 1)


def test_an_unknown_name_lists_the_names_with_a_suggestion():
    fruit = Registry("fruit", forms=("package.module:NAME",))
    for name in ("apple", "apricot", "pear"):
        fruit.register(name, name)
    with pytest.raises(UnknownNameError) as caught:
        fruit.get("aple")
    assert str(caught.value) == (
        "unknown fruit 'aple'; did you mean 'apple'? accepted: apple, apricot, pear, "
        "package.module:NAME"
    )
    assert isinstance(caught.value, KeyError) and caught.value.accepted[-1].startswith("package")
    assert pickle.loads(pickle.dumps(caught.value)).args == caught.value.args
    with pytest.raises(UnknownNameError, match="unknown fruit 'None'"):
        fruit.get(None)


def test_the_group_is_read_on_the_first_lookup_and_loaded_on_first_use(group):
    scans = group(("json-dumps", "json:dumps"), ("abs", "builtins:abs"))
    funcs = Registry("function", "test.group")
    funcs.register("len", len)
    assert not funcs.scanned and scans == []  # building a registry scans nothing
    assert funcs.names() == ["len", "abs", "json-dumps"]  # code first, then the group sorted
    assert funcs.scanned and scans == ["test.group"]
    assert funcs.get("abs") is abs and funcs.get("len") is len
    assert funcs.entry_point("abs").value == "builtins:abs" and funcs.entry_point("len") is None
    assert funcs.where("abs") == "function 'abs' (test.group = builtins:abs)"
    funcs.names()
    assert scans == ["test.group"]  # scanned once
    funcs.rescan()
    assert not funcs.scanned and "abs" in funcs and scans == ["test.group"] * 2


def test_a_failed_entry_point_is_one_line_naming_it(group):
    group(("gone", "no_such_module_anywhere:thing"), ("missing", "json:no_such_attr"))
    funcs = Registry("function", "test.group")
    with pytest.raises(ConfigError) as caught:
        funcs.get("gone")
    message = str(caught.value)
    assert message.startswith(
        "function 'gone' (test.group = no_such_module_anywhere:thing) failed to load: "
        "ModuleNotFoundError"
    )
    assert "\n" not in message and not isinstance(caught.value, UnknownNameError)
    with pytest.raises(ConfigError, match=r"'missing' \(test.group = json:no_such_attr\)"):
        funcs.get("missing")


def test_an_entry_point_reusing_a_registered_name_is_left_out_with_a_warning(group):
    group(("len", "builtins:abs"))
    funcs = Registry("function", "test.group")
    funcs.register("len", len)
    with pytest.warns(UserWarning, match="function entry point 'len' .* is left out"):
        assert funcs.names() == ["len"]
    assert funcs.get("len") is len


def test_without_a_group_nothing_is_scanned(group):
    scans = group(("abs", "builtins:abs"))
    plain = Registry("thing")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert plain.names() == [] and "abs" not in plain
    assert scans == []


def test_each_group_is_named_once_and_only_in_the_registry_module():
    from pathlib import Path

    values = [getattr(registry, name) for name in GROUPS]
    assert len(values) == len(set(values)) == 7
    root = Path(registry.__file__).resolve().parents[1]
    for folder in ("decentral", "controllers", "learned", "studies"):
        for path in (root / folder).rglob("*.py"):
            if path.name == "registry.py" and path.parent.name == "decentral":
                continue
            text = path.read_text()
            if path.name == "fingerprint.py":  # module names, two of them spelled like groups
                text = re.sub(r'(?m)^ *"[\w.]+": "[\w.]+",$', "", text)
            for value in values:
                assert f'"{value}"' not in text, f"{path} spells the group {value!r} again"


def test_the_registries_use_the_type():
    from decentral.control.observability import OBSERVATION_SET_REGISTRY, OBSERVATION_SETS
    from decentral.control.specs import CONTROLLERS
    from decentral.experiments.backends import BACKENDS
    from decentral.experiments.shipped import SHIPPED_PLUGINS
    from decentral.faults.conditions import CONDITION_REGISTRY, CONDITIONS
    from decentral.simulators import SIMULATORS

    for each in (CONTROLLERS, SIMULATORS, CONDITION_REGISTRY, OBSERVATION_SET_REGISTRY,
                 BACKENDS, SHIPPED_PLUGINS):  # fmt: skip
        assert isinstance(each, Registry)
    assert CONDITIONS is CONDITION_REGISTRY.registered
    assert OBSERVATION_SETS is OBSERVATION_SET_REGISTRY.registered
    assert BACKENDS.names() == ["local", "ray"]
    assert SIMULATORS.names()[:2] == ["kinematic", "wheeled"]
    with pytest.raises(UnknownNameError, match="unknown backend 'dask'; accepted: local, ray"):
        BACKENDS.get("dask")
