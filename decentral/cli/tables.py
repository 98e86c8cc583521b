"""Numbers and the summary table as the commands print them."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Callable, Sequence

import typer

from decentral.cli import root
from decentral.cli.root import _say, console, err


def _fmt(value, digits: int = 4) -> str:
    """A number for a table: ``digits`` decimals, never ``-0.000``; ``-`` for None."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if value != value:
            return "nan"
        text = f"{value:.{digits}f}"
        return text[1:] if text.startswith("-") and float(text) == 0 else text
    return str(value)


#: (header, the cell from a summarize() entry, what the header means)
_SUMMARY_COLUMNS: tuple[tuple[str, Callable[[dict], str], str], ...] = (
    ("n", lambda e: str(e.get("episodes", "-")), "episodes"),
    ("fail", lambda e: str(e.get("failed", "-")), "failed episodes"),
    (
        "gap ± CI",
        lambda e: _gap(
            e, f"{_num(e.get('gap_to_optimum'))} ± {_num(e.get('gap_to_optimum_ci95'))}"
        ),
        "gap to the geometric optimum [m], mean ± 95 % CI",
    ),
    ("med", lambda e: _gap(e, _num(e.get("gap_median"))), "its median"),
    ("p90", lambda e: _gap(e, _num(e.get("gap_p90"))), "its 90th percentile"),
    ("opt", lambda e: _gap(e, _num(e.get("reached_optimum_rate"), 2)), "reached-optimum rate"),
    ("succ", lambda e: _num(e.get("success_rate"), 2), "success rate"),
    ("div", lambda e: str(e.get("diverged", "-")), "diverged episodes"),
    ("degr", lambda e: _gap(e, _num(e.get("degradation"))), "degradation vs nominal [m]"),
)


def _gap(entry: dict, cell: str) -> str:
    """``unknown`` for a figure read from the optimum when no ok episode has one known."""
    unknown = entry.get("gap_unknown", 0)
    ok = entry.get("episodes", 0) - entry.get("failed", 0)
    return "unknown" if unknown and unknown == ok else cell


def _num(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return _fmt(float(value), digits)


def summary_lines(entries: Sequence[dict], width: int = 80) -> list[str]:
    """The summary table as plain lines: each controller on a line of its own, its
    conditions indented below it, so names stay whole at any width; the short headers are
    explained below the table. Columns are two spaces apart, one where two would make a
    line longer than ``width``."""
    headers = ["condition", *(h for h, _, _ in _SUMMARY_COLUMNS)]
    rows = [["  " + e["condition"], *(f(e) for _, f, _ in _SUMMARY_COLUMNS)] for e in entries]
    widths = [max(len(r[i]) for r in [headers, *rows]) for i in range(len(headers))]
    gap = "  " if sum(widths) + 2 * (len(widths) - 1) <= width else " "

    def line(cells: list[str]) -> str:
        first = cells[0].ljust(widths[0])
        rest = (c.rjust(w) for c, w in zip(cells[1:], widths[1:], strict=True))
        return gap.join([first, *rest]).rstrip()

    lines = [line(headers)]
    controller = None
    for entry, row in zip(entries, rows, strict=True):
        if entry["controller"] != controller:
            controller = entry["controller"]
            lines.append(str(controller))
        lines.append(line(row))
    legend = "; ".join(f"{h}: {meaning}" for h, _, meaning in _SUMMARY_COLUMNS)
    lines += textwrap.wrap(legend, width=max(width, 40), break_on_hyphens=False)
    return lines


def _print_summary(rows: list[dict]) -> None:
    from decentral.episode.metrics import summarize

    _say(console, "summary")
    for text in summary_lines(summarize(rows), console.width):
        _say(console, text)
    failed = [r for r in rows if r.get("status") != "ok"]
    for row in failed[:10]:
        _say(err, f"failed: {row['key']}: {row.get('reason')}")
        if root._DEBUG and row.get("traceback"):
            _say(err, row["traceback"].rstrip())
    if len(failed) > 10:
        _say(err, f"... and {len(failed) - 10} more failed episode(s)")


def _check_all_failed(rows: list[dict]) -> None:
    """Exit 1 when a sweep produced episodes and every one failed."""
    if rows and all(r.get("status") != "ok" for r in rows):
        _say(err, f"decentral: error: all {len(rows)} episodes failed; reasons above")
        raise typer.Exit(1)
