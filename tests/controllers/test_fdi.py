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


def _monitored(condition: str, target=PAPER_TARGETS["p2"], steps: int = 80, seed: int = 0):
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
    # a dead verdict waits for the longest tolerated delay (1.25 s), then persistence
    assert controller.monitor.first_alarm_step * 0.05 < 2.5


def test_a_dead_base_is_isolated_to_v_and_omega():
    controller = _monitored("disabled_base")
    verdicts = _verdicts(controller)
    assert verdicts["base_v"] == verdicts["base_omega"] == DEAD
    assert all(verdicts[f"arm{i}"] == HEALTHY for i in range(1, 8)), verdicts
    assert controller.monitor.first_alarm_step * 0.05 < 2.0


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
    # the nominal model leaves the servos' own lag out: the fit adds a step or so to 0.25 s
    assert controller.monitor.arm_delay() * 0.05 == pytest.approx(0.25, abs=0.11)


@pytest.mark.parametrize("condition", ["nominal", "sensor_noise"])
@pytest.mark.parametrize("label", ["p2", "p3"])
def test_no_false_alarm(condition, label):
    result = run_episode(build_team("ikpi-fdi"), PAPER_TARGETS[label], condition, duration=8.0)
    assert result.controller_stats["fdi_first_alarm_sum"] == 0
    assert result.controller_stats["fdi_alarm_sum"] == 0
    assert result.metrics["final_distance"] <= 0.02


def test_the_episode_sums_report_the_detection_time():
    result = run_episode(build_team("ikpi-fdi"), PAPER_TARGETS["p1"], "disabled_base", duration=4)
    stats = result.controller_stats
    assert stats["fdi_first_alarm_sum"] == 1
    assert 0 < stats["fdi_detected_at_sum"] < 2.0
    before = stats["fdi_detected_at_sum"] / 0.05  # steps before the alarm
    # in alarm from the detection on (the base stays dead: its probe does not move it);
    # the base's forward DOF declared dead then or within 0.25 s
    assert stats["fdi_alarm_sum"] == pytest.approx(80 - before)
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
    # 6 s: a dead verdict waits for the longest tolerated delay (1.25 s) first
    result = run_episode(build_team(controller), target, condition, seed, duration=6.0)
    assert result.metrics["gap_to_optimum"] <= 0.01
    assert result.controller_stats["fdi_first_alarm_sum"] == 1


def test_a_weak_dof_is_commanded_within_its_limits():
    result = run_episode(build_team("ikpi-fdi"), PAPER_TARGETS["p2"], "weak_base", duration=10.0)
    base = result.trace.commands["base"]
    base = base[np.isfinite(base).all(axis=1)]
    assert np.all(np.abs(base) <= LIMITS.base_velocity + 1e-12)
    assert result.controller_stats["fdi_first_alarm_sum"] == 1
    assert result.metrics["final_distance"] <= 0.01


def _follow(monitor: HealthMonitor, follow: np.ndarray, steps: int, t: float = 0.0, q=None):
    """Feed ``monitor`` a rich command (the base and arm sent what the probe adds to it)
    for ``steps`` steps; each joint moves by ``follow`` times it, the base follows exactly,
    the joints sitting on their servo reference (``q* = q + (d/k) q'``)."""
    from decentral.robot import spec

    ratio = monitor.model.arm_servo_ratio
    if q is None:
        q = spec.ARM_HOME.copy()
        monitor.update(None, np.zeros(2), q, np.zeros(7))
    for _ in range(steps):
        t += 0.05
        planned = np.concatenate([[0.5, 0.5], (0.5 * np.sin(3 * t) + 0.6) * np.ones(7)])
        command = np.where(monitor.health > 0, planned, 0.0) + monitor.probe()
        qd = follow * command[2:]
        q = q + qd * 0.05
        monitor.update(command, command[:2], q - ratio * qd, qd)
    return t, q


def test_the_monitor_on_synthetic_signals():
    """Commands in, velocities out: a joint that follows at 0.3 is weak, one that does not
    move is dead, the others healthy; a base that follows exactly is healthy."""
    monitor = HealthMonitor()
    follow = np.ones(7)
    follow[0], follow[1] = 0.3, 0.0
    _follow(monitor, follow, 60)
    assert monitor.state.tolist()[:4] == [HEALTHY, HEALTHY, WEAK, DEAD]
    assert monitor.health[2] == pytest.approx(0.3, abs=0.05)
    assert all(s == HEALTHY for s in monitor.state[4:])


