import pytest
from conftest import PAPER_TARGETS

from decentral import build_team, run_episode


@pytest.mark.parametrize("controller", ["ikpi-centralized", "ikpi-decentralized"])
@pytest.mark.parametrize("label", sorted(PAPER_TARGETS))
def test_both_ikpi_controllers_reach_the_paper_targets(controller, label):
    result = run_episode(build_team(controller), PAPER_TARGETS[label], "nominal", duration=40.0)
    assert result.status == "ok"
    assert result.metrics["final_distance"] <= 0.01


@pytest.mark.parametrize("label", sorted(PAPER_TARGETS))
def test_decentralized_pair_with_disabled_arm_reaches_the_geometric_optimum(label):
    result = run_episode(build_team("ikpi-decentralized"), PAPER_TARGETS[label], "disabled_arm")
    assert result.metrics["optimum"] > 0.2  # the fault really leaves a gap
    assert abs(result.metrics["gap_to_optimum"]) <= 0.01


def test_base_never_drives_sideways_under_ikpi():
    import numpy as np

    from decentral.episode.world import World

    world = World("nominal")
    sim, velocities = world.simulator, []
    plain_step = sim.step

    def step(*args, **kwargs):  # the base's velocity in its own frame after each step
        out = plain_step(*args, **kwargs)
        vx, vy, yaw = sim.data.qvel[0], sim.data.qvel[1], sim.data.qpos[2]
        velocities.append(
            (np.cos(yaw) * vx + np.sin(yaw) * vy, -np.sin(yaw) * vx + np.cos(yaw) * vy)
        )
        return out

    sim.step = step
    run_episode(build_team("ikpi-centralized"), PAPER_TARGETS["p3"], duration=10.0, world=world)
    forward, lateral = np.abs(np.array(velocities)).T
    assert forward.max() > 0.3
    # the no-slip servo acts once per physics step: creep below 0.5 % (kinematic docstring)
    assert lateral.max() <= 5e-3 * forward.max()


def test_an_ik_solver_failure_is_counted_and_the_episode_goes_on(monkeypatch):
    import mink

    from decentral.controllers import ikpi

    calls = {"n": 0}
    real = ikpi._MinkIK.solve

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] % 3 == 0:
            raise mink.NoSolutionFound("daqp")
        return real(*args, **kwargs)

    monkeypatch.setattr(ikpi._MinkIK, "solve", flaky)
    result = run_episode(build_team("ikpi-centralized"), PAPER_TARGETS["p1"], duration=10.0)
    assert result.status == "ok"
    assert result.controller_stats["ik_failures_sum"] == calls["n"] // 3 > 0
    assert result.metrics["final_distance"] < 0.05  # it still gets there


def test_a_target_out_of_any_reach_is_a_result_not_a_crash():
    result = run_episode(build_team("ikpi-decentralized"), [1.0, 0.0, 3.0], duration=10.0)
    assert result.status == "ok"
    assert result.metrics["optimum"] > 1.0  # the model says: unreachable by this much
    assert result.metrics["final_distance"] >= result.metrics["optimum"] - 1e-6
    assert not result.metrics["success"] and not result.metrics["diverged"]


# --- issue 11: the posture artifact, locked joints, the 3-D arm -------------------------
# a quick-scenario episode (p3, repetition 2): its perturbed start leaves the arm far from home
P3_REP2 = ((-1.991, -0.97, 0.575), 1241756798)


def test_damping_fixes_the_posture_fixed_point_under_perturbed_start():
    """The legacy gain-1 posture task plans a homing motion of the dead arm every step and
    the base cancels its predicted effect: a false fixed point far from the optimum. The
    damping task has no such pull."""
    target, seed = P3_REP2
    fixed = run_episode(build_team("ikpi-centralized"), target, "perturbed_start", seed, 10.0)
    legacy = run_episode(
        build_team("ikpi-centralized-legacy"), target, "perturbed_start", seed, 10.0
    )
    assert fixed.metrics["gap_to_optimum"] <= 0.01
    assert legacy.metrics["gap_to_optimum"] > 0.3


