import pytest

from decentral import ConfigError, UnknownNameError, get_condition
from decentral.conditions import DisableAgent, LockJoint, PerturbArmStart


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
