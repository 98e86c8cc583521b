"""Ctrl-C on a real ``decentral sweep --workers 2``: at worker start-up, mid-sweep (twice)
and during the report. One line, exit 130, no traceback, no worker left, every finished
episode kept, and the same sweep again resumes."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import decentral as dc

pytestmark = pytest.mark.skipif(os.name != "posix", reason="process groups and SIGINT")

SCENARIO = """
name = "ctrl-c"
conditions = ["nominal", "disabled_arm"]
targets = ["p1", "p2", "p3"]
repetitions = 4
duration = 3.0
"""
LINE = re.compile(
    r"decentral: interrupted: (\d+) kept, (\d+) to run; rerun the same command to resume"
)
#: seconds from Ctrl-C to exit the issue allows
PROMPT = 5.0


def _decentral() -> list[str]:
    """The installed ``decentral`` script (what a user runs), else ``python -m``."""
    script = Path(sys.executable).with_name("decentral")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "decentral.cli"]


def _as_from_a_terminal() -> None:
    # a shell starts a background job (CI's `cmd &`) with SIGINT ignored, and the test's own
    # processes inherit that; an interactive shell starts the command with SIGINT at default
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class _Run:
    """``decentral ARGS`` (or ``command``) in a process group of its own, so that SIGINT to
    the group is what a terminal's Ctrl-C sends: the command and its workers alike."""

    def __init__(self, *args: str, command: list[str] | None = None) -> None:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(
            command or [*_decentral(), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, start_new_session=True, env=env, preexec_fn=_as_from_a_terminal,
        )  # fmt: skip
        self.out: list[str] = []
        self.err: list[str] = []
        self._readers = [
            threading.Thread(target=lambda s=s, to=to: to.extend(s), daemon=True)
            for s, to in ((self.proc.stdout, self.out), (self.proc.stderr, self.err))
        ]
        for reader in self._readers:
            reader.start()

    def wait_until(self, ready, timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        while not ready():
            assert self.proc.poll() is None, "".join(self.err)
            assert time.monotonic() < deadline, "the moment to interrupt never came"
            time.sleep(0.01)

    def ctrl_c(self, again_after: float | None = None) -> float:
        """Ctrl-C (and a second one); the seconds until the command exited."""
        started = time.monotonic()
        os.killpg(self.proc.pid, signal.SIGINT)
        if again_after is not None:
            time.sleep(again_after)
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGINT)
        self.finish(timeout=30)
        return time.monotonic() - started

    def finish(self, timeout: float = 120.0) -> int:
        try:
            self.proc.wait(timeout)
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
            for reader in self._readers:
                reader.join(5)
        return self.proc.returncode

    @property
    def stderr(self) -> str:
        return "".join(self.err)

    def alive_in_group(self) -> list[str]:
        """Processes of the command's group still running (Linux /proc; zombies are done)."""
        alive = []
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rpartition(")")[2].split()
            except OSError:
                continue
            if int(fields[2]) == self.proc.pid and fields[0] != "Z":
                alive.append(stat.parent.name)
        return alive


def _interrupted(run: _Run, seconds: float) -> tuple[int, int]:
    """Check the interrupt's outcome; ``(kept, to run)`` from its one line."""
    assert run.proc.returncode == 130, run.stderr
    assert seconds < PROMPT, f"took {seconds:.1f} s to stop"
    assert "Traceback" not in run.stderr and "Error:" not in run.stderr, run.stderr
    lines = [line for line in run.stderr.splitlines() if "interrupted" in line]
    assert len(lines) == 1, run.stderr
    match = LINE.fullmatch(lines[0].strip())
    assert match, lines[0]
    deadline = time.monotonic() + 2.0  # a worker reaped by now, or never
    while run.alive_in_group() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not run.alive_in_group(), "worker processes outlived the command"
    return int(match[1]), int(match[2])


@pytest.fixture
def scenario(tmp_path) -> Path:
    path = tmp_path / "ctrl-c.toml"
    path.write_text(SCENARIO)
    return path


def _sweep(scenario: Path, out: Path) -> tuple[str, ...]:
    return ("sweep", str(scenario), "-c", "ikpi-decentralized", "--workers", "2",
            "--out", str(out))  # fmt: skip


def _episodes(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in (out / "episodes").glob("*.json")}


def test_ctrl_c_while_the_workers_start(scenario, tmp_path):
    out = tmp_path / "res"
    run = _Run(*_sweep(scenario, out))
    run.wait_until((out / "provenance.json").exists)  # the workers start next
    assert _interrupted(run, run.ctrl_c()) == (0, 24)
    assert not _episodes(out)


def test_ctrl_c_twice_mid_sweep_keeps_the_finished_episodes_and_the_rerun_resumes(
    scenario, tmp_path
):
    out = tmp_path / "res"
    run = _Run(*_sweep(scenario, out))
    run.wait_until(lambda: len(_episodes(out)) >= 2)
    kept, todo = _interrupted(run, run.ctrl_c(again_after=0.05))
    finished = _episodes(out)
    assert kept == len(finished) >= 2 and todo == 24 - kept > 0
    assert not list(out.rglob("*.tmp"))

    # the same sweep again (in this process: what the command plans, without its start-up)
    seen: list[dict] = []
    rows = dc.sweep(str(scenario), ["ikpi-decentralized"], out=out, progress=seen.append)
    assert seen[0]["skipped"] == kept and len(seen) == 1 + todo and rows.ok
    after = _episodes(out)
    assert len(after) == 24
    assert all(after[name] == data for name, data in finished.items())  # kept, not rerun


def test_ctrl_c_during_the_report(tmp_path):
    out = tmp_path / "paper"
    # its episodes ran before (here, to save the workers' start-up): the report is next
    dc.sweep("quick", ["plugins:DriveForward"], ["nominal"], out=out, repetitions=1)
    run = _Run("bench", "paper", "--quick", "--reps", "1", "-c", "plugins:DriveForward",
               "--conditions", "nominal", "--workers", "2", "--out", str(out))  # fmt: skip
    run.wait_until(lambda: any(line.startswith("summary") for line in run.out))
    assert _interrupted(run, run.ctrl_c()) == (3, 0)
    assert len(_episodes(out)) == 3 and not (out / "report.html").exists()


SCRIPT = """
import sys
import decentral as dc

if __name__ == "__main__":
    dc.sweep(sys.argv[1], ["ikpi-decentralized"], out=sys.argv[2], workers=2)
"""


def test_ctrl_c_in_a_script_is_the_scripts_own_keyboard_interrupt(scenario, tmp_path):
    script, out = tmp_path / "script.py", tmp_path / "res"
    script.write_text(SCRIPT)
    run = _Run(command=[sys.executable, str(script), str(scenario), str(out)])
    run.wait_until(lambda: len(_episodes(out)) >= 1)
    seconds = run.ctrl_c()
    assert run.proc.returncode == -signal.SIGINT and seconds < PROMPT  # as Ctrl-C ends Python
    assert run.stderr.count("Traceback") == 1 and "multiprocessing" not in run.stderr
    last = run.stderr.strip().splitlines()[-1]
    match = re.fullmatch(r"KeyboardInterrupt: " + LINE.pattern.removeprefix("decentral: "), last)
    assert match and int(match[1]) == len(_episodes(out)), last
