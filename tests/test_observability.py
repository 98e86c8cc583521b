import numpy as np
import pytest

from decentral import (
    ObservationSet,
    Team,
    UnknownNameError,
    get_observation_set,
    register_observation_set,
    run_episode,
)
from decentral.controllers.ikpi import ArmIKPI, BaseIKPI
from decentral.observability import OBSERVATION_SETS, Observation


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
