"""Every exercise check accepts the right answer and rejects a wrong one without giving it."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("control")

from decentral.teaching import exercises as ex
from decentral.teaching import networked_mdp as nm


def _no_leak(verdict, answer) -> None:
    assert not verdict.ok
    assert f"{answer:.3f}" not in verdict.why and f"{answer:.2f}" not in verdict.why


def test_niederlinski() -> None:
    assert ex.check_niederlinski(-0.9907)
    for wrong in (0.4977, 0.9907, 0.3):
        _no_leak(ex.check_niederlinski(wrong), -0.9907)
    assert "diagonal" in ex.check_niederlinski(0.4977).why


def test_pairing() -> None:
    assert ex.check_pairing("off-diagonal")
    assert not ex.check_pairing("diagonal") and not ex.check_pairing("both")


def test_fixed_mode_gain() -> None:
    assert ex.check_fixed_mode_gain([[0.0, -3.0], [0.0, 0.0]])
    bad = ex.check_fixed_mode_gain(np.diag([-5.0, -5.0]))
    assert not bad and "diagonal" in bad.why
    assert not ex.check_fixed_mode_gain([[0.0, 3.0], [0.0, 0.0]])
    assert not ex.check_fixed_mode_gain(np.eye(3))


def test_disk_margin_phase() -> None:
    assert ex.check_disk_margin_phase(0.35, 19.85)
    assert not ex.check_disk_margin_phase(0.35, float(np.degrees(np.arctan(0.35))))


def test_prop1_shipped() -> None:
    assert ex.check_prop1_shipped(["parameters", "ppo"])
    assert "gamma" in ex.check_prop1_shipped(["gamma", "parameters", "ppo"]).why
    assert not ex.check_prop1_shipped(["ppo"]) and not ex.check_prop1_shipped(["nonsense"])


def test_local_loss() -> None:
    assert ex.check_local_loss(3, 0.8, 2.16)
    _no_leak(ex.check_local_loss(3, 0.8, 1.08), 2.16)


def test_joint_ratio() -> None:
    assert ex.check_joint_ratio(1.15, 2, 0.2, 1.3225, False)
    assert not ex.check_joint_ratio(1.15, 2, 0.2, 2.3, False)
    assert not ex.check_joint_ratio(1.15, 2, 0.2, 1.3225, True)


def test_two_agent_effect() -> None:
    assert ex.check_two_agent_effect(0.9, 9.5)
    for wrong in (9.0, 10.0, 90.0):
        _no_leak(ex.check_two_agent_effect(0.9, wrong), 9.5)


def test_two_agent_effect_is_attained() -> None:
    rows = nm.kappa_table(nm.infection_mdp(n=2, gamma=0.9), agent=0)
    assert rows[0].global_effect == pytest.approx(9.5)
    assert rows[0].local_effect == pytest.approx(rows[0].local_bound) == pytest.approx(9.0)


def test_vacuous_until() -> None:
    truth = nm.stated_bound_vacuous_until(0.95)
    assert ex.check_vacuous_until(0.95, truth)
    assert "off by one" in ex.check_vacuous_until(0.95, truth + 1).why


def test_theorem1_scope() -> None:
    assert ex.check_theorem1_scope(["a", "c"])
    assert not ex.check_theorem1_scope(["a", "b", "c"]) and not ex.check_theorem1_scope(["a"])


def test_controller_and_best() -> None:
    from decentral import Controller

    class Good(Controller):
        agents = ("arm",)
        observation_set = "local"

        def act(self, obs):
            return {"arm": -0.5 * obs["arm"]["arm_q"]}

    class Peeks(Good):
        def act(self, obs):
            return {"arm": obs["arm"]["base_pose"]}

    class Constant(Good):
        def act(self, obs):
            return {"arm": np.zeros(7)}

    assert ex.check_controller(Good, "arm")
    assert "does not change" in ex.check_controller(Constant, "arm").why
    bad = ex.check_controller(Peeks, "arm")
    assert not bad and "outside" in bad.why
    summary = [
        {"controller": "a", "condition": "nominal", "gap_to_optimum": 0.1},
        {"controller": "b", "condition": "nominal", "gap_to_optimum": 0.2},
    ]
    assert ex.check_best_controller(summary, "nominal", "a")
    assert not ex.check_best_controller(summary, "nominal", "b")
