"""Many seeds: seed specs, NAME@RUN controller specs (generic, and the shipped seeds),
training several seeds at once, shipping a run, and the time-to-success benchmark."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from decentral.api import resolve_controllers
from decentral.control.specs import build_team, check_spec, declared_runs, split_run
from decentral.errors import ConfigError, UnknownNameError
from decentral.learned.algorithms.recipes import FAMILIES, TRAINING_FAULTS
from decentral.learned.algorithms.seeds import parse_seeds, ship_run, train_seeds
from decentral.learned.benchmarks.time_to_success import time_to_success
from decentral.learned.model.randomization import RANDOMIZABLE
from decentral.learned.policy.checkpoint import (
    CHECKPOINT_DIR,
    DEFAULT_SEED,
    load_checkpoint,
    shipped_path,
    shipped_seeds,
)

ALGOS = ("sarl", "marl-global", "marl-partial")
SMOKE = {"num_envs": 16, "num_steps": 8, "threads": 1, "total_steps": 256}

RUNS_MODULE = """
import numpy as np
from decentral import Controller
from decentral.control.specs import drives, runs


class Hold(Controller):
    def __init__(self, speed):
        self.speed = speed

    def act(self, obs):
        return {"base": np.array([self.speed, 0.0]), "arm": np.zeros(7)}


@drives("base", "arm")
@runs(lambda: ["slow", "fast"], kind="speed")
def hold(run=None):
    return Hold({"slow": 0.1, "fast": 0.5, None: 0.0}[run])
