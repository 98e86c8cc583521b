import mujoco
import numpy as np
import pinocchio as pin

from decentral.robot import LIMITS, Kinematics, build_model, export_mjcf, export_urdf, spec
from decentral.robot import mujoco_model as mjm
from decentral.robot.panda import arm_joint_limits


def test_pinocchio_and_mujoco_end_effector_agree_on_random_configurations():
    kin = Kinematics()
    model = build_model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    site = mjm.index("ee_site")[0]
    worst = 0.0
    for _ in range(200):
        base = rng.uniform([-5, -5, -np.pi], [5, 5, np.pi])
        arm = rng.uniform(LIMITS.arm_lower, LIMITS.arm_upper)
        mjm.set_configuration(model, data, base, arm)
        worst = max(worst, np.abs(data.site_xpos[site] - kin.ee_position(base, arm)).max())
    assert worst <= 1e-9


def test_pinocchio_model_is_planar_root_plus_seven_arm_joints():
    model = Kinematics().model
    assert (model.nq, model.nv) == (11, 10)
    assert [model.names[i] for i in range(2, 9)] == list(spec.ARM_JOINTS)


def test_limits_come_from_the_panda_urdf():
    lower, upper, velocity = arm_joint_limits()
    assert np.allclose(LIMITS.arm_lower, lower) and np.allclose(LIMITS.arm_upper, upper)
    assert lower[3] == -3.0718 and upper[5] == 3.7525 and velocity[0] == 2.175
    assert np.all((spec.ARM_HOME >= lower) & (spec.ARM_HOME <= upper))


def test_jacobian_matches_finite_differences_of_fk():
    kin = Kinematics()
    base, arm = np.array([0.3, -0.2, 0.7]), spec.ARM_HOME + 0.1
    jac = kin.ee_jacobian(base, arm)
    eps = 1e-6
    yaw = base[2]
    # columns: body-frame vx, vy, yaw rate, then the arm joints
    directions = [
        (np.array([np.cos(yaw), np.sin(yaw), 0]) * eps, np.zeros(7)),
        (np.array([-np.sin(yaw), np.cos(yaw), 0]) * eps, np.zeros(7)),
        (np.array([0, 0, eps]), np.zeros(7)),
    ] + [(np.zeros(3), np.eye(7)[i] * eps) for i in range(7)]
    for col, (db, dq) in enumerate(directions):
        numeric = (kin.ee_position(base + db, arm + dq) - kin.ee_position(base, arm)) / eps
        assert np.allclose(jac[:, col], numeric, atol=1e-5)


def test_exported_urdf_and_mjcf_load_elsewhere(tmp_path):
    urdf = export_urdf(tmp_path / "husky_panda.urdf")
    mjcf = export_mjcf(tmp_path / "husky_panda.xml")
    assert pin.buildModelFromUrdf(str(urdf), pin.JointModelPlanar()).nq == 11
    reloaded = mujoco.MjModel.from_xml_path(str(mjcf))
    assert reloaded.nu == 10 and reloaded.nq == 10


def test_home_pose_and_mount_have_one_source():
    kin = Kinematics()
    home = kin.arm_only_ee_position(spec.ARM_HOME)
    assert 0.5 < home[2] < 1.5  # above the chassis
    model = build_model()
    data = mujoco.MjData(model)
    mjm.set_configuration(model, data, np.zeros(3), spec.ARM_HOME)
    link0 = data.xpos[model.body(spec.ARM_ROOT_LINK).id]
    expected = np.array(spec.ARM_MOUNT_XYZ) + [0, 0, spec.BASE_LINK_HEIGHT]
    assert np.allclose(link0, expected)
