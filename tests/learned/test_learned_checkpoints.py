"""Shipped checkpoints load as controllers, act deterministically, and bad files are refused."""

import numpy as np
import pytest
import torch

from decentral.control.interface import Team
from decentral.control.observability import Observation, get_observation_set
from decentral.controllers.ikpi import ArmIKPI
from decentral.episode.runner import run_episode
from decentral.episode.world import World
from decentral.errors import CheckpointError
from decentral.learned.policy.checkpoint import DEFAULT_SEED, load_checkpoint, shipped_path
from decentral.learned.policy import controller as policy


def _signals():
    world = World()
    return world.reset(np.array([0.4, -0.6, 0.5])).observed


@pytest.mark.parametrize("algo", ["sarl", "marl-global", "marl-partial"])
def test_shipped_checkpoint_has_config_seed_and_curve(algo):
    data = load_checkpoint(algo)  # the plain name: the default seed
    assert data["algo"] == algo and data["seed"] == DEFAULT_SEED
    assert shipped_path(algo, suffix=".json").is_file()
    assert shipped_path(algo, suffix="_curve.csv").read_text().startswith("step,")


@pytest.mark.parametrize(
    "factory, split",
    [
        (policy.sarl, [("base", "arm")]),
        (policy.marl_global, [("base",), ("arm",)]),
        (policy.marl_partial, [("base",), ("arm",)]),
    ],
)
def test_policies_are_deterministic_controllers(factory, split):
    made = factory()
    controllers = made if isinstance(made, list) else [made]
    assert [c.agents for c in controllers] == split
    team = Team(controllers)
    signals = _signals()
    first = team.act(signals)
    second = team.act(signals)
    for agent in ("base", "arm"):
        np.testing.assert_array_equal(first[agent], second[agent])
        assert np.all(np.isfinite(first[agent]))


def test_partial_base_observes_only_its_local_set():
    base = policy.marl_partial_base()
    assert base.observation_set == "local"
    obs = {"base": Observation(_signals(), get_observation_set("local"), "base")}
    assert set(base.act(obs)) == {"base"}


def test_learned_base_mixes_with_classical_arm():
    team = Team([policy.marl_partial_base(), ArmIKPI()])
    result = run_episode(team, [0.4, -0.6, 0.5], duration=1.0)
    assert result.status == "ok", result.reason


def test_corrupt_checkpoint_raises(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="corrupt"):
        policy.sarl(bad)
    with pytest.raises(CheckpointError, match="does not exist"):
        policy.sarl(tmp_path / "missing.pt")


def test_layout_mismatch_raises(tmp_path):
    data = torch.load(shipped_path("marl-partial"), weights_only=True)
    data["actors"][0]["layout"] = [["base_pose", 3], ["target", 3], ["ee_pos", 3]]
    path = tmp_path / "swapped.pt"
    torch.save(data, path)
    with pytest.raises(CheckpointError, match="observation layout for base") as err:
        policy.marl_partial(path)
    assert "\n" not in str(err.value)


def test_agent_split_mismatch_raises():
    with pytest.raises(CheckpointError, match="splits agents"):
        policy.sarl(shipped_path("marl-global"))
    with pytest.raises(CheckpointError, match="no actor driving exactly base"):
        policy.marl_partial_base(shipped_path("sarl"))
