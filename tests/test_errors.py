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
