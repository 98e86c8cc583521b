"""Learned policies as ONNX models, for deployment without torch or decentral.

``decentral export onnx POLICY FILE`` (the ``onnx`` entry point of ``decentral.exporters``)
writes **one model per policy**: one input per actor, one output per agent, so
``marl-partial`` gives inputs ``obs_base``, ``obs_arm`` and outputs ``base``, ``arm``, and
``sarl`` gives the input ``obs_base_arm`` and the same two outputs. To deploy one agent of a
decentralized policy on its own computer, export that agent's controller
(``marl-partial-base``): one input, one output. Each actor's graph is exactly
:class:`~decentral.learned.policy.controller.PolicyController`'s deterministic path::

    z       = clip((obs - mean) / sqrt(var + 1e-8), -obs_clip, obs_clip)
    action  = clip(mlp(z), -1, 1)                     # the policy mean (Linear / Tanh layers)
    command = action * scale     # base (v [m/s], omega [rad/s]); arm qdot_1..7 [rad/s]

Everything is float64 (the trained float32 weights, exactly), so the model differs from
torch's float32 forward pass by its rounding only (< 1e-6 on the shipped policies); inputs
and outputs are float64 with a free batch dimension. The layout (names, sizes, units,
agents, observation set), the control period, the limits decentral applies downstream and
the provenance are JSON strings in the model's ``metadata_props`` (see :func:`read_layout`).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from decentral.control.agents import AGENTS, command_slices
from decentral.control.observability import SIGNALS
from decentral.errors import ConfigError, DecentralError
from decentral.robot import LIMITS
from decentral.task.reach import CONTROL_DT

FORMAT = "decentral-onnx-policy"
VERSION = 1
OPSET = 17
IR_VERSION = 8  # readable by onnxruntime >= 1.14
EXTRA = 'ONNX export needs the "export" extra: pip install "decentral[export]"'
COMMAND_UNITS = {"v": "m/s", "omega": "rad/s"}  # every arm channel is a joint rate [rad/s]
MEANINGS = {
    "base": "unicycle command: forward velocity v of base_link and yaw rate omega",
    "arm": "joint velocity commands of panda_joint1..7, integrated downstream into a joint "
    "position reference q*_k = clip(q*_{k-1} + qdot dt, q_lower, q_upper)",
}


def _onnx() -> Any:
    try:
        import onnx
    except ImportError:
        raise ConfigError(EXTRA) from None
    return onnx


def policy_controllers(policy: str) -> list[Any]:
    """The :class:`PolicyController` objects of a learned controller spec or checkpoint path."""
    from decentral.control import specs
    from decentral.learned.policy.controller import PolicyController, load_controllers

    if policy.endswith(".pt") or Path(policy).is_file():
        return load_controllers(policy)
    try:
        controllers = specs.build_team(policy).controllers
    except ConfigError as exc:
        if "=" in policy or not str(exc).startswith("no controller drives"):
            raise
        controllers = specs._instances(policy, {})  # one agent's part: deployable alone
    other = [c for c in controllers if not isinstance(c, PolicyController)]
    if other:
        learned = sorted(
            name
            for name, target in specs.available_controllers().items()
            if target.startswith("decentral.learned.")
        )
        names = ", ".join(getattr(c, "name", type(c).__name__) for c in other)
        raise ConfigError(
            f"{policy!r} is not a learned policy ({names}); accepted: "
            f"{', '.join(learned)} or a checkpoint FILE.pt"
        )
    return controllers


def input_name(agents: tuple[str, ...]) -> str:
    return "obs_" + "_".join(agents)


def layout(controllers: list[Any]) -> dict[str, Any]:
    """The input/output layout of the model :func:`build_model` makes of ``controllers``."""
    inputs, outputs = [], []
    for c in controllers:
        offset, signals = 0, []
        for name, size in c.layout:
            meaning = SIGNALS[name][1]
            signals.append({"name": name, "offset": offset, "size": size, "meaning": meaning})
            offset += size
        inputs.append(
            {
                "name": input_name(c.agents),
                "dtype": "float64",
                "shape": ["batch", offset],
                "agents": list(c.agents),
                "observation_set": c.observation_set,
                "signals": signals,
                "obs_clip": c.clip,
            }
        )
        for agent, part in command_slices(c.agents).items():
            channels = list(AGENTS[agent].commands)
            outputs.append(
                {
                    "name": agent,
                    "dtype": "float64",
                    "shape": ["batch", len(channels)],
                    "agent": agent,
                    "from_input": input_name(c.agents),
                    "channels": channels,
                    "units": [COMMAND_UNITS.get(ch, "rad/s") for ch in channels],
                    "scale": [float(s) for s in c.scale[part]],
                    "meaning": MEANINGS[agent],
                }
            )
    return {"inputs": inputs, "outputs": outputs}


def downstream_limits() -> dict[str, Any]:
    """What decentral's actuation applies after the policy (:mod:`decentral.episode.actuation`)."""
    return {
        "base_velocity": LIMITS.base_velocity.tolist(),
        "base_acceleration": LIMITS.base_acceleration.tolist(),
        "wheel_speed": float(LIMITS.wheel_speed),
        "effective_track": float(LIMITS.effective_track),
        "arm_velocity": LIMITS.arm_velocity.tolist(),
        "arm_acceleration": LIMITS.arm_acceleration.tolist(),
        "arm_lower": LIMITS.arm_lower.tolist(),
        "arm_upper": LIMITS.arm_upper.tolist(),
        "base_time_constant": float(LIMITS.base_time_constant),
        "arm_time_constant": float(LIMITS.arm_time_constant),
        "order": "base: clip to velocity box, scale into the wheel budget "
        "|v| + |omega| effective_track/2 <= wheel_speed (radius kept), rate-limit by "
        "acceleration * control_dt (yaw rate first, within the budget); arm: clip to velocity "
        "limits, rate-limit by arm_acceleration * control_dt; both through a first-order lag "
        "(time constants); the arm's lagged velocity integrates into a position reference "
        "clipped to [arm_lower, arm_upper] (decentral.episode.actuation.actuate)",
    }


