"""Property-based tests: whatever comes in, the answer is a result or a clean error."""

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from decentral import ControllerError, ScenarioError, Team, World
from decentral.experiments.scenario import Scenario, parse_scenario
from decentral.robot import LIMITS

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

scalars = st.one_of(
    st.integers(-5, 50),
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.text(alphabet="abcp123_+ ", max_size=8),
    st.booleans(),
)
values = st.one_of(
    scalars,
    st.lists(scalars, max_size=4),
    st.sampled_from([["p1", "p2"], ["nominal", "disabled_arm"], ["*"], [0.1, 0.2, 0.3]]),
    st.dictionaries(st.sampled_from(["a", "p1"]), st.lists(scalars, max_size=4), max_size=2),
)
keys = st.sampled_from(
    [
        "name",
        "description",
        "controllers",
        "conditions",
        "targets",
        "repetitions",
        "jitter",
        "seed",
        "duration",
        "control_dt",
        "success_tol",
        "bogus",
    ]
)


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return (
            "nan"
            if math.isnan(value)
            else ("inf" if value > 0 else "-inf")
            if math.isinf(value)
            else repr(value)
        )
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"


@FUZZ
@given(st.dictionaries(keys, values, max_size=6), st.booleans())
def test_any_scenario_is_parsed_or_refused_cleanly(fields, with_name):
    if with_name:
        fields = {"name": "fuzz", **fields}
    text = "\n".join(f"{k} = {_toml(v)}" for k, v in fields.items())
    try:
        scenario = parse_scenario(text, source="fuzz.toml")
    except ScenarioError as exc:
        assert str(exc).startswith("fuzz.toml: ") and "\n" not in str(exc)
        return
    assert isinstance(scenario, Scenario) and scenario.repetitions >= 1
    for spec in scenario.episodes(["x"]):
        assert all(math.isfinite(v) for v in spec.target)


outputs = st.one_of(
    st.none(),
    st.text(max_size=3),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=9),
    st.integers(0, 9).flatmap(
        lambda n: st.lists(st.floats(-1e6, 1e6), min_size=n, max_size=n).map(np.array)
    ),
)


class Echo:
    """A controller whose outputs hypothesis chooses."""

    agents = ("base", "arm")
    observation_set = "global"
    name = "echo"

    def __init__(self, out):
        self.out = out

    def act(self, obs):
        return self.out


@FUZZ
@given(st.one_of(outputs, st.fixed_dictionaries({"base": outputs, "arm": outputs})))
def test_any_controller_output_is_a_valid_command_or_a_controller_error(out):
    signals = {
        name: np.zeros(size)
        for name, size in [
            ("base_pose", 3),
            ("base_vel", 2),
            ("arm_q", 7),
            ("arm_qd", 7),
            ("ee_pos", 3),
            ("target", 3),
        ]
    }
    try:
        commands = Team([Echo(out)]).act(signals)
    except ControllerError as exc:
        assert "\n" not in str(exc)
        return
    assert commands["base"].shape == (2,) and commands["arm"].shape == (7,)
    assert np.isfinite(commands["base"]).all() and np.isfinite(commands["arm"]).all()


_WORLD = World("nominal")


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-1e9, 1e9), min_size=2, max_size=2),
    st.lists(st.floats(-1e9, 1e9), min_size=7, max_size=7),
)
def test_any_finite_command_is_applied_within_the_limits(base, arm):
    _WORLD.reset([1.0, 0.0, 0.5])
    applied = _WORLD.step({"base": np.array(base), "arm": np.array(arm)}).applied
    assert np.all(np.abs(applied["base"]) <= LIMITS.base_acceleration * _WORLD.control_dt + 1e-12)
    assert np.all(np.abs(applied["arm"]) <= LIMITS.arm_velocity + 1e-12)
    assert np.all(_WORLD.arm_reference >= LIMITS.arm_lower - 1e-12)
    assert np.all(_WORLD.arm_reference <= LIMITS.arm_upper + 1e-12)
