"""The report's statistics over runs: IQM table, probabilities of improvement, performance
profiles, a ranking stated only as far as the intervals support it, and the paper's claims.

Methods and runs come from the controller specs (``sarl@3``: run 3 of ``sarl``; see
:mod:`decentral.analysis.statistics`); every number is computed from the rows.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from decentral.analysis.claims import check_claims, missing_for_claims
from decentral.analysis.plots import save_figure
from decentral.analysis.statistics import (
    FEW_RUNS,
    Estimate,
    Scores,
    degradation,
    iqm,
    pairwise,
    profiles,
    rate,
    score_matrices,
)
from decentral.episode.metrics import DEFAULT_SUCCESS_TOL, unknown_optimum

#: gap thresholds of the performance profiles [m]
TAUS = np.concatenate([[0.0], np.geomspace(0.002, 2.0, 40)])


@dataclasses.dataclass
class RunsSection:
    """The section as markdown lines, and the figure it shows."""

    markdown: list[str]
    figure: Path | None


def _order(conditions: Sequence[str]) -> list[str]:
    return sorted(conditions, key=lambda c: (c != "nominal", c))


def _runs_line(gaps: dict[str, dict[str, Scores]]) -> str:
    runs: dict[str, tuple[str, ...]] = {}
    for methods in gaps.values():
        for method, scores in methods.items():
            runs.setdefault(method, scores.runs)
    parts = [
        f"{m}: {len(r)} runs ({', '.join(r)})" if len(r) > 1 else f"{m}: 1 run"
        for m, r in sorted(runs.items())
    ]
    lines = "Runs per method: " + "; ".join(parts) + "."
    few = [f"{m} ({len(r)})" for m, r in sorted(runs.items()) if 1 < len(r) < FEW_RUNS]
    if few:
        lines += (
            f" **Warning: fewer than {FEW_RUNS} runs** for {', '.join(few)}: an interval over so"
            " few runs is too narrow (a 95 % bootstrap interval over 3 runs covers the truth"
            " about 3 times in 4), so read those intervals and verdicts as optimistic."
        )
    single = [m for m, r in sorted(runs.items()) if len(r) == 1]
    if single:
        lines += f" One run, no interval over runs: {', '.join(single)}."
    return lines


def _cell(est: Estimate, percent: bool = False) -> str:
    def f(x: float) -> str:
        return f"{100 * x:.0f} %" if percent else f"{x:.3g}"

    tasks = est.episodes // max(est.runs, 1)
    if est.runs <= 1:
        return f"{f(est.value)} (1 run × {tasks})"
    return f"{f(est.value)} [{f(est.low)}, {f(est.high)}] ({est.runs}×{tasks})"


def _method_table(
    by_condition: dict[str, dict[str, Scores]], estimate, percent: bool = False
) -> list[str]:
    """One row per method, one column per condition, cells from ``estimate(scores)``."""
    conditions = _order(by_condition)
    methods = sorted({m for c in by_condition.values() for m in c})
    lines = ["| method | " + " | ".join(conditions) + " |", "|---" * (len(conditions) + 1) + "|"]
    for method in methods:
        cells = [
            _cell(estimate(by_condition[c][method]), percent) if method in by_condition[c] else "–"
            for c in conditions
        ]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return lines


def _degradation(gaps: dict[str, dict[str, Scores]], reps: int) -> list[str]:
    """Per method and fault, the run's IQM gap minus the same run's nominal IQM gap."""
    if "nominal" not in gaps or len(gaps) < 2:
        return ["no nominal condition beside a fault: no degradation to report", ""]
    nominal = gaps["nominal"]
    found = {
        cond: {
            m: d
            for m, s in methods.items()
            if m in nominal and (d := degradation(s, nominal[m], reps)) is not None
        }
        for cond, methods in gaps.items()
        if cond != "nominal"
    }
    conditions = _order(found)
    methods = sorted({m for c in found.values() for m in c})
    lines = ["| method | " + " | ".join(conditions) + " |", "|---" * (len(conditions) + 1) + "|"]
    for method in methods:
        cells = [_cell(found[c][method]) if method in found[c] else "–" for c in conditions]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _gap_success(gaps: dict[str, dict[str, Scores]], reps: int) -> list[str]:
    tol = DEFAULT_SUCCESS_TOL
    success = {
        c: {m: dataclasses.replace(s, values=(s.values <= tol) * 1.0) for m, s in ms.items()}
        for c, ms in gaps.items()
    }
    lines = [f"**success** rate (gap to the optimum <= {100 * tol:.0f} cm), 95 % interval", ""]
    return [*lines, *_method_table(success, lambda s: rate(s, reps), percent=True), ""]


def _rates(rows: Sequence[dict[str, Any]], reps: int) -> list[str]:
    lines = []
    for metric, failed in (("success", 0.0), ("diverged", 1.0)):
        name = "reached the target (final distance <= 3 cm)" if metric == "success" else metric
        lines += [f"**{name}** rate, 95 % interval", ""]
        found = score_matrices(rows, metric, failed=failed)
        lines += [*_method_table(found, lambda s: rate(s, reps), percent=True), ""]
    return lines


def _pairs_tables(gaps: dict[str, dict[str, Scores]], reps: int) -> tuple[list[str], dict]:
    lines: list[str] = []
    found: dict[str, dict[tuple[str, str], Estimate]] = {}
    for cond in _order(gaps):
        several = {m: s for m, s in gaps[cond].items() if len(s.runs) > 1}
        if len(several) < 2:
            continue
        pairs = found[cond] = pairwise(several, reps)
        names = sorted(several)
        lines += [f"**{cond}**: P(row has a lower gap than column)", ""]
        lines += ["| | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
        for a in names:
            cells = ["–" if a == b else str(pairs[a, b]) for b in names]
            lines.append(f"| {a} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines, found


def _ranking(pairs: dict[str, dict[tuple[str, str], Estimate]]) -> list[str]:
    """Per condition, the pairs the intervals separate (P(improvement) interval above 1/2)
    and the pairs they do not."""
    lines = []
    for cond, found in pairs.items():
        names = sorted({a for a, _ in found})
        better = [f"{a} < {b}" for a in names for b in names if a != b and found[a, b].low > 0.5]
        open_ = [
            f"{a} ~ {b}"
            for i, a in enumerate(names)
            for b in names[i + 1 :]
            if found[a, b].low <= 0.5 and found[b, a].low <= 0.5
        ]
        text = f"- **{cond}**: lower gap, separated by the intervals: "
        text += ", ".join(better) or "none"
        text += "; not separated: " + (", ".join(open_) or "none") + "."
        lines.append(text)
    return lines


def _plot_profiles(gaps: dict[str, dict[str, Scores]], path: Path, reps: int) -> Path:
    conditions = _order(gaps)
    fig, axes = plt.subplots(1, len(conditions), figsize=(4.2 * len(conditions), 3.3), dpi=100,
                             squeeze=False, sharey=True)  # fmt: skip
    for ax, cond in zip(axes[0], conditions, strict=True):
        found = profiles(gaps[cond], TAUS, reps)
        for i, (method, (curve, band)) in enumerate(sorted(found.items())):
            colour = f"C{i % 10}"
            runs = len(gaps[cond][method].runs)
            ax.plot(TAUS, curve, color=colour, lw=1.4, label=f"{method} ({runs} runs)")
            ax.fill_between(TAUS, band[0], band[1], color=colour, alpha=0.15)
        ax.set_xscale("symlog", linthresh=0.01)
        ax.set_xlabel("τ: gap to optimum [m]")
        ax.set_title(cond, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("fraction of episodes with gap ≤ τ")
    axes[0][-1].legend(fontsize=6, loc="lower right")
    return save_figure(fig, path)


def _claims(rows: Sequence[dict[str, Any]], reps: int) -> list[str]:
    verdicts = check_claims(rows, reps=reps)
    missing = missing_for_claims(rows)
    if not any(verdicts.values()):
        return [missing or "The methods the paper's claims name share no completed task."]
    lines = []
    for suffix, found in verdicts.items():
        label = "methods as shipped" if not suffix else f"methods named *{suffix}*"
        lines += [f"**{label}**", ""]
        for v in found:
            lines.append(f"- {v['claim']} — **{v['verdict']}**")
            lines += [f"  - {e}" for e in v["evidence"]]
        lines.append("")
    return [*lines, missing, ""] if missing else lines


NOTES = (
    "Statistics over runs (rliable): a method's runs are its controller specs NAME@RUN "
    "(e.g. shipped seeds); a task is one episode setting (target and repetition), the same "
    "for every method. The run is the unit: every number is first aggregated per run "
    "(over its tasks) and its 95 % interval is a percentile bootstrap over whole runs, never "
    "over episodes (episodes of one seed are not independent). IQM: the mean over runs of "
    "each run's interquartile mean of the final gap to the optimum (a method with one run "
    "has no between-run interval; the cell shows runs x tasks). Degradation: each run's "
    "IQM gap under the fault minus the same run's in nominal, averaged over runs. A failed "
    "episode counts as an infinite gap. P(improvement): the probability that a random run "
    "of the row method ends closer to the optimum than a random run of the column method "
    "on a random task (ties 1/2), with a whole-run bootstrap of each method's runs, for "
    "methods with several runs. Success: final gap to the optimum <= 3 cm (under a fault "
    "the optimum may be farther than 3 cm from the target); reached the target: final "
    "distance <= 3 cm; diverged: the gap grew by more than 10 cm (a failed episode counts "
    "as diverged, never as a success). Profiles: the fraction of episodes with gap <= tau "
    "(each run's, averaged over runs)."
)


def runs_section(rows: Sequence[dict[str, Any]], folder: Path, reps: int = 1000) -> RunsSection:
    """The markdown of the section and its profile figure (``figures/profiles.png``)."""
    gaps = score_matrices(rows)
    unknown = sorted({r["condition"] for r in rows if unknown_optimum(r.get("metrics") or {})})
    left_out = [
        f"Optimum unknown (no fault declares its effect on reach), left out: {c}." for c in unknown
    ]
    left_out += [""] if unknown else []
    if not gaps:
        return RunsSection([*left_out, "no complete tasks to compare"], None)
    table = _method_table(gaps, lambda s: iqm(s, reps))
    pair_lines, pairs = _pairs_tables(gaps, reps)
    figure = _plot_profiles(gaps, folder / "figures" / "profiles.png", min(reps, 500))
    md = [
        *left_out,
        _runs_line(gaps),
        "",
        "### IQM of the gap to the optimum [m], 95 % interval",
        "",
    ]
    md += [*table, "", "### Degradation relative to nominal: IQM gap minus nominal [m]", ""]
    md += _degradation(gaps, reps)
    md += ["### Success and divergence", "", *_gap_success(gaps, reps), *_rates(rows, reps)]
    md += ["### Probability of improvement", ""]
    md += pair_lines or ["fewer than two methods with several runs: no pairwise table", ""]
    md += ["### Ranking the intervals support", ""]
    md += [*(_ranking(pairs) or ["no pair of methods with several runs"]), ""]
    md += ["### Performance profiles", "", "![profiles](figures/profiles.png)", ""]
    md += ["### The paper's claims", "", *_claims(rows, reps), "", NOTES, ""]
    return RunsSection(md, figure)


def to_html(lines: Sequence[str], folder: Path) -> str:
    """The few markdown forms :func:`runs_section` writes, as HTML (images embedded)."""
    out: list[str] = []
    table: list[list[str]] = []

    def inline(text: str) -> str:
        text = html.escape(text)
        return re.sub(
            r"\*\*(.+?)\*\*", r"<b>\1</b>", re.sub(r"(?<!\*)\*([^*]+)\*(?!\*)", r"<i>\1</i>", text)
        )

    def flush() -> None:
        if table:
            head, *body = [r for r in table if not set("".join(r)) <= set("-")]
            out.append("<table><tr>" + "".join(f"<th>{inline(c)}</th>" for c in head) + "</tr>")
            out.extend("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in r) + "</tr>" for r in body)
            out.append("</table>")
            table.clear()

    for line in lines:
        if line.startswith("|"):
            table.append([c.strip() for c in line.strip().strip("|").split("|")])
            continue
        flush()
        if image := re.fullmatch(r"!\[(.*)\]\((.+)\)", line):
            data = base64.b64encode((folder / image[2]).read_bytes()).decode()
            out.append(f'<img alt="{html.escape(image[1])}" src="data:image/png;base64,{data}">')
        elif line.startswith("### "):
            out.append(f"<h3>{inline(line[4:])}</h3>")
        elif line.lstrip().startswith("- "):
            depth = 1 + (len(line) - len(line.lstrip())) // 2  # a sub-item nests one deeper
            out.append(f"{'<ul>' * depth}<li>{inline(line.lstrip()[2:])}</li>{'</ul>' * depth}")
        elif line:
            out.append(f"<p>{inline(line)}</p>")
    flush()
    return "\n".join(out)
