import dataclasses
import json
import pickle
import subprocess
import sys

from plugins import ArmHold, DriveForward

from decentral.experiments.jobs import spec_row
from decentral.experiments.results import load_rows
from decentral.experiments.scenario import load_scenario, parse_scenario
from decentral.experiments.sweep import run_sweep
from decentral.faults.conditions import get_condition

TINY = """
name = "tiny"
conditions = ["nominal", "disabled_arm"]
targets = ["p1"]
repetitions = 2
jitter = 0.5
duration = 1.0
"""


def _specs(controllers):
    return parse_scenario(TINY).episodes(controllers)


def test_a_failing_controller_is_recorded_and_the_others_finish(tmp_path):
    specs = _specs(["ikpi-centralized", "plugins:Raises", "missing-controller"])
    rows = run_sweep(specs, out=tmp_path)
    by = {}
    for row in rows:
        by.setdefault(row["controller"], []).append(row)
    assert all(r["status"] == "ok" for r in by["ikpi-centralized"])
    assert all("boom" in r["reason"] for r in by["plugins:Raises"])
    assert all("unknown controller" in r["reason"] for r in by["missing-controller"])
    assert len(list((tmp_path / "episodes").glob("*.json"))) == len(specs)


def test_resume_skips_finished_episodes(tmp_path):
    specs = _specs(["ikpi-decentralized"])
    seen = []
    run_sweep(specs[:2], out=tmp_path)
    rows = run_sweep(specs, out=tmp_path, progress=seen.append)
    assert seen[0] == dict(skipped=2, total=4, finished=2, failed=0, retried=0, superseded=0)
    assert len([s for s in seen if "key" in s]) == 2
    assert len(rows) == 4 and len(load_rows(tmp_path)) == 4
    assert not list(tmp_path.rglob("*.tmp"))


def test_two_workers_give_the_same_files_as_one(tmp_path):
    # an MPC too: its per-step solve times are wall clock and must stay out of the files
    specs = _specs(["ikpi-decentralized", "mpc-centralized"])
    run_sweep(specs, out=tmp_path / "one", workers=1)
    run_sweep(specs, out=tmp_path / "two", workers=2)
    for path in sorted((tmp_path / "one" / "episodes").glob("*.json")):
        twin = tmp_path / "two" / "episodes" / path.name
        assert path.read_bytes() == twin.read_bytes()
    row = json.loads(next((tmp_path / "one" / "episodes").glob("*.json")).read_text())
    assert row["metrics"]["final_distance"] is not None and "timing" not in row
    provenance = json.loads((tmp_path / "one" / "provenance.json").read_text())
    assert "mujoco" in provenance["versions"]


def test_a_spec_keeps_its_key_and_file_spec():
    # the identity of an episode: pinned, so a change to it (every folder reruns) is deliberate
    spec = load_scenario("paper").episodes(["ikpi-centralized"])[0]
    assert spec.key == "ikpi-centralized__nominal__p1__r0__7fdb7e48ce"
    assert list(spec_row(spec)["spec"]) == [
        "controller", "condition", "condition_fingerprint", "target_label", "target",
        "repetition", "seed", "duration", "control_dt", "success_tol",
    ]  # fmt: skip
    assert spec_row(spec)["spec"]["condition"] == "nominal"
    assert spec_row(spec)["spec"]["condition_fingerprint"] == "4f53cda18c2baa0c"
    assert spec.condition_def == get_condition("nominal")
    twin = pickle.loads(pickle.dumps(spec))
    assert twin == spec and hash(twin) == hash(spec) and twin.condition_def == spec.condition_def
    moved = dataclasses.replace(spec, condition="disabled_arm")
    assert moved.condition_def == get_condition("disabled_arm")


USER_SCRIPT = """
import json, sys
import decentral as dc
from decentral.faults.conditions import DisableAgent
from decentral.experiments.scenario import parse_scenario


class MyArm(dc.Controller):
    agents = ("arm",)
    observation_set = "my_set"

    def act(self, obs):
        return {"arm": 0.0 * obs["arm"]["arm_q"]}


if __name__ == "__main__":  # a spawned worker re-runs the script, but not this block
    dc.register_condition(dc.Condition("my_fault", (DisableAgent("arm"),), "made here"))
    dc.register_observation_set(
        dc.ObservationSet("my_set", {"base": ("base_pose", "target"), "arm": ("arm_q", "target")})
    )
    scenario = parse_scenario(
        'name = "mine"\\nconditions = ["nominal", "my_fault"]\\ntargets = ["p1", "p2"]\\n'
        'duration = 1.0\\n'
    )
    rows = dc.sweep(scenario, controllers=["base=ikpi-base,arm=__main__:MyArm"],
                    out=sys.argv[1], workers=2)
    print(json.dumps([[r["condition"], r["status"], r["reason"]] for r in rows]))
"""


