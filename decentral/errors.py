"""decentral's exception hierarchy: each message says what was wrong and what is accepted."""

from __future__ import annotations

import difflib


class DecentralError(Exception):
    """Base class of every error decentral raises on purpose."""


class ModelError(DecentralError):
    """The robot model could not be built or loaded."""


class ConfigError(DecentralError):
    """A user-supplied name, value or file is invalid (CLI exit code 2)."""


class UnknownNameError(ConfigError, KeyError):
    """A controller, condition, scenario, target or observation set is not known.

    Its message suggests the closest accepted names (:func:`suggestions`) and lists them all.

    Args:
        kind: what was looked up (``"controller"``, ``"condition"``, ...).
        name: the name given.
        accepted: every name that would have been accepted.
    """

    def __init__(self, kind: str, name: str, accepted: list[str] | tuple[str, ...]) -> None:
        self.kind, self.name, self.accepted = kind, name, list(accepted)
        close = suggestions(name, self.accepted)
        hint = f"did you mean {_either(close)}? " if close else ""
        super().__init__(
            f"unknown {kind} {name!r}; {hint}accepted: {', '.join(self.accepted) or '-'}"
        )

    def __str__(self) -> str:  # KeyError would quote the message
        return self.args[0]

    def __reduce__(self):  # picklable: a worker process can send it back
        return type(self), (self.kind, self.name, self.accepted)


def suggestions(name: str, accepted: list[str], most: int = 3) -> list[str]:
    """The accepted names closest to ``name``, best first: the shortest it begins (``marl``
    -> ``marl-global``), then the :mod:`difflib` matches as close as the closest one (within
    0.05 of its similarity ratio); none when that is every name. Placeholders
    (``package.module:Class``, ``x,y,z``) are never suggested; case is ignored.

    Args:
        name: the name given.
        accepted: the accepted names.
        most: at most this many suggestions.

    Returns:
        The suggestions, best first (possibly none).
    """
    names = [a for a in accepted if a and not any(c in a for c in ":/, ")]
    lowered = {a.lower(): a for a in names}
    key = name.strip().lower()
    found = sorted((a for a in names if len(key) >= 3 and a.lower().startswith(key)), key=len)
    close = difflib.get_close_matches(key, list(lowered), n=most)
    ratio = {m: difflib.SequenceMatcher(None, key, m).ratio() for m in close}
    found += [lowered[m] for m in close if ratio[m] >= ratio[close[0]] - 0.05]
    found = list(dict.fromkeys(found))[:most]
    return [] if set(found) == set(names) else found  # all of them: the list says as much


def _either(names: list[str]) -> str:
    quoted = [repr(n) for n in names]
    return quoted[0] if len(quoted) == 1 else f"{', '.join(quoted[:-1])} or {quoted[-1]}"


class ScenarioError(ConfigError):
    """A scenario file is malformed; the message names the file and the field."""


class ObservationError(DecentralError):
    """A controller asked for a signal outside its declared observation set."""


class ControllerError(DecentralError):
    """A controller misbehaved: wrong output shape, non-finite output, or it raised."""


class SimulationError(DecentralError):
    """The simulation became unstable (non-finite state or MuJoCo warnings)."""


class CheckpointError(ConfigError):
    """A policy checkpoint is corrupt or does not match the environment."""


class UnknownOptimumWarning(UserWarning):
    """A condition's faults declare no effect on reach: its geometric optimum is unknown."""


def interrupted(kept: int, todo: int) -> KeyboardInterrupt:
    """What Ctrl-C during a sweep or a training of many seeds raises: a plain
    :class:`KeyboardInterrupt` (an unhandled one still ends a script as Ctrl-C does, exit
    status 130: Python does that for this exact type only) whose message, and attributes
    ``kept`` and ``todo``, say how many results are on disk and how many are not; the same
    call again runs only those.

    Args:
        kept: results finished and on disk.
        todo: results still to run.

    Returns:
        The exception, for the caller to raise.
    """
    exc = KeyboardInterrupt(
        f"interrupted: {kept} kept, {todo} to run; rerun the same command to resume"
    )
    exc.kept, exc.todo = kept, todo
    return exc
