"""Faults with a severity, an onset and a window (issue 27, part 2): the written syntax,
the pipeline inside and outside the window, the optimum at onset, and the zoo scenario."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from decentral.episode.world import World
from decentral.errors import ConfigError
from decentral.faults.conditions import (
    BUILTIN_CONDITIONS,
    FAMILIES,
    BaseDrift,
    Condition,
    DelayCommands,
    DisableAgent,
    Latency,
    ScaleCommands,
    SensorBias,
    Windowed,
    get_condition,
)
from decentral.faults.syntax import parse_term, severity, split_terms
from decentral.simulators.base import InitialState
from decentral.task.optimum import episode_optimum, geometric_optimum

# the fingerprints of the named conditions before parameters existed (at 1f67be9)
NAMED = {
    "nominal": "4f53cda18c2baa0c", "disabled_arm": "f92188afe3afbdee",
    "perturbed_start": "6b99abcc25ae8446", "disabled_base": "3b55810a27bf32f5",
    "locked_elbow": "801d6be9f18405f3", "sensor_noise": "0d148497871a830f",
    "push": "31de8615e4ff566f", "weak_arm": "cc2442a3a75f9722",
    "weak_base": "68b93845ed3b808e", "lagging_arm": "7594fe091810a41c",
    "latency": "f057fffb3a2e412f",
}  # fmt: skip


@pytest.mark.parametrize(
    ("text", "faults"),
    [
        ("weak_arm(0.5)", (ScaleCommands("arm", 0.5),)),
        ("lagging_arm(0.6)", (DelayCommands("arm", 0.6),)),
        ("disabled_base@5", (Windowed(DisableAgent("base"), 5.0),)),
        ("disabled_base@1-4", (Windowed(DisableAgent("base"), 1.0, 4.0),)),
        ("base_drift(0.05)", (BaseDrift(0.05),)),
        ("base_drift(-0.05)", (BaseDrift(-0.05),)),
        ("sensor_bias(0.02)", (SensorBias(0.02),)),
        (" weak_arm ( 0.5 ) @ 3 ", (Windowed(ScaleCommands("arm", 0.5), 3.0),)),
        ("disabled_arm+latency(2)@1", (DisableAgent("arm"), Windowed(Latency(2), 1.0))),
    ],
)  # fmt: skip
def test_the_syntax_builds_the_faults(text, faults):
    condition = get_condition(text)
    assert condition.faults == faults
    assert condition.name == text.strip()
    assert pickle.loads(pickle.dumps(condition)) == condition  # to worker processes


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("weak_arm(1.5)", "out of range; accepted: a number 0 <="),
        ("weak_arm(abc)", "severity 'abc' is not a number; accepted: NAME, NAME(SEVERITY)"),
        ("weak_arm(0.5", "is malformed; accepted: NAME"),
        ("disabled_arm(0.3)", "'disabled_arm' takes no severity; accepted: weak_arm(...)"),
        ("disabled_base@4-1", "the window [4, 1) s is empty"),
        ("disabled_base@x", "onset 'x' is not a number"),
        ("latency(1.5)", "is no integer; accepted: an integer 0 <="),
        ("perturbed_start@3", "moves the start and cannot have an onset"),
        ("@3", "is malformed"),
        ("weak_arm(nan)", "is not a number"),
        ("nosuch@3", "unknown condition"),
    ],
)
def test_bad_input_is_one_line_naming_what_is_accepted(text, says):
    with pytest.raises(ConfigError) as info:
        get_condition(text)
    message = str(info.value)
    assert "\n" not in message
    assert says.lower() in message.lower(), message


def test_named_conditions_keep_their_faults_and_fingerprints():
    """The defaults as data and the fingerprints recorded before this change."""
    assert {name: get_condition(name).fingerprint for name in NAMED} == NAMED
    for name, condition in BUILTIN_CONDITIONS.items():
        assert get_condition(name) is condition
    same = {
        "weak_arm(0.3)": "weak_arm",
        "weak_base(0.3)": "weak_base",
        "lagging_arm(0.25)": "lagging_arm",
        "latency(1)": "latency",
        "sensor_noise(0.01)": "sensor_noise",
        "push(60)": "push",
        "perturbed_start(0.5)": "perturbed_start",
        "disabled_base@0": "disabled_base",
    }
    for written, name in same.items():
        assert get_condition(written).fingerprint == get_condition(name).fingerprint, written


def test_a_changed_parameter_or_window_is_another_episode_key():
    prints = {
        get_condition(text).fingerprint
        for text in ("weak_arm", "weak_arm(0.5)", "weak_arm(0.5)@3", "weak_arm(0.5)@3-4",
                     "weak_arm(0.5)@2")
    }  # fmt: skip
    assert len(prints) == 5


def test_split_and_parse():
    assert split_terms("base_drift(+0.05)+latency") == ["base_drift(+0.05)", "latency"]
    term = parse_term("mymod:slow@1.5-2")
    assert (term.name, term.param, term.start, term.end) == ("mymod:slow", None, 1.5, 2.0)
    assert parse_term("weak_arm").end == math.inf


def test_severity_groups_a_family():
    from decentral.faults.conditions import FAMILIES

    assert severity("weak_arm(0.5)@3", FAMILIES) == (
        "weak_arm(·)@3",
        "the arm's command scale",
        0.5,
    )
    assert severity("weak_arm", FAMILIES)[2] == 0.3
    assert severity("disabled_arm+lagging_arm(0.6)", FAMILIES)[0] == "disabled_arm+lagging_arm(·)"
    assert severity("disabled_base@5", FAMILIES) is None
    assert severity("weak_arm+weak_base", FAMILIES) is None


def _applied(condition: str, steps: int, command: dict[str, np.ndarray]):
    world = World(condition)
    world.reset(np.array([1.0, 0.5, 0.6]))
    out = []
    for _ in range(steps):
        out.append((world.time, world.step(command).applied))
    return out


def test_a_scale_with_onset_acts_exactly_inside_its_window():
    arm = np.full(7, 0.1)
    healthy = _applied("nominal", 40, {"arm": arm})
    faulted = _applied("weak_arm(0.5)@0.5-1.5", 40, {"arm": arm})
    for (t, h), (_, f) in zip(healthy, faulted, strict=True):
        if t < 0.5 - 1e-9:
            np.testing.assert_array_equal(f["arm"], h["arm"])  # before: untouched
        elif t < 1.5 - 1e-9:
            assert np.all(f["arm"] < h["arm"])  # inside: weaker (through the lag)
    # the commands as the filter lets them through: exactly inside [0.5, 1.5)
    world = World("weak_arm(0.5)@0.5-1.5")
    world.reset(np.zeros(3))
    window = world.condition.faults[0]
    gate = window.command_filter(world.control_dt)
    for k in range(40):
        t = k * world.control_dt
        got = gate({"arm": arm}, t)["arm"]
        np.testing.assert_array_equal(got, arm * (0.5 if 0.5 <= t + 1e-12 < 1.5 else 1.0))


def test_an_intermittent_disabled_base_drops_its_commands_inside_the_window_only():
    base = np.array([0.3, 0.0])
    record = _applied("disabled_base@1-2", 80, {"base": base})
    healthy = _applied("nominal", 80, {"base": base})
    for (t, f), (_, h) in zip(record, healthy, strict=True):
        if t < 1.0 - 1e-9:
            np.testing.assert_array_equal(f["base"], h["base"])
    inside = [f["base"][0] for t, f in record if 1.5 <= t < 2.0]
    after = [f["base"][0] for t, f in record if t >= 3.5]
    assert max(inside) < 0.3 and after[-1] == pytest.approx(0.3)  # it stops, then recovers


def test_a_drift_adds_to_the_base_command():
    record = _applied("base_drift(0.05)", 60, {"base": np.zeros(2)})
    assert record[-1][1]["base"][0] == pytest.approx(0.05)


def test_a_sensor_bias_with_onset_shifts_what_the_controllers_see():
    world = World("sensor_bias(0.02)@0.5")
    now = world.reset(np.array([1.0, 0.5, 0.6]))
    assert np.array_equal(now.observed["ee_pos"], now.true["ee_pos"])
    for _ in range(10):
        now = world.step({})
    assert now.time == pytest.approx(0.5)
    np.testing.assert_allclose(now.observed["ee_pos"] - now.true["ee_pos"], 0.02)
    assert np.array_equal(now.observed["arm_q"], now.true["arm_q"])


HOME = InitialState(np.zeros(3), __import__("decentral.robot", fromlist=["spec"]).spec.ARM_HOME)


def _path(n: int = 101, dt: float = 0.1):
    """A made-up record: the base drives along x at 0.1 m/s, the arm at home."""
    times = np.arange(n) * dt
    poses = np.stack([0.1 * times, np.zeros(n), np.zeros(n)], axis=1)
    arms = np.tile(HOME.arm_q, (n, 1))
    return times, poses, arms


def test_the_optimum_of_a_fault_with_onset_is_taken_from_the_state_at_onset():
    target = np.array([-2.0, -1.0, 0.4])
    times, poses, arms = _path()
    late = get_condition("disabled_base@5")
    got = episode_optimum(target, late, HOME, times, poses, arms, 10.0)
    at_onset = InitialState(poses[50], arms[50])  # x = 0.5 m at t = 5 s
    expected = geometric_optimum(target, get_condition("disabled_base"), at_onset)
    assert got == pytest.approx(expected, abs=1e-9)
    assert got != pytest.approx(geometric_optimum(target, late, HOME), abs=1e-3)
    # a window that closes before the end: the robot recovers, the healthy optimum
    healed = episode_optimum(
        target, get_condition("disabled_base@1-4"), HOME, times, poses, arms, 10.0
    )
    assert healed == geometric_optimum(target, get_condition("nominal"), HOME)
    # one that lasts past the end counts, from its onset
    lasting = episode_optimum(
        target, get_condition("disabled_base@5-20"), HOME, times, poses, arms, 10.0
    )
    assert lasting == pytest.approx(expected, abs=1e-9)
    # without a window it is the optimum from the start, as before
    assert episode_optimum(
        target, get_condition("disabled_base"), HOME, times, poses, arms, 10.0
    ) == geometric_optimum(target, get_condition("disabled_base"), HOME)


def test_a_permanent_fault_with_a_later_one_counts_both_from_the_later_onset():
    target = np.array([-2.0, -1.0, 0.4])
    times, poses, arms = _path()
    both = get_condition("disabled_arm+disabled_base@5")
    got = episode_optimum(target, both, HOME, times, poses, arms, 10.0)
    held = geometric_optimum(
        target, get_condition("disabled_arm+disabled_base"), InitialState(poses[50], arms[50])
    )
    assert got == pytest.approx(held, abs=1e-9)


def test_an_onset_after_the_episode_is_refused_before_it_runs():
    from decentral.episode.runner import run_episode

    with pytest.raises(ConfigError, match="when the 5 s episode is over"):
        run_episode(None, [1.0, 0.5, 0.6], "disabled_base@6", duration=5.0)


def test_windowed_faults_pickle_and_keep_their_effect():
    window = Windowed(ScaleCommands("arm", 0.0), 2.0, 3.0)
    assert pickle.loads(pickle.dumps(window)) == window
    assert window.reach() == ScaleCommands("arm", 0.0).reach()
    assert Windowed(DisableAgent("arm"), 1.0).reach() == DisableAgent("arm").reach()
    with pytest.raises(ConfigError, match="0 <= start < end"):
        Windowed(DisableAgent("arm"), 3.0, 2.0)
    assert Condition("w", (window,)).disabled_agents == frozenset()  # not dropped all along


def test_the_fault_zoo_scenario_loads():
    from decentral.experiments.scenario import load_scenario

    zoo = load_scenario("fault-zoo")
    assert zoo.targets and zoo.repetitions <= 2
    families = {severity(c, FAMILIES) for c in
                zoo.conditions}  # fmt: skip
    assert any(f and f[0] == "lagging_arm(·)" for f in families)
    assert any(f and f[0] == "weak_arm(·)" for f in families)
    assert any("@" in c and "-" in c for c in zoo.conditions)  # intermittent
    for name in zoo.conditions:
        get_condition(name)


def test_the_report_draws_a_fragility_curve_per_controller(tmp_path):
    import json

    from decentral.analysis.fragility import families
    from decentral.analysis.report import write_report
    from decentral.experiments.results import load_rows
    from decentral.experiments.scenario import parse_scenario
    from decentral.experiments.sweep import run_sweep

    scenario = parse_scenario(
        'name = "tiny-zoo"\ncontrollers = ["ikpi-decentralized"]\n'
        'conditions = ["weak_arm(0.1)", "weak_arm(0.5)@0.5", "lagging_arm(0.5)"]\n'
        'targets = ["p1"]\nrepetitions = 1\nduration = 1.0\n'
    )
    out = tmp_path / "results"
    run_sweep(scenario.episodes(), out=out, config={"scenario": "tiny-zoo", "seed": 0})
    # synthetic episodes: a second controller, and the family at two more severities
    for path in sorted((out / "episodes").glob("*.json")):
        row = json.loads(path.read_text())
        for controller, severity_ in (
            ("other", "0.1"),
            ("other", "0.9"),
            ("ikpi-decentralized", "0.9"),
        ):
            if not row["condition"].startswith("weak_arm(0.1)"):
                continue
            fake = {**row, "controller": controller, "condition": f"weak_arm({severity_})"}
            fake["metrics"] = {**row["metrics"], "gap_to_optimum": 0.1 * float(severity_)}
            fake["key"] = f"{row['key']}-{controller}-{severity_}"
            (out / "episodes" / f"{fake['key']}.json").write_text(json.dumps(fake))
    found = families(load_rows(out))
    assert list(found) == ["weak_arm(·)"]  # one severity each of the others: no curve
    assert found["weak_arm(·)"].severities == [0.1, 0.9]
    assert set(found["weak_arm(·)"].gaps) == {"ikpi-decentralized", "other"}
    paths = write_report(out, tmp_path / "report")
    figure = paths["fragility_weak_arm(·)"]
    assert figure.name == "fragility-weak_arm.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "## Fragility curves" in paths["markdown"].read_text()
    page = paths["html"].read_text()
    assert "<h2>Fragility curves</h2>" in page and 'alt="fragility weak_arm(·)"' in page