@pytest.mark.parametrize("controller", ["ikpi-centralized", "ikpi-decentralized"])
def test_both_ikpi_reach_with_a_locked_elbow(controller):
    result = run_episode(build_team(controller), PAPER_TARGETS["p1"], "locked_elbow", duration=10)
    assert result.metrics["gap_to_optimum"] <= 0.01


def test_the_legacy_posture_stalls_with_a_locked_elbow():
    result = run_episode(build_team("ikpi-centralized-legacy"), PAPER_TARGETS["p1"],
                         "locked_elbow", duration=10)  # fmt: skip
    assert result.metrics["gap_to_optimum"] > 0.1


def test_the_3d_arm_reaches_alone_when_the_base_is_dead():
    result = run_episode(build_team("ikpi-decentralized"), PAPER_TARGETS["p1"], "disabled_base",
                         duration=10.0)  # fmt: skip
    assert result.metrics["optimum"] < 1e-3  # p1 is within the arm's reach
    assert result.metrics["gap_to_optimum"] <= 0.02
    assert result.controller_stats["ikpi-arm.arm_reaching_sum"] > 0
    height = run_episode(build_team("ikpi-decentralized-height"), PAPER_TARGETS["p1"],
                         "disabled_base", duration=10.0)  # fmt: skip
    assert height.metrics["gap_to_optimum"] > 0.3  # the height-only arm leaves the plane


def test_the_3d_arm_leaves_the_plane_to_a_working_base():
    """Nominal: the arm reaches in 3-D only once the base has stopped moving the hand."""
    result = run_episode(build_team("ikpi-decentralized"), PAPER_TARGETS["p2"], duration=10.0)
    assert result.metrics["final_distance"] <= 0.01
    reaching = result.trace.status["ikpi-arm.arm_reaching"]
    assert reaching[:20].sum() == 0  # not while the base drives (the first second)


@pytest.mark.parametrize("start", [(0.0, 0.0, 0.0), (0.8, -0.6, 2.0)])
def test_the_arm_estimates_the_base_yaw_from_its_own_observations(start):
    import numpy as np

    from decentral.control.interface import Task
    from decentral.controllers.fdi import HandMotionObserver
    from decentral.episode.world import World

    target = np.array(PAPER_TARGETS["p3"])  # from the origin the base turns by ~150 degrees
    world, observer = World("nominal"), HandMotionObserver()
    team = build_team("ikpi-decentralized-height")
    now = world.reset(target, base_pose=np.array(start))
    team.reset(Task(target, world.control_dt, 10.0))
    errors, turned = [], 0.0
    for _ in range(200):
        o = now.observed
        observer.update(o["arm_q"], o["ee_pos"], o["base_start"])
        yaw = now.true["base_pose"][2]
        errors.append(abs(np.arctan2(np.sin(observer.yaw - yaw), np.cos(observer.yaw - yaw))))
        turned = max(turned, abs(np.arctan2(np.sin(yaw - start[2]), np.cos(yaw - start[2]))))
        now = world.step(team.act(now.observed))
    assert max(errors) < 0.05 and turned > 1.0


# the geometric optimum of (0, 0, 2.5) in nominal: its height above the highest point the
# hand reaches, the shoulder's height plus the arm's reach (tests/controllers/test_mpc.py
# checks both against decentral.task.optimum, which takes seconds for an unreachable
# target: the episodes here skip it)
HIGH = [0.0, 0.0, 2.5]


def _high_optimum() -> float:
    from decentral.controllers.mpc import problems

    return HIGH[2] - (float(problems.shoulder()[2]) + problems.REACH)


@pytest.mark.parametrize("name", ["ikpi-centralized", "ikpi-decentralized"])
def test_every_ikpi_ends_at_the_optimum_for_a_target_above_all_reach(name, monkeypatch):
    from decentral.episode import runner

    optimum = _high_optimum()
    monkeypatch.setattr(runner, "episode_optimum", lambda *args: optimum)
    result = run_episode(build_team(name), HIGH, duration=20.0)
    assert abs(result.metrics["final_distance"] - optimum) <= 0.01


