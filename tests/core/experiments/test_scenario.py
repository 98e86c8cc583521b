import pytest

from decentral import ScenarioError, UnknownNameError, load_scenario
from decentral.experiments.scenario import available_scenarios, parse_scenario


def test_the_paper_protocol_ships():
    paper = load_scenario("paper")
    assert paper.targets == {"p1": (0.4, -0.6, 0.5), "p2": (0.3, 2.0, 0.7), "p3": (-2.0, -1.0, 0.4)}
    assert paper.repetitions == 10 and paper.jitter == 0.5 and paper.duration == 40.0
    assert paper.conditions == ("nominal", "disabled_arm", "perturbed_start")
    assert {"paper", "quick", "faults"} <= set(available_scenarios())


def test_jitter_is_uniform_in_the_box_seeded_and_shared_by_controllers():
    paper = load_scenario("paper")
    episodes = paper.episodes(["a", "b"])
    assert len(episodes) == 2 * 3 * 3 * 10
    by_controller = {}
    for e in episodes:
        by_controller.setdefault(e.controller, []).append((e.condition, e.target, e.seed))
        offset = [t - c for t, c in zip(e.target, paper.targets[e.target_label], strict=True)]
        assert all(abs(o) <= 0.25 for o in offset)
    assert by_controller["a"] == by_controller["b"]
    assert len({e.target for e in episodes}) == 30
    assert [e.key for e in load_scenario("paper").episodes(["a"])] == [
        e.key for e in episodes if e.controller == "a"
    ]


def test_scenario_from_a_path_with_custom_targets(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('name = "mine"\ntargets = {far = [3.0, 0.0, 0.5]}\nrepetitions = 2\n')
    scenario = load_scenario(path)
    assert scenario.targets == {"far": (3.0, 0.0, 0.5)} and scenario.source == str(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name = ", "not valid TOML"),
        ('name = "x"\nrepetitons = 3', "unknown field 'repetitons'"),
        ('name = "x"\nrepetitions = "ten"', "field 'repetitions' must be int"),
        ('name = "x"\nrepetitions = 0', "field 'repetitions' = 0 out of range"),
        ('name = "x"\njitter = -1.0', "field 'jitter'"),
        ('name = "x"\nduration = nan', "field 'duration'"),
        ('name = "x"\ntargets = ["p9"]', "unknown target 'p9'"),
        ('name = "x"\ntargets = {a = [1.0, 2.0]}', "targets.a' must be 3 finite numbers"),
        ('name = "x"\ntargets = {a = [1.0, 2.0, inf]}', "targets.a' must be 3 finite numbers"),
        ('name = "x"\nconditions = ["nominal", "melted"]', "unknown condition 'melted'"),
        ('name = "x"\ntargets = ["p1", 3]', "3 is neither a label nor a table"),
        ('name = "x"\ntargets = ["p1", {p1 = [1.0, 2.0, 3.0]}]', "label 'p1' given twice"),
        ('name = "x"\ntargets = ["p1", {}]', "empty table"),
        ("repetitions = 2", "missing required field 'name'"),
    ],
)
def test_malformed_scenarios_name_file_and_field(text, message):
    with pytest.raises(ScenarioError, match=message) as info:
        parse_scenario(text, source="bad.toml")
    assert str(info.value).startswith("bad.toml: ")


def test_unknown_scenario_name():
    accepted = "unknown scenario 'nope'; accepted: fault-zoo, faults, paper"
    with pytest.raises(UnknownNameError, match=accepted):
        load_scenario("nope")


def test_targets_may_mix_shipped_labels_and_tables_in_a_list():
    scenario = parse_scenario('name = "x"\ntargets = ["p1", {far = [3.0, 0.0, 0.5]}, "p3"]')
    assert scenario.targets == {
        "p1": (0.4, -0.6, 0.5), "far": (3.0, 0.0, 0.5), "p3": (-2.0, -1.0, 0.4)
    }  # fmt: skip
    section = parse_scenario('name = "x"\n[targets]\nfar = [3.0, 0.0, 0.5]\n')
    assert section.targets == {"far": (3.0, 0.0, 0.5)}


def test_a_target_below_the_floor_is_accepted_with_a_one_line_warning():
    from decentral.task.targets import parse_target

    with pytest.warns(UserWarning, match=r"targets.deep' is below the floor \(z = -0.2 m < 0\)"):
        scenario = parse_scenario('name = "x"\ntargets = {deep = [1.0, 0.0, -0.2]}', "s.toml")
    assert scenario.targets["deep"] == (1.0, 0.0, -0.2)
    with pytest.warns(UserWarning, match="below the floor") as seen:
        parse_target("1,0,-0.1")
    assert len(seen) == 1 and "\n" not in str(seen[0].message)


def test_the_documented_scenario_syntax_parses():
    # the module docstring is the reference for the format: its example must be valid
    import decentral.experiments.scenario as module

    text = module.__doc__.split("::")[1].split("``targets``")[0]
    example = "\n".join(line[4:] for line in text.splitlines())
    assert parse_scenario(example).repetitions == 10


def test_dynamics_is_a_scenario_field_and_part_of_a_non_default_episode_identity():
    import dataclasses

    from decentral.errors import ScenarioError
    from decentral.experiments.scenario import load_scenario, parse_scenario

    quick = load_scenario("quick")
    assert quick.dynamics == "kinematic"
    kinematic = quick.episodes(["ikpi-centralized"])[0]
    assert "dynamics" not in kinematic.identity()  # kinematic keys are what they always were
    wheeled = dataclasses.replace(quick, dynamics="wheeled").episodes(["ikpi-centralized"])[0]
    assert wheeled.identity()["dynamics"] == "wheeled" and wheeled.key != kinematic.key
    text = 'name = "w"\ndynamics = "wheeled"\n'
    assert parse_scenario(text).dynamics == "wheeled"
    with pytest.raises(ScenarioError, match="unknown dynamics 'skates'; accepted: kinematic"):
        parse_scenario('name = "w"\ndynamics = "skates"\n')
