"""The observability sweep's results: curves over seeds, final tables, figures.

:func:`aggregate` reads the run folders :mod:`decentral.studies.observability.sweep` wrote under
``OUT/<task>/`` and writes ``curves.csv`` (IQM and 95 % interval over seeds at each
evaluation point), ``curves.png``, ``final.csv`` (per setting, over seeds, on the package)
and, for ``reach``, ``robustness.png``. On the benchmark tasks ``final.csv`` also has the
reference policies' rows (``references.json``:
:mod:`decentral.studies.observability.references`), the curves their lines,
``equivalence.csv`` the TOST verdict of every pair of settings (:func:`equivalence_rows`)
and ``plateau.csv`` whether each setting's curves had stopped rising (:func:`plateau_rows`).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from decentral.analysis.equivalence import GAIN_FRACTION
from decentral.errors import ConfigError
from decentral.studies.observability.references import FLOOR, read_references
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
    curve_rows: list[dict[str, Any]] = []
    table: list[dict[str, Any]] = []
    trained: dict[Any, list[float]] = {}
    per_seed: dict[Any, list[tuple[np.ndarray, np.ndarray]]] = {}
    for s in settings:
        if task.name == "reach":
            curves = [_reach_curve(r) for r in summaries[s]]
        else:
            curves = [_read_curve(p) for p in sorted((folder / str(s)).glob("seed*/curve.csv"))]
        curves = [c for c in curves if len(c[1])]
        if not curves:
            continue
        per_seed[s] = curves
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
        finals = [r["final_return"] for r in summaries[s]]  # on the package
        trained[s] = finals
        table.append(_final_row("mappo", s, finals))
    columns = ("setting", "step", "seeds", "iqm", "low", "high", "mean")
    write_rows(folder / "curves.csv", curve_rows, columns)
    if task.name == "reach":
        if curve_rows:
            plot_curves(curve_rows, folder / "curves.png", task)
        return {"rows": rows, "summaries": runs}
    entries = [e for e in read_references(folder) if str(e["setting"]) in map(str, settings)]
    references = _reference_rows(entries, settings)
    if curve_rows:
        plot_curves(curve_rows, folder / "curves.png", task, references)
    table += references
    write_rows(folder / "final.csv", table, FINAL_COLUMNS)
    floor = [e["final_return"] for e in entries if e["policy"] == FLOOR]
    pairs = equivalence_rows(trained, floor) if floor else []
    if pairs:
        write_rows(folder / "equivalence.csv", pairs, list(pairs[0]))
    plateaus = plateau_rows(per_seed, trained, floor) if floor else []
    if plateaus:
        write_rows(folder / "plateau.csv", plateaus, list(plateaus[0]))
    return {"rows": table, "summaries": runs, "equivalence": pairs, "plateau": plateaus}


#: the columns of a benchmark task's ``final.csv``: one row per policy and setting
FINAL_COLUMNS = ("policy", "setting", "seeds", "final_iqm", "low", "high", "mean", "std")


def _final_row(policy: str, setting: Any, finals: Sequence[float]) -> dict[str, Any]:
    """One row of the final table: IQM, its 95 % interval, mean and std over seeds."""
    from decentral.analysis.statistics import curve_band

    values = np.asarray(finals, dtype=float)
    iqm, low, high = curve_band([[f] for f in values]) if len(values) > 1 else (values,) * 3
    std = values.std(ddof=1) if len(values) > 1 else 0.0
    return {"policy": policy, "setting": setting, "seeds": len(values),
            "final_iqm": float(iqm[0]), "low": float(low[0]), "high": float(high[0]),
            "mean": values.mean(), "std": std}  # fmt: skip


def _reference_rows(entries: list[dict[str, Any]], settings: Sequence[Any]) -> list[dict[str, Any]]:
    """The reference policies' rows (each seed's evaluation as one value, like a trained
    seed's): the floor (random) first, then the others by name; settings in order."""
    policies = dict.fromkeys(e["policy"] for e in entries)
    rows = []
    for policy in sorted(policies, key=lambda p: (p != FLOOR, p)):
        for s in settings:
            finals = [e["final_return"] for e in entries
                      if e["policy"] == policy and str(e["setting"]) == str(s)]  # fmt: skip
            if finals:
                rows.append(_final_row(policy, s, finals))
    return rows


