"""``decentral report``: the report and table exports of a results folder (``report
RESULTS``), two folders side by side (``report compare``) and the closing-note figures of the
learned methods (``report table``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from typer.core import TyperGroup

from decentral.cli.root import _say, app, console
from decentral.cli.tables import _print_summary

#: the subcommand ``decentral report RESULTS`` runs
_FOLDER = "folder"


class _ReportGroup(TyperGroup):
    """``report`` with subcommands, whose first argument, when it names none of them (nor
    asks for help), is the results folder of ``report folder``: ``decentral report RESULTS``."""

    def parse_args(self, ctx, args: list[str]) -> list[str]:
        if not args or (args[0] not in self.commands and args[0] not in ctx.help_option_names):
            args = [_FOLDER, *args]
        return super().parse_args(ctx, args)


report_app = typer.Typer(
    cls=_ReportGroup,
    help="Reports of results folders. decentral report RESULTS [--csv] [--parquet] writes "
    "report.md / report.html / figures for one (the folder command: RESULTS need not name "
    "it); compare puts two side by side, table prints the learned methods' figures. A "
    "folder named like a command: give it as ./NAME.",
)
app.add_typer(report_app, name="report")


def _results(folder: Path) -> Path:
    """``folder`` if it is a results folder, else the API's one-line error."""
    from decentral.experiments.results import check_results

    return check_results(folder)


@report_app.command(_FOLDER)
def report(
    results: Annotated[Path, typer.Argument(help="a results folder written by sweep/bench")],
    csv: Annotated[
        bool, typer.Option("--csv", help="also write episodes.csv: one row per episode")
    ] = False,
    parquet: Annotated[
        bool,
        typer.Option("--parquet", help="also write episodes.parquet (needs the parquet extra)"),
    ] = False,
) -> None:
    """Write report.md / report.html / figures for a results folder (and table exports)."""
    from decentral.analysis.report import write_report
    from decentral.experiments.results import export_table, load_rows

    _results(results)
    kinds = [kind for kind, wanted in (("csv", csv), ("parquet", parquet)) if wanted]
    exports = [export_table(results, kind) for kind in kinds]
    paths = write_report(results)
    _print_summary(load_rows(results))
    console.print("wrote " + ", ".join(str(p) for p in [*paths.values(), *exports]))


@report_app.command("compare")
def compare(
    first: Annotated[str, typer.Argument(help="results folder(s), comma-separated")],
    second: Annotated[str, typer.Argument(help="results folder(s), comma-separated")],
    out: Annotated[Path, typer.Argument(help="the CSV to write")],
    labels: Annotated[
        tuple[str, str], typer.Option(help="the two sides' names", metavar="FIRST SECOND")
    ] = ("first", "second"),
) -> None:
    """Two results folders side by side: a CSV of each figure on both and its change.

    The same protocol on two worlds, or before and after a change
    (docs/data/sim_to_sim.csv, docs/data/limits_change.csv). Each side may be several
    folders, comma-separated (e.g. one per controller family). One row per controller x
    condition with each figure of decentral.analysis.tables.COMPARED for both folders and
    its change (second minus first); the trained methods' runs are pooled. The two folders'
    provenance is written beside the CSV (OUT.provenance.json)."""
    from decentral.analysis.tables import side_by_side, summarise

    first_, second_ = ([Path(p) for p in arg.split(",")] for arg in (first, second))
    for folder in (*first_, *second_):
        _results(folder)
    table = side_by_side(summarise(*first_), summarise(*second_), tuple(labels))
    out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(out, index=False, float_format="%.5f")
    provenance = {
        label: [_provenance(folder) for folder in folders]
        for label, folders in zip(labels, (first_, second_), strict=True)
    }
    out.with_suffix(".provenance.json").write_text(json.dumps(provenance, indent=2))
    _say(console, f"wrote {out} ({len(table)} rows) and its provenance")


def _provenance(folder: Path) -> dict:
    from decentral.errors import ConfigError

    try:
        return json.loads((folder / "provenance.json").read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(
            f"{folder}/provenance.json is unreadable ({exc}); give folders a sweep wrote"
        ) from None


#: the learned methods and the faults ``report table`` reads
_METHODS = ("sarl", "marl-global", "marl-partial")
_FAULTS = ("disabled_arm", "perturbed_start")


def _pct(est) -> str:
    return f"{100 * est.value:.0f} % [{100 * est.low:.0f}, {100 * est.high:.0f}]"


@report_app.command("table")
def table(
    results: Annotated[Path, typer.Argument(help="a results folder written by sweep/bench")],
    suffix: Annotated[str, typer.Option(help="method name suffix, e.g. -paper-reward")] = "",
) -> None:
    """The learned methods' closing-note figures of a results folder, with 95 % intervals.

    From its episodes: per learned method nominal success (final distance <= 3 cm), the
    IQM gap under each fault, its degradation from nominal and the success there (gap to the
    optimum <= 3 cm), and P(marl-partial has a lower gap than sarl / marl-global) per fault,
    each aggregated per run with its 95 % whole-run bootstrap interval
    (decentral.analysis.statistics)."""
    import dataclasses

    from decentral.analysis.statistics import degradation, improvement, iqm, rate, score_matrices
    from decentral.episode.metrics import DEFAULT_SUCCESS_TOL
    from decentral.experiments.results import load_rows

    rows = load_rows(_results(results))
    gaps = score_matrices(rows)
    success = score_matrices(rows, "success", failed=0.0)
    names = [m + suffix for m in _METHODS]
    for m in names:
        if m not in gaps.get("nominal", {}):
            continue
        s = success["nominal"][m]
        print(f"{m}: runs {', '.join(s.runs)}; nominal success {_pct(rate(s))}; "
              f"nominal IQM gap {iqm(gaps['nominal'][m])} m")  # fmt: skip
        for fault in _FAULTS:
            if m in gaps.get(fault, {}):
                g = gaps[fault][m]
                hit = dataclasses.replace(g, values=(g.values <= DEFAULT_SUCCESS_TOL) * 1.0)
                print(f"  {fault}: IQM gap {iqm(g)} m, "
                      f"degradation {degradation(g, gaps['nominal'][m])} m, "
                      f"success (gap <= 3 cm) {_pct(rate(hit))}")  # fmt: skip
    partial = "marl-partial" + suffix
    for fault in _FAULTS:
        for other in (n for n in names if n != partial):
            if partial in gaps.get(fault, {}) and other in gaps[fault]:
                est = improvement(gaps[fault][partial], gaps[fault][other])
                print(f"{fault}: P({partial} has a lower gap than {other}) = {_pct(est)}")
