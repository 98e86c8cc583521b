import dataclasses

import numpy as np
import pytest

from decentral import ConfigError, World
from decentral.faults.conditions import Condition, Fault
from decentral.robot import LIMITS, spec


def _drive(world, commands, steps):
    poses = [world.reset([1, 1, 0.5]).true["base_pose"]]
    for _ in range(steps):
        poses.append(world.step(commands).true["base_pose"])
    return np.array(poses)


def test_base_never_moves_sideways():
    world = World("nominal")
    # hard turn at full speed while the arm swings: the worst case for side slip
    commands = {"base": np.array([1.0, 2.0]), "arm": np.full(7, 1.0)}
    poses = _drive(world, commands, 80)
    step = np.diff(poses[:, :2], axis=0)
    mid_yaw = 0.5 * (poses[1:, 2] + poses[:-1, 2])
    lateral = -np.sin(mid_yaw) * step[:, 0] + np.cos(mid_yaw) * step[:, 1]
    forward = np.cos(mid_yaw) * step[:, 0] + np.sin(mid_yaw) * step[:, 1]
    assert np.abs(forward).max() > 0.02  # it does move (at the wheel budget's 0.57 m/s)
    # O(dt) integration creep only (see World's docstring): below 1 % of the travel
    assert np.abs(lateral).max() < 0.01 * np.abs(forward).max()
    straight = World("nominal")
    poses = _drive(straight, {"base": np.array([1.0, 0.0]), "arm": np.full(7, 1.0)}, 40)
    assert np.abs(poses[:, 1]).max() < 1e-4


def test_disabled_arm_does_not_move():
    world = World("disabled_arm")
    start = world.reset([1, 1, 0.5]).observed["arm_q"]
    for _ in range(40):
        signals = world.step({"base": np.array([0.8, 1.0]), "arm": np.full(7, 2.0)}).observed
    assert np.abs(signals["arm_q"] - start).max() < 1e-3
    assert np.abs(signals["base_pose"][:2]).max() > 0.1


def test_arm_holds_its_pose_under_gravity_when_not_commanded():
    world = World("nominal")
    world.reset([1, 1, 0.5])
    for _ in range(100):
        signals = world.step({"base": np.zeros(2), "arm": np.zeros(7)}).observed
    assert np.abs(signals["arm_q"] - spec.ARM_HOME).max() < 1e-4


@pytest.mark.filterwarnings("ignore:the .* command .* is clipped")
def test_commands_are_clipped_to_the_limits():
    world = World("nominal")
    world.reset([1, 1, 0.5])
    for _ in range(20):
        applied = world.step({"base": np.array([50.0, -50.0]), "arm": np.full(7, 100.0)}).applied
    # the box (1 m/s, 2 rad/s), then the wheel budget: both scaled, the radius kept
    boxed = np.array([LIMITS.base_velocity[0], -LIMITS.base_velocity[1]])
    assert np.allclose(applied["base"], boxed / LIMITS.wheel_load(boxed))
    assert np.allclose(applied["arm"], LIMITS.arm_velocity)
    assert np.all(world.arm_reference <= LIMITS.arm_upper)
    # acceleration limits: the first step can only reach a * dt (before the lag)
    instant = World("nominal", limits=LIMITS.without_lag())
    instant.reset([1, 1, 0.5])
    applied = instant.step({"base": np.array([1.0, 2.0]), "arm": np.full(7, 9.0)}).applied
    assert np.allclose(applied["base"], LIMITS.base_acceleration * world.control_dt)
    assert np.allclose(applied["arm"], LIMITS.arm_acceleration * world.control_dt)
    lagged = World("nominal")
    lagged.reset([1, 1, 0.5])
    applied = lagged.step({"base": np.array([1.0, 2.0]), "arm": np.zeros(7)}).applied
    ramp = LIMITS.base_acceleration * world.control_dt
    gain = 1 - np.exp(-world.control_dt / LIMITS.base_time_constant)
    assert np.allclose(applied["base"], gain * ramp)


def test_perturbed_start_is_seeded_and_stated():
    a = World("perturbed_start").reset([1, 0, 0.5], seed=3).observed["arm_q"]
    b = World("perturbed_start").reset([1, 0, 0.5], seed=3).observed["arm_q"]
    c = World("perturbed_start").reset([1, 0, 0.5], seed=4).observed["arm_q"]
    assert np.array_equal(a, b) and not np.allclose(a, c)
    offset = a - spec.ARM_HOME
    assert 0 < np.abs(offset).max() <= 0.5 + 1e-9


def test_control_period_must_be_a_multiple_of_the_physics_step():
    with pytest.raises(ConfigError, match="multiple of the physics step"):
        World("nominal", control_dt=0.0123)


def test_push_moves_the_base_and_sensor_noise_only_touches_observations():
    final = {}
    for name in ("push", "nominal"):
        world = World(name)
        world.reset([1, 0, 0.5])
        for _ in range(int(5.4 / world.control_dt)):
            final[name] = world.step({"base": np.zeros(2), "arm": np.zeros(7)}).true
    deflection = final["push"]["ee_pos"] - final["nominal"]["ee_pos"]
    assert deflection[1] > 1e-3
    seen = World("sensor_noise").reset([1, 0, 0.5], seed=1)
    assert not np.allclose(seen.observed["ee_pos"], seen.true["ee_pos"])


def test_signals_are_read_only_so_agents_cannot_talk_through_them():
    result = World("nominal").reset([1, 0, 0.5])
    for signals in (result.observed, result.true):
        for name, value in signals.items():
            with pytest.raises(ValueError, match="read-only"):
                value[0] = 99.0
            assert not value.flags.writeable, name


def test_a_command_filter_fault_is_applied_before_the_limits():
    @dataclasses.dataclass(frozen=True)
    class HalfSpeed(Fault):
        def filter_commands(self, commands, time):
            return {agent: 0.5 * value for agent, value in commands.items()}

    world = World(Condition("half", (HalfSpeed(),)), limits=LIMITS.without_lag())
    world.reset([1, 0, 0.5])
    applied = world.step({"base": np.array([0.1, 0.0]), "arm": np.full(7, 0.2)}).applied
    assert np.allclose(applied["base"], [0.05, 0.0]) and np.allclose(applied["arm"], 0.1)


def test_locked_joint_and_disabled_base_declarations_reach_the_actuators():
    world = World("locked_elbow+disabled_base", limits=LIMITS.without_lag())
    world.reset([1, 0, 0.5])
    applied = world.step({"base": np.array([0.1, 0.3]), "arm": np.full(7, 0.2)}).applied
    assert np.array_equal(applied["base"], [0.0, 0.0])
    assert applied["arm"][3] == 0.0 and np.allclose(np.delete(applied["arm"], 3), 0.2)
