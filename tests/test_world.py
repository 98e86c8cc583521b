import numpy as np
import pytest

from decentral import ConfigError, World
from decentral.robot import LIMITS, spec


def _drive(world, commands, steps):
    poses = [world.true_signals()["base_pose"]]
    for _ in range(steps):
        world.step(commands)
        poses.append(world.true_signals()["base_pose"])
    return np.array(poses)


def test_base_never_moves_sideways():
    world = World("nominal")
    world.reset([1, 1, 0.5])
    # hard turn at full speed while the arm swings: the worst case for side slip
    commands = {"base": np.array([1.0, 2.0]), "arm": np.full(7, 1.0)}
    poses = _drive(world, commands, 80)
    step = np.diff(poses[:, :2], axis=0)
    mid_yaw = 0.5 * (poses[1:, 2] + poses[:-1, 2])
    lateral = -np.sin(mid_yaw) * step[:, 0] + np.cos(mid_yaw) * step[:, 1]
    forward = np.cos(mid_yaw) * step[:, 0] + np.sin(mid_yaw) * step[:, 1]
    assert np.abs(forward).max() > 0.04  # it does move
    # O(dt) integration creep only (see World's docstring): below 1 % of the travel
    assert np.abs(lateral).max() < 0.01 * np.abs(forward).max()
    straight = World("nominal")
    straight.reset([1, 1, 0.5])
    poses = _drive(straight, {"base": np.array([1.0, 0.0]), "arm": np.full(7, 1.0)}, 40)
    assert np.abs(poses[:, 1]).max() < 1e-4


def test_disabled_arm_does_not_move():
    world = World("disabled_arm")
    start = world.reset([1, 1, 0.5])["arm_q"]
    for _ in range(40):
        signals = world.step({"base": np.array([0.8, 1.0]), "arm": np.full(7, 2.0)})
    assert np.abs(signals["arm_q"] - start).max() < 1e-3
    assert np.abs(signals["base_pose"][:2]).max() > 0.1


def test_arm_holds_its_pose_under_gravity_when_not_commanded():
    world = World("nominal")
    world.reset([1, 1, 0.5])
    for _ in range(100):
        signals = world.step({"base": np.zeros(2), "arm": np.zeros(7)})
    assert np.abs(signals["arm_q"] - spec.ARM_HOME).max() < 1e-4


def test_commands_are_clipped_to_the_limits():
    world = World("nominal")
    world.reset([1, 1, 0.5])
    for _ in range(20):
        world.step({"base": np.array([50.0, -50.0]), "arm": np.full(7, 100.0)})
    assert np.allclose(world.applied["base"], [LIMITS.base_velocity[0], -LIMITS.base_velocity[1]])
    assert np.allclose(world.applied["arm"], LIMITS.arm_velocity)
    assert np.all(world.arm_reference <= LIMITS.arm_upper)
    # acceleration limit: the first step can only reach a * dt
    world.reset([1, 1, 0.5])
    world.step({"base": np.array([1.0, 2.0]), "arm": np.zeros(7)})
    assert np.allclose(world.applied["base"], LIMITS.base_acceleration * world.control_dt)


def test_perturbed_start_is_seeded_and_stated():
    a = World("perturbed_start").reset([1, 0, 0.5], seed=3)["arm_q"]
    b = World("perturbed_start").reset([1, 0, 0.5], seed=3)["arm_q"]
    c = World("perturbed_start").reset([1, 0, 0.5], seed=4)["arm_q"]
    assert np.array_equal(a, b) and not np.allclose(a, c)
    offset = a - spec.ARM_HOME
    assert 0 < np.abs(offset).max() <= 0.5 + 1e-9


def test_control_period_must_be_a_multiple_of_the_physics_step():
    with pytest.raises(ConfigError, match="multiple of the physics step"):
        World("nominal", control_dt=0.0123)


def test_push_moves_the_base_and_sensor_noise_only_touches_observations():
    pushed, calm = World("push"), World("nominal")
    for world in (pushed, calm):
        world.reset([1, 0, 0.5])
        for _ in range(int(5.4 / world.control_dt)):
            world.step({"base": np.zeros(2), "arm": np.zeros(7)})
    deflection = pushed.true_signals()["ee_pos"] - calm.true_signals()["ee_pos"]
    assert deflection[1] > 1e-3
    noisy = World("sensor_noise")
    seen = noisy.reset([1, 0, 0.5], seed=1)
    assert not np.allclose(seen["ee_pos"], noisy.last_true["ee_pos"])
