"""The classical controllers' benchmarks, plugged into ``decentral bench`` through the
entry-point group ``decentral.benchmarks``: ``ikpi`` (``"decentral.controllers.bench:ikpi"``,
a ratio to a baseline measured in the same process) and ``mpc`` (per-step times per solver,
:mod:`decentral.controllers.mpc.timing`). The heavy imports wait for the call: the CLI
loads this module to build ``decentral bench --help``."""

from __future__ import annotations

import time
from typing import Annotated

import typer


def ikpi(steps: int = 400) -> dict[str, float]:
    """IK-PI step time as a ratio to a bare mink.solve_ik call on the same problem."""
    return ikpi_overhead(steps)


def ikpi_overhead(steps: int = 400) -> dict[str, float]:
    """Time of a centralized IK-PI ``act`` versus the bare ``mink.solve_ik`` it wraps, on the
    same problems (states replayed from an episode to p3). Goal: ratio <= 1.5."""
    import mink
    import numpy as np

    from decentral.control.interface import Task
    from decentral.control.observability import Observation, get_observation_set
    from decentral.controllers.ikpi import SOLVER, CentralizedIKPI
    from decentral.episode.world import World

    world = World("nominal")
    controller = CentralizedIKPI()
    controller.reset(Task(np.array([-2.0, -1.0, 0.4]), world.control_dt, 40.0))
    signals = world.reset(np.array([-2.0, -1.0, 0.4])).observed
    obs_set = get_observation_set("global")
    recorded = []
    for _ in range(steps):
        obs = {a: Observation(signals, obs_set, a) for a in controller.agents}
        recorded.append(obs)
        signals = world.step(controller.act(obs)).observed
    ik = controller.ik
    # Each replayed step: the controller's whole act, then the bare solve_ik on exactly the
    # QP that act just posed (same configuration, same task targets). Best of 3 passes.
    act_time = bare_time = float("inf")
    for _ in range(3):
        act_total = bare_total = 0.0
        for obs in recorded:
            t0 = time.perf_counter()
            controller.act(obs)
            t1 = time.perf_counter()
            mink.solve_ik(
                ik.configuration,
                [ik.ee_task, ik.posture_task],
                world.control_dt,
                SOLVER,
                damping=1e-6,
                limits=ik.limits,
                constraints=ik.constraints,
            )
            t2 = time.perf_counter()
            act_total += t1 - t0
            bare_total += t2 - t1
        act_time = min(act_time, act_total / steps)
        bare_time = min(bare_time, bare_total / steps)
    return {
        "ikpi_step_us": act_time * 1e6,
        "bare_solve_ik_us": bare_time * 1e6,
        "ratio": act_time / bare_time,
        "goal": 1.5,
    }


def _listed(values: list[str] | None) -> list[str] | None:
    """Repeated and ','-separated option values as one list (None when none given)."""
    names = [v.strip() for value in values or () for v in value.split(",")]
    return [n for n in names if n] or None


def mpc(
    quick: Annotated[bool, typer.Option(help="2 s episodes instead of 5 s")] = False,
    duration: Annotated[
        float | None, typer.Option(help="episode length \\[s] (default 5, --quick 2)")
    ] = None,
    solvers: Annotated[
        list[str] | None,
        typer.Option(
            help="repeated or ','-separated (default: rti-hpipm, rti-osqp, fatrop, ipopt)"
        ),
    ] = None,
    mpcs: Annotated[
        list[str] | None,
        typer.Option(help="centralized | decentralized, repeated or ','-separated (default: both)"),
    ] = None,
    compile_time: Annotated[
        bool, typer.Option(help="also time a build with an empty cache")
    ] = False,
) -> None:
    """Per-step time of the MPC controllers, per solver and path, on the paper's targets p1-p3.

    Prints a table (median and 95th percentile per control step, wall and CPU, whole step,
    feedback and preparation), then each RTI solver's compiled medians against the goals as
    ratios to its interpreted path and to ipopt in the same run.
    \f
    Args:
        quick: 2 s episodes instead of 5 s.
        duration: episode length [s] (overrides ``quick``).
        solvers: solvers to time (default: all of ``timing.SOLVERS``).
        mpcs: MPCs to time (default: centralized and decentralized).
        compile_time: also time a build with an empty cache.
    """
    import math

    from decentral.controllers.mpc import timing
    from decentral.errors import ConfigError

    mpcs = _listed(mpcs)
    for name in mpcs or ():
        if name not in timing.MPCS:
            raise ConfigError(f"--mpcs {name!r}; accepted: {', '.join(timing.MPCS)}")
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise ConfigError(f"--duration must be a positive finite number, got {duration}")
    timing.run(quick, duration, _listed(solvers), mpcs, compile_time)
