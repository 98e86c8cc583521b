"""Controllers defined outside the package, loaded by tests as ``plugins:Class``."""

from __future__ import annotations

import numpy as np

from decentral import Controller


class DriveForward(Controller):
    """Drives the base straight ahead; the arm holds still."""

    name = "drive-forward"

    def act(self, obs):
        return {"base": np.array([0.5, 0.0]), "arm": np.zeros(7)}


class WrongShape(Controller):
    def act(self, obs):
        return {"base": np.zeros(3), "arm": np.zeros(7)}


class ReturnsNaN(Controller):
    def act(self, obs):
        return {"base": np.array([np.nan, 0.0]), "arm": np.zeros(7)}


class Raises(Controller):
    def act(self, obs):
        raise RuntimeError("boom")


class Peeks(Controller):
    """An arm controller on the local set that tries to read the base pose."""

    agents = ("arm",)
    observation_set = "local"

    def act(self, obs):
        obs["arm"]["base_pose"]
        return {"arm": np.zeros(7)}


class ArmHold(Controller):
    agents = ("arm",)
    observation_set = "local"
    name = "arm-hold"

    def act(self, obs):
        return {"arm": np.zeros(7)}


def forward_factory(speed: float = 0.3):
    """A factory entry: returns a controller instance."""
    controller = DriveForward()
    controller.act = lambda obs: {"base": np.array([speed, 0.0]), "arm": np.zeros(7)}
    return controller


def tiny_bench(repeats: int = 2) -> dict:
    """A benchmark plug-in (entry-point group decentral.benchmarks) for the CLI tests."""
    return {"repeats": repeats, "ratio": 1.0}


def text_bench(name: str = "you") -> str:
    """A benchmark plug-in whose figures are a line of text."""
    return f"hello {name}: ratio 1.0"


def printing_bench() -> None:
    """A benchmark plug-in that prints its figures itself."""
    print("printed: ratio 1.0")


def register_hello(app) -> None:
    """A CLI plug-in (entry-point group decentral.cli): adds ``decentral hello``."""

    @app.command()
    def hello(name: str = "world") -> None:
        """Say hello."""
        print(f"hello {name}")


# a condition built from the library's faults (entry-point group decentral.conditions)
from decentral.faults.conditions import Condition, ScaleCommands  # noqa: E402

speed_cap = Condition("speed_cap", (ScaleCommands("base", 0.5),), "base at half speed")
not_a_condition = 3
