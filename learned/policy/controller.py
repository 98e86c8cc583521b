"""Trained policies as controllers, loaded from checkpoints (the shipped ones by default).

* :func:`sarl` -- one controller driving base and arm from the global observation;
* :func:`marl_global`, :func:`marl_partial` -- ``[base controller, arm controller]``;
* :func:`marl_global_base`, :func:`marl_partial_arm`, ... -- one agent's part, to mix with
  any other controller, e.g. ``Team([marl_partial_base(), ArmIKPI()])``;
* :func:`sarl_paper_reward`, ... -- the reward ablation (the paper's exact reward);
* :func:`sarl_randomized`, ... -- the domain-randomised recipe;
* :func:`sarl_fault_trained`, ... -- trained under faults the protocol does not report.

Each loads a shipped seed (``run="3"``, the spec ``sarl@3``; default
:data:`~decentral.learned.policy.checkpoint.DEFAULT_SEED`) or a ``checkpoint`` file.

Evaluation is deterministic: the command is the policy mean, clipped to the normalised
action box and scaled to command units; the world applies its limits on top. The mean is
computed with numpy in float64 from the trained float32 weights (:class:`PolicyMLP`), one
observation at a time, so an episode's numbers never depend on what else its process runs.
A process loads each checkpoint file once (:func:`load_controllers` keeps the last few it
read, keyed by path, size and modification time).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from decentral.control.agents import command_slices
from decentral.control.interface import Controller
from decentral.control.observability import Observation
from decentral.control.specs import drives, runs
from decentral.errors import CheckpointError
from decentral.learned.policy.checkpoint import (
    DEFAULT_SEED,
    build_actor,
    check_layout,
    load_checkpoint,
    resolve,
    shipped_path,
    shipped_seeds,
)


class PolicyMLP:
    """An actor's mean network evaluated with numpy in float64, one observation at a time.

    The trained float32 weights, exactly, in float64 (as the ONNX export computes), layer by
    layer ``h = tanh(W h + b)``, the last layer linear. Every call evaluates one vector with
    the same fixed-size operations into the same buffers, so a command depends only on its
    own observation: never on which other episodes a process ran before or beside it. It
    replaces the per-step torch call, whose framework overhead (module dispatch, tensor
    conversions) cost several times the arithmetic of these small networks. One object is
    for one thread at a time (its buffers are its own, reused by every call).
    """

    def __init__(self, state_dict: Mapping[str, Any], sizes: list[int], path: str) -> None:
        layers = len(sizes) - 1
        expected = {"log_std": (sizes[-1],)}
        for i in range(layers):
            expected[f"mean.{2 * i}.weight"] = (sizes[i + 1], sizes[i])
            expected[f"mean.{2 * i}.bias"] = (sizes[i + 1],)
        missing = [k for k in expected if k not in state_dict]
        extra = [k for k in state_dict if k not in expected]
        shapes = [
            f"{k}: {tuple(state_dict[k].shape)} instead of {shape}"
            for k, shape in expected.items()
            if k in state_dict and tuple(state_dict[k].shape) != shape
        ]
        problems = [
            *([f"missing {', '.join(missing)}"] if missing else []),
            *([f"unexpected {', '.join(extra)}"] if extra else []),
            *shapes,
        ]
        if problems:
            raise CheckpointError(
                f"checkpoint {path} weights do not fit the network: {'; '.join(problems)}"
            )

        def array(key: str) -> np.ndarray:
            return state_dict[key].detach().cpu().double().numpy()

        # W h + b as one product [W | b] [h; 1]: each layer's input buffer ends in a 1
        self.weights = [
            np.ascontiguousarray(
                np.hstack([array(f"mean.{2 * i}.weight"), array(f"mean.{2 * i}.bias")[:, None]])
            )
            for i in range(layers)
        ]
        self._inputs = [np.ones(size + 1) for size in sizes[:-1]]

    @property
    def input(self) -> np.ndarray:
        """The buffer the next call reads its observation from (write it, then call)."""
        return self._inputs[0][:-1]

    def __call__(self, z: np.ndarray | None = None) -> np.ndarray:
        """The network's output (a new array) for one normalised observation ``z``, or for
        the one already in :attr:`input`."""
        if z is not None:
            self.input[:] = z
        for w, x, y in zip(self.weights[:-1], self._inputs[:-1], self._inputs[1:], strict=True):
            hidden = y[:-1]
            np.dot(w, x, out=hidden)
            np.tanh(hidden, out=hidden)
        return np.dot(self.weights[-1], self._inputs[-1])


class PolicyController(Controller):
    """One actor of a checkpoint: normalise the observation, take the mean, scale it."""

    def __init__(self, actor: dict[str, Any], path: str, name: str) -> None:
        check_layout(actor, path)
        self._actor = actor
        self._net: Any = None
        self.agents = tuple(actor["agents"])
        self.observation_set = str(actor["observation_set"])
        self.name = name
        self.checkpoint = path  # the file it came from (provenance of exports)
        self.layout = [(str(n), int(s)) for n, s in actor["layout"]]
        self.mean = actor["obs_mean"].double().numpy()
        self.std = np.sqrt(actor["obs_var"].double().numpy() + 1e-8)
        self.clip = float(actor["obs_clip"])
        self.scale = actor["action_scale"].double().numpy()
        sizes = [len(self.mean), *(int(h) for h in actor["hidden"]), len(self.scale)]
        self.mlp = PolicyMLP(actor["state_dict"], sizes, path)
        self._splits = list(command_slices(self.agents).items())

    @property
    def net(self) -> Any:
        """The actor as a torch module (built on first use: ONNX export reads its layers;
        evaluation uses ``mlp``, the same weights in float64)."""
        if self._net is None:
            self._net = build_actor(self._actor, self.checkpoint)
        return self._net

    def action(self, vector: np.ndarray) -> np.ndarray:
        """Deterministic normalised action in [-1, 1] for one flat observation vector."""
        z = self.mlp.input  # normalised in place (np.clip's Python overhead would double this)
        np.subtract(vector, self.mean, out=z)
        np.divide(z, self.std, out=z)
        np.minimum(np.maximum(z, -self.clip, out=z), self.clip, out=z)
        action = self.mlp()
        return np.minimum(np.maximum(action, -1.0, out=action), 1.0, out=action)

    def act(self, obs: Mapping[str, Observation]) -> dict[str, np.ndarray]:
        command = self.action(obs[self.agents[0]].vector()) * self.scale
        return {agent: command[part].copy() for agent, part in self._splits}


@functools.lru_cache(maxsize=32)
def _read(path: str, absolute: str, mtime_ns: int, size: int) -> dict[str, Any]:
    return load_checkpoint(path)


def _load(checkpoint: str | Path) -> dict[str, Any]:
    """:func:`load_checkpoint`, read once per process while the file stays the same (a
    sweep builds the same policy for every episode; nothing here changes what it returns)."""
    path = resolve(checkpoint)
    try:
        stat = path.stat()
    except OSError:
        return load_checkpoint(checkpoint)  # says what is wrong with it
    return _read(str(path), str(path.resolve()), stat.st_mtime_ns, stat.st_size)


def load_controllers(
    checkpoint: str | Path, agents: tuple[str, ...] | None = None, label: str | None = None
) -> list[PolicyController]:
    """Controllers for every actor of ``checkpoint`` (or only the one driving ``agents``)."""
    data = _load(checkpoint)
    path = data["path"]
    label = label or str(data.get("algo", Path(path).stem))
    actors = data["actors"]
    if agents is not None:
        actors = [a for a in actors if tuple(a["agents"]) == tuple(agents)]
        if not actors:
            split = " / ".join("+".join(a["agents"]) for a in data["actors"])
            raise CheckpointError(
                f"checkpoint {path} has no actor driving exactly {'+'.join(agents)}; "
                f"its agent split is {split}"
            )
    out = []
    for actor in actors:
        suffix = "" if len(data["actors"]) == 1 else "-" + "+".join(actor["agents"])
        out.append(PolicyController(actor, path, f"{label}{suffix}"))
    return out


def _expect(controllers: list[PolicyController], split: list[tuple[str, ...]], path) -> None:
    got = [c.agents for c in controllers]
    if got != split:
        raise CheckpointError(
            f"checkpoint {path} splits agents as {_split(got)}; expected {_split(split)}"
        )


def _split(split: list[tuple[str, ...]]) -> str:
    return " / ".join("+".join(agents) for agents in split)


def _checkpoint(algo: str, checkpoint: str | Path | None, run: str | None, family=None):
    """The file a factory loads: ``checkpoint`` as given, else the shipped seed ``run``
    (default :data:`~decentral.learned.policy.checkpoint.DEFAULT_SEED`) of ``algo``."""
    if checkpoint is not None:
        if run is not None:
            raise CheckpointError(f"give a checkpoint or a shipped seed ({algo}@N), not both")
        return checkpoint
    seed = DEFAULT_SEED if run is None else int(run)
    return shipped_path(algo, seed, family)


def _label(algo: str, checkpoint: str | Path | None, run: str | None) -> str:
    return algo if checkpoint is not None else f"{algo}@{run or DEFAULT_SEED}"


def _seeds(algo: str, family: str | None = None):
    return lambda: [str(s) for s in shipped_seeds(algo, family)]


def _whole(algo: str, checkpoint, run, family=None, name=None) -> list[PolicyController]:
    """Every actor of a shipped (or given) checkpoint of ``algo``, checked for its split."""
    path = _checkpoint(algo, checkpoint, run, family)
    controllers = load_controllers(path, label=_label(name or algo, checkpoint, run))
    split = [("base", "arm")] if algo == "sarl" else [("base",), ("arm",)]
    _expect(controllers, split, path)
    return controllers


@drives("base", "arm")
@runs(_seeds("sarl"), kind="shipped seed")
def sarl(checkpoint: str | Path | None = None, run: str | None = None) -> PolicyController:
    """The single-agent policy: one controller for base and arm (global observation)."""
    return _whole("sarl", checkpoint, run)[0]


@drives("base", "arm")
@runs(_seeds("marl-global"), kind="shipped seed")
def marl_global(
    checkpoint: str | Path | None = None, run: str | None = None
) -> list[PolicyController]:
    """MARL with global observations: ``[base, arm]`` controllers."""
    return _whole("marl-global", checkpoint, run)


@drives("base", "arm")
@runs(_seeds("marl-partial"), kind="shipped seed")
def marl_partial(
    checkpoint: str | Path | None = None, run: str | None = None
) -> list[PolicyController]:
    """MARL with local observations: ``[base, arm]`` controllers."""
    return _whole("marl-partial", checkpoint, run)


def _part(algo: str, agent: str, checkpoint, run) -> PolicyController:
    path = _checkpoint(algo, checkpoint, run)
    return load_controllers(path, (agent,), label=_label(algo, checkpoint, run))[0]


@drives("base")
@runs(_seeds("marl-global"), kind="shipped seed")
def marl_global_base(checkpoint: str | Path | None = None, run: str | None = None):
    return _part("marl-global", "base", checkpoint, run)


@drives("arm")
@runs(_seeds("marl-global"), kind="shipped seed")
def marl_global_arm(checkpoint: str | Path | None = None, run: str | None = None):
    return _part("marl-global", "arm", checkpoint, run)


@drives("base")
@runs(_seeds("marl-partial"), kind="shipped seed")
def marl_partial_base(checkpoint: str | Path | None = None, run: str | None = None):
    return _part("marl-partial", "base", checkpoint, run)


@drives("arm")
@runs(_seeds("marl-partial"), kind="shipped seed")
def marl_partial_arm(checkpoint: str | Path | None = None, run: str | None = None):
    return _part("marl-partial", "arm", checkpoint, run)


# --- named recipes: the same methods trained otherwise (not in "*") -----------------------

#: the folder (under ``checkpoints/``) and name suffix of the paper-reward ablation
PAPER_REWARD = "paper-reward"
#: the folder and name suffix of the domain-randomised recipe (``decentral train --randomize all``)
RANDOMIZED = "randomized"
#: the folder and name suffix of the recipe trained under faults the protocol does not report
FAULT_TRAINED = "fault-trained"


def _family(algo: str, family: str, what: str):
    @drives("base", "arm")
    @runs(_seeds(algo, family), kind="shipped seed")
    def factory(run: str | None = None) -> list[PolicyController]:
        return _whole(algo, None, run, family, name=f"{algo}-{family}")

    factory.__doc__ = f"``{algo}`` {what}."
    factory.variant_of = algo  # named, not in "*"
    return factory


_PAPER = "trained with the paper's exact reward (an ablation)"
sarl_paper_reward = _family("sarl", PAPER_REWARD, _PAPER)
marl_global_paper_reward = _family("marl-global", PAPER_REWARD, _PAPER)
marl_partial_paper_reward = _family("marl-partial", PAPER_REWARD, _PAPER)

_RANDOMIZED = "trained with domain randomisation over every range of decentral.robot.ranges"
sarl_randomized = _family("sarl", RANDOMIZED, _RANDOMIZED)
marl_global_randomized = _family("marl-global", RANDOMIZED, _RANDOMIZED)
marl_partial_randomized = _family("marl-partial", RANDOMIZED, _RANDOMIZED)

_FAULTS = "trained under faults apart from the protocol's (learned.algorithms.recipes)"
sarl_fault_trained = _family("sarl", FAULT_TRAINED, _FAULTS)
marl_global_fault_trained = _family("marl-global", FAULT_TRAINED, _FAULTS)
marl_partial_fault_trained = _family("marl-partial", FAULT_TRAINED, _FAULTS)
