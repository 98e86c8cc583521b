"""MPC controllers: reach the paper's targets, respect limits, survive solver failures."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from decentral.control.interface import Task, Team
from decentral.control.observability import Observation, get_observation_set
from decentral.control.specs import build_team
from decentral.controllers.mpc import (
    ArmMPC,
    BaseMPC,
    CentralizedMPC,
    MultipleShootingOCP,
    OCPProblem,
    RecedingHorizonMPC,
    SolverOptions,
    Weights,
    decentralized_mpc,
    problems,
)
from decentral.episode.runner import run_episode
from decentral.errors import ConfigError
from decentral.robot import LIMITS, Kinematics, spec
from decentral.robot.unicycle import unicycle_step

TARGETS = {"p1": (0.4, -0.6, 0.5), "p2": (0.3, 2.0, 0.7), "p3": (-2.0, -1.0, 0.4)}
DURATION = 10.0  # s; both MPCs settle within about 5 s on p1-p3


@pytest.fixture(scope="module")
def centralized() -> Team:
    return Team([CentralizedMPC()])


@pytest.fixture(scope="module")
def decentralized() -> Team:
    return Team(decentralized_mpc())


def _signals(target=(1.0, 0.5, 0.6), base=(0.0, 0.0, 0.0), arm=spec.ARM_HOME):
    base, arm = np.asarray(base, dtype=float), np.asarray(arm, dtype=float)
    return {
        "base_pose": base,
        "base_vel": np.zeros(2),
        "arm_q": arm,
        "arm_qd": np.zeros(7),
        "ee_pos": Kinematics().ee_position(base, arm),
        "target": np.asarray(target, dtype=float),
        "base_start": base,
    }


def _obs(controller, signals):
    obs_set = get_observation_set(controller.observation_set)
    return {a: Observation(signals, obs_set, a) for a in controller.agents}


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_centralized_reaches_targets(centralized, name):
    result = run_episode(centralized, TARGETS[name], "nominal", duration=DURATION)
    assert result.status == "ok", result.reason
    assert result.metrics["final_distance"] <= 0.01
    assert result.controller_stats["solver_failures_sum"] == 0


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_decentralized_reaches_targets(decentralized, name):
    result = run_episode(decentralized, TARGETS[name], "nominal", duration=DURATION)
    assert result.status == "ok", result.reason
    assert result.metrics["final_distance"] <= 0.01


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_decentralized_reaches_geometric_optimum_with_disabled_arm(decentralized, name):
    result = run_episode(decentralized, TARGETS[name], "disabled_arm", duration=DURATION)
    assert result.status == "ok", result.reason
    assert result.metrics["optimum"] > 0.2  # the arm cannot fix the height
    assert abs(result.metrics["gap_to_optimum"]) <= 0.01


def test_injected_failures_fall_back_and_are_counted():
    controller = CentralizedMPC(fail_at=range(20, 25))
    result = run_episode(Team([controller]), TARGETS["p1"], "nominal", duration=DURATION)
    assert result.status == "ok", result.reason
    assert result.controller_stats["solver_failures_sum"] == 5
    assert result.controller_stats["fallbacks_sum"] == 5
    assert result.metrics["final_distance"] <= 0.01


def test_fallback_replays_the_shifted_plan_then_zero():
    controller = BaseMPC(fail_at={0, 2})
    controller.reset(Task(np.array([2.0, 1.0, 0.6]), 0.05, 5.0))
    first = controller.act(_obs(controller, _signals((2.0, 1.0, 0.6))))["base"]
    assert np.allclose(first, 0.0)  # no plan yet: a zero command
    assert controller.status()["fallbacks"] == 1
    second = controller.act(_obs(controller, _signals((2.0, 1.0, 0.6))))["base"]
    assert controller.status()["fallbacks"] == 0 and np.linalg.norm(second) > 0
    plan_u = controller.predicted()[0]
    third = controller.act(_obs(controller, _signals((2.0, 1.0, 0.6))))["base"]
    assert controller.status()["fallbacks"] == 1
    # the previous plan read one control step (half an MPC step) later, within the limits
    expected = LIMITS.clip_base(0.5 * (plan_u[0] + plan_u[1]), second, 0.05)
    np.testing.assert_allclose(third, expected, atol=1e-12)
    assert controller.failures == 2 and controller.fallbacks == 2


def test_solver_exception_is_a_counted_failure(monkeypatch):
    controller = ArmMPC()

    def broken(*args, **kwargs):
        raise RuntimeError("solver crashed")

    monkeypatch.setattr(controller.ocp, "solve", broken)
    result = run_episode(Team([BaseMPC(), controller]), TARGETS["p1"], duration=1.0)
    assert result.status == "ok", result.reason
    assert result.controller_stats["mpc-arm.solver_failures_sum"] == 20
    assert result.controller_stats["mpc-arm.fallbacks_sum"] == 20
    assert result.controller_stats["mpc-base.solver_failures_sum"] == 0


def test_time_limit_counts_late_solves_as_failures():
    result = run_episode(Team([CentralizedMPC(time_limit=1e-9)]), TARGETS["p1"], duration=0.5)
    assert result.status == "ok", result.reason
    assert result.controller_stats["fallbacks_sum"] == 10


@pytest.mark.parametrize("pair", [False, True])
def test_commands_respect_limits(centralized, decentralized, pair):
    """What the MPCs send is within every limit the actuation pipeline enforces: the base's
    velocity box, wheel budget and acceleration, the arm's velocity and acceleration."""
    team = decentralized if pair else centralized
    result = run_episode(team, TARGETS["p3"], "nominal", duration=3.0)
    base, arm = result.trace.commands["base"], result.trace.commands["arm"]
    sent = np.all(np.isfinite(base), axis=1)
    base, arm = base[sent], arm[sent]
    assert np.all(np.abs(base) <= LIMITS.base_velocity + 1e-9)
    assert np.all(LIMITS.wheel_load(base) <= LIMITS.wheel_speed + 1e-9)
    assert np.max(LIMITS.wheel_load(base)) > 0.99 * LIMITS.wheel_speed  # p3 is far: at speed
    steps = np.abs(np.diff(np.vstack([np.zeros(2), base]), axis=0))
    assert np.all(steps <= LIMITS.base_acceleration * 0.05 + 1e-9)
    assert np.all(np.abs(arm) <= LIMITS.arm_velocity + 1e-9)
    steps = np.abs(np.diff(np.vstack([np.zeros(7), arm]), axis=0))
    assert np.all(steps <= LIMITS.arm_acceleration * 0.05 + 1e-9)


