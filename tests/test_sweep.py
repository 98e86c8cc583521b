import json

from decentral.scenario import parse_scenario
from decentral.sweep import load_rows, run_sweep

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
    assert seen[0] == {"skipped": 2, "total": 4}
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
