"""A script run from the repository root imports the local decentral/ folder, which has no
controllers/: after a plain ``pip install .`` that used to fail with ``No module named
'decentral.controllers'``. The source tree maps the plug-in folders itself."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# as after a non-editable install: no editable-install finder, the checkout first on the path
SCRIPT = f"""
import json, sys
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
sys.path.insert(0, {str(ROOT)!r})
import decentral.controllers.ikpi, decentral.learned, decentral.studies, decentral.scenarios
from importlib import resources
import decentral
print(json.dumps({{
    "decentral": decentral.__file__,
    "controllers": decentral.controllers.__file__,
    "learned": decentral.learned.__file__,
    "studies": decentral.studies.__file__,
    "scenarios": sorted(p.name for p in resources.files("decentral.scenarios").iterdir()),
    "tests": __import__("importlib.util").util.find_spec("decentral.tests") is not None,
}}))
"""


def test_the_source_tree_maps_the_plug_in_folders_into_decentral(tmp_path):
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout.strip().splitlines()[-1])
    assert found["decentral"] == str(ROOT / "decentral" / "__init__.py")
    assert found["controllers"] == str(ROOT / "controllers" / "__init__.py")
    assert found["learned"] == str(ROOT / "learned" / "__init__.py")
    assert found["studies"] == str(ROOT / "studies" / "__init__.py")
    assert "paper.toml" in found["scenarios"]
    assert not found["tests"]  # only the mapped folders, nothing else at the root
