"""The SB3 race: the batched model as an SB3 VecEnv, SB3's policy as a controller, the
ratios' arithmetic, a tiny race through the command line, and bad input."""

from __future__ import annotations

import csv
import json
import math
import sys

import numpy as np
import pytest
import torch

pytest.importorskip("stable_baselines3")

import gymnasium
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.vec_env import VecNormalize

from decentral import cli
from decentral.control.agents import AGENT_NAMES
from decentral.control.observability import get_observation_set
from decentral.learned import ENV_ID
from decentral.learned.benchmarks.race import (
    EXTRA,
    FIGURES,
    SIDES,
    bound,
    order,
    ratio,
    sb3_race,
)
from decentral.learned.benchmarks.race_sides import ZOO_PPO, SB3Policy, zoo_kwargs
from decentral.learned.benchmarks.sb3_env import BatchedVecEnv, observation_columns
from decentral.learned.model.batched import BatchedReach, ModelConfig, signal_slices
from decentral.learned.model.envs import ReachEnv
from decentral.learned.policy import evaluate as evaluation


def _cli(monkeypatch, capsys, *args):
    monkeypatch.setattr(sys, "argv", ["decentral", *args])
    code = 0
    try:
        cli.main()
    except SystemExit as exc:
        code = exc.code or 0
    out = capsys.readouterr()
    return code, out.out, out.err


def test_reach_env_passes_sb3s_env_checker():
    check_env(gymnasium.make(ENV_ID).unwrapped, warn=False)


def test_the_vec_envs_observation_is_the_mujoco_envs_layout():
    names = [s for s, _ in get_observation_set("global").layout(AGENT_NAMES[0])]
    assert names == list(ReachEnv("global").signal_names)
    slices = signal_slices()
    expected = np.concatenate([np.arange(slices[s].start, slices[s].stop) for s in names])
    assert list(observation_columns("global")) == list(expected)
    assert len(observation_columns("local")) < len(expected)  # another set, other columns


def test_the_vec_env_steps_the_batched_model_and_reports_time_outs():
    model = ModelConfig(episode_steps=5)
    venv, twin = BatchedVecEnv(4, model, seed=3), BatchedReach(4, model, seed=3)
    columns = torch.as_tensor(observation_columns())
    obs = venv.reset()
    state = twin.reset()
    assert obs.dtype == np.float32 and obs.shape == (4, 25)
    np.testing.assert_array_equal(obs, state[:, columns].numpy())
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(12):
        action = rng.uniform(-1.5, 1.5, (4, 9)).astype(np.float32)
        obs, rewards, dones, infos = venv.step(action)
        state, reward, truncated, final = twin.step(torch.as_tensor(action))
        np.testing.assert_array_equal(rewards, reward.numpy())
        np.testing.assert_array_equal(dones, truncated.numpy())
        np.testing.assert_array_equal(obs, state[:, columns].numpy())  # already reset
        for i in np.flatnonzero(dones):
            ended += 1
            info = infos[i]
            assert info["TimeLimit.truncated"] is True and info["episode"]["l"] >= 1
            np.testing.assert_array_equal(info["terminal_observation"], final[i, columns].numpy())
        assert all(not infos[i] for i in np.flatnonzero(~dones))
    assert ended >= 4  # every robot timed out at least once
    venv.seed(7)  # takes effect at the next reset: the same draws as a model seeded 7
    np.testing.assert_array_equal(venv.reset(), BatchedReach(4, model, seed=7).reset()[:, columns])


def test_the_sb3_policy_controller_is_sb3s_deterministic_action():
    venv = VecNormalize(BatchedVecEnv(8, seed=1), gamma=ZOO_PPO["gamma"])
    torch.manual_seed(0)
    model = PPO("MlpPolicy", venv, seed=1, device="cpu", **zoo_kwargs(ZOO_PPO))
    venv.reset()
    rng = np.random.default_rng(1)
    for _ in range(20):  # moves VecNormalize's statistics off their start
        venv.step(rng.uniform(-1, 1, (8, 9)).astype(np.float32))
    raw = venv.get_original_obs()
    policy = SB3Policy(model, venv, np.ones(9))
    expected, _ = model.predict(venv.normalize_obs(raw), deterministic=True)
    got = np.stack([policy.action(row) for row in raw])
    np.testing.assert_allclose(got, np.clip(expected, -1, 1), atol=1e-5)
    assert np.abs(got).max() > 1e-4  # a real network output, not zeros


def _run(side, seed, value, steps, censored):
    return {"side": side, "seed": seed, "train_time_s": value, "steps": steps,
            "censored": censored, "competent": not censored}  # fmt: skip


