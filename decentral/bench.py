"""Benchmarks: each figure is a ratio to a baseline measured in the same process."""

from __future__ import annotations

import time

import mujoco
import numpy as np

from decentral.interface import Controller, Team
from decentral.runner import run_episode
from decentral.world import World


class _Hold(Controller):
    """Zero commands: isolates the evaluation loop's own cost."""

    name = "hold"

    def act(self, obs):
        return {"base": np.zeros(2), "arm": np.zeros(7)}


def loop_throughput(seconds: float = 20.0, repeats: int = 20) -> dict[str, float]:
    """Physics steps per second of ``run_episode`` (controller time excluded) versus a bare
    ``mujoco.mj_step`` loop on the same model. Goal: ratio >= 0.8.

    Each figure is the best of ``repeats``; a bare loop runs right before and right after
    every episode, so a burst of load on a shared machine hits both sides alike.
    """
    world = World("nominal")
    team = Team([_Hold()])
    best_loop = best_bare = 0.0

    def bare(steps: int) -> float:
        data = mujoco.MjData(world.model)
        t0 = time.perf_counter()
        for _ in range(steps // world.substeps):
            mujoco.mj_step(world.model, data, world.substeps)  # as World.step calls it
        return steps / (time.perf_counter() - t0)

    for _ in range(repeats):
        steps = round(seconds / world.control_dt) * world.substeps
        best_bare = max(best_bare, bare(steps))
        result = run_episode(team, [1.0, 0.5, 0.6], "nominal", duration=seconds, world=world)
        steps = (result.trace.length - 1) * world.substeps
        loop_time = result.timing["loop_time"] - np.nansum(result.trace.controller_time)
        best_loop = max(best_loop, steps / loop_time)
        best_bare = max(best_bare, bare(steps))
    return {
        "episode_seconds": seconds,
        "loop_steps_per_s": best_loop,
        "bare_mj_step_steps_per_s": best_bare,
        "ratio": best_loop / best_bare,
        "goal": 0.8,
    }


def ikpi_overhead(steps: int = 400) -> dict[str, float]:
    """Time of a centralized IK-PI ``act`` versus the bare ``mink.solve_ik`` it wraps, on the
    same problems (states replayed from an episode to p3). Goal: ratio <= 1.5."""
    import mink

    from decentral.controllers.ikpi import SOLVER, CentralizedIKPI
    from decentral.interface import Task
    from decentral.observability import Observation, get_observation_set

    world = World("nominal")
    controller = CentralizedIKPI()
    controller.reset(Task(np.array([-2.0, -1.0, 0.4]), world.control_dt, 40.0))
    signals = world.reset(np.array([-2.0, -1.0, 0.4]))
    obs_set = get_observation_set("global")
    recorded = []
    for _ in range(steps):
        obs = {a: Observation(signals, obs_set, a) for a in controller.agents}
        recorded.append(obs)
        signals = world.step(controller.act(obs))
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


def sweep_speedup(
    controllers: list[str] | None = None, repetitions: int = 2, duration: float = 20.0
) -> dict[str, float]:
    """Wall time of the same sweep with ``--workers 1`` and ``--workers 2``, and the ratio."""
    import dataclasses
    import tempfile

    from decentral.api import resolve_controllers
    from decentral.scenario import load_scenario
    from decentral.sweep import run_sweep

    scenario = dataclasses.replace(
        load_scenario("paper"), repetitions=repetitions, duration=duration
    )
    specs = scenario.episodes(resolve_controllers(controllers or ["*"]))
    times = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            run_sweep(specs, out=out, workers=workers)
            times[workers] = time.perf_counter() - t0
    return {
        "episodes": len(specs),
        "workers_1_s": times[1],
        "workers_2_s": times[2],
        "speedup": times[1] / times[2],
    }
