"""Per-step solve time of the MPC controllers, per solver, on the paper's targets p1-p3.

    python benchmarks/bench_mpc.py            # 5 s episodes per target
    python benchmarks/bench_mpc.py --quick    # 2 s episodes
    python benchmarks/bench_mpc.py --solvers rti-osqp ipopt --duration 8

For every MPC (centralized; decentralized = base + arm MPC, timed together as one control
step) and every solver, it runs one nominal episode per target and times each control step's
``act`` call: wall-clock (what a real-time loop sees; inflated when the machine is shared)
and process CPU time (robust to other load). It prints the median and 95th percentile of
both, the fast default's median and its speed-up over ipopt in the same run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from decentral.controllers.mpc import DEFAULT_SOLVER, CentralizedMPC, decentralized_mpc
from decentral.interface import Team
from decentral.runner import run_episode

TARGETS = {"p1": (0.4, -0.6, 0.5), "p2": (0.3, 2.0, 0.7), "p3": (-2.0, -1.0, 0.4)}
SOLVERS = ("rti-osqp", "fatrop", "ipopt")
MPCS = {
    "centralized": lambda solver: [CentralizedMPC(solver=solver)],
    "decentralized": lambda solver: decentralized_mpc(solver=solver),
}


class TimedTeam(Team):
    """A team that records the wall and CPU time of every control step."""

    def __init__(self, controllers) -> None:
        super().__init__(controllers)
        self.wall: list[float] = []
        self.cpu: list[float] = []

    def act(self, signals):
        wall, cpu = time.perf_counter(), time.process_time()
        out = super().act(signals)
        self.cpu.append(time.process_time() - cpu)
        self.wall.append(time.perf_counter() - wall)
        return out


def bench(mpc: str, solver: str, duration: float) -> dict:
    team = TimedTeam(MPCS[mpc](solver))
    finals, failures = [], 0.0
    for target in TARGETS.values():
        result = run_episode(team, target, "nominal", duration=duration)
        finals.append(result.metrics["final_distance"])
        failures += sum(v for k, v in result.controller_stats.items() if "solver_failures" in k)
    wall, cpu = np.asarray(team.wall) * 1e3, np.asarray(team.cpu) * 1e3
    return {
        "median": float(np.median(wall)),
        "p95": float(np.percentile(wall, 95)),
        "cpu_median": float(np.median(cpu)),
        "cpu_p95": float(np.percentile(cpu, 95)),
        "steps": len(wall),
        "failures": int(failures),
        "worst_final": float(np.max(finals)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="2 s episodes instead of 5 s")
    parser.add_argument("--duration", type=float, default=None, help="episode length [s]")
    parser.add_argument("--solvers", nargs="+", default=list(SOLVERS))
    parser.add_argument("--mpcs", nargs="+", default=list(MPCS), choices=list(MPCS))
    args = parser.parse_args(argv)
    duration = args.duration or (2.0 if args.quick else 5.0)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"MPC per-step solve time, nominal, targets p1-p3, {duration:g} s each; "
        f"{os.cpu_count()} CPUs, load average {load:.2f}"
    )
    header = (
        f"{'mpc':<14}{'solver':<10}{'median ms':>10}{'p95 ms':>9}{'cpu med':>9}{'cpu p95':>9}"
        f"{'steps':>7}{'fails':>7}{'worst final m':>15}"
    )
    print(header)
    print("-" * len(header))
    results: dict[tuple[str, str], dict] = {}
    for mpc in args.mpcs:
        for solver in args.solvers:
            r = results[mpc, solver] = bench(mpc, solver, duration)
            print(
                f"{mpc:<14}{solver:<10}{r['median']:>10.2f}{r['p95']:>9.2f}{r['cpu_median']:>9.2f}"
                f"{r['cpu_p95']:>9.2f}{r['steps']:>7d}{r['failures']:>7d}{r['worst_final']:>15.4f}",
                flush=True,
            )
    print()
    for mpc in args.mpcs:
        fast = results.get((mpc, DEFAULT_SOLVER))
        if fast is None:
            continue
        line = (
            f"{mpc}: fast default {DEFAULT_SOLVER} median {fast['median']:.2f} ms wall, "
            f"{fast['cpu_median']:.2f} ms CPU"
        )
        exact = results.get((mpc, "ipopt"))
        if exact is not None:
            line += (
                f"; {exact['median'] / fast['median']:.1f}x faster than ipopt by wall median "
                f"({exact['cpu_median'] / fast['cpu_median']:.1f}x by CPU)"
            )
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
