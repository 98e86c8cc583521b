"""The one command path: faults, then limits, then the lag, the same on numpy and torch."""

import dataclasses

import numpy as np
import pytest
import torch

from decentral.episode.actuation import ActuatorState, actuate, at_rest
from decentral.robot import LIMITS, spec
from decentral.robot.limits import clamp

DT = 0.05


def _random_state(rng: np.random.Generator, n: int) -> ActuatorState:
    """Actuators mid-motion: every command inside the velocity box and the wheel budget."""
    base = rng.uniform(-1, 1, (n, 2)) * LIMITS.base_velocity
    base = base / np.maximum(LIMITS.wheel_load(base), 1.0)[:, None]
    arm = rng.uniform(-1, 1, (n, 7)) * LIMITS.arm_velocity
    reference = rng.uniform(LIMITS.arm_lower, LIMITS.arm_upper, (n, 7))
    return ActuatorState(base, arm, 0.9 * base, 0.9 * arm, reference)


def test_numpy_and_torch_apply_the_same_limits_masks_and_lag():
    rng = np.random.default_rng(0)
    n = 256
    state = _random_state(rng, n)
    base = rng.uniform(-5, 5, (n, 2))
    arm = rng.uniform(-5, 5, (n, 7))
    base_on = rng.uniform(size=(n, 1)) < 0.7
    arm_on = rng.uniform(size=(n, 7)) < 0.7
    got = actuate(LIMITS, state, base, arm, base_on, arm_on, DT)
    t = torch.tensor
    twin = actuate(
        LIMITS.to_torch(torch.float64),
        ActuatorState(*(t(x) for x in state)),
        *(t(x) for x in (base, arm, base_on, arm_on)),
        DT,
    )
    for a, b in zip(got, twin, strict=True):
        np.testing.assert_allclose(a, b.numpy(), rtol=0, atol=1e-15)
    assert np.all(got.arm[~arm_on] == 0.0)
    assert np.all(got.arm_command[~arm_on] == 0.0)
    # a dropped base ramps towards 0 within its acceleration limit
    step = LIMITS.base_acceleration * DT
    held = np.clip(0.0, state.base_command - step, state.base_command + step)
    off = ~base_on[:, 0]
    np.testing.assert_allclose(got.base_command[off], held[off], atol=1e-12)


def test_every_limit_holds_on_random_commands():
    rng = np.random.default_rng(1)
    n = 2000
    state = _random_state(rng, n)
    got = actuate(
        LIMITS, state, rng.uniform(-5, 5, (n, 2)), rng.uniform(-9, 9, (n, 7)), None, None, DT
    )
    tol = 1e-12
    for base in (got.base_command, got.base):
        assert np.all(np.abs(base) <= LIMITS.base_velocity + tol)
        assert np.all(LIMITS.wheel_load(base) <= LIMITS.wheel_speed + tol)
    for arm in (got.arm_command, got.arm):
        assert np.all(np.abs(arm) <= LIMITS.arm_velocity + tol)
    ramp = np.abs(got.base_command - state.base_command)
    assert np.all(ramp <= LIMITS.base_acceleration * DT + tol)
    arm_ramp = np.abs(got.arm_command - state.arm_command)
    assert np.all(arm_ramp <= LIMITS.arm_acceleration * DT + tol)
    assert np.all((got.arm_reference >= LIMITS.arm_lower) & (got.arm_reference <= LIMITS.arm_upper))


def test_the_lag_never_breaks_the_acceleration_limits():
    """A first-order lag behind a ramp-limited command changes by at most the ramp."""
    state = at_rest(spec.ARM_HOME.copy())
    rng = np.random.default_rng(2)
    for _ in range(400):
        new = actuate(LIMITS, state, rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 7), None, None, DT)
        assert np.all(np.abs(new.base - state.base) <= LIMITS.base_acceleration * DT + 1e-12)
        assert np.all(np.abs(new.arm - state.arm) <= LIMITS.arm_acceleration * DT + 1e-12)
        state = new


