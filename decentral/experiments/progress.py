"""Progress of long work: the events a run of jobs sends, and one rich view of them.

:func:`decentral.experiments.runner.run_jobs` calls a ``progress`` callable with:

1. the first counts, once: ``{"total", "skipped", "finished", "failed", "retried"}`` (jobs
   in all; kept from the store; of those, OK and failed; failed ones on disk run again),
   plus what the caller adds (an episode sweep: ``"superseded"``);
2. each job's record as it ends (it has the job's ``"key"``);
3. where the view asks for them (its ``updates`` attribute is True), a running job's
   progress: ``{"update": key, "completed", "total", "info"}``.

:class:`Bars` shows them with rich: one bar for the whole run (episodes), or one bar per
job (training seeds, study runs).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

Progress = Callable[[dict[str, Any]], None]


def is_start(event: dict[str, Any]) -> bool:
    """Whether ``event`` is the first counts of a run."""
    return "total" in event and "skipped" in event


def is_update(event: dict[str, Any]) -> bool:
    """Whether ``event`` is a running job's progress (not a record)."""
    return "update" in event


class Bars:
    """A rich view of a run's events (nothing at all when ``enabled`` is False).

    Args:
        labels: one bar per job, ``{key: label}``; None for one bar for the whole run.
        describe: the text beside the whole run's bar after a record (default: its key).
        on_start: called with the first counts and the bar's console (a resume message),
            enabled or not.
        console: the rich console to draw on (default: rich's).
        enabled: False for no output (a quiet run).
    """

    def __init__(
        self,
        labels: dict[str, str] | None = None,
        describe: Callable[[dict[str, Any]], str] | None = None,
        on_start: Callable[[dict[str, Any], Any], None] | None = None,
        console: Any = None,
        enabled: bool = True,
    ) -> None:
        self.labels, self.describe, self.on_start = labels, describe, on_start
        self.console, self.enabled = console, enabled
        self.tasks: dict[str, Any] = {}

    @property
    def updates(self) -> bool:
        """Whether this view shows running jobs' progress (one bar per job)."""
        return self.enabled and self.labels is not None

    def __enter__(self) -> Bars:
        if not self.enabled:
            return self
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        info = TextColumn("{task.fields[info]}")
        if self.labels is None:  # the whole run: episodes done of all, the last one's outcome
            columns = (MofNCompleteColumn(), TimeElapsedColumn(), info)
        else:  # a bar per job: its share done, what it last reported
            columns = (TextColumn("{task.percentage:>3.0f} %"), info, TimeElapsedColumn())
        head = (TextColumn("{task.description}"), BarColumn())
        self.bar = Progress(*head, *columns, console=self.console)
        self.bar.__enter__()
        if self.labels is None:
            self.tasks[""] = self.bar.add_task("episodes", total=None, info="")
        return self

    def _job(self, key: str) -> Any:
        """The bar of job ``key``, added when the job first reports (kept jobs get none)."""
        if key not in self.tasks:
            label = (self.labels or {}).get(key, key)
            self.tasks[key] = self.bar.add_task(label, total=None, info="")
        return self.tasks[key]

    def __call__(self, event: dict[str, Any]) -> None:
        """Show one event (see the module docstring); ``on_start`` is called even when the
        view is not enabled (a resume message is not a progress bar)."""
        if is_start(event) and self.on_start is not None:
            self.on_start(event, self.bar.console if self.enabled else self.console)
        if not self.enabled:
            return
        if is_start(event):
            if self.labels is None:
                self.bar.update(self.tasks[""], total=event["total"], completed=event["skipped"])
        elif is_update(event):
            task = self._job(event["update"])
            self.bar.update(task, completed=event["completed"], total=event["total"],
                            info=event["info"])  # fmt: skip
        elif self.labels is None:
            text = self.describe(event) if self.describe else event.get("key", "")
            self.bar.update(self.tasks[""], advance=1, info=text)
        else:
            task = self._job(event.get("key", ""))
            total = self.bar.tasks[task].total or 1.0
            info = "done" if event.get("status") == "ok" else "failed"
            self.bar.update(task, total=total, completed=total, info=info)

    def __exit__(self, *exc: Any) -> None:
        if self.enabled:
            self.bar.__exit__(*exc)


__all__ = ["Bars", "Progress", "is_start", "is_update"]
