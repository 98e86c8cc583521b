"""decentral's exception hierarchy: each message says what was wrong and what is accepted."""

from __future__ import annotations


class DecentralError(Exception):
    """Base class of every error decentral raises on purpose."""


class ModelError(DecentralError):
    """The robot model could not be built or loaded."""


class ConfigError(DecentralError):
    """A user-supplied name, value or file is invalid (CLI exit code 2)."""


class UnknownNameError(ConfigError, KeyError):
    """A controller, condition, scenario, target or observation set is not known."""

    def __init__(self, kind: str, name: str, accepted: list[str] | tuple[str, ...]) -> None:
        self.kind, self.name, self.accepted = kind, name, list(accepted)
        super().__init__(f"unknown {kind} {name!r}; accepted: {', '.join(self.accepted) or '-'}")

    def __str__(self) -> str:  # KeyError would quote the message
        return self.args[0]

    def __reduce__(self):  # picklable: a worker process can send it back
        return type(self), (self.kind, self.name, self.accepted)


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


def interrupted(kept: int, todo: int) -> KeyboardInterrupt:
    """What Ctrl-C during a sweep or a training of many seeds raises: a plain
    :class:`KeyboardInterrupt` (an unhandled one still ends a script as Ctrl-C does, exit
    status 130: Python does that for this exact type only) whose message, and attributes
    ``kept`` and ``todo``, say how many results are on disk and how many are not; the same
    call again runs only those."""
    exc = KeyboardInterrupt(
        f"interrupted: {kept} kept, {todo} to run; rerun the same command to resume"
    )
    exc.kept, exc.todo = kept, todo
    return exc