def _actor_nodes(c: Any, k: int) -> tuple[list, list]:
    """Nodes and initializers computing the agents' commands of controller ``c``."""
    from onnx import helper, numpy_helper

    def const(name: str, value: Any, dtype: Any) -> str:
        inits.append(numpy_helper.from_array(np.asarray(value, dtype=dtype), f"a{k}_{name}"))
        return f"a{k}_{name}"

    nodes: list = []
    inits: list = []
    obs = input_name(c.agents)
    p = f"a{k}_"
    mean, std = const("mean", c.mean, np.float64), const("std", c.std, np.float64)
    nodes.append(helper.make_node("Sub", [obs, mean], [p + "centred"]))
    nodes.append(helper.make_node("Div", [p + "centred", std], [p + "z"]))
    lo, hi = const("zlo", -c.clip, np.float64), const("zhi", c.clip, np.float64)
    nodes.append(helper.make_node("Clip", [p + "z", lo, hi], [p + "zc"]))
    h = p + "zc"
    for i, layer in enumerate(c.net.mean, start=1):
        kind = type(layer).__name__
        if kind == "Linear":
            w = layer.weight.detach().numpy()
            b = layer.bias.detach().numpy()
            args = [h, const(f"w{i}", w, np.float64), const(f"b{i}", b, np.float64)]
            nodes.append(helper.make_node("Gemm", args, [f"{p}h{i}"], transB=1))
        elif kind == "Tanh":
            nodes.append(helper.make_node("Tanh", [h], [f"{p}h{i}"]))
        else:
            raise DecentralError(f"cannot export a {kind} layer to ONNX (Linear and Tanh only)")
        h = f"{p}h{i}"
    one, minus = const("one", 1.0, np.float64), const("minus_one", -1.0, np.float64)
    nodes.append(helper.make_node("Clip", [h, minus, one], [p + "action"]))
    scale = const("scale", c.scale, np.float64)
    nodes.append(helper.make_node("Mul", [p + "action", scale], [p + "command"]))
    parts = command_slices(c.agents)
    if len(parts) == 1:
        nodes.append(helper.make_node("Identity", [p + "command"], list(parts)))
    else:
        sizes = const("split", [s.stop - s.start for s in parts.values()], np.int64)
        nodes.append(helper.make_node("Split", [p + "command", sizes], list(parts), axis=1))
    return nodes, inits


