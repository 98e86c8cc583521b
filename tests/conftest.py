import os
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))
# spawned sweep workers must find tests/plugins.py too
os.environ.setdefault("COLUMNS", "200")  # rich tables unwrapped in captured output
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(TESTS), os.environ.get("PYTHONPATH")]))

PAPER_TARGETS = {"p1": (0.4, -0.6, 0.5), "p2": (0.3, 2.0, 0.7), "p3": (-2.0, -1.0, 0.4)}


@pytest.fixture(autouse=True)
def _no_mujoco_log(tmp_path, monkeypatch):
    # MuJoCo writes MUJOCO_LOG.TXT into the working directory on warnings
    monkeypatch.chdir(tmp_path)
