"""The one kinematic chain: its numpy, casadi and torch evaluators all equal Pinocchio."""

import casadi as ca
import numpy as np
import pytest
import torch

from decentral.errors import ModelError
from decentral.robot import LIMITS, Kinematics, pinocchio_model, spec
from decentral.robot.chain import (
    TorchKinematics,
    casadi_ee_function,
    casadi_ee_jacobian_function,
    ee_chain,
    ee_position,
    read_chain,
)


def _configurations(n: int = 100, seed: int = 0):
    rng = np.random.default_rng(seed)
    base = np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    return base, rng.uniform(LIMITS.arm_lower, LIMITS.arm_upper, (n, 7))


@pytest.fixture(scope="module")
def pinocchio_fk():
    base, arm = _configurations()
    kin = Kinematics()
    return base, arm, np.array([kin.ee_position(b, q) for b, q in zip(base, arm, strict=True)])


def test_chain_is_read_from_the_model():
    chain = ee_chain()
    assert chain.frame == spec.EE_FRAME
    assert [j.name for j in chain.arm_joints] == list(spec.ARM_JOINTS)
    assert chain.joints[0].kind == "planar"
    with pytest.raises(ModelError, match="not in the model"):
        read_chain(pinocchio_model(), "no_such_frame")


def test_numpy_evaluator_matches_pinocchio_batched_and_single(pinocchio_fk):
    base, arm, want = pinocchio_fk
    np.testing.assert_allclose(ee_position(base, arm), want, atol=1e-12)
    np.testing.assert_allclose(ee_position(base[3], arm[3]), want[3], atol=1e-12)


def test_casadi_evaluator_and_jacobian_match_pinocchio(pinocchio_fk):
    base, arm, want = pinocchio_fk
    ee = casadi_ee_function()
    got = np.array([np.asarray(ee(b, q)).ravel() for b, q in zip(base, arm, strict=True)])
    np.testing.assert_allclose(got, want, atol=1e-12)
    kin = Kinematics()
    jac = casadi_ee_jacobian_function()
    for b, q in list(zip(base, arm, strict=True))[:10]:
        sym = np.asarray(jac(b, q))
        # Pinocchio's Jacobian is w.r.t. body-frame base velocity; rotate x/y to world
        analytic = kin.ee_jacobian(b, q)
        c, s = np.cos(b[2]), np.sin(b[2])
        world = analytic.copy()
        world[:, 0], world[:, 1] = (
            c * analytic[:, 0] - s * analytic[:, 1],
            (s * analytic[:, 0] + c * analytic[:, 1]),
        )
        np.testing.assert_allclose(sym, world, atol=1e-10)
    assert isinstance(ee(ca.SX.sym("b", 3), ca.SX.sym("q", 7)), ca.SX)


@pytest.mark.parametrize("dtype, tol", [(torch.float64, 1e-12), (torch.float32, 2e-5)])
def test_torch_evaluator_matches_pinocchio(pinocchio_fk, dtype, tol):
    base, arm, want = pinocchio_fk
    got = TorchKinematics(dtype).ee_position(
        torch.tensor(base, dtype=dtype), torch.tensor(arm, dtype=dtype)
    )
    np.testing.assert_allclose(got.numpy(), want, atol=tol)