def test_forward_speed_and_yaw_rate_share_the_wheel_budget():
    # from a standstill, within the ramp: no budget binds yet
    slow = LIMITS.clip_base(np.array([1.0, 2.0]), np.zeros(2), DT)
    np.testing.assert_allclose(slow, LIMITS.base_acceleration * DT)
    # steady at full speed, a full turn request: the radius v / omega is kept, both slow down
    at_speed = np.array([1.0, 0.0])
    for _ in range(40):
        at_speed = LIMITS.clip_base(np.array([1.0, 2.0]), at_speed, DT)
    half = LIMITS.effective_track / 2
    assert at_speed[0] + at_speed[1] * half == pytest.approx(LIMITS.wheel_speed)
    assert at_speed[1] / at_speed[0] == pytest.approx(2.0)
    # turning in place at 2 rad/s is within the budget (2 * 0.38 < 1): the box binds first
    spin = np.zeros(2)
    for _ in range(40):
        spin = LIMITS.clip_base(np.array([0.0, 2.0]), spin, DT)
    np.testing.assert_allclose(spin, [0.0, 2.0])


def test_at_full_speed_a_turn_slows_the_base_instead_of_blocking():
    at_speed = np.array([1.0, 0.0])  # on the budget's edge
    turned = LIMITS.clip_base(np.array([1.0, 2.0]), at_speed, DT)
    assert turned[1] > 0.0 and turned[0] < 1.0
    assert LIMITS.wheel_load(turned) <= LIMITS.wheel_speed + 1e-12
    assert np.all(np.abs(turned - at_speed) <= LIMITS.base_acceleration * DT + 1e-12)


def test_the_lag_is_the_exact_first_order_step_and_zero_turns_it_off():
    tau = 0.1
    y = LIMITS.lag(np.ones(2), np.zeros(2), tau, DT)
    np.testing.assert_allclose(y, 1 - np.exp(-DT / tau))
    assert np.all(LIMITS.lag(np.ones(2), y, 0.0, DT) == 1.0)
    no_lag = dataclasses.replace(LIMITS, base_time_constant=0.0, arm_time_constant=0.0)
    got = actuate(no_lag, at_rest(spec.ARM_HOME.copy()), np.ones(2), np.ones(7), None, None, DT)
    np.testing.assert_array_equal(got.base, got.base_command)
    np.testing.assert_array_equal(got.arm, got.arm_command)


def test_clamp_is_min_of_max():
    x = np.array([-2.0, 0.5, 3.0])
    np.testing.assert_array_equal(clamp(x, -1.0, 1.0), [-1.0, 0.5, 1.0])


def test_one_robot_and_a_batch_get_the_same_bits():
    rng = np.random.default_rng(3)
    n = 500
    state = _random_state(rng, n)
    commands = rng.uniform(-3, 3, (n, 2))
    batch = LIMITS.clip_base(commands, state.base_command, DT)
    one = np.array(
        [LIMITS.clip_base(c, p, DT) for c, p in zip(commands, state.base_command, strict=True)]
    )
    np.testing.assert_array_equal(one, batch)


def test_a_command_no_limit_binds_passes_bit_for_bit():
    rng = np.random.default_rng(1)
    passed = 0
    for _ in range(3000):
        previous = LIMITS.clip_base(rng.normal(size=2), np.zeros(2), 10.0)
        u = previous + 0.01 * rng.normal(size=2)
        inside = (
            np.all(np.abs(u) <= LIMITS.base_velocity)
            and LIMITS.wheel_load(u) <= LIMITS.wheel_speed
            and np.all(np.abs(u - previous) <= LIMITS.base_acceleration * DT)
        )
        if inside:
            np.testing.assert_array_equal(LIMITS.clip_base(u, previous, DT), u)
            passed += 1
    assert passed > 1000
