"""Ray beyond one machine: a sweep on a two-node cluster (``ray.cluster_utils.Cluster`` on
this machine: a head and one worker node, 1 CPU each) writes the same episode files, byte
for byte, as the local process pool -- with a plug-in controller that only the driver can
import, which reaches the workers through Ray's runtime_env."""

from __future__ import annotations

import importlib.util
import json
import sys
import time
from pathlib import Path

import pytest

import decentral as dc
from decentral.cli import main
from decentral.errors import ConfigError
from decentral.experiments.backends.ray import build_runtime_env
from decentral.experiments.scenario import parse_scenario

PLUGIN_MODULE = "decentral_test_user_plugin"
PLUGIN = """
import numpy as np

from decentral import Controller


class Creep(Controller):
    '''A user's controller, defined outside the package.'''

    name = "creep"

    def act(self, obs):
        return {"base": np.array([0.2, 0.1]), "arm": np.full(7, 0.05)}
"""
SCENARIO = """
name = "cluster"
targets = ["p1"]
conditions = ["nominal"]
repetitions = 2
duration = 2.0
"""
CONTROLLERS = ["ikpi-centralized", f"{PLUGIN_MODULE}:Creep"]


@pytest.fixture
def user_plugin(tmp_path, monkeypatch):
    """The plug-in in a folder of its own, on the driver's sys.path only (neither the
    working directory, which Ray puts on the workers' path, nor PYTHONPATH)."""
    folder = tmp_path / "user_code"
    folder.mkdir()
    (folder / f"{PLUGIN_MODULE}.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(folder))
    yield folder / f"{PLUGIN_MODULE}.py"
    sys.modules.pop(PLUGIN_MODULE, None)


@pytest.fixture
def cluster():
    pytest.importorskip("ray", reason="ray is not installed (pip install 'decentral[ray]')")
    from ray.cluster_utils import Cluster

    try:
        cluster = Cluster(
            initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False}
        )
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes(timeout=60)
    except Exception as exc:
        pytest.skip(f"Ray cannot start a two-node cluster here: {type(exc).__name__}: {exc}")
    yield cluster
    cluster.shutdown()


def _plugin_importable_on_workers(address: str) -> tuple[bool, int]:
    import ray

    ray.init(address=address, log_to_driver=False)
    try:

        @ray.remote(num_cpus=1)
        def importable() -> bool:
            return importlib.util.find_spec(PLUGIN_MODULE) is not None

        return ray.get(importable.remote()), sum(1 for n in ray.nodes() if n["Alive"])
    finally:
        ray.shutdown()


def _episode_files(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "episodes").glob("*.json"))}


def test_a_two_node_sweep_writes_the_local_pools_episode_files(
    cluster, user_plugin, tmp_path, monkeypatch
):
    importable, nodes = _plugin_importable_on_workers(cluster.address)
    assert nodes == 2
    assert not importable, "the plug-in must reach the workers only through runtime_env"
    scenario = tmp_path / "cluster.toml"
    scenario.write_text(SCENARIO)

    started = time.perf_counter()  # through the CLI: sweep --backend ray --address
    monkeypatch.setattr(sys, "argv", ["decentral", "sweep", str(scenario), "-c",
                                      ",".join(CONTROLLERS), "--backend", "ray", "--address",
                                      cluster.address, "--no-ray-pip", "--out",
                                      str(tmp_path / "ray")])  # fmt: skip
    with pytest.raises(SystemExit) as done:
        main()
    assert not done.value.code
    ray_s = time.perf_counter() - started
    started = time.perf_counter()
    rows = dc.sweep(scenario, CONTROLLERS, out=tmp_path / "local", workers=2)
    local_s = time.perf_counter() - started

    assert [r["status"] for r in rows] == ["ok"] * 4, [r.get("reason") for r in rows]
    on_ray, local = _episode_files(tmp_path / "ray"), _episode_files(tmp_path / "local")
    assert len(on_ray) == 4 and on_ray == local
    print(f"2 Ray nodes {ray_s:.1f} s, local pool of 2 {local_s:.1f} s: {ray_s / local_s:.2f}")


def test_the_runtime_env_ships_decentral_the_plug_in_and_pinned_requirements(user_plugin, tmp_path):
    specs = parse_scenario(SCENARIO).episodes(CONTROLLERS)
    env = build_runtime_env(specs, tmp_path / "stage")
    shipped = [Path(p) for p in env["py_modules"]]
    decentral_dir = next(p for p in shipped if p.name == "decentral")
    for sub in ("controllers", "learned", "scenarios"):  # in place, as installed
        assert (decentral_dir / sub / "__init__.py").is_file()
    assert (decentral_dir / "scenarios" / "paper.toml").is_file()
    assert not list(decentral_dir.rglob("__pycache__"))
    assert user_plugin.resolve() in shipped
    (metadata,) = [p for p in shipped if p.name.endswith(".dist-info")]
    assert (
        "ikpi-centralized = decentral.controllers.ikpi"
        in (metadata / "entry_points.txt").read_text()
    )
    from importlib.metadata import version

    pins = env["pip"]["packages"]
    assert f"mujoco=={version('mujoco')}" in pins and not any(p.startswith("ray") for p in pins)
    assert "pip" not in build_runtime_env(specs, tmp_path / "stage2", pip=False)


def test_an_address_needs_the_ray_backend():
    with pytest.raises(ConfigError, match=r"an address .* is for the ray backend"):
        dc.sweep(parse_scenario(SCENARIO), ["ikpi-centralized"], address="ray://head:10001")


def test_training_and_the_observability_sweep_bring_their_files_back(
    cluster, tmp_path, monkeypatch
):
    """A node writes on its own disk: each seed's (or run's) folder comes back to ``out``."""
    pytest.importorskip("mpe2", reason="the marl extra is not installed")
    from decentral.learned.algorithms.seeds import train_seeds

    out = tmp_path / "seeds"
    (done,) = train_seeds("marl-partial", [3], out, backend="ray", address=cluster.address,
                          progress=False, ray_pip=False, num_envs=16, num_steps=8, threads=1,
                          total_steps=256)  # fmt: skip
    folder = (out / "marl-partial" / "seed3").resolve()
    assert (folder / "DONE").is_file()
    assert Path(done["checkpoint"]).is_file() and Path(done["checkpoint"]).is_relative_to(folder)

    obs = tmp_path / "obs"
    monkeypatch.setattr(sys, "argv", ["decentral", "bench", "observability", "simple-spread",
                                      "--settings", "2", "--seeds", "1", "--steps", "3200",
                                      "--evals", "1", "--eval-episodes", "1", "--backend", "ray",
                                      "--address", cluster.address, "--no-ray-pip", "--out",
                                      str(obs)])  # fmt: skip
    with pytest.raises(SystemExit) as end:
        main()
    assert not end.value.code
    run = obs / "simple-spread" / "2" / "seed1"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["final_return_on"] == "package" and (run / "curve.csv").is_file()