def test_a_dead_verdict_clears_when_the_joint_moves_again():
    """No latching: a dead joint is probed, and once it follows again it is healthy (and
    a joint that stays dead stays dead under the same probe)."""
    monitor = HealthMonitor()
    follow = np.ones(7)
    follow[1] = follow[3] = 0.0
    t, q = _follow(monitor, follow, 60)
    assert monitor.state[3] == monitor.state[5] == DEAD
    follow[1] = 1.0  # joint 2 works again; joint 4 does not
    _follow(monitor, follow, 60, t, q)
    assert monitor.state[3] == HEALTHY and monitor.health[3] == 1.0
    assert monitor.state[5] == DEAD


def test_an_intermittent_dead_base_is_declared_and_cleared():
    """``disabled_base@1-4``: the base is declared dead inside the window and healthy again
    after it (the plan uses it again: the episode ends at the target)."""
    result = run_episode(
        build_team("ikpi-fdi"), PAPER_TARGETS["p2"], "disabled_base@1-4", duration=8
    )
    time = result.trace.time[:-1]
    health = result.trace.status["fdi_health_base_v"][: len(time)]
    assert np.any(health[(time >= 1) & (time < 4)] == 0.0)
    assert np.all(health[time >= 6.0] == 1.0)
    assert result.metrics["final_distance"] <= 0.01


def _zoo_target(label: str, repetition: int):
    from decentral.experiments.scenario import load_scenario

    zoo = load_scenario("fault-zoo")
    return zoo.jittered_target(label, repetition), zoo.episode_seed(label, repetition)


@pytest.mark.parametrize("repetition", [0, 1])
@pytest.mark.parametrize("dynamics", ["kinematic", "wheeled"])
@pytest.mark.parametrize("controller", ["ikpi-fdi", "mpc-fdi"])
def test_no_false_alarm_in_nominal_on_either_world(controller, dynamics, repetition):
    # the fault zoo's p3 (a half turn first): on the wheeled world the turn saturates on
    # the ground, which a monitor without the correlation test took for a weak base
    target, seed = _zoo_target("p3", repetition)
    result = run_episode(build_team(controller), target, "nominal", seed, duration=5.0,
                         simulator=dynamics)  # fmt: skip
    assert result.status == "ok"
    assert result.controller_stats["fdi_alarm_sum"] == 0


@pytest.mark.parametrize(("condition", "label"), [("nominal", "p3"), ("random_start", "p1")])
def test_a_healthy_wheeled_base_that_trails_the_nominal_lag_is_not_late(condition, label):
    # the robustness scenario's repetition 2 on wheels: the skid-steering base trails the
    # monitor's first-order lag by 4-6 control steps while it turns (once read as "late")
    from decentral.experiments.scenario import load_scenario

    robustness = load_scenario("robustness")
    target, seed = robustness.jittered_target(label, 2), robustness.episode_seed(label, 2)
    result = run_episode(build_team("mpc-fdi"), target, condition, seed, duration=4.0,
                         simulator="wheeled")  # fmt: skip
    assert result.status == "ok"
    assert result.controller_stats["fdi_alarm_sum"] == 0


@pytest.mark.parametrize("condition", ["lagging_arm(1.0)", "base_drift(0.1)"])
@pytest.mark.parametrize("controller", ["ikpi-fdi", "mpc-fdi"])
def test_lag_and_drift_declare_no_healthy_input_dead(controller, condition):
    """A 1 s arm delay and a base drift break nothing: no DOF may be declared dead (or
    weak) at any step."""
    target, seed = _zoo_target("p2", 0)
    result = run_episode(build_team(controller), target, condition, seed, duration=8.0)
    for dof in DOFS:
        health = result.trace.status[f"fdi_health_{dof}"]
        assert np.all(health[np.isfinite(health)] == 1.0), (dof, condition)


@pytest.mark.parametrize("base_lag", [0.05, 0.2])
def test_the_monitor_does_not_need_the_exact_lag(base_lag):
    """The nominal base lag (an estimate, 0.1 s) halved or doubled: still no false alarm
    in nominal, and a dead base still found."""
    from decentral.controllers.fdi.nominal import NominalModel

    for condition, alarms in (("nominal", 0), ("disabled_base", 1)):
        monitor = HealthMonitor(model=NominalModel(base_lag=base_lag))
        team = Team([FaultAwareIKPI(monitor=monitor)])
        result = run_episode(team, PAPER_TARGETS["p2"], condition, duration=4.0)
        assert result.controller_stats["fdi_first_alarm_sum"] == alarms, condition