def test_when_the_rate_limits_leave_no_solution_the_ik_solves_without_them(monkeypatch):
    import mink

    from decentral.controllers import ikpi, mink_qp

    real = mink_qp.CachedQP.solve
    seen = []

    def strict(qp, dt):
        rated = any(isinstance(limit, ikpi.CommandRateLimit) for limit in qp.terms[1])
        seen.append(rated)
        if rated:
            raise mink.NoSolutionFound("daqp")
        return real(qp, dt)

    monkeypatch.setattr(mink_qp.CachedQP, "solve", strict)
    result = run_episode(build_team("ikpi-centralized"), PAPER_TARGETS["p1"], duration=5.0)
    assert result.controller_stats["ik_failures_sum"] == 0
    assert seen[:2] == [True, False]
    assert result.metrics["final_distance"] < 0.05


def test_the_ik_plans_within_the_acceleration_limits_and_the_wheel_budget():
    import numpy as np

    from decentral.robot import LIMITS

    result = run_episode(build_team("ikpi-centralized"), PAPER_TARGETS["p3"], duration=5.0)
    commands = result.trace.commands
    base, arm = commands["base"], commands["arm"]
    base, arm = base[np.isfinite(base).all(axis=1)], arm[np.isfinite(arm).all(axis=1)]
    dt = 0.05
    assert np.all(np.abs(np.diff(arm, axis=0)) <= LIMITS.arm_acceleration * dt + 1e-6)
    assert np.all(np.abs(np.diff(base, axis=0)) <= LIMITS.base_acceleration * dt + 1e-6)
    assert np.all(LIMITS.wheel_load(base) <= LIMITS.wheel_speed + 1e-6)


# --- issue 30: the IK's QP built from cached constant parts ------------------------------


def _iks():
    """The _MinkIK of each IK-PI flavour: whole body (damping, legacy posture), frozen base."""
    from decentral.controllers import ikpi

    return {
        "centralized": ikpi.CentralizedIKPI().ik,
        "legacy": ikpi.LegacyCentralizedIKPI().ik,
        "arm": ikpi.ArmIKPI().reach_ik,
        "arm-height": ikpi.HeightArmIKPI().ik,
    }


def _bare_solve_ik(ik, limits, dt):
    import mink

    from decentral.controllers import ikpi

    return mink.solve_ik(
        ik.configuration,
        [ik.ee_task, ik.posture_task],
        dt,
        ikpi.SOLVER,
        damping=ikpi.DAMPING,
        limits=limits,
        constraints=ik.constraints,
    )


def _random_step(ik, rng):
    """A random state, desired velocity and last command (some rate windows infeasible)."""
    import numpy as np

    from decentral.robot import LIMITS

    low, high = ik.model.jnt_range[3:].T
    pose = np.array([*rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi)])
    arm_q = rng.uniform(low + 0.01, high - 0.01)
    ik.rate.arm_previous = rng.uniform(-1, 1, 7) * LIMITS.arm_velocity
    ik.rate.base_previous = rng.uniform(-1, 1, 2) * LIMITS.base_velocity * 0.5
    if rng.uniform() < 0.3:  # a joint at its limit, coming at full speed: no way to stop
        joint = rng.integers(7)
        arm_q[joint] = high[joint] - 1e-4
        ik.rate.arm_previous[joint] = LIMITS.arm_velocity[joint]
    return pose, arm_q, rng.normal(scale=0.5, size=3)


@pytest.mark.parametrize("flavour", ["centralized", "legacy", "arm", "arm-height"])
def test_the_cached_qp_solves_to_mink_solve_iks_bits(flavour):
    """The cached QP's solution equals a fresh mink.solve_ik's on the same terms, to the
    bit, with and without the rate limit (the fallback when its windows are infeasible)."""
    import mink
    import numpy as np

    ik, rng, dt = _iks()[flavour], np.random.default_rng(3), 0.05
    ik.reset(dt)
    fallbacks = 0
    for _ in range(60):
        pose, arm_q, u = _random_step(ik, rng)
        before = ik.rate.arm_previous, ik.rate.base_previous
        qdot = ik.solve(pose, arm_q, u, dt)
        ik.rate.arm_previous, ik.rate.base_previous = before  # the windows solve() had
        try:
            expected = _bare_solve_ik(ik, [*ik.limits, ik.rate], dt)
        except mink.NoSolutionFound:
            expected = _bare_solve_ik(ik, ik.limits, dt)
            fallbacks += 1
        assert np.array_equal(qdot, expected)
    assert set(ik._qps) == {True, False}  # both QPs were used: with and without the rate
    assert all(qp is not None for qp in ik._qps.values())
    assert 0 < fallbacks < 60


