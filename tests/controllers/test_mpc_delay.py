"""The delay-aware MPC (``mpc-centralized-delay``): its prediction through commands in flight,
its closed loop under a delay, and that it leaves the default MPC as it was."""

from __future__ import annotations

import numpy as np
import pytest

from decentral.api import resolve_controllers
from decentral.control.interface import Task, Team
from decentral.control.observability import Observation, get_observation_set
from decentral.control.specs import build_team, variant_of
from decentral.controllers.mpc import CentralizedMPC, DelayAwareMPC
from decentral.controllers.mpc.delay import predict
from decentral.episode.runner import run_episode
from decentral.episode.world import DEFAULT_CONTROL_DT
from decentral.errors import ConfigError
from decentral.faults.conditions import DelayCommands, Latency
from decentral.robot import Kinematics, spec

#: a target of none of the shipped scenarios (the protocol's are p1-p3 and their jitters)
TARGET = (1.0, 0.5, 0.6)
DT = DEFAULT_CONTROL_DT


def _observe(controller, x: np.ndarray, target=TARGET) -> dict[str, Observation]:
    signals = {
        "base_pose": x[:3].copy(),
        "base_vel": np.zeros(2),
        "arm_q": x[3:].copy(),
        "arm_qd": np.zeros(7),
        "ee_pos": Kinematics().ee_position(x[:3], x[3:]),
        "target": np.asarray(target, dtype=float),
        "base_start": np.zeros(3),
    }
    obs_set = get_observation_set(controller.observation_set)
    return {a: Observation(signals, obs_set, a) for a in controller.agents}


@pytest.mark.parametrize(
    ("fault", "delays"),
    [
        (Latency(3), {"arm_delay": 3 * DT, "base_delay": 3 * DT}),
        (DelayCommands("arm", 0.25), {"arm_delay": 0.25}),  # lagging_arm: the base on time
    ],
)
def test_the_prediction_is_the_delayed_plants_state_when_the_command_acts(fault, delays):
    """A plant on the MPC's own model behind the fault's own command queue: the state the
    controller solves from each step is the plant's state when that step's command acts
    (``D`` steps later), to rounding."""
    controller = DelayAwareMPC(**delays)
    controller.reset(Task(np.asarray(TARGET), DT, 10.0))
    late = fault.command_filter(DT)
    depth = controller.depth
    assert depth == 5 if isinstance(fault, DelayCommands) else depth == 3
    x = np.concatenate([np.zeros(3), spec.ARM_HOME])
    plant, predicted = [x.copy()], []
    for k in range(30):
        obs = _observe(controller, x)
        predicted.append(controller._parameters(obs)[0])
        sent = controller.act(obs)
        arrived = late(sent, k * DT)
        x = predict(x, [np.concatenate([arrived["base"], arrived["arm"]])], DT)
        plant.append(x.copy())
    moved = np.abs(np.array(plant[-1]) - plant[0]).max()
    assert moved > 0.05  # the check means something: the robot moved
    for k in range(len(predicted) - depth):
        np.testing.assert_allclose(predicted[k], plant[k + depth], rtol=0, atol=1e-12)


def test_before_its_first_command_arrives_the_robot_is_predicted_still():
    controller = DelayAwareMPC(arm_delay=0.25)
    controller.reset(Task(np.asarray(TARGET), DT, 10.0))
    x = np.concatenate([np.zeros(3), spec.ARM_HOME])
    in_flight = controller.in_flight("arm")
    assert len(in_flight) == 5 and all(np.all(u == 0) for u in in_flight)
    np.testing.assert_array_equal(controller._parameters(_observe(controller, x))[0], x)


def test_it_beats_the_plain_mpc_under_an_arm_delay():
    """Under ``lagging_arm`` (0.25 s) the plain MPC keeps correcting errors its commands in
    flight already correct and ends far off; the one told the delay ends at the target."""
    plain = run_episode(Team([CentralizedMPC()]), TARGET, "lagging_arm", duration=6.0)
    aware = run_episode(Team([DelayAwareMPC()]), TARGET, "lagging_arm", duration=6.0)
    plain_gap = plain.metrics["gap_to_optimum"]
    aware_gap = aware.metrics["gap_to_optimum"]
    assert aware_gap < 0.005, aware_gap
    assert aware_gap < plain_gap / 10, (aware_gap, plain_gap)


def test_without_delays_it_is_the_centralized_mpc_bit_for_bit():
    """Zero declared delays: the same commands as ``mpc-centralized``; building the variant
    (which shares the centralized OCP's build) leaves the centralized closed loop as it was."""
    before = run_episode(Team([CentralizedMPC()]), TARGET, "nominal", duration=2.0)
    aware = run_episode(
        Team([DelayAwareMPC(arm_delay=0.0, base_delay=0.0)]), TARGET, "nominal", duration=2.0
    )
    after = run_episode(Team([CentralizedMPC()]), TARGET, "nominal", duration=2.0)
    for agent in ("base", "arm"):
        np.testing.assert_array_equal(aware.trace.commands[agent], before.trace.commands[agent])
        np.testing.assert_array_equal(after.trace.commands[agent], before.trace.commands[agent])


def test_registered_as_a_named_variant_with_its_declared_prior():
    team = build_team("mpc-centralized-delay")
    (controller,) = team.controllers
    assert isinstance(controller, DelayAwareMPC)
    assert (controller.arm_delay, controller.base_delay) == (0.25, 0.0)
    assert variant_of("mpc-centralized-delay") == "mpc-centralized"
    assert "mpc-centralized-delay" not in resolve_controllers(["*"])
    with pytest.raises(ConfigError, match="accepted: 0 to 10 s"):
        DelayAwareMPC(arm_delay=-0.1)


def test_the_expert_is_told_each_conditions_delays():
    from decentral.controllers.mpc.delays import told_prior

    assert told_prior("nominal") == {"base_delay": 0.0, "arm_delay": 0.0}
    assert told_prior("lagging_arm(0.6)") == {"base_delay": 0.0, "arm_delay": 0.6}
    assert told_prior("latency(3)") == pytest.approx({"base_delay": 0.15, "arm_delay": 0.15})


def test_bench_mpc_delay_prints_a_row_per_condition_and_variant(monkeypatch, capsys):
    from cli_helpers import run_cli

    args = ("bench", "mpc-delay", "--duration", "0.3", "--repetitions", "1",
            "--conditions", "latency", "--validation")  # fmt: skip
    code, out, err = run_cli(monkeypatch, capsys, *args)
    assert code == 0, err
    assert "validation draws (seed 20261222)" in out
    rows = [line for line in out.splitlines() if line.startswith("latency")]
    assert [r.split()[1] for r in rows] == [
        "mpc-centralized",
        "told",
        "told,",
        "default",
        "mpc-fdi",
    ]
    code, _, err = run_cli(monkeypatch, capsys, "bench", "mpc-delay", "--repetitions", "0")
    assert code == 2 and err.count("\n") == 1 and "--repetitions must be >= 1" in err
