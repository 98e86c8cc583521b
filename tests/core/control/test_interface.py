import numpy as np
import pytest
from plugins import ArmHold, DriveForward, Peeks, Raises, ReturnsNaN, WrongShape

from decentral import ConfigError, ControllerError, ObservationError, Team, run_episode
from decentral.controllers.ikpi import BaseIKPI


def _signals():
    return {
        "base_pose": np.zeros(3),
        "base_vel": np.zeros(2),
        "arm_q": np.zeros(7),
        "arm_qd": np.zeros(7),
        "ee_pos": np.ones(3),
        "target": np.ones(3),
        "base_start": np.zeros(3),
    }


def test_centralized_team_drives_both_agents():
    team = Team([DriveForward()])
    assert team.centralized and team.owner == {"base": "drive-forward", "arm": "drive-forward"}
    commands = team.act(_signals())
    assert commands["base"].shape == (2,) and commands["arm"].shape == (7,)


def test_mixed_families_compose_into_one_team():
    team = Team([BaseIKPI(), ArmHold()])
    assert not team.centralized
    result = run_episode(team, [1.5, 0.5, 1.0], duration=2.0)
    assert result.status == "ok"


@pytest.mark.parametrize(
    ("controllers", "message"),
    [
        ([ArmHold()], "no controller drives base"),
        ([DriveForward(), ArmHold()], "driven by both"),
        ([object()], "is not a controller"),
    ],
)
def test_bad_teams_are_refused(controllers, message):
    with pytest.raises(ConfigError, match=message):
        Team(controllers)


@pytest.mark.parametrize(
    ("controller", "message"),
    [
        (WrongShape(), r"shape \(3,\) for agent 'base'; expected \(2,\)"),
        (ReturnsNaN(), "non-finite command"),
        (Raises(), "raised RuntimeError: boom"),
    ],
)
def test_misbehaving_controllers_raise_controller_error(controller, message):
    with pytest.raises(ControllerError, match=message):
        Team([controller]).act(_signals())


def test_local_observation_refuses_to_peek():
    team = Team([BaseIKPI(), Peeks()])
    with pytest.raises(ObservationError, match="cannot see 'base_pose'"):
        team.act(_signals())


def test_a_failing_controller_ends_the_episode_as_failed_keeping_the_trace():
    class FailsLater(DriveForward):
        calls = 0

        def act(self, obs):
            self.calls += 1
            if self.calls > 10:
                raise ValueError("late failure")
            return super().act(obs)

    result = run_episode(Team([FailsLater()]), [1, 0, 0.5], duration=5.0)
    assert result.status == "failed" and "late failure" in result.reason
    assert result.reason.endswith("(at step 10, t = 0.50 s)")
    assert "ValueError: late failure" in result.traceback and "in act" in result.traceback
    assert "traceback" in result.to_dict() and "traceback" not in _ok_result().to_dict()
    assert result.trace.length == 11  # the ten good steps and the start are kept
    assert result.metrics["success"] is False


def _ok_result():
    return run_episode(Team([DriveForward()]), [1, 0, 0.5], duration=0.1)


class BaseOnlyWithArm(BaseIKPI):
    name = "base-with-arm"

    def act(self, obs):
        return {**super().act(obs), "arm": np.ones(7)}


def test_commands_for_agents_a_controller_does_not_drive_warn_once_per_controller():
    team = Team([BaseOnlyWithArm(), ArmHold()])
    with pytest.warns(UserWarning, match=r"base-with-arm drives base but also returned") as seen:
        result = run_episode(team, [1.5, 0.5, 1.0], duration=0.5)
    assert result.status == "ok" and len(seen) == 1
    assert "commands for arm; they are ignored" in str(seen[0].message)
    assert np.nanmax(np.abs(result.trace.commands["arm"])) == 0  # arm-hold's zeros, not ones