@pytest.mark.parametrize("pair", [False, True])
def test_plans_respect_the_acceleration_and_wheel_limits(pair):
    """Every stage of every plan: each command's change within ``a_max h`` (the first within
    ``a_max Δt`` of the command sent before), the base within its wheel budget -- up to the
    QP's tolerance (OSQP, eps 1e-4)."""
    controllers = decentralized_mpc() if pair else [CentralizedMPC()]
    worst = {"rate": 0.0, "wheel": 0.0}
    for controller in controllers:
        act = controller.act

        def checked(obs, controller=controller, act=act):
            before = controller.u_last.copy()
            out = act(obs)
            u = controller.predicted()[0]
            agents = controller.agents
            accel = np.concatenate(
                [LIMITS.base_acceleration] * ("base" in agents)
                + [LIMITS.arm_acceleration] * ("arm" in agents)
            )
            change = np.abs(np.diff(np.vstack([before, u]), axis=0))
            limit = np.vstack(
                [accel * controller.control_dt, np.tile(accel * controller.step, (len(u) - 1, 1))]
            )
            worst["rate"] = max(worst["rate"], float(np.max(change - limit)))
            if "base" in agents:
                excess = LIMITS.wheel_load(u[:, :2]) - LIMITS.wheel_speed
                worst["wheel"] = max(worst["wheel"], float(np.max(excess)))
            return out

        controller.act = checked
    result = run_episode(Team(controllers), TARGETS["p3"], "nominal", duration=2.0)
    assert result.status == "ok", result.reason
    assert worst["rate"] <= 2e-3 and worst["wheel"] <= 2e-3, worst


