"""Kill a sweep mid-way (SIGKILL), re-run it: no lost and no duplicated episodes."""

import json
import os
import signal
import subprocess
import sys
import time

from decentral.experiments.results import load_rows
from decentral.experiments.scenario import load_scenario
from decentral.experiments.sweep import run_sweep

SCENARIO = """
name = "killme"
conditions = ["nominal", "disabled_arm"]
targets = ["p1", "p3"]
repetitions = 3
jitter = 0.5
duration = 4.0
"""


def test_killed_sweep_resumes_to_the_same_results(tmp_path):
    path = tmp_path / "killme.toml"
    path.write_text(SCENARIO)
    out = tmp_path / "res"
    code = (
        f"import decentral as dc; dc.sweep({str(path)!r}, "
        f"controllers=['ikpi-decentralized'], out={str(out)!r})"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], env=os.environ.copy())
    deadline = time.time() + 60
    while time.time() < deadline and len(list((out / "episodes").glob("*.json"))) < 3:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = len(list((out / "episodes").glob("*.json")))
    specs = load_scenario(path).episodes(["ikpi-decentralized"])
    assert 3 <= finished < len(specs), "the sweep should have been killed mid-way"

    rows = run_sweep(specs, out=out)
    keys = [r["key"] for r in load_rows(out)]
    assert sorted(keys) == sorted(s.key for s in specs)  # none lost, none twice
    assert all(r["status"] == "ok" for r in rows)

    fresh = tmp_path / "fresh"
    run_sweep(specs, out=fresh)
    for spec in specs:
        name = f"{spec.key}.json"
        assert json.loads((out / "episodes" / name).read_text()) == json.loads(
            (fresh / "episodes" / name).read_text()
        )
