"""The evaluation loop's benchmarks: its throughput against a bare ``mj_step`` loop
(``decentral bench loop``) and a sweep's speed-up on two workers (``decentral bench workers``).
Each figure is a ratio to a baseline measured in the same process."""

from __future__ import annotations

import time

import mujoco
import numpy as np

from decentral.control.agents import AGENTS
from decentral.control.interface import Controller, Team
from decentral.episode.runner import run_episode
from decentral.episode.world import World


class _Hold(Controller):
    """Zero commands: isolates the evaluation loop's own cost."""

    name = "hold"

    def act(self, obs):
        return {name: np.zeros(agent.command_size) for name, agent in AGENTS.items()}


def loop_throughput(seconds: float = 20.0, repeats: int = 20) -> dict[str, float]:
    """Physics steps per second of ``run_episode`` (controller time excluded) versus a bare
    ``mujoco.mj_step`` loop on the same model. Goal: ratio >= 0.8.

    Each figure is the best of ``repeats``; a bare loop runs right before and right after
    every episode, so a burst of load on a shared machine hits both sides alike.
    """
    world = World("nominal")  # the default, kinematic MuJoCo simulator
    sim = world.simulator
    team = Team([_Hold()])
    best_loop = best_bare = 0.0

    def bare(steps: int) -> float:
        data = mujoco.MjData(sim.model)
        t0 = time.perf_counter()
        for _ in range(steps // sim.substeps):
            mujoco.mj_step(sim.model, data, sim.substeps)  # as the simulator's step calls it
        return steps / (time.perf_counter() - t0)

    for _ in range(repeats):
        steps = round(seconds / world.control_dt) * sim.substeps
        best_bare = max(best_bare, bare(steps))
        result = run_episode(team, [1.0, 0.5, 0.6], "nominal", duration=seconds, world=world)
        steps = (result.trace.length - 1) * sim.substeps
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


def sweep_speedup(
    controllers: list[str] | None = None, repetitions: int = 2, duration: float = 20.0
) -> dict[str, float]:
    """Wall time of the same sweep with ``--workers 1`` and ``--workers 2``, and the ratio."""
    import dataclasses
    import tempfile

    from decentral.api import resolve_controllers
    from decentral.experiments.scenario import load_scenario
    from decentral.experiments.sweep import run_sweep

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
