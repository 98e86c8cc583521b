"""A sweep on a two-node Ray cluster against the local process pool, in one process.

    python benchmarks/bench_ray_cluster.py [--reps 3] [--duration 10]

Brings up ``ray.cluster_utils.Cluster`` on this machine (a head and one worker node, 1 CPU
each), runs the same sweep through ``--backend ray --address`` (decentral shipped through
``runtime_env``, no pip step) and on a local pool of 2 workers, checks the episode files are
identical and prints the wall times and their ratio (Ray / local). The Ray figure includes
connecting and uploading the runtime_env; the local one includes spawning the pool.

Ray runs its workers at ``nice 15`` by default (its ``worker_niceness``), the local pool at
the driver's niceness: on a loaded machine that alone makes Ray many times slower. The
benchmark starts the cluster with ``RAY_worker_niceness`` = ``--ray-niceness`` (default 0,
the local pool's) so the ratio measures Ray, not the scheduler; ``--ray-niceness 15`` shows
Ray's default.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import decentral as dc
from decentral.experiments.scenario import parse_scenario

CONTROLLERS = ["ikpi-centralized", "ikpi-decentralized"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=3)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--ray-niceness", type=int, default=0)
    args = parser.parse_args()
    os.environ["RAY_worker_niceness"] = str(args.ray_niceness)  # noqa: SIM112 (Ray's name)
    from ray.cluster_utils import Cluster

    scenario = parse_scenario(
        f'name = "ray-bench"\ntargets = ["p1", "p2", "p3"]\nconditions = ["nominal", '
        f'"disabled_arm"]\nrepetitions = {args.reps}\nduration = {args.duration}\n'
    )
    episodes = len(scenario.episodes(CONTROLLERS))
    cluster = Cluster(
        initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False}
    )
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes(timeout=60)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp)
            started = time.perf_counter()
            dc.sweep(scenario, CONTROLLERS, out=out / "ray", backend="ray",
                     address=cluster.address, ray_pip=False)  # fmt: skip
            ray_s = time.perf_counter() - started
            started = time.perf_counter()
            dc.sweep(scenario, CONTROLLERS, out=out / "local", workers=2)
            local_s = time.perf_counter() - started
            same = sorted((out / "ray" / "episodes").glob("*.json")) and all(
                p.read_bytes() == (out / "local" / "episodes" / p.name).read_bytes()
                for p in (out / "ray" / "episodes").glob("*.json")
            )
    finally:
        cluster.shutdown()
    print(
        f"{episodes} episodes of {args.duration:g} s: 2 Ray nodes {ray_s:.1f} s, local pool "
        f"of 2 {local_s:.1f} s; ratio {ray_s / local_s:.2f}; identical files: {bool(same)}"
    )


if __name__ == "__main__":
    main()