def test_problems_bound_accelerations_and_the_wheel_budget():
    whole = problems.whole_body_problem(Weights(), horizon=3, step=0.1)
    accel = np.concatenate([LIMITS.base_acceleration, LIMITS.arm_acceleration])
    assert list(whole.rate_index) == list(range(9))
    np.testing.assert_array_equal(whole.rate_limit, accel * 0.1)
    rows, lower, upper = whole.u_rows
    u = np.array([0.5, 1.0, *np.zeros(7)])  # one side at 0.5 + 0.38 = 0.88 m/s
    assert np.max(np.abs(rows @ u)) == pytest.approx(LIMITS.wheel_load(u[:2]))
    np.testing.assert_array_equal(upper, [LIMITS.wheel_speed] * 2)
    np.testing.assert_array_equal(lower, -upper)
    arm = problems.arm_reach_problem(Weights(), horizon=3, step=0.1)
    np.testing.assert_array_equal(arm.rate_limit, LIMITS.arm_acceleration * 0.1)
    assert arm.u_rows is None
    base = problems.base_lever_problem(Weights(), horizon=3, step=0.1)
    np.testing.assert_array_equal(base.rate_limit, LIMITS.base_acceleration * 0.1)
    assert base.u_rows[0].shape == (2, 2)


@pytest.mark.parametrize("arm_alone", [False, True])
def test_a_joint_that_cannot_stop_inside_its_bound_does_not_fail_the_solve(arm_alone):
    """Joint 2 moving at 1.6 rad/s towards its lower bound, 0.15 rad away: with 7.5 rad/s^2
    it needs 0.17 rad to stop, so the joint bound gives way to the braking path (and only
    as far as it must); the solve succeeds and the arm brakes as hard as it may."""
    controller = ArmMPC() if arm_alone else CentralizedMPC()
    controller.reset(Task(np.array([1.0, 0.5, 0.6]), 0.05, 5.0))
    arm = spec.ARM_HOME.copy()
    arm[1] = LIMITS.arm_lower[1] + 0.15
    u_last = np.zeros(controller.nu)
    u_last[controller.nu - 7 + 1] = -1.6
    controller.u_last = u_last
    out = controller.act(_obs(controller, _signals((1.0, 0.5, 0.6), arm=arm)))
    assert controller.status()["solver_failures"] == 0
    assert out["arm"][1] == pytest.approx(-1.6 + LIMITS.arm_acceleration[1] * 0.05, abs=1e-3)
    q = controller.predicted()[1][:, controller.nx - 7 + 1]
    assert np.min(q) < LIMITS.arm_lower[1] + problems.JOINT_MARGIN  # gave way
    assert np.min(q) >= arm[1] - 1.6**2 / (2 * LIMITS.arm_acceleration[1]) - 0.02


def test_centralized_command_is_within_bounds_on_one_step():
    controller = CentralizedMPC()
    controller.reset(Task(np.array([3.0, 2.0, 0.3]), 0.05, 5.0))
    previous = np.zeros(9)
    for _ in range(5):
        out = controller.act(_obs(controller, _signals((3.0, 2.0, 0.3))))
        u = np.concatenate([out["base"], out["arm"]])
        assert np.all(np.abs(u[:2]) <= LIMITS.base_velocity + 1e-12)
        assert np.all(np.abs(u[:2] - previous[:2]) <= LIMITS.base_acceleration * 0.05 + 1e-12)
        assert LIMITS.wheel_load(u[:2]) <= LIMITS.wheel_speed + 1e-12
        assert np.all(np.abs(u[2:]) <= LIMITS.arm_velocity + 1e-12)
        assert np.all(np.abs(u[2:] - previous[2:]) <= LIMITS.arm_acceleration * 0.05 + 1e-12)
        previous = u


