"""IK-PI benchmarks, plugged into ``decentral bench`` through the entry-point group
``decentral.benchmarks`` (``ikpi = "decentral.controllers.bench:ikpi"``). Each figure is
a ratio to a baseline measured in the same process. The heavy imports wait for the call:
the CLI loads this module to build ``decentral bench --help``."""

from __future__ import annotations

import time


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