"""


@pytest.mark.parametrize(
    ("text", "seeds"),
    [("3", [3]), ("1-5", [1, 2, 3, 4, 5]), ("1,3,7", [1, 3, 7]), ("1-3, 7,2", [1, 2, 3, 7])],
)
def test_seed_specs(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "a", "5-1", "1-", "-2", "1..3", "1;2", "1.5"])
def test_bad_seed_specs_name_the_accepted_forms(text):
    with pytest.raises(ConfigError, match=r"bad seed spec .*range A-B or a list such as 1,3,7"):
        parse_seeds(text)


def test_bad_seed_spec_on_the_command_line_is_one_line_exit_2():
    done = subprocess.run([sys.executable, "-m", "decentral.cli", "train", "sarl", "--seeds",
                           "2-x"], capture_output=True, text=True)  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "bad seed spec '2-x'" in done.stderr


def test_train_seeds_on_the_command_line(tmp_path):
    done = subprocess.run([sys.executable, "-m", "decentral.cli", "train", "sarl", "--seeds", "2",
                           "--steps", "100", "--eval-every", "100000000", "--workers", "1",
                           "--out", str(tmp_path)], capture_output=True, text=True)  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "sarl" / "seed2" / "sarl.json").read_text())
    batch = summary["config"]["num_envs"] * summary["config"]["num_steps"]
    assert summary["seed"] == 2 and summary["steps"] == batch  # at least one update
    assert json.loads((tmp_path / "sarl" / "seed2" / "DONE").read_text())["competent_at"] is None


def test_runs_are_generic_name_at_run_specs(tmp_path, monkeypatch):
    (tmp_path / "held.py").write_text(RUNS_MODULE)
    monkeypatch.chdir(tmp_path)
    assert split_run("held:hold@fast") == ("held:hold", "fast")
    assert declared_runs("held:hold") == ["slow", "fast"]
    assert build_team("held:hold@fast").controllers[0].speed == 0.5
    assert build_team("held:hold").controllers[0].speed == 0.0  # the plain name: no run
    with pytest.raises(UnknownNameError, match="unknown speed 'held:hold@medium'; accepted: "
                       "held:hold@slow, held:hold@fast"):  # fmt: skip
        check_spec("held:hold@medium")
    assert resolve_controllers(["held:hold@*"]) == ["held:hold@slow", "held:hold@fast"]
    with pytest.raises(ConfigError, match="declares no runs"):
        check_spec("ikpi-centralized@1")


@pytest.mark.parametrize("algo", ALGOS)
def test_every_shipped_seed_is_a_controller(algo):
    seeds = shipped_seeds(algo)
    if not seeds:
        pytest.skip(f"no {algo} seed shipped yet")
    assert DEFAULT_SEED in seeds
    for seed in seeds:
        data = load_checkpoint(f"{algo}@{seed}")
        assert data["algo"] == algo and data["seed"] == seed
        summary = json.loads(shipped_path(algo, seed, suffix=".json").read_text())
        assert summary["seed"] == seed and summary["config"]["algo"] == algo
        assert summary["checkpoint"] == f"seed{seed}.pt" and "provenance" in summary
        assert shipped_path(algo, seed, suffix="_curve.csv").read_text().startswith("step,")
    steps = {json.loads(shipped_path(algo, s, suffix=".json").read_text())["config"]
             ["total_steps"] for s in seeds}  # fmt: skip
    assert len(steps) == 1  # every seed of a method from the same budget
    team = build_team(f"{algo}@{seeds[-1]}")
    assert all(c.name.startswith(f"{algo}@{seeds[-1]}") for c in team.controllers)
    assert build_team(algo).controllers[0].name.startswith(f"{algo}@{DEFAULT_SEED}")
    with pytest.raises(UnknownNameError, match=f"unknown shipped seed '{algo}@999'; .*accepted: "
                       f"{algo}@{seeds[0]}"):  # fmt: skip
        check_spec(f"{algo}@999")


def test_star_keeps_plain_names_and_star_at_star_lists_every_seed():
    star = resolve_controllers(["*"])
    assert "sarl" in star and not any("@" in n or "paper-reward" in n for n in star)
    every = resolve_controllers(["*@*"])
    for algo in ALGOS:
        seeds = shipped_seeds(algo)
        expected = [f"{algo}@{s}" for s in seeds] or [algo]
        assert [n for n in every if n.partition("@")[0] == algo] == expected
    assert "ikpi-centralized" in every
    assert not any(f in n for n in every for f in FAMILIES)  # named recipes, not in "*"


def test_scenarios_of_the_protocol_evaluate_every_shipped_seed():
    from decentral.experiments.scenario import load_scenario

    for name in ("paper", "quick"):
        assert "*@*" in load_scenario(name).controllers
    ablation = load_scenario("paper-reward")
    assert set(ablation.conditions) == {"nominal", "disabled_arm", "perturbed_start"}
    assert any(c.endswith("-paper-reward@*") for c in ablation.controllers)


def test_train_seeds_on_a_pool_then_ship(tmp_path):
    out = tmp_path / "runs"
    done = train_seeds("sarl", [1, 2], out, workers=2, progress=False, **SMOKE)
    assert [d["seed"] for d in done] == [1, 2]
    for seed in (1, 2):
        run = out / "sarl" / f"seed{seed}"
        assert {"sarl.pt", "sarl.json", "sarl_curve.csv", "DONE"} <= {p.name for p in run.iterdir()}
        ship_run(run, "sarl", seed, "test-family", tmp_path / "ship", {"note": "test"})
    marks = {s: (out / "sarl" / f"seed{s}" / "DONE").stat().st_mtime_ns for s in (1, 2)}
    assert train_seeds("sarl", [2, 1], out, progress=False, **SMOKE) == done[::-1]  # kept
    assert marks == {s: (out / "sarl" / f"seed{s}" / "DONE").stat().st_mtime_ns for s in (1, 2)}
    shipped = tmp_path / "ship" / "test-family" / "sarl"
    assert sorted(p.name for p in shipped.iterdir()) == sorted(
        f"seed{s}{x}" for s in (1, 2) for x in (".pt", ".json", "_curve.csv")
    )
    summary = json.loads((shipped / "seed2.json").read_text())
    assert summary["seed"] == 2 and summary["provenance"]["note"] == "test"
    assert summary["provenance"]["versions"]["torch"] and "wall" in summary["done"]
    a, b = (load_checkpoint(shipped / f"seed{s}.pt") for s in (1, 2))
    assert not all(
        (x == y).all()
        for x, y in zip(a["actors"][0]["state_dict"].values(),
                        b["actors"][0]["state_dict"].values(), strict=True)
    )  # fmt: skip
    with pytest.raises(ConfigError, match="no DONE file"):
        ship_run(tmp_path, "sarl", 3, None, tmp_path / "ship")


def test_train_seeds_on_ray(tmp_path):
    pytest.importorskip("ray", reason="ray is not installed (pip install 'decentral[ray]')")
    done = train_seeds("marl-partial", [3], tmp_path, workers=1, backend="ray", progress=False,
                       **SMOKE)  # fmt: skip
    assert done[0]["seed"] == 3 and (tmp_path / "marl-partial" / "seed3" / "DONE").is_file()
    with pytest.raises(ConfigError, match="unknown backend 'dask'; accepted: local, ray"):
        train_seeds("sarl", [1], tmp_path, backend="dask")
    with pytest.raises(ConfigError, match="is for the ray backend; add --backend ray"):
        train_seeds("sarl", [1], tmp_path, address="head:6379")


def test_time_to_success_reads_every_shipped_seed():
    figures = time_to_success()
    assert figures["goal_s"] == 180.0
    for algo in ALGOS:
        method = figures["methods"][algo]
        assert sorted(method["seeds"] + method["not_measured"]) == shipped_seeds(algo)
        for seed in method["not_measured"]:  # trained before the criterion: unknown, not never
            summary = json.loads((CHECKPOINT_DIR / algo / f"seed{seed}.json").read_text())
            assert "competent_at" not in summary
        assert method["succeeded"] == sum(t is not None for t in method["success_time_s"])
    with pytest.raises(
        ConfigError,
        match="unknown family 'nope'; accepted: paper-reward, randomized, fault-trained",
    ):
        time_to_success("nope")
    assert CHECKPOINT_DIR.is_dir()


def test_learning_curves_across_seeds(tmp_path):
    from decentral.learned.algorithms.curves import plot_seed_curves, seed_curves

    curves = seed_curves("sarl")
    assert len(curves) == len(shipped_seeds("sarl"))
    assert all(c["step"][0] > 0 and np.isfinite(c["final_distance_median"]).all() for c in curves)
    figure = plot_seed_curves("sarl", tmp_path / "curves.png")
    assert figure.read_bytes()[:4] == b"\x89PNG"
    assert plot_seed_curves("sarl", tmp_path / "none.png", family="no-such-family") is None


@pytest.mark.parametrize("family", sorted(FAMILIES))
@pytest.mark.parametrize("algo", ALGOS)
def test_named_recipes_ship_as_named_controllers(algo, family):
    seeds = shipped_seeds(algo, family)
    if not seeds:
        pytest.skip(f"no {family} {algo} seed shipped yet")
    name = f"{algo}-{family}"
    assert declared_runs(name) == [str(s) for s in seeds]
    summary = json.loads(shipped_path(algo, seeds[0], family, ".json").read_text())
    assert summary["family"] == family
    reward, model = summary["config"]["reward"], summary["config"]["model"]
    if family == "paper-reward":
        assert reward["posture_coef"] == 0.06 and reward["precision_coef"] == 0.0
        assert reward["progress_coef"] == 0.0 and not model.get("randomize")
    elif family == "randomized":
        assert set(model["randomize"]) == set(RANDOMIZABLE) and reward["progress_coef"] > 0
    else:
        assert [c for c, _ in model["conditions"]] == list(TRAINING_FAULTS)
        assert not {"disabled_arm", "perturbed_start"} & set(TRAINING_FAULTS)  # not the test's
    team = build_team(f"{name}@{seeds[0]}")
    assert all(c.name.startswith(f"{name}@{seeds[0]}") for c in team.controllers)
