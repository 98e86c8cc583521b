"""The observability sweep's results: curves over seeds, final tables, figures.

:func:`aggregate` reads the run folders :mod:`decentral.studies.observability.sweep` wrote under
``OUT/<task>/`` and writes ``curves.csv`` (IQM and 95 % interval over seeds at each
evaluation point), ``curves.png``, ``final.csv`` (per setting, over seeds, on the package)
and, for ``reach``, ``robustness.png``.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from decentral.studies.observability.spec import REACH_CONDITIONS, SweepTask, get_task
from decentral.studies.observability.tables import write_rows


def _read_curve(path: Path) -> tuple[np.ndarray, np.ndarray]:
    steps, values = [], []
    with path.open() as f:
        for row in csv.DictReader(f):
            if row.get("eval_return") not in (None, ""):
                steps.append(float(row["step"]))
                values.append(float(row["eval_return"]))
    return np.asarray(steps), np.asarray(values)


def _summaries(out: Path, task: str, settings: Sequence[Any]) -> dict[Any, list[dict]]:
    found: dict[Any, list[dict]] = {}
    for s in settings:
        files = sorted((out / task / str(s)).glob("seed*/summary.json"))
        found[s] = [json.loads(f.read_text()) for f in files]
    return found


def aggregate(out: str | Path, task_name: str, settings: Sequence[Any]) -> dict[str, Any]:
    """Curves (IQM and 95 % interval over seeds at each evaluation point), the final table
    and their files under ``OUT/<task>/``; returns the table ``rows`` and the runs'
    ``summaries`` it was computed from."""
    from decentral.analysis.statistics import curve_band

    out, task = Path(out), get_task(task_name)
    folder = out / task.name
    summaries = _summaries(out, task.name, settings)
    runs = [r for s in settings for r in summaries[s]]
    if task.name == "reach":
        rows = _reach_table(summaries)
        write_rows(folder / "final.csv", rows, list(rows[0]) if rows else ["setting"])
        if rows:
            plot_robustness(rows, folder / "robustness.png")
    curve_rows, table = [], []
    for s in settings:
        if task.name == "reach":
            curves = [_reach_curve(r) for r in summaries[s]]
        else:
            curves = [_read_curve(p) for p in sorted((folder / str(s)).glob("seed*/curve.csv"))]
        curves = [c for c in curves if len(c[1])]
        if not curves:
            continue
        length = min(len(c[1]) for c in curves)
        stack = np.array([c[1][:length] for c in curves])
        steps = curves[0][0][:length]
        point, low, high = curve_band(list(stack)) if len(stack) > 1 else (stack[0],) * 3
        for i in range(length):
            curve_rows.append(
                {"setting": s, "step": int(steps[i]), "seeds": len(stack),
                 "iqm": point[i], "low": low[i], "high": high[i], "mean": stack[:, i].mean()}
            )  # fmt: skip
        if task.name == "reach":
            continue
        finals = np.array([r["final_return"] for r in summaries[s]])  # on the package
        f_iqm, f_low, f_high = (
            curve_band([[f] for f in finals]) if len(finals) > 1 else (finals,) * 3
        )
        table.append(
            {"setting": s, "seeds": len(finals), "final_iqm": float(f_iqm[0]),
             "low": float(f_low[0]), "high": float(f_high[0]), "mean": finals.mean(),
             "std": finals.std(ddof=1) if len(finals) > 1 else 0.0}
        )  # fmt: skip
    columns = ("setting", "step", "seeds", "iqm", "low", "high", "mean")
    write_rows(folder / "curves.csv", curve_rows, columns)
    if curve_rows:
        plot_curves(curve_rows, folder / "curves.png", task)
    if task.name == "reach":
        return {"rows": rows, "summaries": runs}
    write_rows(folder / "final.csv", table, ("setting", "seeds", "final_iqm", "low", "high",
                                                "mean", "std"))  # fmt: skip
    return {"rows": table, "summaries": runs}


def _reach_curve(summary: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The MuJoCo median final distance [m] at each evaluation along training."""
    evaluations = summary["train_summary"].get("evaluations", [])
    steps = np.array([e["step"] for e in evaluations], dtype=float)
    return steps, np.array([e["median_final_distance"] for e in evaluations], dtype=float)