def test_ipopt_option_reaches_p1():
    result = run_episode(Team([CentralizedMPC(solver="ipopt")]), TARGETS["p1"], duration=6.0)
    assert result.status == "ok", result.reason
    assert result.metrics["final_distance"] <= 0.01
    assert result.controller_stats["iterations_sum"] > 0


@pytest.mark.parametrize("solver", ["simplex", "rti-", "rti-no-such-qp", None])
def test_unknown_solver_is_a_config_error_listing_the_accepted_names(solver):
    with pytest.raises(
        ConfigError, match=r"unknown MPC solver .*accepted: rti-hpipm, rti-osqp, .*ipopt"
    ):
        CentralizedMPC(solver=solver)
    with pytest.raises(ConfigError, match="unknown MPC solver"):
        SolverOptions(solver)


def test_the_receding_horizon_base_is_abstract():
    with pytest.raises(TypeError, match="abstract"):
        RecedingHorizonMPC()


def test_ocp_builder_on_a_scalar_integrator():
    """The transcription alone: x+ = x + u, |u| <= 1, |du| <= 0.5 (first 0.25), drive x to 1."""
    problem = OCPProblem(
        nx=1,
        nu=1,
        n_params=1,
        dynamics=lambda x, u: x + u,
        stage=lambda x, u, du, p: ca.vertcat(x - p[0], 0.1 * u),
        terminal=lambda x, p: 10 * (x - p[0]),
        horizon=5,
        u_bounds=(np.array([-1.0]), np.array([1.0])),
        x_bounds=(np.array([-np.inf]), np.array([np.inf])),
        rate_index=[0],
        rate_limit=np.array([0.5]),
    )
    ocp = MultipleShootingOCP(problem, SolverOptions("ipopt"))
    assert (ocp.nz, ocp.nw, ocp.ng) == (2, 5 * 3 + 2, 5 * 3)
    ocp.set_first_rate_limit(np.array([0.25]))
    w, ok, iterations = ocp.solve(np.zeros(ocp.nw), np.array([1.0]))
    assert ok and iterations > 0
    u, z = ocp.split(w)
    np.testing.assert_array_equal(ocp.join(u, z), w)
    assert u.shape == (5, 1) and z.shape == (6, 2)
    du = np.diff(np.concatenate([[0.0], u[:, 0]]))
    assert abs(du[0]) <= 0.25 + 1e-7 and np.all(np.abs(du) <= 0.5 + 1e-7)
    np.testing.assert_allclose(z[1:, 0], np.cumsum(u[:, 0]), atol=1e-9)  # the dynamics
    np.testing.assert_allclose(z[1:, 1], u[:, 0], atol=1e-9)  # z carries the previous u


def test_problems_use_the_shared_unicycle_and_joint_integrator():
    rng = np.random.default_rng(0)
    h = 0.1
    x, u = rng.normal(size=10), rng.normal(size=9)
    whole = problems.whole_body_problem(Weights(), horizon=3, step=h)
    expected = [*unicycle_step(x[0], x[1], x[2], u[0], u[1], h, np), *(x[3:] + h * u[2:])]
    np.testing.assert_allclose(
        np.asarray(ca.evalf(whole.dynamics(ca.DM(x), ca.DM(u)))).ravel(),
        expected,
        rtol=0,
        atol=1e-15,
    )
    base = problems.base_lever_problem(Weights(), horizon=3, step=h)
    np.testing.assert_allclose(
        np.asarray(ca.evalf(base.dynamics(ca.DM(x[:3]), ca.DM(u[:2])))).ravel(),
        expected[:3],
        rtol=0,
        atol=1e-15,
    )


