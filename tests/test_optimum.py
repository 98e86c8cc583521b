import numpy as np

from decentral.conditions import Condition, InitialState, LockJoint, get_condition
from decentral.optimum import geometric_optimum
from decentral.robot import Kinematics, spec


def _home():
    return InitialState(np.zeros(3), spec.ARM_HOME.copy())


def test_frozen_arm_optimum_is_the_height_difference():
    target = np.array([0.3, 2.0, 0.7])
    height = Kinematics().arm_only_ee_position(spec.ARM_HOME)[2]
    value = geometric_optimum(target, get_condition("disabled_arm"), _home())
    assert np.isclose(value, abs(0.7 - height))
    # the numeric path (a frozen arm expressed as seven locked joints) agrees
    locked = Condition("all_locked", tuple(LockJoint(i) for i in range(7)))
    assert np.isclose(geometric_optimum(target, locked, _home()), value, atol=1e-6)


def test_nominal_targets_are_reachable_and_far_ones_are_not_without_the_base():
    assert geometric_optimum(np.array([-2.0, -1.0, 0.4]), get_condition("nominal"), _home()) < 1e-6
    gap = geometric_optimum(np.array([-2.0, -1.0, 0.4]), get_condition("disabled_base"), _home())
    assert 1.0 < gap < 2.3  # the Panda reaches about 0.85 m from its shoulder
