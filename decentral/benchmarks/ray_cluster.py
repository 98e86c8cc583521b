"""A sweep on a two-node Ray cluster against the local process pool, in one process
(``decentral bench ray-cluster [--reps 3] [--duration 10]``).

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

import os
import tempfile
import time
from pathlib import Path

CONTROLLERS = ["ikpi-centralized", "ikpi-decentralized"]


def ray_cluster(reps: int = 3, duration: float = 10.0, ray_niceness: int = 0) -> str:
    """A sweep on a two-node Ray cluster against a local pool of 2: wall times, Ray / local.
    \f
    Args:
        reps: repetitions per target (3 targets, 2 conditions, 2 IK-PI controllers).
        duration: episode length [s].
        ray_niceness: the Ray workers' niceness (Ray's own default is 15).

    Returns:
        One line: the episodes, both wall times, their ratio (Ray / local) and whether
        both wrote identical episode files.
    """
    import decentral as dc
    from decentral.errors import ConfigError
    from decentral.experiments.scenario import parse_scenario

    os.environ["RAY_worker_niceness"] = str(ray_niceness)  # noqa: SIM112 (Ray's name)
    try:
        from ray.cluster_utils import Cluster
    except ImportError:
        raise ConfigError('bench ray-cluster needs Ray: pip install "decentral[ray]"') from None

    scenario = parse_scenario(
        f'name = "ray-bench"\ntargets = ["p1", "p2", "p3"]\nconditions = ["nominal", '
        f'"disabled_arm"]\nrepetitions = {reps}\nduration = {duration}\n'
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
    return (
        f"{episodes} episodes of {duration:g} s: 2 Ray nodes {ray_s:.1f} s, local pool "
        f"of 2 {local_s:.1f} s; ratio {ray_s / local_s:.2f}; identical files: {bool(same)}"
    )