def test_parameters_anchor_the_models_to_the_observation():
    """Whole body: the FK bias is round-off; base: the lever carried with the base gives back
    the observed hand; arm: the reach is the hand in the arm's own frame."""
    base, arm = np.array([0.7, -0.3, 1.1]), spec.ARM_HOME + 0.1
    signals = _signals((1.0, 0.5, 0.6), base, arm)
    x0, p = problems.whole_body_parameters(
        signals["base_pose"], signals["arm_q"], signals["ee_pos"], signals["target"]
    )
    np.testing.assert_array_equal(x0, np.concatenate([base, arm]))
    assert np.max(np.abs(p[3:])) < 1e-12
    x0, p = problems.base_lever_parameters(base, signals["ee_pos"], signals["target"])
    c, s = np.cos(base[2]), np.sin(base[2])
    hand_xy = base[:2] + np.array([[c, -s], [s, c]]) @ p[2:4]
    np.testing.assert_allclose(hand_xy, signals["ee_pos"][:2], atol=1e-12)
    x0, p = problems.arm_height_parameters(arm, signals["ee_pos"], signals["target"])
    local = Kinematics().ee_position(np.zeros(3), arm)
    np.testing.assert_allclose(p, [0.6, signals["ee_pos"][2] - local[2], *local[:2]], atol=1e-12)


def test_builds_from_import_specs():
    team = build_team("decentral.controllers.mpc:CentralizedMPC")
    assert team.centralized and team.controllers[0].agents == ("base", "arm")
    pair = build_team("decentral.controllers.mpc:decentralized_mpc", horizon=10)
    assert [c.name for c in pair.controllers] == ["mpc-base", "mpc-arm"]
    assert [c.observation_set for c in pair.controllers] == ["local", "local+start"]
    assert pair.controllers[0].horizon == 10


# --- issue 11: the 3-D arm, reachable goals, fault-aware bounds --------------------------
def test_the_3d_arm_mpc_reaches_alone_when_the_base_is_dead():
    result = run_episode(Team(decentralized_mpc()), TARGETS["p1"], "disabled_base", duration=6.0)
    assert result.status == "ok", result.reason
    assert result.metrics["optimum"] < 1e-3
    assert result.metrics["gap_to_optimum"] <= 0.02
    assert result.controller_stats["mpc-arm.arm_reaching_sum"] > 0


def test_arm_reach_parameters_turn_the_error_into_the_arm_frame():
    arm = spec.ARM_HOME + 0.1
    local = Kinematics().ee_position(np.zeros(3), arm)
    ee, target, yaw = np.array([1.0, 2.0, 0.7]), np.array([1.1, 1.9, 0.6]), 0.6
    _, p = problems.arm_reach_parameters(arm, ee, target, yaw, reach=True)
    c, s = np.cos(yaw), np.sin(yaw)
    turned = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) @ (target - ee)
    np.testing.assert_allclose(p[:3], local + turned, atol=1e-12)
    assert p[3] == 1.0 and np.allclose(p[4:], local[:2])
    assert problems.arm_reach_parameters(arm, ee, target, yaw, reach=False)[1][3] == 0.0
    # a goal out of the arm's reach is moved onto its ball, 2 mm inside
    _, far = problems.arm_reach_parameters(arm, ee, target + [2.0, 0, 0], yaw, reach=True)
    assert np.linalg.norm(far[:3] - problems.shoulder()) == pytest.approx(problems.REACH - 0.002)


def test_the_reach_ball_matches_the_model_and_the_geometric_optimum():
    """The shoulder and reach radius the MPCs aim unreachable targets with: the shoulder is
    the model's joint 2, and the optimum of a far target with the base fixed is its distance
    minus the reach."""
    import pinocchio as pin

    from decentral.faults.conditions import InitialState, get_condition
    from decentral.robot.pinocchio_model import configuration
    from decentral.task.optimum import geometric_optimum

    kinematics = Kinematics()
    pin.forwardKinematics(
        kinematics.model, kinematics.data, configuration(np.zeros(3), spec.ARM_HOME)
    )
    joint2 = kinematics.data.oMi[kinematics.model.getJointId("panda_joint2")].translation
    np.testing.assert_allclose(joint2, problems.shoulder(), atol=1e-12)
    # the shoulder sits where the description puts it: base_link, the mount, link0 -> joint 2
    assert problems.shoulder()[2] == pytest.approx(
        spec.BASE_LINK_HEIGHT + spec.ARM_MOUNT_XYZ[2] + 0.333, abs=1e-9
    )
    start = InitialState(np.zeros(3), spec.ARM_HOME.copy())
    far = np.array([0.3, 2.0, 0.7])
    expected = np.linalg.norm(far - problems.shoulder()) - problems.REACH
    assert geometric_optimum(far, get_condition("disabled_base"), start) == pytest.approx(
        expected, abs=1e-3
    )
    high = np.array([0.0, 0.0, 2.5])
    goal = problems.reachable_goal(high, np.zeros(3), base_moves=True, margin=0.002)
    assert goal[2] == pytest.approx(problems.shoulder()[2] + problems.REACH - 0.002)
    np.testing.assert_array_equal(
        problems.reachable_goal(np.array(TARGETS["p1"]), np.zeros(3), True, 0.002),
        TARGETS["p1"],
    )


