"""How fast, and how batch-independent, a learned policy's evaluation is, path by path.

``decentral bench policy-speed [--algo sarl] [--batch 8]`` times one control step's policy
evaluation (normalise, network, clip) of a shipped checkpoint's first actor:

* ``torch-1``: the torch module in float32 on one observation (the evaluation path before
  :class:`~decentral.learned.policy.controller.PolicyMLP`);
* ``numpy-1``: :meth:`PolicyController.action` -- ``PolicyMLP``, float64 numpy, one
  observation (today's path);
* ``torch-N`` / ``numpy-N``: the same network on a stacked batch of ``--batch``
  observations in one call (torch float32; numpy float64 ``Z @ W.T``), as episodes run in
  lockstep would evaluate it, per observation;

and, for each batched path, in how many of 200 random batches some row differs (any bit)
from the same observation evaluated alone: a lockstep runner is only correct with a path
that never differs. Prints JSON.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Annotated, Any

import numpy as np
import typer


def _best(call: Callable[[], Any], number: int, repeat: int = 7) -> float:
    """Best seconds per call over ``repeat`` runs of ``number`` calls."""
    best = float("inf")
    for _ in range(repeat):
        started = time.perf_counter()
        for _ in range(number):
            call()
        best = min(best, (time.perf_counter() - started) / number)
    return best


def measure(algo: str = "sarl", batch: int = 8, trials: int = 200) -> dict[str, Any]:
    import torch

    from decentral.learned.policy.controller import load_controllers

    controller = load_controllers(algo)[0]
    net = controller.net
    layers = [(w[:, :-1], w[:, -1]) for w in controller.mlp.weights]  # (W, b) per layer
    mean, std, clip = controller.mean, controller.std, controller.clip

    def normalise(vectors: np.ndarray) -> np.ndarray:
        return np.clip((vectors - mean) / std, -clip, clip)

    def torch_path(vectors: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            out = net(torch.as_tensor(normalise(vectors), dtype=torch.float32))
        return np.clip(out.double().numpy(), -1.0, 1.0)

    def numpy_batched(vectors: np.ndarray) -> np.ndarray:
        h = normalise(vectors)
        for i, (w, b) in enumerate(layers):
            h = h @ w.T + b
            if i < len(layers) - 1:
                h = np.tanh(h)
        return np.clip(h, -1.0, 1.0)

    def numpy_rows(vectors: np.ndarray) -> np.ndarray:
        return np.stack([controller.action(v) for v in vectors])

    rng = np.random.default_rng(0)

    def probes(n: int) -> np.ndarray:
        return mean + std * rng.normal(0.0, 2.0, (n, len(mean)))

    one, many = probes(1), probes(batch)
    per_step = {
        "torch-1": _best(lambda: torch_path(one), 1000),
        "numpy-1": _best(lambda: controller.action(one[0]), 1000),
        f"torch-{batch}": _best(lambda: torch_path(many), 300) / batch,
        f"numpy-{batch}": _best(lambda: numpy_batched(many), 300) / batch,
    }
    differs = {}
    for name, path in (("torch", torch_path), ("numpy", numpy_batched), ("rows", numpy_rows)):
        bad = 0
        for _ in range(trials):
            vectors = probes(int(rng.integers(2, 4 * batch)))
            alone = np.vstack([path(vectors[i : i + 1]) for i in range(len(vectors))])
            bad += not np.array_equal(path(vectors), alone)
        differs[name] = bad
    torch_1 = per_step["torch-1"]
    return {
        "algo": algo,
        "actor": "+".join(controller.agents),
        "torch_threads": torch.get_num_threads(),
        "per_observation_us": {k: v * 1e6 for k, v in per_step.items()},
        "speedup_over_torch_1": {k: torch_1 / v for k, v in per_step.items()},
        "batches_with_a_row_that_differs_from_it_alone": {
            "torch": differs["torch"],
            "numpy": differs["numpy"],
            "numpy-1 row by row": differs["rows"],
            "of": trials,
        },
    }


def policy_speed(
    algo: Annotated[str, typer.Option(help="a learned method or NAME@SEED")] = "sarl",
    batch: Annotated[int, typer.Option(help="observations per batched call")] = 8,
) -> dict[str, Any]:
    """How fast, and how batch-independent, a learned policy's evaluation is, path by path.
    \f
    Args:
        algo: a learned method or ``NAME@SEED`` (its shipped checkpoint's first actor).
        batch: observations per batched call.

    Returns:
        Microseconds per observation and the speed-up over ``torch-1`` per path, and for
        each batched path in how many of 200 random batches a row differs from it alone.
    """
    from decentral.errors import ConfigError

    if batch < 1:
        raise ConfigError(f"--batch must be >= 1, got {batch}")
    return measure(algo, batch)
