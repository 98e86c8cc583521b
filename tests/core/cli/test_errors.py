"""The exception hierarchy: one-line messages that survive a trip to a worker process."""

import pickle

import pytest

from decentral.errors import ConfigError, UnknownNameError


def test_unknown_name_error_pickles_with_its_message_and_fields():
    error = UnknownNameError("observation set", "nope", ["global", "local"])
    back = pickle.loads(pickle.dumps(error))
    assert isinstance(back, ConfigError) and isinstance(back, KeyError)
    assert str(back) == "unknown observation set 'nope'; accepted: global, local"
    assert (back.kind, back.name, back.accepted) == ("observation set", "nope", ["global", "local"])


def test_unknown_name_error_is_one_line_without_quotes():
    with pytest.raises(KeyError) as info:
        raise UnknownNameError("task", "x", [])
    assert str(info.value) == "unknown task 'x'; accepted: -"


@pytest.mark.parametrize(
    ("name", "accepted", "hint"),
    [
        (
            "ikpi-centralised",
            ["ikpi-arm", "ikpi-centralized", "mpc-centralized"],
            "'ikpi-centralized'",
        ),
        ("sral", ["sarl", "marl-global", "marl-partial"], "'sarl'"),
        (
            "marl",
            ["sarl", "marl-partial", "marl-global", "ikpi-arm"],
            "'marl-global', 'marl-partial' or 'sarl'",
        ),
        ("Nominal", ["nominal", "disabled_arm"], "'nominal'"),
    ],
)
def test_unknown_name_error_suggests_the_closest_names_first(name, accepted, hint):
    message = str(UnknownNameError("controller", name, accepted))
    assert message == (
        f"unknown controller {name!r}; did you mean {hint}? accepted: {', '.join(accepted)}"
    )


def test_unknown_name_error_suggests_no_placeholder_and_nothing_far():
    far = UnknownNameError("target", "nope", ["p1", "p2", "x,y,z", "package.module:Class"])
    assert str(far) == "unknown target 'nope'; accepted: p1, p2, x,y,z, package.module:Class"
    assert "did you mean" not in str(
        UnknownNameError("controller", "pkg.mod:Clas", ["pkg.mod:Class"])
    )
    back = pickle.loads(pickle.dumps(UnknownNameError("condition", "nominl", ["nominal", "push"])))
    assert str(back) == (
        "unknown condition 'nominl'; did you mean 'nominal'? accepted: nominal, push"
    )
    # suggesting every accepted name adds nothing to the list that follows
    every = UnknownNameError("shipped seed", "sarl@9", ["sarl@1", "sarl@2", "sarl@3"])
    assert str(every) == "unknown shipped seed 'sarl@9'; accepted: sarl@1, sarl@2, sarl@3"


def test_cli_unknown_controller_is_one_line_with_a_suggestion(monkeypatch, capsys):
    import sys

    from decentral.cli import main

    monkeypatch.setattr(sys, "argv", ["decentral", "run", "--controller", "ikpi-centralised"])
    with pytest.raises(SystemExit) as info:
        main()
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1
    assert "did you mean 'ikpi-centralized'? accepted: ikpi-arm" in err
