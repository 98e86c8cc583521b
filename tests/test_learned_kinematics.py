"""The batched torch model agrees with Pinocchio and mirrors the world's limits."""

import numpy as np
import torch

from decentral.learned.kinematics import (
    BatchedReach,
    ModelConfig,
    TorchKinematics,
    pinocchio_ee_position,
    signal_slices,
)
from decentral.robot import LIMITS, spec


def test_batched_fk_matches_pinocchio():
    rng = np.random.default_rng(0)
    base = rng.uniform([-3, -3, -np.pi], [3, 3, np.pi], (64, 3))
    arm = rng.uniform(LIMITS.arm_lower, LIMITS.arm_upper, (64, 7))
    kin = TorchKinematics()
    got = kin.ee_position(
        torch.tensor(base, dtype=torch.float32), torch.tensor(arm, dtype=torch.float32)
    ).numpy()
    want = np.array([pinocchio_ee_position(b, q) for b, q in zip(base, arm, strict=True)])
    np.testing.assert_allclose(got, want, atol=2e-5)


def test_batched_model_rate_limits_base_and_clips_arm():
    env = BatchedReach(4, ModelConfig(episode_steps=1000, arm_start_noise=0.0))
    env.reset()
    action = torch.ones(4, 9)
    state, *_ = env.step(action)
    dt = env.cfg.control_dt
    s = signal_slices()
    np.testing.assert_allclose(
        state[0, s["base_vel"]].numpy(), LIMITS.base_acceleration * dt, rtol=1e-5
    )
    for _ in range(200):
        state, *_ = env.step(action)
    np.testing.assert_allclose(state[0, s["base_vel"]].numpy(), LIMITS.base_velocity, rtol=1e-5)
    q = state[0, s["arm_q"]].numpy()
    assert np.all(q <= LIMITS.arm_upper + 1e-6)
    np.testing.assert_allclose(q, LIMITS.arm_upper, atol=1e-5)  # all joints driven up
    assert np.allclose(state[0, s["arm_qd"]].numpy(), 0.0)  # at the limit: no motion


def test_batched_model_resets_on_time_out_from_home():
    env = BatchedReach(3, ModelConfig(episode_steps=2, arm_start_noise=0.0))
    env.reset()
    env.steps[:] = 0
    s = signal_slices()
    env.step(torch.zeros(3, 9))
    state, _, truncated, final = env.step(torch.ones(3, 9))
    assert truncated.all()
    np.testing.assert_allclose(
        state[:, s["arm_q"]].numpy(), np.tile(spec.ARM_HOME, (3, 1)), atol=1e-6
    )
    assert not torch.allclose(final[:, s["arm_q"]], state[:, s["arm_q"]])
