"""``dc.sweep`` in a script: workers from an unguarded top level are refused before any
episode runs, and a sweep whose episodes failed says so and returns a status to check."""

from __future__ import annotations

import subprocess
import sys
import time
import types
import warnings

import pytest

import decentral as dc
from decentral.experiments.backends.main_guard import check_main_guarded
from decentral.experiments.scenario import parse_scenario

TINY = """
name = "tiny"
conditions = ["nominal"]
targets = ["p1", "p2"]
duration = 0.5
"""

UNGUARDED = f"""
import sys
import decentral as dc
from decentral.experiments.scenario import parse_scenario

rows = dc.sweep(parse_scenario({TINY!r}), ["ikpi-decentralized"], out=sys.argv[1], workers=2)
print(len(rows), "rows")
"""


def test_an_unguarded_script_is_one_line_config_error_before_any_episode(tmp_path):
    script = tmp_path / "my_sweep.py"
    script.write_text(UNGUARDED)
    out = tmp_path / "res"
    started = time.monotonic()
    done = subprocess.run(
        [sys.executable, str(script), str(out)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode != 0 and "rows" not in done.stdout
    last = done.stderr.strip().splitlines()[-1]
    assert last == (
        "decentral.errors.ConfigError: worker processes started from the top level of "
        "my_sweep.py (line 6): each one imports my_sweep.py again and would run that line "
        'again; put the call under `if __name__ == "__main__":` (or use workers=1)'
    )
    assert "BrokenProcessPool" not in done.stderr and not out.exists()  # no folder, no episode
    assert time.monotonic() - started < 60


def _as_main(tmp_path, monkeypatch, source: str) -> None:
    """Run ``source`` as the ``__main__`` script ``script.py`` would be."""
    path = tmp_path / "script.py"
    path.write_text(source)
    main = types.ModuleType("__main__")
    main.__file__, main.__spec__ = str(path), None
    main.check = check_main_guarded
    monkeypatch.setitem(sys.modules, "__main__", main)
    exec(compile(source, str(path), "exec"), vars(main))


@pytest.mark.parametrize(
    "source",
    [
        'if __name__ == "__main__":\n    check()\n',
        'def main():\n    check()\n\n\nif "__main__" == __name__:\n    main()\n',
        "def later():\n    check()\n",  # defined, never called at the top level
    ],
)
def test_a_guarded_call_is_fine(tmp_path, monkeypatch, source):
    _as_main(tmp_path, monkeypatch, source)


@pytest.mark.parametrize(
    ("source", "line"),
    [
        ("import os\ncheck()\n", 2),
        ('def main():\n    check()\n\n\nmain()\nif __name__ == "__main__":\n    pass\n', 5),
    ],
)
def test_an_unguarded_call_names_the_script_and_the_line(tmp_path, monkeypatch, source, line):
    with pytest.raises(dc.ConfigError, match=rf"top level of script\.py \(line {line}\)"):
        _as_main(tmp_path, monkeypatch, source)


def test_no_script_to_import_again_is_fine(monkeypatch):
    main = types.ModuleType("__main__")  # python -c, an interactive session: no __file__
    monkeypatch.setitem(sys.modules, "__main__", main)
    exec(compile("check()", "<string>", "exec"), {**vars(main), "check": check_main_guarded})


def test_a_sweep_with_failed_episodes_warns_and_says_so_in_its_status():
    scenario = parse_scenario(TINY)
    with pytest.warns(UserWarning, match=r"^2 of 4 episodes failed \(rows\.failed lists them\)"):
        rows = dc.sweep(scenario, ["ikpi-decentralized", "plugins:Raises"])
    assert isinstance(rows, list) and len(rows) == 4 and rows.ok is False
    assert [r["controller"] for r in rows.failed] == ["plugins:Raises"] * 2
    assert "boom" in rows.failed[0]["reason"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fine = dc.sweep(scenario, ["ikpi-decentralized"])
    assert fine.ok is True and fine.failed == [] and fine == list(fine)