@pytest.mark.parametrize("pair", [False, True])
def test_mpcs_end_at_the_optimum_for_a_target_above_all_reach(centralized, pair, monkeypatch):
    from decentral.episode import runner

    optimum = 2.5 - problems.shoulder()[2] - problems.REACH  # the reach ball, checked above
    monkeypatch.setattr(runner, "episode_optimum", lambda *args: optimum)
    team = Team(decentralized_mpc()) if pair else centralized
    result = run_episode(team, [0.0, 0.0, 2.5], "nominal", duration=20.0)
    assert abs(result.metrics["final_distance"] - optimum) <= 0.01


def test_command_bounds_can_freeze_a_command_on_every_stage():
    controller = CentralizedMPC(horizon=5)
    lower, upper = -np.ones(9), np.ones(9)
    lower[3] = upper[3] = 0.0
    controller.ocp.set_command_bounds(lower, upper)
    controller.reset(Task(np.array([1.0, 0.5, 0.6]), 0.05, 1.0))
    out = controller.act(_obs(controller, _signals((1.0, 0.5, 0.6))))
    assert out["arm"][1] == 0.0
    u, _ = controller.predicted()
    assert np.all(u[:, 3] == 0.0) and np.all(np.abs(u) <= 1.0 + 1e-9)


def test_controllers_of_one_problem_share_its_build_not_its_state(monkeypatch):
    """A sweep builds a team per episode: the symbolic OCP is built once per problem and
    copied, each copy with its own bounds and solver memory; the closed loop is the fresh
    build's, bit for bit. Casadi's plug-ins keep their memory inside the Function, so those
    OCPs are built anew."""
    from decentral.controllers.mpc import controller as mpc_controller
    from decentral.controllers.mpc.ocp import SolverOptions

    a, b = CentralizedMPC(horizon=5), CentralizedMPC(horizon=5)
    assert a.ocp.rti.f is b.ocp.rti.f  # the symbolic build, shared
    assert a.ocp.lbw is not b.ocp.lbw and a.ocp.rti.hpipm is not b.ocp.rti.hpipm
    assert CentralizedMPC(horizon=6).ocp.rti.f is not a.ocp.rti.f
    osqp = CentralizedMPC(horizon=5, solver="rti-osqp", compiled=False)
    options = SolverOptions("rti-osqp", 1, None, None, 0.0, False)
    assert mpc_controller._BUILT[osqp.problem_key(options)] is None  # each builds its own

    copied = run_episode(Team([b]), TARGETS["p2"], "disabled_arm", duration=1.0)
    monkeypatch.setattr(mpc_controller.RecedingHorizonMPC, "problem_key", lambda *_: None)
    fresh = CentralizedMPC(horizon=5)
    assert fresh.ocp.rti.f is not a.ocp.rti.f
    built = run_episode(Team([fresh]), TARGETS["p2"], "disabled_arm", duration=1.0)
    for agent in ("base", "arm"):
        np.testing.assert_array_equal(copied.trace.commands[agent], built.trace.commands[agent])


def test_an_unhashable_problem_key_builds_anew():
    weights = dataclasses.replace(Weights(), arm_effort=np.array(0.5))  # arrays do not hash
    controller = CentralizedMPC(horizon=3, weights=weights)
    assert controller.ocp.nw > 0