def test_the_cached_qp_is_the_qp_mink_and_qpsolvers_build():
    """H, c and daqp's [G; A], bounds and senses equal those mink.build_ik and qpsolvers
    assemble, to the bit (signed zeros included)."""
    from ctypes import c_int

    import mink
    import numpy as np

    from decentral.controllers import ikpi

    ik, rng, dt = _iks()["centralized"], np.random.default_rng(5), 0.05
    ik.reset(dt)
    for _ in range(10):
        ik.solve(*_random_step(ik, rng), dt)
        qp = ik._qps[True]
        limits = [*ik.limits, ik.rate]
        H, c, A, upper, lower, sense = qp.assemble(dt)
        problem = mink.build_ik(
            ik.configuration, [ik.ee_task, ik.posture_task], dt, ikpi.DAMPING, limits,
            ik.constraints,
        )  # fmt: skip
        rows = len(problem.h)
        expected = {
            "H": problem.P,
            "c": problem.q,
            "A": np.vstack([problem.G, problem.A]),
            "upper": np.hstack([problem.h, problem.b]),
            "lower": np.full(rows + len(problem.b), -1e30),
            "sense": np.array([0] * rows + [5] * len(problem.b), dtype=c_int),
        }
        got = {"H": H, "c": c, "A": A, "upper": upper, "lower": lower, "sense": sense}
        for name, value in expected.items():
            assert np.array_equal(got[name], value), name
            assert np.array_equal(np.signbit(got[name]), np.signbit(value)), name


def test_a_replaced_limit_or_constraint_rebuilds_the_cached_qp():
    """FaultAwareIKPI replaces the IK's limits and constraints when a verdict changes: the
    cache sees new objects and builds a new QP on them."""
    import mink
    import numpy as np

    from decentral.controllers import ikpi
    from decentral.robot import spec

    ik, rng, dt = _iks()["centralized"], np.random.default_rng(7), 0.05
    ik.reset(dt)
    step = _random_step(ik, rng)
    ik.solve(*step, dt)
    first = ik._qps[True]
    slow = {j: 0.01 for j in (*spec.BASE_JOINTS, *spec.ARM_JOINTS)}
    ik.limits = [mink.ConfigurationLimit(ik.model), mink.VelocityLimit(ik.model, slow)]
    base_dofs = [ik.model.joint(n).dofadr[0] for n in spec.BASE_JOINTS]
    ik.constraints = [mink.DofFreezingTask(ik.model, dof_indices=base_dofs)]
    assert not first.matches([ik.ee_task, ik.posture_task], [*ik.limits, ik.rate], ik.constraints)
    ik.rate.reset()
    qdot = ik.solve(*step[:2], step[2], dt)
    assert ik._qps[True] is not first
    assert np.max(np.abs(qdot)) <= 0.01 + 1e-9  # the new velocity limit holds
    assert np.all(np.abs(qdot[:3]) <= 1e-12)  # the frozen base
    ik.rate.reset()
    assert np.array_equal(qdot, _bare_solve_ik(ik, [*ik.limits, ik.rate], dt))
    assert ikpi.mink_qp.build(ik.configuration, [ik.ee_task], ik.limits, [], 0.0, "osqp") is None


def test_unknown_terms_fall_back_to_mink_solve_ik():
    import mink
    import numpy as np

    from decentral.controllers import mink_qp

    class Wider(mink.ConfigurationLimit):
        pass

    ik, dt = _iks()["centralized"], 0.05
    ik.reset(dt)
    ik.limits = [Wider(ik.model), ik.limits[1]]
    assert mink_qp.build(ik.configuration, [ik.ee_task], ik.limits, [], 0.0, "daqp") is None
    pose, arm_q, u = _random_step(ik, np.random.default_rng(9))
    ik.rate.reset()
    qdot = ik.solve(pose, arm_q, u, dt)
    assert ik._qps[True] is None  # mink.solve_ik built the QP
    ik.rate.reset()
    assert np.array_equal(qdot, _bare_solve_ik(ik, [*ik.limits, ik.rate], dt))


