"""Fault detection and isolation: the health monitor and the fault-aware controllers."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER_TARGETS

from decentral import build_team, run_episode
from decentral.control.interface import Task, Team
from decentral.controllers.fdi import DOFS, FaultAwareIKPI, HealthMonitor
from decentral.controllers.fdi.monitor import DEAD, HEALTHY, LATE, WEAK
from decentral.episode.world import World
from decentral.robot import LIMITS


def _monitored(condition: str, target=PAPER_TARGETS["p2"], steps: int = 60, seed: int = 0):
    """Run ikpi-fdi for ``steps`` control steps; the controller and the first alarm step."""
    world, controller = World(condition), FaultAwareIKPI()
    team = Team([controller])
    now = world.reset(np.asarray(target, dtype=float), seed)
    team.reset(Task(np.asarray(target, dtype=float), world.control_dt, steps * 0.05, seed))
    for _ in range(steps):
        now = world.step(team.act(now.observed))
    return controller


def _verdicts(controller) -> dict[str, int]:
    return dict(zip(DOFS, controller.monitor.state.tolist(), strict=True))


def test_a_dead_arm_is_isolated_to_the_arm_joints():
    controller = _monitored("disabled_arm")
    verdicts = _verdicts(controller)
    assert verdicts["base_v"] == verdicts["base_omega"] == HEALTHY
    moved = [f"arm{i}" for i in (1, 2, 4, 6)]  # the joints the reach asks to move
    assert all(verdicts[name] == DEAD for name in moved), verdicts
    assert controller.monitor.first_alarm_step * 0.05 < 1.5  # detected within 1.5 s


def test_a_dead_base_is_isolated_to_v_and_omega():
    controller = _monitored("disabled_base")
    verdicts = _verdicts(controller)
    assert verdicts["base_v"] == verdicts["base_omega"] == DEAD
    assert all(verdicts[f"arm{i}"] == HEALTHY for i in range(1, 8)), verdicts
    assert controller.monitor.first_alarm_step * 0.05 < 1.0


def test_a_locked_elbow_is_isolated_to_joint_4():
    controller = _monitored("locked_elbow", PAPER_TARGETS["p1"])
    verdicts = _verdicts(controller)
    assert verdicts["arm4"] == DEAD
    assert [name for name, v in verdicts.items() if v != HEALTHY] == ["arm4"]


def test_a_weak_arm_is_weak_with_its_gain():
    controller = _monitored("weak_arm")
    weak = controller.monitor.state[2:] == WEAK
    assert weak.sum() >= 3
    np.testing.assert_allclose(controller.monitor.health[2:][weak], 0.3, atol=0.08)


def test_a_late_arm_is_late_not_weak():
    controller = _monitored("lagging_arm")
    states = controller.monitor.state[2:]
    assert (states == LATE).sum() >= 3 and not np.isin(states, (WEAK, DEAD)).any()
    assert controller.monitor.arm_delay() * 0.05 == pytest.approx(0.25)


@pytest.mark.parametrize("condition", ["nominal", "sensor_noise"])
@pytest.mark.parametrize("label", ["p2", "p3"])
def test_no_false_alarm(condition, label):
    result = run_episode(build_team("ikpi-fdi"), PAPER_TARGETS[label], condition, duration=8.0)
    assert result.controller_stats["fdi_first_alarm_sum"] == 0
    assert result.controller_stats["fdi_alarm_sum"] == 0
    assert result.metrics["final_distance"] <= 0.02


def test_the_episode_sums_report_the_detection_time():
    result = run_episode(build_team("ikpi-fdi"), PAPER_TARGETS["p1"], "disabled_base", duration=3)
    stats = result.controller_stats
    assert stats["fdi_first_alarm_sum"] == 1
    assert 0 < stats["fdi_detected_at_sum"] < 1.0
    before = stats["fdi_detected_at_sum"] / 0.05  # steps before the alarm
    # in alarm from the detection on; the base's forward DOF declared dead then or within
    # 0.25 s (at 1.5 m/s^2 its excitation builds slower than the yaw rate's)
    assert stats["fdi_alarm_sum"] == pytest.approx(60 - before)
    assert before <= stats["fdi_health_base_v_sum"] <= before + 5


@pytest.mark.parametrize(
    ("controller", "condition"),
    [
        ("ikpi-fdi", "perturbed_start"),
        ("ikpi-fdi", "disabled_base"),
        ("mpc-fdi", "perturbed_start"),
        ("mpc-fdi", "disabled_base"),
    ],
)
def test_the_fault_aware_controllers_reach_the_optimum(controller, condition):
    # quick p3/2 (far, perturbed start); with the base dead, a target within the arm's reach
    # (for one out of reach the optimum alone takes seconds to compute; docs/controllers.md)
    target, seed = (-1.991, -0.97, 0.575), 1241756798
    if condition == "disabled_base":
        target = (0.6, -0.4, 0.6)
    result = run_episode(build_team(controller), target, condition, seed, duration=5.0)
    assert result.metrics["gap_to_optimum"] <= 0.01
    assert result.controller_stats["fdi_first_alarm_sum"] == 1


def test_a_weak_dof_is_commanded_within_its_limits():
    result = run_episode(build_team("ikpi-fdi"), PAPER_TARGETS["p2"], "weak_base", duration=10.0)
    base = result.trace.commands["base"]
    base = base[np.isfinite(base).all(axis=1)]
    assert np.all(np.abs(base) <= LIMITS.base_velocity + 1e-12)
    assert result.controller_stats["fdi_first_alarm_sum"] == 1
    assert result.metrics["final_distance"] <= 0.01


def test_the_monitor_on_synthetic_signals():
    """Commands in, velocities out: a joint that follows at 0.3 is weak, one that does not
    move is dead, the others healthy; a base that follows exactly is healthy."""
    from decentral.robot import spec

    monitor = HealthMonitor()
    q = spec.ARM_HOME.copy()
    monitor.update(None, np.zeros(2), q, np.zeros(7))
    follow = np.ones(7)
    follow[0], follow[1] = 0.3, 0.0
    t = 0.0
    for _ in range(40):
        t += 0.05
        command = np.concatenate([[0.5, 0.5], (0.5 * np.sin(t) + 0.6) * np.ones(7)])
        q = q + follow * command[2:] * 0.05
        # the joints sit on their (reconstructed) reference: q* = q + tau * qd
        monitor.update(command, command[:2], q - 0.1 * follow * command[2:], follow * command[2:])
    assert monitor.state.tolist()[:4] == [HEALTHY, HEALTHY, WEAK, DEAD]
    assert monitor.health[2] == pytest.approx(0.3, abs=0.05)
    assert all(s == HEALTHY for s in monitor.state[4:])
