"""The compiled MPC path: same closed loop as the interpreted one, cached, falls back cleanly;
the RTI split into preparation and feedback computes what the unsplit step computes."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import warnings

import casadi
import numpy as np
import pytest

from decentral.control.interface import Task, Team
from decentral.control.observability import Observation, get_observation_set
from decentral.controllers.mpc import (
    CentralizedMPC,
    compiled,
    decentralized_mpc,
    problems,
    rti,
    structured,
)
from decentral.controllers.mpc.ocp import MultipleShootingOCP, SolverOptions
from decentral.episode.runner import run_episode
from decentral.robot import LIMITS, Kinematics, spec

TARGETS = {"p1": (0.4, -0.6, 0.5), "p2": (0.3, 2.0, 0.7), "p3": (-2.0, -1.0, 0.4)}
DURATION = 4.0  # s: both paths are well into the approach (they settle within ~5 s)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """A private cache, compiled into once for the module (-O1)."""
    with pytest.MonkeyPatch.context() as mp:
        root = tmp_path_factory.mktemp("decentral-cache")
        mp.setenv("DECENTRAL_CACHE", str(root))
        mp.setenv("DECENTRAL_MPC_CFLAGS", "-O1")
        yield root / "mpc"


@pytest.fixture(scope="module")
def compiled_mpc(cache) -> CentralizedMPC:
    controller = CentralizedMPC(compiled=True)
    assert controller.ocp.compiled, "gcc is expected on the test machines"
    return controller


def _libraries(cache) -> list:
    return sorted(p.name for p in cache.glob("*.so"))


@pytest.mark.parametrize("solver", ["rti-hpipm", "rti-osqp"])
@pytest.mark.parametrize("name", sorted(TARGETS))
def test_compiled_and_interpreted_closed_loops_agree(compiled_mpc, name, solver):
    """Fresh controllers (the QP solver's memory carries ~1e-9 from episode to episode); the
    default (``rti-hpipm``: the QP data compiled or not, HPIPM called the same way) and
    ``rti-osqp`` (the OSQP call generated as C, or casadi's plug-in)."""
    fresh = CentralizedMPC(solver=solver, compiled=True)  # from the cache
    assert fresh.ocp.compiled
    fast = run_episode(Team([fresh]), TARGETS[name], "nominal", duration=DURATION)
    interpreted = CentralizedMPC(solver=solver, compiled=False)
    assert not interpreted.ocp.compiled
    slow = run_episode(Team([interpreted]), TARGETS[name], "nominal", duration=DURATION)
    assert fast.status == slow.status == "ok"
    assert fast.controller_stats["solver_failures_sum"] == 0
    assert abs(fast.metrics["final_distance"] - slow.metrics["final_distance"]) <= 1e-6
    for agent in ("base", "arm"):
        np.testing.assert_allclose(
            fast.trace.commands[agent], slow.trace.commands[agent], rtol=0, atol=1e-12
        )
    assert fast.metrics["final_distance"] <= 0.01


def test_a_second_construction_loads_the_cache(compiled_mpc, cache, monkeypatch):
    before = _libraries(cache)
    assert before and not list(cache.glob(".*.c"))  # no temporary left behind

    def no_compiler(*args, **kwargs):
        raise AssertionError("compiled again")

    monkeypatch.setattr(compiled.subprocess, "run", no_compiler)
    again = CentralizedMPC(compiled=True)
    assert again.ocp.compiled and not again.ocp.rti.compiled_now
    assert _libraries(cache) == before


def test_without_a_compiler_the_interpreted_path_runs_with_one_notice(
    tmp_path, monkeypatch, recwarn
):
    monkeypatch.setenv("DECENTRAL_CACHE", str(tmp_path))  # empty: it would have to compile
    monkeypatch.setenv("DECENTRAL_CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setattr(compiled, "_issued", set())
    controller = CentralizedMPC(horizon=5, compiled=True)
    notices = [w for w in recwarn if issubclass(w.category, compiled.CompiledMPCWarning)]
    assert len(notices) == 1
    message = str(notices[0].message)
    assert "no C compiler" in message and "interpreted" in message and "\n" not in message
    assert not controller.ocp.compiled
    with warnings.catch_warnings():
        warnings.simplefilter("error", compiled.CompiledMPCWarning)
        CentralizedMPC(horizon=5, compiled=True)  # said once is enough
    result = run_episode(Team([controller]), TARGETS["p1"], duration=1.0)
    assert result.status == "ok" and result.controller_stats["solver_failures_sum"] == 0


def test_a_failing_compiler_falls_back_too(tmp_path, monkeypatch):
    monkeypatch.setenv("DECENTRAL_CACHE", str(tmp_path))
    monkeypatch.setenv("DECENTRAL_CC", "false")  # exists, always fails
    monkeypatch.setattr(compiled, "_issued", set())
    with pytest.warns(compiled.CompiledMPCWarning, match="failed"):
        controller = CentralizedMPC(horizon=5, compiled=True)
    assert not controller.ocp.compiled


def test_parallel_workers_share_one_library(tmp_path):
    """Two processes building the same (small) Function at once: one library, both load it."""
    script = textwrap.dedent(
        f"""
        import casadi as ca, numpy as np, os
        os.environ["DECENTRAL_CACHE"] = {str(tmp_path)!r}
        from decentral.controllers.mpc import compiled
        x = ca.SX.sym("x", 2)
        f = ca.Function("twice", [x], [2 * x])
        (g,), _ = compiled.load([f], "mpc_test")
        out = np.zeros(2)
        assert g([np.array([1.0, 2.0])], [out]) == 0 and list(out) == [2.0, 4.0]
        """
    )
    workers = [subprocess.Popen([sys.executable, "-c", script]) for _ in range(2)]
    assert [w.wait(timeout=120) for w in workers] == [0, 0]
    assert len(list((tmp_path / "mpc").glob("*.so"))) == 1
    assert not list((tmp_path / "mpc").glob(".*.so"))


def test_the_split_assembles_the_unsplit_qp_data():
    """Preparation (what the measurement does not touch) + feedback (z0, p) = the whole
    linearisation of the unsplit step, bit for bit."""
    problem = problems.whole_body_problem(problems.Weights(), horizon=6, step=0.1)
    ocp = MultipleShootingOCP(problem, SolverOptions(compiled=False))
    f = ocp.rti.f
    rng = np.random.default_rng(3)
    w, p = 0.3 * rng.normal(size=ocp.nw), rng.normal(size=6)
    hess, grad, jac_g, gv = ocp.qp_data(w, p)
    ocp.rti.prepare(w + 0.0)  # the feedback below changes z0 and p only
    moved = w.copy()
    moved[: ocp.nz] += 0.1
    ocp.rti.prepare(np.concatenate([moved[: ocp.nz], w[ocp.nz :]]))
    fixed = ocp.rti.prepared
    data = f.assemble(fixed, np.asarray(f.measure(w, p, fixed[: f.n_jac])).ravel())
    np.testing.assert_array_equal(data["h"], np.asarray(hess.nonzeros()))
    np.testing.assert_array_equal(data["g"], np.asarray(grad).ravel())
    np.testing.assert_array_equal(data["a"], np.asarray(jac_g.nonzeros()))
    np.testing.assert_array_equal(data["c"], np.asarray(gv).ravel())
    assert f.n_measured < f.n_fixed  # most of the work is prepared ahead


def test_preparing_ahead_changes_nothing(monkeypatch):
    """A controller that prepares after each command and one that linearises everything in
    the feedback phase (preparation switched off) send the same commands, bit for bit."""
    ahead, inline = CentralizedMPC(compiled=False), CentralizedMPC(compiled=False)
    monkeypatch.setattr(inline, "_prepare_next", lambda: 0.0)
    a = run_episode(Team([ahead]), TARGETS["p2"], duration=1.5)
    b = run_episode(Team([inline]), TARGETS["p2"], duration=1.5)
    for agent in ("base", "arm"):
        np.testing.assert_array_equal(a.trace.commands[agent], b.trace.commands[agent])


def test_a_stale_preparation_is_redone(compiled_mpc):
    """New command bounds between steps (as ``mpc-fdi`` sets them) invalidate the prepared
    warm start: the step equals the interpreted controller's, which does the same."""
    task = Task(np.array([1.0, 0.5, 0.6]), 0.05, 1.0)
    fast, fresh = CentralizedMPC(compiled=True), CentralizedMPC(compiled=False)
    for controller in (fast, fresh):
        controller.reset(task)
        controller.act(_obs(controller, _signals((1.0, 0.5, 0.6))))
    lower, upper = -np.ones(9), np.ones(9)
    lower[4] = upper[4] = 0.0
    outs = []
    for controller in (fast, fresh):
        controller.ocp.set_command_bounds(lower, upper)
        outs.append(controller.act(_obs(controller, _signals((1.0, 0.5, 0.6)))))
        controller.ocp.set_command_bounds(*problems_bounds())
    np.testing.assert_array_equal(outs[0]["arm"], outs[1]["arm"])
    assert outs[0]["arm"][2] == 0.0


def problems_bounds():
    bound = np.concatenate([LIMITS.base_velocity, LIMITS.arm_velocity])
    return -bound, bound


def _signals(target):
    base, arm = np.zeros(3), spec.ARM_HOME.copy()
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


def test_both_phases_are_in_the_status_and_the_results(compiled_mpc):
    result = run_episode(Team([compiled_mpc]), TARGETS["p1"], duration=0.5)
    feedback = np.asarray(result.trace.status["feedback_time"])
    preparation = np.asarray(result.trace.status["preparation_time"])
    steps = np.isfinite(feedback)
    assert steps.sum() == 10 and np.all(feedback[steps] > 0) and np.all(preparation[steps] > 0)
    assert result.timing["feedback_time_sum"] == pytest.approx(np.sum(feedback[steps]))
    status = compiled_mpc.status()
    assert {"feedback_time", "preparation_time", "solve_time"} <= set(status)
    exact = CentralizedMPC(solver="ipopt")
    run_episode(Team([exact]), TARGETS["p1"], duration=0.2)
    assert exact.status()["preparation_time"] == 0.0 and not exact.ocp.compiled


@pytest.mark.parametrize("solver", ["rti-hpipm", "rti-osqp"])
def test_a_deep_copy_gets_its_own_solver_memory(compiled_mpc, solver):
    import copy

    original = CentralizedMPC(solver=solver, compiled=True)
    twin = copy.deepcopy(original)
    memory = "hpipm" if solver == "rti-hpipm" else "_qp"
    assert twin.ocp.compiled
    assert getattr(twin.ocp.rti, memory) is not getattr(original.ocp.rti, memory)
    a = run_episode(Team([CentralizedMPC(solver=solver)]), TARGETS["p1"], duration=1.0)
    b = run_episode(Team([twin]), TARGETS["p1"], duration=1.0)
    assert a.metrics["final_distance"] == pytest.approx(b.metrics["final_distance"], abs=1e-9)


def test_controllers_come_and_go(cache):
    """The last instance of a shape gone, the next one still gets a sound solver memory (a
    subprocess: a fault here is a segmentation fault)."""
    script = textwrap.dedent(
        """
        import gc
        from decentral.controllers.mpc import CentralizedMPC
        from decentral.control.interface import Team
        from decentral.episode.runner import run_episode
        for _ in range(3):
            controller = CentralizedMPC(horizon=3, compiled=True)
            assert controller.ocp.compiled
            run_episode(Team([controller]), (0.4, -0.6, 0.5), duration=0.3)
            del controller
            gc.collect()
        """
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=300)
    assert done.returncode == 0, done.stderr.decode()[-500:]


# --- HPIPM on the QP's stage structure (rti-hpipm, the default) -------------------------
def test_the_default_is_hpipm_on_the_stage_structure(compiled_mpc):
    assert isinstance(compiled_mpc.ocp.rti, rti.HpipmRTI) and compiled_mpc.ocp.compiled
    result = run_episode(Team([CentralizedMPC()]), TARGETS["p2"], duration=1.0)
    assert 0 < result.controller_stats["iterations_sum"] <= 50 * 20  # HPIPM's own count


def test_hpipm_solves_the_qp_osqp_solves(cache):
    """One RTI QP mid-approach (p3, after 1 s), solved by both paths and by qpOASES (an
    active-set method, exact to rounding) as the reference: HPIPM's step is feasible to 1e-9
    and optimal to 1e-5 of the cost, OSQP's (eps 1e-4) to 1e-3; their first commands agree
    to a few mrad/s. (The QP is flat in some directions: steps of equal cost differ more.)"""
    controllers = {}
    for solver in ("rti-osqp", "rti-hpipm"):
        controllers[solver] = CentralizedMPC(solver=solver, compiled=True)
        run_episode(Team([controllers[solver]]), TARGETS["p3"], duration=1.0)
    ocp = controllers["rti-osqp"].ocp
    w0 = controllers["rti-osqp"].plan.copy()
    p = np.concatenate([TARGETS["p3"], np.zeros(3)])
    lbw, ubw = ocp.lbw.copy(), ocp.ubw.copy()
    lbw[: ocp.nz] = ubw[: ocp.nz] = w0[: ocp.nz]
    ocp._give_way(w0[: ocp.nz], lbw, ubw)
    hess, grad, jac_g, gv = ocp.qp_data(w0, p)
    reference_qp = casadi.conic(
        "reference", "qpoases", {"h": hess.sparsity(), "a": jac_g.sparsity()},
        {"printLevel": "none"},
    )  # fmt: skip
    sol = reference_qp(
        h=hess, g=grad, a=jac_g, lba=ocp.lbg - gv, uba=ocp.ubg - gv, lbx=lbw - w0, ubx=ubw - w0
    )
    assert reference_qp.stats()["success"]
    h, g = np.asarray(casadi.DM(hess).full()), np.asarray(grad).ravel()
    a, c = np.asarray(casadi.DM(jac_g).full()), np.asarray(gv).ravel()

    def cost(dw):
        return 0.5 * dw @ h @ dw + g @ dw

    best = cost(np.asarray(sol["x"]).ravel())
    w_osqp, ok_osqp, _ = ocp.solve(w0, p)
    w_hpipm, ok_hpipm, iterations = controllers["rti-hpipm"].ocp.solve(w0, p)
    assert ok_osqp and ok_hpipm and 0 < iterations <= 50
    dw = controllers["rti-hpipm"].ocp.rti.hpipm.dw
    rows = a @ dw + c
    assert np.all(rows >= ocp.lbg - 1e-9) and np.all(rows <= ocp.ubg + 1e-9)
    assert np.all(w0 + dw >= lbw - 1e-9) and np.all(w0 + dw <= ubw + 1e-9)
    assert cost(dw) - best <= 1e-5 * abs(best)
    assert cost(w_osqp - w0) - best <= 1e-3 * abs(best)
    u = slice(ocp.nz, ocp.nz + ocp.nu)
    assert np.max(np.abs(w_hpipm[u] - w_osqp[u])) <= 5e-3


@pytest.mark.parametrize("pair", [False, True])
def test_hpipm_and_osqp_reach_the_same_targets(cache, pair):
    """The closed loop of the HPIPM path against the default's: both reach p1-p3 in 10 s,
    their final distances within a millimetre of each other."""
    for target in TARGETS.values():
        finals = []
        for solver in ("rti-osqp", "rti-hpipm"):
            controllers = (
                decentralized_mpc(solver=solver) if pair else [CentralizedMPC(solver=solver)]
            )
            result = run_episode(Team(controllers), target, "nominal", duration=10.0)
            assert result.status == "ok"
            assert sum(v for k, v in result.controller_stats.items() if "failures" in k) == 0
            finals.append(result.metrics["final_distance"])
        assert max(finals) <= 0.01 and abs(finals[0] - finals[1]) <= 1e-3, finals


def test_hpipm_keeps_frozen_commands_and_copies_get_their_own_workspace(cache):
    import copy

    controller = CentralizedMPC(solver="rti-hpipm", horizon=5)
    lower, upper = -np.ones(9), np.ones(9)
    lower[3] = upper[3] = 0.0
    controller.ocp.set_command_bounds(lower, upper)
    twin = copy.deepcopy(controller)
    assert twin.ocp.rti.hpipm is not controller.ocp.rti.hpipm
    for c in (controller, twin):
        c.reset(Task(np.array([1.0, 0.5, 0.6]), 0.05, 1.0))
    outs = [c.act(_obs(c, _signals((1.0, 0.5, 0.6)))) for c in (controller, twin)]
    assert outs[0]["arm"][1] == 0.0 and controller.status()["solver_failures"] == 0
    np.testing.assert_array_equal(outs[0]["arm"], outs[1]["arm"])
    assert np.all(controller.predicted()[0][:, 3] == 0.0)


def test_a_qp_without_stage_structure_is_refused():
    problem = problems.whole_body_problem(problems.Weights(), horizon=3, step=0.1)
    ocp = MultipleShootingOCP(problem, SolverOptions(compiled=False))
    f = ocp.rti.f
    dense = casadi.Sparsity.dense(ocp.nw, ocp.nw)  # a Hessian coupling every stage
    values = np.ones(f.a_sparsity.nnz())
    with pytest.raises(structured.StructureError, match="couples two stages"):
        structured.StageLayout(
            ocp.N, ocp.nx, ocp.nz, ocp.nu, 11, dense, f.a_sparsity, values, ocp.lbw, ocp.ubw
        )


def test_without_a_compiler_hpipm_falls_back_to_casadis_plugin(tmp_path, monkeypatch):
    monkeypatch.setenv("DECENTRAL_CACHE", str(tmp_path))
    monkeypatch.setenv("DECENTRAL_CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setattr(compiled, "_issued", set())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        controller = CentralizedMPC(solver="rti-hpipm", horizon=5)
    notices = [w for w in caught if issubclass(w.category, compiled.CompiledMPCWarning)]
    assert len(notices) == 1 and "hpipm plug-in" in str(notices[0].message)
    assert not isinstance(controller.ocp.rti, rti.HpipmRTI) and not controller.ocp.compiled