def test_the_ratio_is_the_geometric_mean_of_per_seed_ratios_with_a_seed_interval():
    ours = [_run("ours", s, t, n, False) for s, t, n in ((1, 10.0, 100), (2, 20.0, 100),
                                                        (3, 40.0, 400))]  # fmt: skip
    sb3 = [_run("sb3", s, t, n, False) for s, t, n in ((1, 30.0, 50), (2, 20.0, 100),
                                                      (3, 160.0, 200))]  # fmt: skip
    time_ratio = ratio(sb3, ours, "time")
    assert time_ratio["per_seed"] == {1: 3.0, 2: 1.0, 3: 4.0}
    assert time_ratio["value"] == pytest.approx(12.0 ** (1 / 3))
    assert time_ratio["low"] == pytest.approx(1.0) and time_ratio["high"] == pytest.approx(4.0)
    assert time_ratio["is"] == "estimate" and "warning" in time_ratio
    steps = ratio(sb3, ours, "steps")
    assert steps["value"] == pytest.approx(0.5 ** (2 / 3)) and steps["is"] == "estimate"
    sb3[0]["censored"] = True
    assert ratio(sb3, ours, "time")["is"] == "lower bound"
    ours[2]["censored"] = True
    assert ratio(sb3, ours, "time")["censored"] == {"sb3": 1, "ours": 1}
    assert ratio(sb3, ours, "time")["is"] == "undetermined"
    assert [bound(0, 0), bound(2, 0), bound(0, 1)] == ["estimate", "lower bound", "upper bound"]


def test_a_tiny_race_through_the_command_line(monkeypatch, capsys, tmp_path):
    full = evaluation.validation_set
    monkeypatch.setattr(evaluation, "validation_set", lambda *a: dict(list(full(*a).items())[:3]))
    out = tmp_path / "race"
    args = ("bench", "sb3-race", "--quick", "--seeds", "1,2", "--minutes", "0.04", "--out", out)
    code, stdout, err = _cli(monkeypatch, capsys, *map(str, args))
    assert code == 0, err
    figures = json.loads(stdout)
    assert figures["settings"]["validation_targets"] == 3  # the patch reached every side
    assert "[sb3-race] ours seed 1:" in err and "SB3 on MuJoCo / ours: time" in err
    runs = figures["runs"]
    assert [(r["side"], r["seed"]) for r in runs] == [(s, n) for n in (1, 2) for s in order(n)]
    assert order(1) == ("sb3-batched", "sb3-mujoco", "ours") and sorted(order(2)) == sorted(SIDES)
    for run in runs:
        assert run["censored"] == (not run["competent"])
        assert run["training_s"] + run["evaluation_s"] <= run["wall_s"] + 1e-6
        if run["side"] != "ours":
            assert run["stopped_by"] in ("competence", "time cap", "step cap")
    by = {(r["side"], r["seed"]): r for r in runs}
    for side in SIDES[1:]:
        for figure, key in FIGURES.items():
            got = figures["ratios"][side][figure]
            per_seed = [by[side, s][key] / by["ours", s][key] for s in (1, 2)]
            assert got["value"] == pytest.approx(math.exp(np.mean(np.log(per_seed))))
            assert got["low"] <= got["value"] <= got["high"]
            censored = (sum(by[side, s]["censored"] for s in (1, 2)),
                        sum(by["ours", s]["censored"] for s in (1, 2)))  # fmt: skip
            assert got["is"] == bound(*censored)
    saved = json.loads((out / "race.json").read_text())
    assert all(len(r["evaluations"]) >= 1 for r in saved["runs"])  # one at the cap, at least
    with open(out / "curves.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["side"] for r in rows} == set(SIDES)
    assert (out / "curves.png").stat().st_size > 1000
    assert len(list((out / "runs").glob("*.json"))) == 6
    record = json.loads((out / "provenance.json").read_text())
    assert record["config"]["sb3_settings"]["n_steps"] == ZOO_PPO["n_steps"]
    assert "ReacherBulletEnv-v0" in record["config"]["sb3_settings_source"]
    assert record["config"]["threads"] == 1 and record["git_commit"]
    code, again, err = _cli(monkeypatch, capsys, *map(str, args))  # started again: kept
    assert code == 0 and err.count("[finished before: kept]") == 6, err
    assert [r["train_time_s"] for r in json.loads(again)["runs"]] == [
        r["train_time_s"] for r in runs
    ]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--seeds", "x"), "bad seed spec"),
        (("--seeds", "3"), "at least 2 seeds"),
        (("--steps", "0"), "--steps and --eval-every must be >= 1"),
        (("--minutes", "0"), "--minutes > 0"),
        (("--eval-every", "0"), "--steps and --eval-every must be >= 1"),
        (("--out", "/proc/race"), "is not writable"),
    ],
)
def test_bad_input_is_one_line_exit_2(monkeypatch, capsys, args, message):
    code, _, err = _cli(monkeypatch, capsys, "bench", "sb3-race", *args)
    lines = [line for line in err.splitlines() if "warning" not in line]
    assert code == 2 and len(lines) == 1 and message in lines[0], err


def test_missing_extra_names_it(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import raises ImportError
    with pytest.raises(Exception, match=r'the "race" extra'):
        sb3_race(quick=True, out=tmp_path)
    assert "decentral[race]" in EXTRA