def test_conditions_and_observation_sets_registered_in_a_script_reach_spawned_workers(
    tmp_path,
):
    script = tmp_path / "user_script.py"
    script.write_text(USER_SCRIPT)
    out = tmp_path / "res"
    done = subprocess.run(
        [sys.executable, str(script), str(out)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    rows = json.loads(done.stdout.strip().splitlines()[-1])
    assert len(rows) == 4 and all(status == "ok" for _, status, _ in rows), rows
    assert sorted({cond for cond, _, _ in rows}) == ["my_fault", "nominal"]
    files = [json.loads(p.read_text()) for p in (out / "episodes").glob("*.json")]
    assert sorted(f["spec"]["condition"] for f in files) == [
        "my_fault", "my_fault", "nominal", "nominal"
    ]  # fmt: skip


def test_retry_failed_runs_the_failed_episodes_again_and_keeps_the_ok_ones(tmp_path):
    specs = _specs(["ikpi-centralized", "plugins:Raises"])
    run_sweep(specs, out=tmp_path)
    kept = []
    run_sweep(specs, out=tmp_path, progress=kept.append)
    assert kept[0] == dict(skipped=8, total=8, finished=4, failed=4, retried=0, superseded=0)
    retried = []
    rows = run_sweep(specs, out=tmp_path, progress=retried.append, retry_failed=True)
    assert retried[0] == dict(skipped=4, total=8, finished=4, failed=0, retried=4, superseded=0)
    assert [r["controller"] for r in retried[1:]] == ["plugins:Raises"] * 4
    assert [r["status"] for r in rows] == ["ok"] * 4 + ["failed"] * 4


def test_a_failed_row_keeps_its_traceback_and_ok_files_have_none(tmp_path):
    specs = _specs(["ikpi-centralized", "plugins:Raises"])
    run_sweep(specs, out=tmp_path)
    files = {p.name: json.loads(p.read_text()) for p in (tmp_path / "episodes").glob("*.json")}
    failed = [f for f in files.values() if f["status"] == "failed"]
    assert len(failed) == 4 and all("traceback" not in f for f in files.values() if f not in failed)
    assert "RuntimeError: boom" in failed[0]["traceback"]
    assert 'raise RuntimeError("boom")' in failed[0]["traceback"]  # the controller's own line
    assert failed[0]["reason"].endswith("(at step 0, t = 0.00 s)")


def test_api_sweep_checks_every_name_before_any_work(tmp_path):
    import pytest

    import decentral as dc
    from decentral import ConfigError, UnknownNameError

    out, tiny = tmp_path / "never", parse_scenario(TINY)
    with pytest.raises(UnknownNameError, match="unknown controller 'ikpi-centralised'"):
        dc.sweep(tiny, controllers=["ikpi-centralized", "ikpi-centralised"], out=out)
    with pytest.raises(UnknownNameError, match="unknown condition 'disabled-arm'"):
        dc.sweep(parse_scenario(TINY), conditions=["disabled-arm"], out=out)
    with pytest.raises(ConfigError, match="does not drive agent 'base'"):
        dc.sweep(parse_scenario(TINY), controllers=["base=ikpi-arm,arm=ikpi-arm"], out=out)
    with pytest.raises(ConfigError, match=r"sweep controllers are specs \(strings\)") as info:
        dc.sweep(parse_scenario(TINY), controllers=[DriveForward()], out=out)
    assert "\n" not in str(info.value) and "module:Class" in str(info.value)
    assert not out.exists()


def test_api_sweep_overrides_conditions_duration_and_repetitions():
    from decentral.api import plan_sweep

    plan = plan_sweep(
        parse_scenario(TINY), ["ikpi-centralized"], ["push"], duration=0.5, repetitions=3
    )
    assert [s.condition for s in plan.specs] == ["push"] * 3
    assert {s.duration for s in plan.specs} == {0.5} and plan.config["repetitions"] == 3


def test_api_run_takes_a_controller_object_a_list_or_a_team():
    import decentral as dc
    from decentral.controllers.ikpi import BaseIKPI

    assert dc.run(DriveForward(), [2.0, 0.0, 0.5], duration=0.2).controller == "drive-forward"
    mixed = dc.run([BaseIKPI(), ArmHold()], "p1", duration=0.2)
    assert mixed.status == "ok" and mixed.controller == "ikpi-base+arm-hold"
    team = dc.Team([DriveForward()], name="mine")
    assert dc.run(team, "p1", duration=0.2).controller == "mine"


def test_load_results_is_a_data_frame_of_episodes_and_provenance_names_the_plug_ins(tmp_path):
    import decentral as dc

    specs = _specs(["ikpi-centralized", "plugins:Raises"])
    run_sweep(specs, out=tmp_path, config={"controllers": ["ikpi-centralized", "plugins:Raises"]})
    frame = dc.load_results(tmp_path)
    assert len(frame) == len(specs) and frame["key"].is_unique
    assert {"controller", "condition", "status", "final_distance", "gap_to_optimum"} <= set(
        frame.columns
    )
    ok = frame[frame["status"] == "ok"]
    assert len(ok) == 4 and ok["final_distance"].notna().all()
    assert (frame[frame["status"] == "failed"]["reason"].str.contains("boom")).all()
    plugins = json.loads((tmp_path / "provenance.json").read_text())["plugins"]
    ikpi = plugins["ikpi-centralized"]
    assert ikpi["distribution"] == "decentral" and ikpi["version"]
    assert ikpi["entry_point"] == "decentral.controllers.ikpi:CentralizedIKPI"
    assert plugins["plugins:Raises"]["file"].endswith("plugins.py")


def test_load_results_of_a_missing_folder_says_so(tmp_path):
    import pytest

    import decentral as dc

    with pytest.raises(dc.ConfigError, match="does not exist"):
        dc.load_results(tmp_path / "nope")
