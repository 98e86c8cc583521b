"""The closing-note figures of a results folder, computed from its episodes: per method
nominal success (final distance <= 3 cm), the IQM gap under each fault, its degradation
from nominal and the success there (gap to the optimum <= 3 cm), and P(marl-partial has a
lower gap than sarl / marl-global) per fault, each aggregated per run with its 95 %
whole-run bootstrap interval (:mod:`decentral.analysis.statistics`).

    python scripts/seed_numbers.py results/paper [--suffix=-paper-reward]
"""

from __future__ import annotations

import argparse
import dataclasses

from decentral.analysis.statistics import degradation, improvement, iqm, rate, score_matrices
from decentral.episode.metrics import DEFAULT_SUCCESS_TOL
from decentral.experiments.results import load_rows

METHODS = ("sarl", "marl-global", "marl-partial")
FAULTS = ("disabled_arm", "perturbed_start")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results")
    parser.add_argument("--suffix", default="", help="method name suffix, e.g. -paper-reward")
    args = parser.parse_args()
    rows = load_rows(args.results)
    gaps = score_matrices(rows)
    success = score_matrices(rows, "success", failed=0.0)
    names = [m + args.suffix for m in METHODS]
    for m in names:
        if m not in gaps.get("nominal", {}):
            continue
        s = success["nominal"][m]
        print(f"{m}: runs {', '.join(s.runs)}; nominal success {pct(rate(s))}; "
              f"nominal IQM gap {iqm(gaps['nominal'][m])} m")  # fmt: skip
        for fault in FAULTS:
            if m in gaps.get(fault, {}):
                g = gaps[fault][m]
                hit = dataclasses.replace(g, values=(g.values <= DEFAULT_SUCCESS_TOL) * 1.0)
                print(f"  {fault}: IQM gap {iqm(g)} m, "
                      f"degradation {degradation(g, gaps['nominal'][m])} m, "
                      f"success (gap <= 3 cm) {pct(rate(hit))}")  # fmt: skip
    partial = "marl-partial" + args.suffix
    for fault in FAULTS:
        for other in (n for n in names if n != partial):
            if partial in gaps.get(fault, {}) and other in gaps[fault]:
                est = improvement(gaps[fault][partial], gaps[fault][other])
                print(f"{fault}: P({partial} has a lower gap than {other}) = {pct(est)}")


def pct(est) -> str:
    return f"{100 * est.value:.0f} % [{100 * est.low:.0f}, {100 * est.high:.0f}]"


if __name__ == "__main__":
    main()
