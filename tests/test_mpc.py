"""MPC controllers: reach the paper's targets, respect limits, survive solver failures."""

from __future__ import annotations

import numpy as np
import pytest

from decentral.controllers.mpc import (
    ArmMPC,
    BaseMPC,
    CentralizedMPC,
    decentralized_mpc,
)
from decentral.interface import Task, Team
from decentral.observability import Observation, get_observation_set
from decentral.registry import build_team
from decentral.robot import LIMITS, Kinematics, spec
from decentral.runner import run_episode

TARGETS = {"p1": (0.4, -0.6, 0.5), "p2": (0.3, 2.0, 0.7), "p3": (-2.0, -1.0, 0.4)}
DURATION = 10.0  # s; both MPCs settle within about 5 s on p1-p3


@pytest.fixture(scope="module")
def centralized() -> Team:
    return Team([CentralizedMPC()])


@pytest.fixture(scope="module")
def decentralized() -> Team:
    return Team(decentralized_mpc())


def _signals(target=(1.0, 0.5, 0.6), base=(0.0, 0.0, 0.0), arm=spec.ARM_HOME):
    base, arm = np.asarray(base, dtype=float), np.asarray(arm, dtype=float)
    return {
        "base_pose": base,
        "base_vel": np.zeros(2),
        "arm_q": arm,
        "arm_qd": np.zeros(7),
        "ee_pos": Kinematics().ee_position(base, arm),
        "target": np.asarray(target, dtype=float),
    }


def _obs(controller, signals):
    obs_set = get_observation_set(controller.observation_set)
    return {a: Observation(signals, obs_set, a) for a in controller.agents}


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_centralized_reaches_targets(centralized, name):
    result = run_episode(centralized, TARGETS[name], "nominal", duration=DURATION)
    assert result.status == "ok", result.reason
    assert result.metrics["final_distance"] <= 0.01
    assert result.controller_stats["solver_failures_sum"] == 0


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_decentralized_reaches_targets(decentralized, name):
    result = run_episode(decentralized, TARGETS[name], "nominal", duration=DURATION)
    assert result.status == "ok", result.reason
    assert result.metrics["final_distance"] <= 0.01


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_decentralized_reaches_geometric_optimum_with_disabled_arm(decentralized, name):
    result = run_episode(decentralized, TARGETS[name], "disabled_arm", duration=DURATION)
    assert result.status == "ok", result.reason
    assert result.metrics["optimum"] > 0.2  # the arm cannot fix the height
    assert abs(result.metrics["gap_to_optimum"]) <= 0.01


def test_injected_failures_fall_back_and_are_counted():
    controller = CentralizedMPC(fail_at=range(20, 25))
    result = run_episode(Team([controller]), TARGETS["p1"], "nominal", duration=DURATION)
    assert result.status == "ok", result.reason
    assert result.controller_stats["solver_failures_sum"] == 5
    assert result.controller_stats["fallbacks_sum"] == 5
    assert result.metrics["final_distance"] <= 0.01


def test_fallback_replays_the_shifted_plan_then_zero():
    controller = BaseMPC(fail_at={0, 2})
    controller.reset(Task(np.array([2.0, 1.0, 0.6]), 0.05, 5.0))
    first = controller.act(_obs(controller, _signals((2.0, 1.0, 0.6))))["base"]
    assert np.allclose(first, 0.0)  # no plan yet: a zero command
    assert controller.status()["fallbacks"] == 1
    second = controller.act(_obs(controller, _signals((2.0, 1.0, 0.6))))["base"]
    assert controller.status()["fallbacks"] == 0 and np.linalg.norm(second) > 0
    plan_u = controller.predicted()[0]
    third = controller.act(_obs(controller, _signals((2.0, 1.0, 0.6))))["base"]
    assert controller.status()["fallbacks"] == 1
    # the previous plan read one control step (half an MPC step) later, within the limits
    expected = LIMITS.clip_base(0.5 * (plan_u[0] + plan_u[1]), second, 0.05)
    np.testing.assert_allclose(third, expected, atol=1e-12)
    assert controller.failures == 2 and controller.fallbacks == 2


def test_solver_exception_is_a_counted_failure(monkeypatch):
    controller = ArmMPC()

    def broken(*args, **kwargs):
        raise RuntimeError("solver crashed")

    monkeypatch.setattr(controller.ocp, "solve", broken)
    result = run_episode(Team([BaseMPC(), controller]), TARGETS["p1"], duration=1.0)
    assert result.status == "ok", result.reason
    assert result.controller_stats["mpc-arm.solver_failures_sum"] == 20
    assert result.controller_stats["mpc-arm.fallbacks_sum"] == 20
    assert result.controller_stats["mpc-base.solver_failures_sum"] == 0


def test_time_limit_counts_late_solves_as_failures():
    result = run_episode(Team([CentralizedMPC(time_limit=1e-9)]), TARGETS["p1"], duration=0.5)
    assert result.status == "ok", result.reason
    assert result.controller_stats["fallbacks_sum"] == 10


def test_commands_respect_limits(centralized):
    result = run_episode(centralized, TARGETS["p3"], "nominal", duration=3.0)
    base = result.trace.commands["base"]
    base = base[np.all(np.isfinite(base), axis=1)]
    assert np.all(np.abs(base) <= LIMITS.base_velocity + 1e-9)
    steps = np.abs(np.diff(np.vstack([np.zeros(2), base]), axis=0))
    assert np.all(steps <= LIMITS.base_acceleration * 0.05 + 1e-9)


def test_centralized_command_is_within_bounds_on_one_step():
    controller = CentralizedMPC()
    controller.reset(Task(np.array([3.0, 2.0, 0.3]), 0.05, 5.0))
    previous = np.zeros(9)
    for _ in range(5):
        out = controller.act(_obs(controller, _signals((3.0, 2.0, 0.3))))
        u = np.concatenate([out["base"], out["arm"]])
        assert np.all(np.abs(u[:2]) <= LIMITS.base_velocity + 1e-12)
        assert np.all(np.abs(u[:2] - previous[:2]) <= LIMITS.base_acceleration * 0.05 + 1e-12)
        assert np.all(np.abs(u[2:]) <= LIMITS.arm_velocity + 1e-12)
        previous = u


def test_ipopt_option_reaches_p1():
    result = run_episode(Team([CentralizedMPC(solver="ipopt")]), TARGETS["p1"], duration=6.0)
    assert result.status == "ok", result.reason
    assert result.metrics["final_distance"] <= 0.01
    assert result.controller_stats["iterations_sum"] > 0


def test_unknown_solver_is_rejected():
    with pytest.raises(ValueError, match="unknown MPC solver"):
        CentralizedMPC(solver="simplex")


def test_builds_from_import_specs():
    team = build_team("decentral.controllers.mpc:CentralizedMPC")
    assert team.centralized and team.controllers[0].agents == ("base", "arm")
    pair = build_team("decentral.controllers.mpc:decentralized_mpc", horizon=10)
    assert [c.name for c in pair.controllers] == ["mpc-base", "mpc-arm"]
    assert all(c.observation_set == "local" for c in pair.controllers)
    assert pair.controllers[0].horizon == 10
