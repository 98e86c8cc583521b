"""Stable-Baselines3 PPO versus decentral's batched PPO trainer: wall-clock time to nominal success.

Side by side on the same task: SB3's PPO (its own defaults, ``MlpPolicy``, one env) trains on
the Gymnasium env ``decentral/Reach-v0`` (MuJoCo, global observation, 9 normalised actions).
Every ``--eval-every`` environment steps a callback wraps the current SB3 policy as a
:class:`decentral.control.interface.Controller` (agents ``("base", "arm")``, observation set
``"global"``, deterministic action, same action scaling as the env) and evaluates it with the
protocol our trainer's policies are evaluated with
(:func:`decentral.learned.policy.evaluate.evaluate`:
:func:`decentral.episode.runner.run_episode` on p1, p2, p3 and the same three random targets, 20 s
episodes, nominal); success = median final distance <= 3 cm. Evaluation time is not counted
as training time (as in :func:`decentral.learned.algorithms.train.train`).

The budget is our trainer's wall time: the shipped ``sarl`` checkpoint's time to first
success (``sarl.json``), else its training wall time (``sarl.pt``), else ``--budget-s``
(default 600 s). Printed at the end, as a ratio: our time to success / SB3's time to success,
or, if SB3 does not get there within the budget, SB3's median final distance at the budget
(and its ratio to the 3 cm tolerance and to our trainer's distance at the same training time,
read from ``sarl.json``'s evaluations).

    pip install "stable-baselines3>=2.3" "torch==2.13.0"   # benchmark extra, not a dependency
    python benchmarks/bench_sb3.py                # budget from the shipped checkpoint, or 600 s
    python benchmarks/bench_sb3.py --quick        # ~60 s of training: a smoke run (< 2 min)
    python benchmarks/bench_sb3.py --budget-s 1200 --eval-every 50000 --csv sb3_curve.csv

Settings: SB3's PPO defaults (printed at the start), one env, no ``VecNormalize``, CPU, one
torch thread by default (``--threads``; a 64x64 MLP gains nothing from more, and on a shared
machine extra threads contend badly).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

try:
    import stable_baselines3
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
except ImportError:
    try:
        from importlib.metadata import version

        TORCH = version("torch").split("+")[0]
    except Exception:
        TORCH = "<your installed torch version>"
    print(
        f"bench_sb3 needs Stable-Baselines3 (a benchmark extra): pip install "
        f'"stable-baselines3>=2.3" "torch=={TORCH}"',
        file=sys.stderr,
    )
    sys.exit(2)

import gymnasium
import torch

from decentral.control.interface import Controller, Team
from decentral.control.observability import get_observation_set
from decentral.episode.metrics import DEFAULT_SUCCESS_TOL
from decentral.episode.runner import run_episode
from decentral.errors import SimulationError
from decentral.learned import ENV_ID
from decentral.learned.policy.evaluate import eval_targets

DEFAULT_BUDGET_S = 600.0
QUICK_BUDGET_S = 60.0
OBSERVATION_SET = "global"  # what decentral/Reach-v0 observes by default
EVAL_DURATION = 20.0  # s, as decentral.learned.evaluate


class EndOnInstability(gymnasium.Wrapper):
    """End an episode whose MuJoCo simulation goes unstable instead of crashing training.

    ``decentral/Reach-v0`` raises :class:`~decentral.errors.SimulationError` when an action
    drives MuJoCo unstable (exploration found ``mjWARN_BADQACC`` after ~160k steps); here
    that step returns the last observation, reward 0 and ``terminated=True``, and is counted.
    """

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.instabilities = 0
        self._last_obs = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._last_obs = obs
        return obs, info

    def step(self, action):
        try:
            obs, reward, terminated, truncated, info = self.env.step(action)
        except SimulationError as exc:
            self.instabilities += 1
            return self._last_obs, 0.0, True, False, {"simulation_error": str(exc)}
        self._last_obs = obs
        return obs, reward, terminated, truncated, info


class SB3Controller(Controller):
    """An SB3 policy as a decentral controller: one actor for base and arm."""

    agents = ("base", "arm")
    observation_set = OBSERVATION_SET
    name = "sb3-ppo"

    def __init__(self, model: PPO, scale: np.ndarray) -> None:
        self.model = model
        self.scale = np.asarray(scale, dtype=float)

    def act(self, obs):
        vector = obs["base"].vector().astype(np.float32)
        action, _ = self.model.predict(vector, deterministic=True)
        command = np.clip(np.asarray(action, dtype=float), -1.0, 1.0) * self.scale
        return {"base": command[:2].copy(), "arm": command[2:].copy()}


def mujoco_eval(controller, targets: dict[str, np.ndarray]) -> dict:
    """The protocol of :func:`decentral.learned.policy.evaluate.evaluate` (nominal, 20 s, seed 0),
    spelled out with :func:`decentral.episode.runner.run_episode` so failed episodes say why."""
    team = Team([controller])
    finals: dict[str, float] = {}
    failures: list[str] = []
    for name, xyz in targets.items():
        result = run_episode(team, xyz, "nominal", seed=0, duration=EVAL_DURATION)
        if result.status == "ok":
            finals[name] = float(result.metrics["final_distance"])
        else:
            finals[name] = float("inf")
            failures.append(f"{name}: {result.reason}")
    median = float(np.median(list(finals.values())))
    return {
        "final_distance": finals,
        "median_final_distance": median,
        "success": median <= DEFAULT_SUCCESS_TOL,
        "failures": failures,
    }


class EvalBudgetCallback(BaseCallback):
    """MuJoCo evaluation every ``eval_every`` steps; stops at success or at the budget.

    Training time = wall time since ``learn`` started minus the time spent evaluating.
    """

    def __init__(self, scale, eval_every: int, budget_s: float, targets, stop_on_success=True):
        super().__init__()
        self.scale = scale
        self.eval_every = int(eval_every)
        self.budget_s = float(budget_s)
        self.targets = targets
        self.stop_on_success = stop_on_success
        self.evaluations: list[dict] = []
        self.success_at: dict | None = None
        self.next_eval = self.eval_every

    def _on_training_start(self) -> None:
        self.t0 = time.perf_counter()
        self.eval_time = 0.0

    def train_time(self) -> float:
        return time.perf_counter() - self.t0 - self.eval_time

    def evaluate_now(self) -> dict:
        train_time = self.train_time()
        t0 = time.perf_counter()
        result = mujoco_eval(SB3Controller(self.model, self.scale), self.targets)
        eval_s = time.perf_counter() - t0
        self.eval_time += eval_s
        row = {
            "step": int(self.num_timesteps),
            "train_time": train_time,
            "eval_s": eval_s,
            **result,
        }
        self.evaluations.append(row)
        failed = f"; {len(row['failures'])} failed: {row['failures'][0]}" if row["failures"] else ""
        print(
            f"  step {row['step']:>9,}  train {train_time:6.0f} s  "
            f"median final distance {row['median_final_distance'] * 100:6.1f} cm"
            f"  (eval {eval_s:.0f} s{failed})",
            flush=True,
        )
        if row["success"] and self.success_at is None:
            self.success_at = {"step": row["step"], "train_time": train_time}
        return row

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_eval:
            self.next_eval += self.eval_every
            row = self.evaluate_now()
            if row["success"] and self.stop_on_success:
                return False
        return self.train_time() < self.budget_s


def shipped_reference(name: str = "sarl") -> dict:
    """Our trainer's figures from the shipped checkpoint (empty if none is shipped)."""
    from decentral.learned.policy.checkpoint import CHECKPOINT_DIR, load_checkpoint

    ref: dict = {}
    meta = CHECKPOINT_DIR / f"{name}.json"
    if meta.is_file():
        try:
            summary = json.loads(meta.read_text())
        except (OSError, ValueError):
            summary = {}
        hit = summary.get("success_at")
        if isinstance(hit, dict) and "train_time" in hit:
            ref["success_time"] = float(hit["train_time"])
            ref["success_step"] = int(hit.get("step", 0))
        if "train_time_s" in summary:
            ref["train_time"] = float(summary["train_time_s"])
        if "steps" in summary:
            ref["steps"] = int(summary["steps"])
        if summary.get("machine"):
            ref["machine"] = str(summary["machine"])
        ref["curve"] = [
            (float(e["train_time"]), float(e["median_final_distance"]), int(e.get("step", 0)))
            for e in summary.get("evaluations", [])
            if e.get("condition", "nominal") == "nominal" and "train_time" in e
        ]
    if (CHECKPOINT_DIR / f"{name}.pt").is_file():
        try:
            data = load_checkpoint(name)
        except Exception as exc:  # a broken shipped checkpoint must not stop the benchmark
            print(f"  (shipped {name} checkpoint unreadable: {exc})", flush=True)
            return ref
        ref.setdefault("train_time", float(data.get("wall_time", 0.0)) or None)
        ref.setdefault("steps", int(data.get("steps", 0)))
        ref["checkpoint"] = data["path"]
    return {k: v for k, v in ref.items() if v is not None}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--budget-s",
        type=float,
        default=None,
        help="training wall time for SB3 (default: our shipped sarl's time, else 600 s)",
    )
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_BUDGET_S:.0f} s smoke run")
    parser.add_argument(
        "--eval-every",
        type=int,
        default=None,
        help="environment steps between MuJoCo evaluations (default 20480; quick 10240)",
    )
    parser.add_argument("--seed", type=int, default=1, help="SB3 / env seed")
    parser.add_argument("--eval-seed", type=int, default=1, help="random eval targets (as train)")
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch CPU threads (default 1: a 64x64 MLP gains nothing from more, and on a "
        "shared machine extra threads contend; 0 = torch's default)",
    )
    parser.add_argument("--csv", type=Path, default=None, help="write SB3's evaluation curve here")
    args = parser.parse_args()

    if args.threads > 0:
        torch.set_num_threads(args.threads)
    ref = shipped_reference()
    if args.budget_s is not None:
        budget, source = args.budget_s, "--budget-s"
    elif args.quick:
        budget, source = QUICK_BUDGET_S, "--quick"
    elif "success_time" in ref:
        budget, source = ref["success_time"], "shipped sarl: time to first success"
    elif "train_time" in ref:
        budget, source = ref["train_time"], "shipped sarl: training wall time"
    else:
        budget, source = DEFAULT_BUDGET_S, "default (no shipped sarl checkpoint)"
    eval_every = args.eval_every or (10_240 if args.quick else 20_480)
    targets = eval_targets(seed=args.eval_seed)

    env = EndOnInstability(gymnasium.make(ENV_ID))
    core = env.unwrapped.core
    assert tuple(env.unwrapped.signal_names) == get_observation_set(OBSERVATION_SET).of("base")
    model = PPO("MlpPolicy", env, seed=args.seed, verbose=0, device="cpu")

    print(
        f"SB3 {stable_baselines3.__version__} PPO on {ENV_ID} (MlpPolicy, SB3 defaults: "
        f"n_steps={model.n_steps}, batch_size={model.batch_size}, n_epochs={model.n_epochs}, "
        f"lr={model.learning_rate}, gamma={model.gamma}, gae_lambda={model.gae_lambda}, "
        f"1 env, no VecNormalize); episode {core.episode_steps} steps; "
        f"torch {torch.__version__} on CPU, {torch.get_num_threads()} thread(s), "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.2f}",
        flush=True,
    )
    print(
        f"budget {budget:.0f} s of training ({source}); MuJoCo evaluation every "
        f"{eval_every:,} steps on {', '.join(targets)} (20 s, nominal, success <= "
        f"{DEFAULT_SUCCESS_TOL * 100:.0f} cm)",
        flush=True,
    )

    callback = EvalBudgetCallback(core.scale, eval_every, budget, targets)
    model.learn(total_timesteps=10**12, callback=callback)
    train_time = callback.train_time()
    if not callback.evaluations or callback.evaluations[-1]["step"] != model.num_timesteps:
        callback.evaluate_now()  # the policy as it is at the budget
    final = callback.evaluations[-1]
    steps = int(model.num_timesteps)
    print(
        f"SB3: {steps:,} steps in {train_time:.0f} s of training "
        f"({steps / max(train_time, 1e-9):,.0f} steps/s; {env.instabilities} episode(s) ended "
        f"by a MuJoCo instability; load average now {os.getloadavg()[0]:.2f})",
        flush=True,
    )

    if ref.get("machine"):
        print(f"ours was timed on: {ref['machine']}", flush=True)
    ours, ours_label = None, ""
    earlier = [e for e in ref.get("curve", []) if e[0] <= budget + 1.0]
    if earlier:
        t, ours, step = max(earlier)
        at = f"{ours * 100:.1f} cm at {t:.0f} s of training ({step:,} steps)"
        ours_label = f"our trainer's {at}"
        print(f"ours at the budget (last evaluation by then): median final distance {at}")
    if "checkpoint" in ref:
        from decentral.learned.policy.controller import sarl

        shipped = mujoco_eval(sarl(ref["checkpoint"]), targets)["median_final_distance"]
        if ours is None:
            ours, ours_label = shipped, f"our shipped policy's {shipped * 100:.1f} cm"
        print(
            f"ours (shipped sarl, {ref.get('steps', 0):,} steps, "
            f"{ref.get('train_time', float('nan')):.0f} s of training): median final distance "
            f"{shipped * 100:.1f} cm",
            flush=True,
        )

    hit = callback.success_at
    if hit:
        print(
            f"SB3 reaches nominal success after {hit['train_time']:.0f} s of training "
            f"({hit['step']:,} steps)",
            flush=True,
        )
        if "success_time" in ref:
            ratio = ref["success_time"] / hit["train_time"]
            print(
                f"RATIO our time to success / SB3 time to success = "
                f"{ref['success_time']:.0f} s / {hit['train_time']:.0f} s = {ratio:.3f}"
            )
        else:
            print("RATIO n/a: our time to success is unknown (no shipped sarl.json success_at)")
    else:
        d = final["median_final_distance"]
        line = (
            f"RATIO SB3 does not reach success within {budget:.0f} s ({source}): its median final "
            f"distance at that wall time = {d * 100:.1f} cm = {d / DEFAULT_SUCCESS_TOL:.1f} x the "
            f"{DEFAULT_SUCCESS_TOL * 100:.0f} cm tolerance"
        )
        if ours:
            line += f" = {d / ours:.1f} x {ours_label}"
        print(line)
    finals = "  ".join(f"{k} {v * 100:.1f}" for k, v in final["final_distance"].items())
    print(f"SB3 final distances at the end [cm]: {finals}")

    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["step", "train_time", "median_final_distance", "success"])
            for row in callback.evaluations:
                writer.writerow(
                    [
                        row["step"],
                        f"{row['train_time']:.2f}",
                        row["median_final_distance"],
                        int(row["success"]),
                    ]
                )
        print(f"wrote {args.csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
