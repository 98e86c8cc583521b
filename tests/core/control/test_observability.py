import numpy as np
import pytest

from decentral import (
    Controller,
    ObservationSet,
    Team,
    UnknownNameError,
    get_observation_set,
    register_observation_set,
    run_episode,
)
from decentral.control.observability import OBSERVATION_SETS, Observation
from decentral.controllers.ikpi import ArmIKPI, BaseIKPI


def test_local_sets_follow_the_paper():
    local = get_observation_set("local")
    assert local.of("base") == ("base_pose", "ee_pos", "target")
    assert local.of("arm") == ("arm_q", "arm_qd", "ee_pos", "target")
    assert local.size("base") == 9 and local.size("arm") == 20
    assert set(get_observation_set("global").of("base")) >= {"base_pose", "arm_q", "target"}


def test_vector_concatenates_in_declared_order():
    signals = {
        "base_pose": np.array([1.0, 2, 3]),
        "ee_pos": np.array([4.0, 5, 6]),
        "target": np.array([7.0, 8, 9]),
    }
    obs = Observation(signals, get_observation_set("local"), "base")
    assert obs.vector().tolist() == list(range(1, 10))
    assert list(obs) == ["base_pose", "ee_pos", "target"]


def test_users_can_add_a_set_without_touching_the_core():
    register_observation_set(
        ObservationSet("blind_base", {"base": ("ee_pos", "target"), "arm": ("arm_q", "target")})
    )
    try:

        class BlindBase(BaseIKPI):
            observation_set = "blind_base"

            def act(self, obs):
                obs["base"]["ee_pos"]
                return {"base": np.zeros(2)}

        result = run_episode(Team([BlindBase(), ArmIKPI()]), [1, 0, 0.8], duration=1.0)
        assert result.status == "ok"
    finally:
        OBSERVATION_SETS.pop("blind_base")


def test_unknown_signals_and_sets_are_named():
    with pytest.raises(UnknownNameError, match="unknown signal 'gps'"):
        ObservationSet("bad", {"base": ("gps",)})
    with pytest.raises(UnknownNameError, match="unknown observation set 'nope'; accepted: global"):
        get_observation_set("nope")


class _Scribbler(Controller):
    """A base controller that tries to talk to the arm through the observation."""

    agents = ("base",)
    observation_set = "global"
    name = "scribbler"

    def __init__(self, swallow: bool, write: bool = True):
        self.swallow, self.write = swallow, write

    def act(self, obs):
        try:
            if self.write:
                obs["base"]["ee_pos"][0] = 99.0
        except ValueError:
            if not self.swallow:
                raise
        return {"base": np.array([0.2, 0.1])}


class _Listener(Controller):
    agents = ("arm",)
    observation_set = "global"
    name = "listener"

    def __init__(self):
        self.seen = []

    def act(self, obs):
        self.seen.append(float(obs["arm"]["ee_pos"][0]))
        return {"arm": np.zeros(7)}


def test_writing_into_an_observation_is_a_clear_controller_error():
    result = run_episode(Team([_Scribbler(swallow=False), _Listener()]), [1, 0, 0.5], duration=1)
    assert result.status == "failed"
    assert "tried to write into an observation" in result.reason and "read-only" in result.reason


def test_one_agent_cannot_change_what_the_other_agent_or_the_metrics_see():
    listener = _Listener()
    team = Team([_Scribbler(swallow=True), listener])
    silent = Team([_Scribbler(swallow=True, write=False), _Listener()])
    quiet = run_episode(silent, [1, 0, 0.5], duration=1)
    result = run_episode(team, [1, 0, 0.5], duration=1)
    assert result.status == "ok" and max(listener.seen) < 2.0  # never the 99 written
    np.testing.assert_array_equal(result.trace.distance, quiet.trace.distance)
    assert result.metrics == quiet.metrics
