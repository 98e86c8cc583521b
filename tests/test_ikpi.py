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

    result = run_episode(build_team("ikpi-centralized"), PAPER_TARGETS["p3"], duration=10.0)
    pose = result.trace.base_pose
    step = np.diff(pose[:, :2], axis=0)
    yaw = 0.5 * (pose[1:, 2] + pose[:-1, 2])
    lateral = -np.sin(yaw) * step[:, 0] + np.cos(yaw) * step[:, 1]
    travel = np.linalg.norm(step, axis=1)
    assert np.all(np.abs(lateral) <= 0.01 * travel + 1e-6)


def test_an_ik_solver_failure_is_counted_and_the_episode_goes_on(monkeypatch):
    import mink

    from decentral.controllers import ikpi

    calls = {"n": 0}
    real = mink.solve_ik

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] % 3 == 0:
            raise mink.NoSolutionFound("daqp")
        return real(*args, **kwargs)

    monkeypatch.setattr(ikpi.mink, "solve_ik", flaky)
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
