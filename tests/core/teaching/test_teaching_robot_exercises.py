"""The robot tutorials' exercise checks accept the right answer and reject wrong ones
without giving the answer away; the observability ones read the shipped tables."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from decentral.teaching import exercises as ex
from decentral.teaching import robot_exercises as rx

DATA = Path(__file__).resolve().parents[3] / "docs" / "data" / "observability"


def _no_leak(verdict, answer: float) -> None:
    assert not verdict.ok
    assert f"{answer:.3f}" not in verdict.why and f"{answer:.2f}" not in verdict.why


def test_exercises_reexports_the_robot_checks() -> None:
    for name in rx.__all__:
        assert getattr(ex, name) is getattr(rx, name)


def test_disabled_arm_optimum() -> None:
    from decentral import TARGETS
    from decentral.robot import Kinematics, spec

    kin = Kinematics()
    height = kin.arm_only_ee_position(spec.ARM_HOME)[2]
    truth = abs(TARGETS["p2"][2] - height)
    assert rx.check_disabled_arm_optimum("p2", truth)
    start = np.linalg.norm(kin.ee_position(np.zeros(3), spec.ARM_HOME) - TARGETS["p2"])
    wrong = rx.check_disabled_arm_optimum("p2", start)
    _no_leak(wrong, truth)
    assert "distance at the start" in wrong.why
    _no_leak(rx.check_disabled_arm_optimum("p2", truth + 0.2), truth)


def test_optimum_depends() -> None:
    assert rx.check_optimum_depends(["target_z", "arm_start"])
    extra = rx.check_optimum_depends(["target_z", "arm_start", "base_start"])
    assert not extra and "leaves the optimum" in extra.why
    assert "1 more" in rx.check_optimum_depends(["target_z"]).why
    assert not rx.check_optimum_depends(["nonsense"])


def test_largest_gap() -> None:
    results = {
        ("a", "disabled_arm", "p1"): {"final_distance": 0.50, "gap_to_optimum": 0.001},
        ("b", "nominal", "p1"): {"final_distance": 0.12, "gap_to_optimum": 0.12},
        ("c", "nominal", "p2"): {"final_distance": 0.02, "gap_to_optimum": 0.02},
    }
    assert ex.check_largest_gap(results, ("b", "nominal", "p1"))
    assert ex.check_largest_gap(results, ["b", "nominal", "p1"])
    wrong = ex.check_largest_gap(results, ("a", "disabled_arm", "p1"))
    assert not wrong and "geometry" in wrong.why
    assert not ex.check_largest_gap(results, ("c", "nominal", "p2"))
    assert not ex.check_largest_gap(results, "p1")


def test_separated_settings_on_the_shipped_tables() -> None:
    pursuit = pd.read_csv(DATA / "pursuit" / "final.csv")
    spread = pd.read_csv(DATA / "simple-spread" / "final.csv")
    assert ex.check_separated_settings(pursuit, [(7, 14), (14, 10)])
    assert ex.check_separated_settings(spread, [])
    extra = ex.check_separated_settings(pursuit, [(7, 14), (10, 14), (7, 10)])
    assert not extra and "overlap" in extra.why
    assert "1 more" in ex.check_separated_settings(pursuit, [(7, 14)]).why
    assert not ex.check_separated_settings(spread, [(2, 3)])


def test_ladder_signals() -> None:
    from decentral.control.observability import get_observation_set

    rung, agent = "local+base-sees-arm", "base"
    truth = set(get_observation_set(rung).of(agent)) - set(get_observation_set("local").of(agent))
    assert truth and ex.check_ladder_signals(rung, agent, truth)
    local = next(iter(get_observation_set("local").of(agent)))
    assert "local set already" in ex.check_ladder_signals(rung, agent, {*truth, local}).why
    assert "more" in ex.check_ladder_signals(rung, agent, []).why
    assert ex.check_ladder_signals("local-no-ee", "arm", [])


def test_gap_ratio_on_the_shipped_table() -> None:
    reach = pd.read_csv(DATA / "reach" / "final.csv").set_index("setting")
    truth = reach.loc["global", "disabled_arm_gap_mm"] / reach.loc["local", "disabled_arm_gap_mm"]
    table = reach.reset_index()
    assert ex.check_gap_ratio(table, "disabled_arm", truth)
    assert ex.check_gap_ratio(table.round(1), "disabled_arm", truth)  # as the page shows it
    inverse = ex.check_gap_ratio(table, "disabled_arm", 1 / truth)
    assert not inverse and "local over global" in inverse.why
    nominal = reach.loc["global", "nominal_gap_mm"] / reach.loc["local", "nominal_gap_mm"]
    assert "under nominal" in ex.check_gap_ratio(table, "disabled_arm", nominal).why
    _no_leak(ex.check_gap_ratio(table, "disabled_arm", 2 * truth), truth)
    assert not ex.check_gap_ratio(table, "push", 1.0)


@pytest.mark.parametrize("check", rx.__all__[1:])
def test_every_check_has_a_docstring(check: str) -> None:
    assert getattr(rx, check).__doc__