def build_model(controllers: list[Any], meta: dict[str, Any]) -> Any:
    """An ONNX model of ``controllers`` (one input per actor, one output per agent)."""
    onnx = _onnx()
    from onnx import TensorProto, helper

    spec = layout(controllers)
    nodes, inits = [], []
    for k, c in enumerate(controllers):
        n, i = _actor_nodes(c, k)
        nodes += n
        inits += i
    double = TensorProto.DOUBLE
    graph = helper.make_graph(
        nodes,
        "decentral_policy",
        [helper.make_tensor_value_info(x["name"], double, x["shape"]) for x in spec["inputs"]],
        [helper.make_tensor_value_info(y["name"], double, y["shape"]) for y in spec["outputs"]],
        inits,
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", OPSET)],
        producer_name="decentral",
        ir_version=IR_VERSION,
        doc_string=__doc__.split("\n\n")[2],
    )
    props = {
        "decentral.format": f"{FORMAT}/{VERSION}",
        "decentral.layout": json.dumps(spec),
        "decentral.control_dt": repr(CONTROL_DT),
        "decentral.limits": json.dumps(downstream_limits()),
        **{f"decentral.{k}": v if isinstance(v, str) else json.dumps(v) for k, v in meta.items()},
    }
    helper.set_model_props(model, props)
    onnx.checker.check_model(model)
    return model


def read_layout(path: str | Path) -> dict[str, Any]:
    """The ``decentral.*`` metadata of an exported model, JSON values decoded."""
    onnx = _onnx()
    model = onnx.load(str(path), load_external_data=False)
    out: dict[str, Any] = {}
    for prop in model.metadata_props:
        if prop.key.startswith("decentral."):
            try:
                out[prop.key[10:]] = json.loads(prop.value)
            except ValueError:
                out[prop.key[10:]] = prop.value
    return out


def max_error(path: str | Path, controllers: list[Any], observations: dict[str, Any]) -> float:
    """Largest ``|onnxruntime - PolicyController|`` command difference on ``observations``
    (input name -> ``(n, size)`` array)."""
    try:
        import onnxruntime
    except ImportError:
        raise ConfigError(EXTRA) from None
    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    names = [o.name for o in session.get_outputs()]
    got = dict(zip(names, session.run(names, observations), strict=True))
    worst = 0.0
    for c in controllers:
        obs = observations[input_name(c.agents)]
        torch_cmd = np.stack([c.action(v) * c.scale for v in obs])
        for agent, part in command_slices(c.agents).items():
            worst = max(worst, float(np.abs(got[agent] - torch_cmd[:, part]).max()))
    return worst


def _probes(controllers: list[Any], n: int = 64) -> dict[str, np.ndarray]:
    """Observations around each actor's training statistics, some beyond the clip."""
    rng = np.random.default_rng(0)
    return {
        input_name(c.agents): c.mean + c.std * rng.normal(0.0, 2.0 * c.clip / 3, (n, len(c.mean)))
        for c in controllers
    }


def export_onnx(policy: str, path: Path) -> str:
    """Write the ONNX model of a learned policy (a controller name or a checkpoint FILE.pt),
    check it against torch with onnxruntime, and say what was written."""
    from decentral.experiments.provenance import provenance

    _onnx()
    controllers = policy_controllers(policy)
    checkpoint = getattr(controllers[0], "checkpoint", None)
    if checkpoint is None and (policy.endswith(".pt") or Path(policy).is_file()):
        checkpoint = policy
    source: dict[str, Any] = {"policy": policy}
    if checkpoint is not None and Path(checkpoint).is_file():
        source["checkpoint"] = str(checkpoint)
        source["checkpoint_sha256"] = hashlib.sha256(Path(checkpoint).read_bytes()).hexdigest()
    meta = {
        "policy": policy,
        "controllers": [c.name for c in controllers],
        "provenance": provenance(**source),
    }
    model = build_model(controllers, meta)
    path = Path(path)
    try:
        path.write_bytes(model.SerializeToString())
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror or exc}") from None
    error = max_error(path, controllers, _probes(controllers))
    if not error <= 1e-5:
        raise DecentralError(f"{path}: onnxruntime differs from torch by {error:.2e} (> 1e-5)")
    ins = ", ".join(f"{x['name']}[{x['shape'][1]}]" for x in layout(controllers)["inputs"])
    outs = ", ".join(f"{y['name']}[{y['shape'][1]}]" for y in layout(controllers)["outputs"])
    return f"wrote {path}: {ins} -> {outs}; max |onnxruntime - torch| = {error:.1e}"
