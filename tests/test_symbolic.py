"""The casadi FK generated from the Pinocchio model equals Pinocchio's FK."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from decentral.controllers.symbolic import ee_function, ee_jacobian_function, frame_position
from decentral.robot import LIMITS, Kinematics, pinocchio_model, spec


def _random_configurations(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        base = np.array([*rng.uniform(-5.0, 5.0, 2), rng.uniform(-np.pi, np.pi)])
        yield base, rng.uniform(LIMITS.arm_lower, LIMITS.arm_upper)


def test_fk_matches_pinocchio_on_random_configurations():
    kin, ee = Kinematics(), ee_function()
    worst = 0.0
    for base, arm in _random_configurations(200):
        symbolic = np.asarray(ee(base, arm)).ravel()
        worst = max(worst, float(np.max(np.abs(symbolic - kin.ee_position(base, arm)))))
    assert worst <= 1e-12


def test_fk_at_home_matches_pinocchio():
    kin = Kinematics()
    p = np.asarray(ee_function()(np.zeros(3), spec.ARM_HOME)).ravel()
    np.testing.assert_allclose(p, kin.ee_position(np.zeros(3), spec.ARM_HOME), atol=1e-12)


def test_jacobian_matches_central_finite_differences():
    ee, jac = ee_function(), ee_jacobian_function()
    eps = 1e-6
    for base, arm in _random_configurations(20, seed=1):
        x = np.concatenate([base, arm])
        analytic = np.asarray(jac(base, arm))
        numeric = np.zeros((3, 10))
        for i in range(10):
            dx = np.zeros(10)
            dx[i] = eps
            plus = np.asarray(ee((x + dx)[:3], (x + dx)[3:])).ravel()
            minus = np.asarray(ee((x - dx)[:3], (x - dx)[3:])).ravel()
            numeric[:, i] = (plus - minus) / (2 * eps)
        np.testing.assert_allclose(analytic, numeric, atol=1e-8)


def test_jacobian_matches_pinocchio_frame_jacobian():
    """Pinocchio's base columns are body-frame (vx, vy, yaw rate); map d/d(x, y) into them."""
    kin, jac = Kinematics(), ee_jacobian_function()
    for base, arm in _random_configurations(20, seed=2):
        analytic = np.asarray(jac(base, arm))
        pin_jac = kin.ee_jacobian(base, arm)
        c, s = np.cos(base[2]), np.sin(base[2])
        body_xy = analytic[:, :2] @ np.array([[c, -s], [s, c]])
        np.testing.assert_allclose(body_xy, pin_jac[:, :2], atol=1e-10)
        np.testing.assert_allclose(analytic[:, 2:], pin_jac[:, 2:], atol=1e-10)


def test_unknown_frame_raises():
    q = ca.SX.sym("q", pinocchio_model().nq)
    with pytest.raises(KeyError):
        frame_position(pinocchio_model(), "no_such_frame", q)
