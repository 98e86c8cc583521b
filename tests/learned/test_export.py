"""ONNX export of learned policies: onnxruntime matches the torch path on recorded episodes."""

from __future__ import annotations

import sys

import numpy as np
import pytest

pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

from decentral import cli  # noqa: E402
from decentral.control.agents import command_slices  # noqa: E402
from decentral.control.interface import Team  # noqa: E402
from decentral.episode.runner import run_episode  # noqa: E402
from decentral.learned.policy.checkpoint import CHECKPOINT_DIR  # noqa: E402
from decentral.learned.policy.controller import load_controllers  # noqa: E402
from decentral.learned.policy.export import export_onnx, input_name, read_layout  # noqa: E402
from decentral.task.reach import CONTROL_DT  # noqa: E402
from decentral.task.targets import TARGETS  # noqa: E402

SHIPPED = sorted(CHECKPOINT_DIR.rglob("*.pt"))


def _shipped(algo: str) -> str:
    """One shipped checkpoint file of ``algo`` (whatever the folder layout)."""
    return str(next(p for p in SHIPPED if algo in (p.stem, p.parent.name)))


class Recorder:
    """Wraps a PolicyController: records each observation vector and the command it gave."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.agents, self.observation_set, self.name = inner.agents, inner.observation_set, "rec"
        self.obs: list[np.ndarray] = []
        self.commands: list[dict[str, np.ndarray]] = []

    def act(self, obs):
        self.obs.append(np.array(obs[self.agents[0]].vector(), dtype=float))
        out = self.inner.act(obs)
        self.commands.append({a: np.array(v) for a, v in out.items()})
        return out


def _record(controllers) -> list[Recorder]:
    """A short episode per (target, condition) through the runner, recording every step."""
    recorders = [Recorder(c) for c in controllers]
    team = Team(recorders)
    for target, condition in [("p1", "nominal"), ("p3", "perturbed_start")]:
        result = run_episode(team, TARGETS[target], condition, seed=1, duration=1.5)
        assert result.status == "ok", result.reason
    return recorders


def test_every_shipped_checkpoint_is_there():
    for algo in ("sarl", "marl-global", "marl-partial"):
        assert _shipped(algo)


@pytest.mark.parametrize(
    "checkpoint", SHIPPED, ids=[str(p.relative_to(CHECKPOINT_DIR)) for p in SHIPPED]
)
def test_onnxruntime_matches_the_policy_controller_on_recorded_observations(tmp_path, checkpoint):
    path = tmp_path / "policy.onnx"
    message = export_onnx(str(checkpoint), path)
    assert "max |onnxruntime - torch|" in message
    controllers = load_controllers(checkpoint)
    recorders = _record(controllers)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    feeds = {input_name(r.agents): np.stack(r.obs) for r in recorders}
    assert {i.name for i in session.get_inputs()} == set(feeds)
    names = [o.name for o in session.get_outputs()]
    got = dict(zip(names, session.run(None, feeds), strict=True))
    worst = 0.0
    for r in recorders:
        assert len(r.obs) == 2 * round(1.5 / CONTROL_DT)
        for agent in command_slices(r.agents):
            torch_out = np.stack([c[agent] for c in r.commands])
            assert got[agent].shape == torch_out.shape
            worst = max(worst, float(np.abs(got[agent] - torch_out).max()))
            assert np.abs(torch_out).max() > 1e-3  # the policy does something: not a blank test
    print(f"{checkpoint.stem}: max abs error {worst:.2e}", file=sys.stderr)
    assert worst <= 1e-5


def test_metadata_gives_layout_units_and_control_period(tmp_path):
    path = tmp_path / "mp.onnx"
    export_onnx(_shipped("marl-partial"), path)
    meta = read_layout(path)
    assert meta["format"] == "decentral-onnx-policy/1"
    assert meta["control_dt"] == CONTROL_DT
    inputs = {x["name"]: x for x in meta["layout"]["inputs"]}
    assert set(inputs) == {"obs_base", "obs_arm"}
    assert inputs["obs_base"]["observation_set"] == "local"
    assert [s["name"] for s in inputs["obs_base"]["signals"]] == ["base_pose", "ee_pos", "target"]
    assert inputs["obs_arm"]["shape"] == ["batch", 20]
    outputs = {y["name"]: y for y in meta["layout"]["outputs"]}
    assert outputs["base"]["units"] == ["m/s", "rad/s"] and outputs["base"]["scale"] == [1.0, 2.0]
    assert outputs["arm"]["channels"][0] == "qdot1" and outputs["arm"]["from_input"] == "obs_arm"


def test_clipping_is_baked_in(tmp_path):
    """Far-out observations saturate exactly as in torch (obs clip, then action clip)."""
    path = tmp_path / "sarl.onnx"
    export_onnx(_shipped("sarl"), path)
    (c,) = load_controllers(_shipped("sarl"))
    rng = np.random.default_rng(3)
    obs = c.mean + c.std * rng.normal(0, 50 * c.clip, (32, len(c.mean)))
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    base, arm = session.run(["base", "arm"], {"obs_base_arm": obs})
    torch_cmd = np.stack([c.action(v) * c.scale for v in obs])
    assert np.abs(np.hstack([base, arm]) - torch_cmd).max() <= 1e-5
    assert np.all(np.abs(base) <= c.scale[:2] + 1e-12)


def test_one_agent_of_a_decentralized_policy_exports_alone(tmp_path):
    path = tmp_path / "base.onnx"
    export_onnx("marl-partial-base", path)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    assert [i.name for i in session.get_inputs()] == ["obs_base"]
    assert [o.name for o in session.get_outputs()] == ["base"]


def _cli(monkeypatch, capsys, *args):
    monkeypatch.setattr(sys, "argv", ["decentral", *args])
    code = 0
    try:
        cli.main()
    except SystemExit as exc:
        code = exc.code or 0
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_writes_the_model(monkeypatch, capsys, tmp_path):
    args = ("export", "onnx", _shipped("sarl"), str(tmp_path / "s.onnx"))
    code, out, _ = _cli(monkeypatch, capsys, *args)
    assert code == 0 and "wrote" in out and (tmp_path / "s.onnx").is_file()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("onnx", "ikpi-centralized", "x.onnx"), "is not a learned policy"),
        (("onnx", "no-such-policy", "x.onnx"), "unknown controller 'no-such-policy'"),
        (("onnx", _shipped("sarl"), "/proc/no/x.onnx"), "cannot write /proc/no/x.onnx"),
        (("onnx", _shipped("sarl"), "."), "cannot write .: Is a directory"),
        (("onnx", "missing.pt", "x.onnx"), "checkpoint missing.pt does not exist"),
        (("onnx", "sarl"), "export onnx takes SOURCE FILE"),
        (("urdf", "a", "b"), "export urdf takes FILE"),
        (("tflite", "sarl", "x"), "unknown export kind 'tflite'; accepted: urdf, mjcf, onnx"),
    ],
)
def test_bad_input_is_one_line_exit_2(monkeypatch, capsys, tmp_path, args, message):
    monkeypatch.chdir(tmp_path)
    code, _, err = _cli(monkeypatch, capsys, "export", *args)
    lines = [line for line in err.splitlines() if "warning" not in line]
    assert code == 2 and len(lines) == 1 and message in lines[0], err


def test_missing_extra_names_it(monkeypatch, tmp_path):
    import builtins

    real = builtins.__import__

    def no_onnx(name, *args, **kwargs):
        if name == "onnx" or name.startswith("onnx."):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_onnx)
    with pytest.raises(Exception, match=r'the "export" extra: pip install "decentral\[export\]"'):
        export_onnx(_shipped("sarl"), tmp_path / "x.onnx")


def test_the_docs_example_runs_and_matches_torch(monkeypatch, tmp_path):
    """docs/deployment.md's numpy + onnxruntime block, on the exported shipped policy."""
    import re
    from pathlib import Path

    from decentral.control.observability import Observation, get_observation_set

    page = Path(__file__).parents[2] / "docs" / "deployment.md"
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(tmp_path)
    export_onnx(_shipped("marl-partial"), tmp_path / "marl-partial.onnx")
    scope: dict = {}
    exec(blocks[0], scope)
    signals, commands = scope["signals"], scope["commands"]
    for c in load_controllers(_shipped("marl-partial")):
        obs = {a: Observation(signals, get_observation_set(c.observation_set), a) for a in c.agents}
        for agent, torch_cmd in c.act(obs).items():
            assert np.abs(commands[agent] - torch_cmd).max() <= 1e-5


def test_a_shipped_seed_by_name(tmp_path):
    path = tmp_path / "seed.onnx"
    export_onnx("sarl@1", path)
    meta = read_layout(path)
    assert meta["policy"] == "sarl@1" and meta["controllers"] == ["sarl@1"]
    with pytest.raises(Exception, match=r"unknown shipped seed 'sarl@999'"):
        export_onnx("sarl@999", tmp_path / "x.onnx")
