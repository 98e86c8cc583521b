import pytest

from decentral import ConfigError, UnknownNameError, get_condition
from decentral.faults.conditions import DisableAgent, LockJoint, PerturbArmStart


def test_builtin_conditions_are_data():
    assert get_condition("nominal").faults == ()
    assert get_condition("disabled_arm").disabled_agents == {"arm"}
    perturbed = get_condition("perturbed_start")
    assert perturbed.disabled_agents == {"arm"}
    assert any(isinstance(f, PerturbArmStart) for f in perturbed.faults)


def test_conditions_compose_with_plus():
    combo = get_condition("disabled_base+locked_elbow+sensor_noise")
    assert combo.disabled_agents == {"base"} and combo.locked_arm_joints == {3}
    assert combo.name == "disabled_base+locked_elbow+sensor_noise"


def test_bad_condition_names_and_faults():
    with pytest.raises(UnknownNameError, match="unknown condition 'broken'"):
        get_condition("nominal+broken")
    with pytest.raises(UnknownNameError, match="unknown agent 'wheel'"):
        DisableAgent("wheel")
    with pytest.raises(ConfigError, match=r"0\.\.6"):
        LockJoint(9)


def test_weak_and_lagging_faults_scale_and_delay_only_their_agent():
    import numpy as np

    from decentral import World
    from decentral.robot import LIMITS

    instant = LIMITS.without_lag()  # the faults alone, not the actuators' lag
    command = {"base": np.array([0.05, 0.2]), "arm": np.full(7, 0.2)}
    for name, base, arm in (("weak_arm", 1.0, 0.3), ("weak_base", 0.3, 1.0)):
        world = World(name, limits=instant)
        world.reset([1, 0, 0.5])
        applied = world.step(command).applied
        np.testing.assert_allclose(applied["base"], base * command["base"])
        np.testing.assert_allclose(applied["arm"], arm * command["arm"])
    world = World("lagging_arm", limits=instant)
    for _ in range(2):  # the delay line starts empty at every reset
        world.reset([1, 0, 0.5])
        arms = [world.step(command).applied["arm"] for _ in range(6)]
        assert all(np.all(a == 0.0) for a in arms[:5])  # 0.25 s = 5 control steps
        np.testing.assert_allclose(arms[5], command["arm"])
        assert np.all(world.step(command).applied["base"] != 0.0)


def test_weak_and_lagging_faults_leave_the_geometric_optimum_unchanged():
    import numpy as np

    from decentral.faults.conditions import InitialState
    from decentral.robot import spec
    from decentral.task.optimum import geometric_optimum

    start = InitialState(np.zeros(3), spec.ARM_HOME.copy())
    for name in ("weak_arm", "weak_base", "lagging_arm"):
        assert geometric_optimum([1.0, 0.5, 0.6], get_condition(name), start) < 1e-6


def test_partial_fault_parameters_are_checked():
    from decentral.faults.conditions import DelayCommands, ScaleCommands

    with pytest.raises(ConfigError, match="factor"):
        ScaleCommands("arm", 1.5)
    with pytest.raises(ConfigError, match="delay"):
        DelayCommands("arm", -1.0)
    with pytest.raises(UnknownNameError, match="agent"):
        ScaleCommands("gripper", 0.5)


def test_latency_delays_every_agent_by_whole_control_steps():
    import numpy as np

    from decentral import World
    from decentral.faults.conditions import Condition, Latency
    from decentral.robot import LIMITS

    command = {"base": np.array([0.05, 0.2]), "arm": np.full(7, 0.2)}
    world = World(Condition("late", (Latency(2),)), limits=LIMITS.without_lag())
    for _ in range(2):  # the line starts empty at every reset
        world.reset([1, 0, 0.5])
        applied = [world.step(command).applied for _ in range(3)]
        for early in applied[:2]:
            assert all(np.all(v == 0.0) for v in early.values())
        np.testing.assert_allclose(applied[2]["base"], command["base"])
        np.testing.assert_allclose(applied[2]["arm"], command["arm"])
    # a registered one-step latency composes with the faults
    both = World("disabled_arm+latency", limits=LIMITS.without_lag())
    both.reset([1, 0, 0.5])
    first, second = (both.step(command).applied for _ in range(2))
    assert np.all(first["base"] == 0.0) and np.allclose(second["base"], command["base"])
    assert np.all(second["arm"] == 0.0)


@pytest.mark.parametrize("steps", [-1, 101, 1.5, True])
def test_a_bad_latency_is_one_clear_line(steps):
    from decentral.faults.conditions import Latency

    with pytest.raises(ConfigError, match="Latency steps") as info:
        Latency(steps)
    assert "\n" not in str(info.value)


def test_random_start_moves_the_base_and_only_the_declared_prior_tells_the_arm():
    import numpy as np

    from decentral.control.observability import get_observation_set
    from decentral.episode.world import World
    from decentral.faults.conditions import RandomBaseStart

    starts = []
    for seed in range(6):
        now = World("random_start").reset(np.array([1.0, 0.5, 0.8]), seed=seed)
        pose = now.true["base_pose"]
        assert np.allclose(now.true["base_start"], pose)  # the prior is where it started
        assert np.all(np.abs(pose[:2]) <= 1.0) and -np.pi <= pose[2] < np.pi
        starts.append(pose.copy())
    assert np.ptp(np.array(starts)[:, 2]) > 1.0  # the heading really varies
    again = World("random_start").reset(np.array([1.0, 0.5, 0.8]), seed=3).true["base_pose"]
    assert np.array_equal(again, starts[3])  # seeded
    assert World("random_start(0)").reset(np.zeros(3)).true["base_pose"][:2].tolist() == [0, 0]
    assert "base_start" not in get_observation_set("local").of("arm")
    assert "base_start" in get_observation_set("local+start").of("arm")
    with pytest.raises(ConfigError, match="accepted: >= 0"):
        RandomBaseStart(-1.0)


@pytest.mark.parametrize("controller", ["ikpi-decentralized", "mpc-decentralized"])
def test_the_decentralized_arm_reaches_alone_from_a_random_start(controller):
    # with the base dead the arm alone must turn the error into its frame: without the
    # start prior (the observer told the origin) seed 0 ends ~5 cm off for both pairs
    from decentral import build_team, run_episode

    for seed in (0, 1):
        condition = "random_start+disabled_base"
        result = run_episode(build_team(controller), [1.0, 0.5, 0.8], condition, seed, 20.0)
        assert result.metrics["optimum"] > 0.2 and result.metrics["gap_to_optimum"] <= 0.012
