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
