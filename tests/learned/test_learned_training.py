"""A short PPO / MAPPO run improves the return and writes a loadable checkpoint."""

import csv
import json
import math

import numpy as np
import pytest

from decentral.episode.world import World
from decentral.errors import ConfigError
from decentral.learned.algorithms.train import FAULT_FRACTION, make_config, train
from decentral.learned.policy import controller as policy

SMOKE = {"num_envs": 128, "num_steps": 16, "threads": 1}


def test_sarl_smoke_run_improves_and_saves(tmp_path):
    summary = train("sarl", tmp_path, total_steps=100_000, progress=False, **SMOKE)
    with open(summary["curve_csv"]) as fh:
        rows = list(csv.DictReader(fh))
    returns = [float(r["episode_return"]) for r in rows if r["episode_return"] != "nan"]
    early, late = np.mean(returns[:5]), np.mean(returns[-5:])
    assert late > early + 5.0, (early, late)
    assert (tmp_path / "sarl_curve.png").stat().st_size > 1000
    saved = json.loads((tmp_path / "sarl.json").read_text())
    assert saved["seed"] == 1 and saved["config"]["algo"] == "sarl"
    controller = policy.sarl(summary["checkpoint"])
    world = World()
    from decentral.control.interface import Team

    command = Team([controller]).act(world.reset(np.array([1.0, 1.0, 0.8])).observed)
    assert command["base"].shape == (2,) and command["arm"].shape == (7,)


@pytest.mark.parametrize("algo", ["marl-global", "marl-partial"])
def test_mappo_smoke_run_saves_two_actors(tmp_path, algo):
    summary = train(algo, tmp_path, total_steps=10_000, progress=False, **SMOKE)
    base, arm = getattr(policy, algo.replace("-", "_"))(summary["checkpoint"])
    assert base.agents == ("base",) and arm.agents == ("arm",)
    expected = "local" if algo == "marl-partial" else "global"
    assert base.observation_set == expected
    assert math.isclose(summary["config"]["gamma"], 0.90 if algo == "marl-partial" else 0.95)


def test_unknown_algorithm_and_option_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="unknown algorithm"):
        train("dqn", tmp_path, progress=False)
    with pytest.raises(ConfigError, match="unknown PPO option 'lr'"):
        train("sarl", tmp_path, progress=False, lr=1.0)


def test_training_faults_are_named_conditions_sharing_the_fault_fraction(tmp_path):
    assert make_config("sarl", train_under_faults=True).model.conditions == (
        ("disabled_arm", FAULT_FRACTION),
    )  # the flag's old meaning
    named = make_config("marl-global", train_under_faults="disabled_base, locked_elbow")
    assert named.model.conditions == (
        ("disabled_base", FAULT_FRACTION / 2),
        ("locked_elbow", FAULT_FRACTION / 2),
    )
    assert make_config("sarl").model.conditions == ()
    with pytest.raises(ConfigError, match="unknown condition 'broken_arm'"):
        make_config("sarl", train_under_faults="broken_arm")
    with pytest.raises(ConfigError, match="name at least one condition"):
        make_config("sarl", train_under_faults=" , ")
    with pytest.raises(ConfigError, match="cannot simulate ScaleCommands"):
        train("sarl", tmp_path, total_steps=1, train_under_faults="weak_arm", progress=False,
              **SMOKE)  # fmt: skip


def test_the_sigmoid_form_is_the_tanh_network_to_float_rounding():
    import torch

    from decentral.learned.model.networks import forward_sigmoid_form, mlp, sigmoid_form

    torch.manual_seed(0)
    net, x = mlp([25, 64, 64, 9], out_std=1.0), 3.0 * torch.randn(512, 25)
    fast = forward_sigmoid_form(sigmoid_form(net), x)
    assert (fast - net(x)).abs().max() < 1e-5  # measured 1.2e-6 on outputs of size ~2.5
    grads = [torch.autograd.grad(y.square().sum(), list(net.parameters())) for y in (net(x), fast)]
    for a, b in zip(*grads, strict=True):
        assert (a - b).abs().max() <= 1e-4 * a.abs().max()