@pytest.mark.parametrize("with_base", [True, False])
def test_the_rate_limits_refill_gives_the_full_fills_numbers(with_base):
    import numpy as np

    from decentral.controllers.ikpi import CommandRateLimit
    from decentral.robot import mujoco_model as mjm

    limit = CommandRateLimit(mjm.shared_model(), 0.05, with_base=with_base)
    limit.arm_previous, limit.base_previous = np.linspace(-1, 1, 7), np.array([0.3, -0.2])
    G, h = np.empty((limit.rows, limit.nv)), np.empty(limit.rows)
    fresh_G, fresh_h = G.copy(), h.copy()
    limit.fill_qp_inequalities(G, h, 0.3, 1.0)
    for yaw in (-2.9, -0.0, 1.2, np.pi / 2):
        limit.refill_qp_inequalities(G, h, yaw, 0.05)
        limit.fill_qp_inequalities(fresh_G, fresh_h, yaw, 0.05)
        for got, expected in ((G, fresh_G), (h, fresh_h)):
            assert np.array_equal(got, expected)
            assert np.array_equal(np.signbit(got), np.signbit(expected))


def test_the_cached_qp_logs_a_joint_out_of_range_as_mink_does(caplog):
    """solve_ik's check_limits(safety_break=False) logs such a joint at debug level only."""
    import logging

    import numpy as np

    from decentral.robot import spec

    ik, dt = _iks()["centralized"], 0.05
    ik.reset(dt)
    arm_q = np.array(spec.ARM_HOME, dtype=float)
    with caplog.at_level(logging.DEBUG, logger="mink"):
        ik.solve(np.zeros(3), arm_q, np.zeros(3), dt)
        assert not caplog.records
        arm_q[3] = 0.0  # the elbow's range ends at -0.07 rad
        ik.solve(np.zeros(3), arm_q, np.zeros(3), dt)
    assert ik._qps[True] is not None
    assert any("outside of its limits" in r.getMessage() for r in caplog.records)


def test_bench_ikpi_times_the_act_against_solve_ik_on_the_same_qp():
    from decentral.controllers import bench

    out = bench.ikpi_overhead(steps=10)
    assert out["goal"] == bench.IKPI_GOAL == 1.2
    for key in ("ikpi_step_us", "bare_solve_ik_us", "bare_solve_ik_mink_limits_us",
                "cached_solve_us"):  # fmt: skip
        assert out[key] > 0
    # the same quotient; the microseconds are the seconds times 1e6, rounded apart
    assert out["ratio"] == pytest.approx(out["ikpi_step_us"] / out["bare_solve_ik_us"], rel=1e-12)


def test_a_copied_ikpi_builds_its_own_cached_qp():
    """The cache's fills hold views of its buffers: a pickled or deep-copied controller
    drops it and builds its own, solving to the original's bits."""
    import copy
    import pickle

    import numpy as np

    from decentral.controllers.ikpi import CentralizedIKPI

    controller, rng, dt = CentralizedIKPI(), np.random.default_rng(11), 0.05
    ik = controller.ik
    ik.reset(dt)
    ik.solve(*_random_step(ik, rng), dt)
    for twin in (copy.deepcopy(controller).ik, pickle.loads(pickle.dumps(controller)).ik):
        assert twin.cached_qp() is None
        step = _random_step(ik, rng)
        twin.rate.arm_previous = ik.rate.arm_previous.copy()
        twin.rate.base_previous = ik.rate.base_previous.copy()
        assert np.array_equal(twin.solve(*step, dt), ik.solve(*step, dt))
        assert twin.cached_qp() is not ik.cached_qp() is not None
    with pytest.raises(TypeError, match="not copied"):
        copy.deepcopy(ik.cached_qp())