def _reach_table(summaries: dict[Any, list[dict]]) -> list[dict[str, Any]]:
    rows = []
    for s, runs in summaries.items():
        if not runs:
            continue
        row: dict[str, Any] = {"setting": s, "seeds": len(runs)}
        for c in REACH_CONDITIONS:
            per_seed = [float(np.median(list(r["gap_to_optimum"][c].values()))) for r in runs]
            row[f"{c}_gap_mm"] = 1000 * float(np.mean(per_seed))
            row[f"{c}_gap_mm_min"] = 1000 * float(np.min(per_seed))
            row[f"{c}_gap_mm_max"] = 1000 * float(np.max(per_seed))
            row[f"{c}_success"] = float(np.mean([r["success"][c] for r in runs]))
        rows.append(row)
    return rows


def plot_robustness(rows: list[dict[str, Any]], path: Path) -> Path:
    """Gap to the optimum per observation set (ladder order), one line per condition."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    x = np.arange(len(rows))
    for i, c in enumerate(REACH_CONDITIONS):
        mean = np.array([r[f"{c}_gap_mm"] for r in rows])
        low = mean - np.array([r[f"{c}_gap_mm_min"] for r in rows])
        high = np.array([r[f"{c}_gap_mm_max"] for r in rows]) - mean
        ax.errorbar(x + (i - 1) * 0.08, mean, yerr=[low, high], marker="o", capsize=3, label=c)
    ax.set_xticks(x, [r["setting"] for r in rows], rotation=15, fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("gap to the optimum [mm]")
    ax.set_title(
        "reach: gap by what each agent sees (least -> most)\nmean over seeds, bars: seed min-max",
        fontsize=10,
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def format_table(rows: list[dict[str, Any]]) -> str:
    """The final table as aligned text (numbers to 3 significant digits; the reach table as
    ``gap mean [seed min-max]`` in mm per condition, ``n`` seeds, ``ok`` the nominal success
    rate), to fit 80 columns."""
    if rows and "nominal_gap_mm" in rows[0]:

        def mm(x: float) -> str:
            return f"{x:.0f}" if x >= 10 else f"{x:.1f}"

        def cell(r: dict[str, Any], c: str) -> str:
            lo, hi = r[f"{c}_gap_mm_min"], r[f"{c}_gap_mm_max"]
            return f"{mm(r[f'{c}_gap_mm'])} [{mm(lo)}-{mm(hi)}]"

        short = {"nominal": "nominal", "disabled_arm": "disabled", "perturbed_start": "perturbed"}
        rows = [
            {"setting": r["setting"], "n": r["seeds"],
             **{short.get(c, c): cell(r, c) for c in REACH_CONDITIONS},
             "ok": f"{r['nominal_success']:.2f}"}
            for r in rows
        ]  # fmt: skip
    if not rows:
        return "(no finished runs)"
    columns = list(rows[0])
    cells = [[c for c in columns]] + [
        [f"{r[c]:.3g}" if isinstance(r[c], float) else str(r[c]) for c in columns] for r in rows
    ]
    widths = [max(len(row[i]) for row in cells) for i in range(len(columns))]
    return "\n".join(
        "  ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)) for row in cells
    )


def plot_curves(rows: list[dict[str, Any]], path: Path, task: SweepTask) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for s in dict.fromkeys(r["setting"] for r in rows):
        mine = [r for r in rows if r["setting"] == s]
        x = [r["step"] for r in mine]
        label = str(s) if task.name == "reach" else f"k = {s}"
        ax.plot(x, [r["iqm"] for r in mine], label=label)
        ax.fill_between(x, [r["low"] for r in mine], [r["high"] for r in mine], alpha=0.2)
    seeds = max((r["seeds"] for r in rows), default=0)
    ax.set_xlabel("environment steps")
    where = "its tested twin" if task.trainer.get("curve_on") == "twin" else "the package"
    ax.set_ylabel(
        "MuJoCo median final distance [m]"
        if task.name == "reach"
        else f"return on {where} (IQM, 95 % CI)"
    )
    ax.set_title(f"{task.name}: learning curves, {seeds} seeds per setting", fontsize=10)
    ax.legend(fontsize=8, title=task.setting, title_fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
