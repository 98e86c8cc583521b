"""Learned policies evaluated with numpy in float64 (``PolicyMLP``): the trained network,
and an episode's numbers never depend on what else its process ran before or beside it."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from decentral.errors import CheckpointError
from decentral.experiments.jobs import run_spec
from decentral.experiments.results import open_results, write_episode
from decentral.experiments.scenario import parse_scenario
from decentral.experiments.sweep import run_sweep
from decentral.learned.policy.checkpoint import shipped_path
from decentral.learned.policy import controller as policy

#: sarl and marl-partial, nominal and a fault, two targets: 8 short episodes
SCENARIO = parse_scenario(
    'name = "policy-identity"\nconditions = ["nominal", "perturbed_start"]\n'
    'targets = ["p1", "p3"]\nrepetitions = 1\njitter = 0.5\nduration = 2.0\n'
)


def _torch_action(controller, vectors: np.ndarray) -> np.ndarray:
    """The old evaluation path: the torch module in float32, a batch at once."""
    z = np.clip((vectors - controller.mean) / controller.std, -controller.clip, controller.clip)
    with torch.no_grad():
        mean = controller.net(torch.as_tensor(z, dtype=torch.float32)).double().numpy()
    return np.clip(mean, -1.0, 1.0)


@pytest.mark.parametrize("factory", [policy.sarl, policy.marl_global, policy.marl_partial])
def test_the_numpy_network_is_the_trained_torch_network(factory):
    made = factory()
    for controller in made if isinstance(made, list) else [made]:
        rng = np.random.default_rng(0)
        size = len(controller.mean)
        # around the training statistics, some far beyond the observation clip
        probes = controller.mean + controller.std * rng.normal(0.0, 4.0, (256, size))
        ours = np.stack([controller.action(v) for v in probes])
        assert ours.dtype == np.float64 and ours.shape == (256, len(controller.scale))
        assert np.abs(ours - _torch_action(controller, probes)).max() <= 1e-5  # float32 rounding
        assert np.abs(ours).max() > 1e-2 and np.abs(ours).max() <= 1.0
        again = np.stack([controller.action(v) for v in probes[::-1]])[::-1]
        assert np.array_equal(ours, again)  # no state carried from one call to the next


def test_an_episode_in_a_worker_that_ran_others_is_the_episode_alone(tmp_path):
    """Each episode one at a time (fresh controllers, the checkpoint read anew) gives the
    same file, byte for byte, as in a 2-worker sweep where each worker runs several
    episodes of the same policies in turn from the checkpoints it read once."""
    specs = SCENARIO.episodes(["sarl", "marl-partial"])
    alone = open_results(tmp_path / "alone")
    for spec in specs:
        policy._read.cache_clear()
        row = run_spec(spec)
        assert row["status"] == "ok", row["reason"]
        write_episode(alone, row)
    run_sweep(specs, out=tmp_path / "pool", workers=2)
    run_sweep(specs[::-1], out=tmp_path / "serial", workers=1)  # one process, another order
    files = sorted((tmp_path / "alone" / "episodes").glob("*.json"))
    assert len(files) == len(specs) == 8
    for path in files:
        for other in ("pool", "serial"):
            assert path.read_bytes() == (tmp_path / other / "episodes" / path.name).read_bytes()


def test_a_rewritten_checkpoint_is_read_again(tmp_path):
    path = tmp_path / "sarl.pt"
    data = torch.load(shipped_path("sarl"), weights_only=True)
    torch.save(data, path)
    vector = policy.sarl(path).mean.copy()
    before = policy.sarl(path).action(vector)
    data["actors"][0]["state_dict"]["mean.4.bias"] += 0.5
    torch.save(data, path)
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    after = policy.sarl(path).action(vector)
    assert not np.array_equal(before, after)


def test_weights_that_do_not_fit_the_layers_are_one_line(tmp_path):
    data = torch.load(shipped_path("sarl"), weights_only=True)
    state = data["actors"][0]["state_dict"]
    state["mean.2.weight"] = state["mean.2.weight"][:, :10]
    del state["mean.4.bias"]
    path = tmp_path / "bad.pt"
    torch.save(data, path)
    with pytest.raises(CheckpointError, match="weights do not fit the network") as err:
        policy.sarl(path)
    message = str(err.value)
    assert "missing mean.4.bias" in message and "mean.2.weight: (64, 10)" in message
    assert "\n" not in message