def equivalence_rows(
    trained: dict[Any, Sequence[float]], floor: Sequence[float], fraction: float = GAIN_FRACTION
) -> list[dict[str, Any]]:
    """TOST for every pair of settings on their per-seed final returns, with the margin
    fixed before looking: ``fraction`` of the learning gain, the pooled trained seeds' mean
    minus the floor's (the random policy's) mean return. Settings with fewer than two seeds
    are left out. One row per pair: the difference ``a - b``, its 90 % (TOST) and 95 %
    intervals, the margin and its parts, and the verdict."""
    from decentral.analysis.equivalence import gain_margin, pairwise_tost

    values = {s: list(v) for s, v in trained.items() if len(v) >= 2}
    pooled = [x for v in values.values() for x in v]
    if len(values) < 2:
        return []
    margin = gain_margin(pooled, float(np.mean(floor)), fraction)
    return [
        {"setting_a": a, "setting_b": b, "seeds_a": len(values[a]), "seeds_b": len(values[b]),
         "difference": t.difference, "tost_low": t.tost_low, "tost_high": t.tost_high,
         "low": t.low, "high": t.high, "margin": t.margin, "verdict": t.verdict,
         "trained_mean": float(np.mean(pooled)), "floor_mean": float(np.mean(floor)),
         "fraction": fraction}
        for (a, b), t in pairwise_tost(values, margin).items()
    ]  # fmt: skip


def plateau_rows(
    curves: dict[Any, Sequence[tuple[Sequence[float], Sequence[float]]]],
    trained: dict[Any, Sequence[float]],
    floor: Sequence[float],
    fraction: float = GAIN_FRACTION,
) -> list[dict[str, Any]]:
    """The plateau test (:mod:`decentral.analysis.plateau`) of every setting's learning
    curves over its last 20 % of steps, with the margin of :func:`equivalence_rows` (the same
    share of the learning gain, fixed before looking). One row per setting with at least two
    seeds; a setting whose window holds too few evaluations gets the verdict ``unknown``."""
    from decentral.analysis.equivalence import gain_margin
    from decentral.analysis.plateau import WINDOW_FRACTION, plateau_test

    pooled = [x for v in trained.values() for x in v]
    if not pooled:
        return []
    margin = gain_margin(pooled, float(np.mean(floor)), fraction)
    rows = []
    for s, seeds in curves.items():
        if len(seeds) < 2:
            continue
        row: dict[str, Any] = {"setting": s, "seeds": len(seeds), "window": WINDOW_FRACTION}
        try:
            t = plateau_test(seeds, margin)
        except ConfigError as exc:
            rows.append({**row, "verdict": "unknown", "why": str(exc), "margin": margin})
            continue
        e = t.test
        rows.append({**row, "window_start": t.window_start, "window_end": t.window_end,
                     "points": t.points, "change": e.difference, "tost_low": e.tost_low,
                     "tost_high": e.tost_high, "low": e.low, "high": e.high,
                     "margin": e.margin, "verdict": t.verdict})  # fmt: skip
    return rows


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


def plot_curves(
    rows: list[dict[str, Any]],
    path: Path,
    task: SweepTask,
    references: Sequence[dict[str, Any]] = (),
) -> Path:
    """The learning curves (IQM and 95 % band over seeds per setting) and each reference
    policy's mean final return on the package as a horizontal line: one grey line where it
    is the same at every setting, else one per setting in that setting's colour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    colours = {}
    for s in dict.fromkeys(r["setting"] for r in rows):
        mine = [r for r in rows if r["setting"] == s]
        x = [r["step"] for r in mine]
        label = str(s) if task.name == "reach" else f"k = {s}"
        (line,) = ax.plot(x, [r["iqm"] for r in mine], label=label)
        colours[str(s)] = line.get_color()
        ax.fill_between(x, [r["low"] for r in mine], [r["high"] for r in mine], alpha=0.2)
    styles = iter(("--", ":", "-."))
    for policy in dict.fromkeys(r["policy"] for r in references):
        mine = [r for r in references if r["policy"] == policy]
        style = next(styles, "--")
        means = np.array([r["mean"] for r in mine], dtype=float)
        if np.ptp(means) <= 1e-9 * max(1.0, float(np.abs(means).max())):
            ax.axhline(means[0], color="0.3", ls=style, lw=1, label=f"{policy} (every k)")
            continue
        for r in mine:
            ax.axhline(r["mean"], color=colours.get(str(r["setting"]), "0.3"), ls=style, lw=1,
                       label=f"{policy}, k = {r['setting']}")  # fmt: skip
    seeds = max((r["seeds"] for r in rows), default=0)
    ax.set_xlabel("environment steps")
    where = "its tested twin" if task.trainer.get("curve_on") == "twin" else "the package"
    ax.set_ylabel(
        "MuJoCo median final distance [m]"
        if task.name == "reach"
        else f"return on {where} (IQM, 95 % CI)"
    )
    ax.set_title(f"{task.name}: learning curves, {seeds} seeds per setting", fontsize=10)
    ax.legend(fontsize=7, title=task.setting, title_fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
