"""The one progress view: a run's events, running jobs' reports, and rich bars."""

from __future__ import annotations

import io
from dataclasses import dataclass

from rich.console import Console

from decentral.experiments.execution import Execution
from decentral.experiments.progress import Bars, is_start, is_update
from decentral.experiments.runner import run_jobs


@dataclass(frozen=True)
class Halves:
    """A job that reports half way and at the end."""

    name: str

    @property
    def key(self) -> str:
        return self.name

    def run(self, scratch=None, report=None) -> dict:
        for done in (1, 2):
            if report is not None:
                report.put((self.name, done, 2, f"step {done}"))
        return {"status": "ok", "reason": ""}

    def failed(self, reason: str) -> dict:
        return {"status": "failed", "reason": reason}


class Seen(list):
    updates = True  # a view that shows running jobs' progress gets their reports

    def __call__(self, event: dict) -> None:
        self.append(event)


def test_a_view_that_asks_for_updates_gets_the_jobs_reports():
    seen = Seen()
    run_jobs([Halves("a"), Halves("b")], Execution(), progress=seen)
    assert is_start(seen[0]) and seen[0]["total"] == 2
    updates = [(e["update"], e["completed"], e["info"]) for e in seen if is_update(e)]
    assert updates == [("a", 1, "step 1"), ("a", 2, "step 2"), ("b", 1, "step 1"),
                       ("b", 2, "step 2")]  # fmt: skip
    assert [e["key"] for e in seen[1:] if not is_update(e)] == ["a", "b"]


def test_a_plain_callback_gets_no_reports():
    seen: list[dict] = []
    run_jobs([Halves("a")], Execution(), progress=seen.append)
    assert len(seen) == 2 and not any(is_update(e) for e in seen)


def test_bars_draw_one_bar_per_job_and_call_on_start_even_when_quiet():
    out = io.StringIO()
    console = Console(file=out, width=100, force_terminal=False)
    with Bars({"a": "job a", "b": "job b"}, console=console) as view:
        run_jobs([Halves("a"), Halves("b")], Execution(), progress=view)
    text = out.getvalue()
    assert "job a" in text and "job b" in text and "done" in text
    starts: list[dict] = []
    with Bars({"a": "a"}, on_start=lambda counts, _: starts.append(counts), enabled=False) as quiet:
        run_jobs([Halves("a")], Execution(), progress=quiet)
    assert starts and starts[0]["total"] == 1 and not quiet.updates
