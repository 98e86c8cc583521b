"""Scenario files: targets, conditions, repetitions, jitter and seeds, as TOML.

A scenario is found by name in ``decentral.scenarios`` (``paper``, ``quick``, ...) or
by path. Every field is checked; errors name the file and the field::

    name = "paper"                 # required; everything else has a default
    description = "..."
    controllers = ["*"]            # specs; "*" = every registered controller driving both
    conditions = ["nominal", "disabled_arm", "perturbed_start"]   # "a+b" composes;
                                   # "package.module:NAME" is a Condition of your own
    targets = ["p1", "p2", "p3"]   # the shipped targets by label (default)
    repetitions = 10
    jitter = 0.5                   # side of the uniform box around each target [m]
    seed = 0
    duration = 40.0                # [s]
    control_dt = 0.05              # [s]
    success_tol = 0.03             # [m]

``targets`` is one of

* a list of shipped labels: ``targets = ["p1", "p3"]``;
* a table of your own, label -> ``[x, y, z]`` in the world frame [m]:
  ``targets = {far = [3.0, 0.0, 0.5], low = [1.0, 1.0, 0.2]}``, or the same as a
  ``[targets]`` section with one ``far = [3.0, 0.0, 0.5]`` line per target (a section
  goes after every top-level field);
* a list mixing both: ``targets = ["p1", {far = [3.0, 0.0, 0.5]}]``.

Labels are unique. A target below the floor (z < 0) is accepted with a warning.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from decentral.control.observability import OBSERVATION_SETS, ObservationSet
from decentral.episode.metrics import DEFAULT_SUCCESS_TOL
from decentral.errors import ConfigError, ScenarioError, UnknownNameError
from decentral.faults.conditions import Condition, get_condition
from decentral.faults.timed import check_windows
from decentral.loader import import_from_cwd
from decentral.task.reach import CONTROL_DT as DEFAULT_CONTROL_DT
from decentral.task.reach import DEFAULT_SIMULATOR as DEFAULT_DYNAMICS
from decentral.task.reach import EPISODE_DURATION as DEFAULT_DURATION
from decentral.task.targets import TARGETS, floor_warning

_FIELDS: dict[str, tuple[type | tuple[type, ...], Any]] = {
    "name": (str, None),
    "description": (str, ""),
    "controllers": (list, ["*"]),
    "conditions": (list, ["nominal"]),
    "targets": ((list, dict), ["p1", "p2", "p3"]),
    "repetitions": (int, 1),
    "jitter": ((int, float), 0.0),
    "seed": (int, 0),
    "duration": ((int, float), DEFAULT_DURATION),
    "control_dt": ((int, float), DEFAULT_CONTROL_DT),
    "success_tol": ((int, float), DEFAULT_SUCCESS_TOL),
    "dynamics": (str, DEFAULT_DYNAMICS),
}


#: the fields that identify an episode: its key, and the ``"spec"`` of its result file
_IDENTITY = (
    "controller",
    "condition",
    "condition_fingerprint",
    "target_label",
    "target",
    "repetition",
    "seed",
    "duration",
    "control_dt",
    "success_tol",
)


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of a sweep; ``key`` identifies it for resuming.

    A spec carries what a worker process needs and may not have: the :class:`Condition`
    itself (``condition`` stays its name) and the observation sets registered where the spec
    was made (a spawned worker has only the built-in ones). Both are resolved when the spec
    is made, from the registries of that process, and travel with it when it is pickled.
    ``condition`` may also be given as a :class:`Condition` object.

    The condition's :attr:`~decentral.faults.conditions.Condition.fingerprint`, taken then too, is
    part of the episode's identity: a condition redefined under the same name gives new
    keys, so its episodes run again instead of resuming.
    """

    controller: str
    condition: str
    target_label: str
    target: tuple[float, float, float]
    repetition: int
    seed: int
    duration: float
    control_dt: float
    success_tol: float
    #: the simulator backend (see :mod:`decentral.simulators`): "kinematic" or "wheeled"
    dynamics: str = DEFAULT_DYNAMICS
    #: the condition named ``condition`` (None if no such condition is registered: the
    #: episode then fails with the reason when it runs)
    condition_def: Condition | None = field(default=None, compare=False, repr=False)
    #: observation sets to register while the episode runs (default: every registered one)
    observation_sets: tuple[ObservationSet, ...] | None = field(
        default=None, compare=False, repr=False
    )
    #: the digest of ``condition_def``'s faults (None if it is None); set from it, and
    #: pickled with the spec, so a worker keeps the key its parent gave it
    condition_fingerprint: str | None = field(init=False, default=None, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.condition, Condition):
            object.__setattr__(self, "condition_def", self.condition)
            object.__setattr__(self, "condition", self.condition.name)
        elif self.condition_def is None or self.condition_def.name != self.condition:
            try:
                resolved: Condition | None = get_condition(self.condition)
            except ConfigError:  # unknown, or a module:NAME that does not load
                resolved = None
            object.__setattr__(self, "condition_def", resolved)
        if self.observation_sets is None:
            object.__setattr__(self, "observation_sets", tuple(OBSERVATION_SETS.values()))
        definition = self.condition_def
        object.__setattr__(
            self, "condition_fingerprint", None if definition is None else definition.fingerprint
        )

    def __reduce__(self) -> tuple[Any, ...]:
        # the condition's fault classes may live in a module of the current directory
        # (--condition mymod:NAME), which a spawned worker's sys.path lacks: unpickling
        # imports those modules as the parent did, then sets the fields (the state)
        condition = self.condition_def
        modules = [] if condition is None else [type(f).__module__ for f in condition.faults]
        return _unpickled_spec, (sorted(set(modules)),), dict(self.__dict__)

    def identity(self) -> dict[str, Any]:
        """The identifying fields, in order (the ``"spec"`` of the episode's result file);
        ``dynamics`` only when it is not the default."""
        fields = {name: getattr(self, name) for name in _IDENTITY}
        if self.dynamics != DEFAULT_DYNAMICS:
            fields["dynamics"] = self.dynamics
        return fields

    @property
    def key(self) -> str:
        text = repr(tuple(self.identity().values()))
        slug = f"{self.controller}__{self.condition}__{self.target_label}__r{self.repetition}"
        slug = "".join(c if c.isalnum() or c in "-_." else "-" for c in slug)
        return f"{slug}__{hashlib.sha1(text.encode()).hexdigest()[:10]}"


def _unpickled_spec(modules: list[str]) -> EpisodeSpec:
    """An empty :class:`EpisodeSpec` for pickle to fill in (its fields as pickled, nothing
    resolved again), once the modules its condition's faults come from are imported."""
    for module in modules:
        if module not in sys.modules:
            with contextlib.suppress(ImportError):  # then unpickling says what is missing
                import_from_cwd(module)
    return object.__new__(EpisodeSpec)


@dataclass(frozen=True)
class Scenario:
    """A sweep's recipe: which controllers, under which conditions, reach which targets, how
    often, and with which seed (read from TOML by :func:`load_scenario`).

    Attributes:
        name: the scenario's name.
        description: one line for listings.
        controllers: controller specs; wildcards as :func:`~decentral.api.resolve_controllers`
            reads them (``"*"``: every registered whole-robot controller).
        conditions: condition names.
        targets: target label -> ``(x, y, z)`` [m].
        repetitions: episodes per controller, condition and target.
        jitter: side [m] of the box each repetition's target is moved in (0: none).
        seed: the seed of the targets' jitter and of every episode's seed.
        duration: episode length [s].
        control_dt: control period [s].
        success_tol: distance [m] to the target that counts as success.
        dynamics: the simulator backend.
        source: where it was read from (a file path or ``scenarios/NAME.toml``).
    """

    name: str
    description: str = ""
    controllers: tuple[str, ...] = ("*",)
    conditions: tuple[str, ...] = ("nominal",)
    targets: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    repetitions: int = 1
    jitter: float = 0.0
    seed: int = 0
    duration: float = DEFAULT_DURATION
    control_dt: float = DEFAULT_CONTROL_DT
    success_tol: float = DEFAULT_SUCCESS_TOL
    dynamics: str = DEFAULT_DYNAMICS
    source: str = ""

    def jittered_target(self, label: str, repetition: int) -> tuple[float, float, float]:
        """Target ``label`` moved uniformly in a ``jitter``-sided box; the same for every
        controller and condition (seeded by scenario seed, target label and repetition)."""
        base = np.asarray(self.targets[label])
        if self.jitter == 0:
            return tuple(float(v) for v in base)
        rng = np.random.default_rng([self.seed, _stable(label), repetition])
        moved = base + rng.uniform(-self.jitter / 2, self.jitter / 2, 3)
        return tuple(float(v) for v in moved)

    def episode_seed(self, label: str, repetition: int) -> int:
        """The seed of every episode of target ``label``'s repetition ``repetition``: the same
        for every controller and condition, so they are compared on the same draws.

        Args:
            label: a target label of :attr:`targets`.
            repetition: the repetition, from 0.

        Returns:
            A seed derived from :attr:`seed`, the label and the repetition.
        """
        return int(
            np.random.SeedSequence([self.seed, _stable(label), repetition]).generate_state(1)[0]
        )

    def episodes(self, controllers: list[str] | None = None) -> list[EpisodeSpec]:
        """Every episode of the scenario.

        Args:
            controllers: controller specs to run; None: :attr:`controllers`.

        Returns:
            One spec per controller, condition, target and repetition, in that nesting.
        """
        names = list(controllers or self.controllers)
        return [
            EpisodeSpec(
                controller=c,
                condition=cond,
                target_label=label,
                target=self.jittered_target(label, rep),
                repetition=rep,
                seed=self.episode_seed(label, rep),
                duration=self.duration,
                control_dt=self.control_dt,
                success_tol=self.success_tol,
                dynamics=self.dynamics,
            )
            for c in names
            for cond in self.conditions
            for label in self.targets
            for rep in range(self.repetitions)
        ]


def check_dynamics(name: str, where: str = "dynamics") -> str:
    """``name`` if it is a registered simulator backend, else a one-line ConfigError."""
    from decentral.simulators import available_simulators

    if name not in available_simulators():
        raise ScenarioError(
            f"{where}: unknown dynamics {name!r}; accepted: {', '.join(available_simulators())}"
        )
    return name


def _stable(text: str) -> int:
    return int(hashlib.sha1(text.encode()).hexdigest()[:8], 16)


def available_scenarios() -> list[str]:
    folder = resources.files("decentral.scenarios")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path | Scenario) -> Scenario:
    """A scenario by registered name or by file path (a Scenario passes through).

    Args:
        name_or_path: a shipped scenario's name (``"paper"``, ``"quick"``), a path to a TOML
            file, or a :class:`Scenario`.

    Returns:
        The checked scenario.

    Raises:
        UnknownNameError: neither a shipped name nor a file.
        ScenarioError: a missing file, or a field that is not valid (naming the file and
            the field).
    """
    if isinstance(name_or_path, Scenario):
        return name_or_path
    text = str(name_or_path)
    path = Path(text)
    try:
        is_file = path.suffix == ".toml" or path.exists()
    except OSError:  # e.g. a name too long to be a path
        is_file = False
    if is_file:
        if not path.is_file():
            raise ScenarioError(f"scenario file {text!r} does not exist")
        return parse_scenario(path.read_text(), source=str(path))
    if text in available_scenarios():
        resource = resources.files("decentral.scenarios") / f"{text}.toml"
        return parse_scenario(resource.read_text(), source=f"scenarios/{text}.toml")
    raise UnknownNameError("scenario", text, [*available_scenarios(), "path/to/file.toml"])


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse and check scenario TOML; errors name ``source`` and the field."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from None
    unknown = sorted(set(raw) - set(_FIELDS))
    if unknown:
        raise ScenarioError(
            f"{source}: unknown field {unknown[0]!r}; accepted: {', '.join(_FIELDS)}"
        )
    values: dict[str, Any] = {}
    for key, (kind, default) in _FIELDS.items():
        if key not in raw:
            if default is None:
                raise ScenarioError(f"{source}: missing required field {key!r}")
            values[key] = default
            continue
        value = raw[key]
        if isinstance(value, bool) or not isinstance(value, kind):
            names = (
                kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
            )
            raise ScenarioError(f"{source}: field {key!r} must be {names}, got {value!r}")
        values[key] = value
    values["targets"] = _targets(values["targets"], source)
    _check_ranges(values, source)
    for name in values["conditions"]:
        try:
            check_windows(get_condition(name), float(values["duration"]))
        except ConfigError as exc:  # unknown, or a module:NAME that does not load
            raise ScenarioError(f"{source}: field 'conditions': {exc}") from None
    for name in values["controllers"]:
        if not isinstance(name, str) or not name:
            raise ScenarioError(f"{source}: field 'controllers' must list names, got {name!r}")
    return Scenario(
        name=values["name"],
        description=values["description"],
        controllers=tuple(values["controllers"]),
        conditions=tuple(values["conditions"]),
        targets=values["targets"],
        repetitions=values["repetitions"],
        jitter=float(values["jitter"]),
        seed=values["seed"],
        duration=float(values["duration"]),
        control_dt=float(values["control_dt"]),
        success_tol=float(values["success_tol"]),
        dynamics=check_dynamics(values["dynamics"], f"{source}: field 'dynamics'"),
        source=source,
    )


def _target_items(value: Any, source: str) -> list[tuple[Any, Any]]:
    """``targets`` as ``(label, xyz or None for a shipped label)`` pairs, in order."""
    if isinstance(value, dict):
        return list(value.items())
    items: list[tuple[Any, Any]] = []
    for entry in value:
        if isinstance(entry, dict):  # an inline table in the list: {far = [3.0, 0.0, 0.5]}
            if not entry:
                raise ScenarioError(f"{source}: field 'targets': empty table {{}} in the list")
            items.extend(entry.items())
        elif isinstance(entry, str):
            items.append((entry, None))
        else:
            raise ScenarioError(
                f"{source}: field 'targets': {entry!r} is neither a label nor a table; "
                f"accepted: {', '.join(TARGETS)} or {{label = [x, y, z]}}"
            )
    return items


def _targets(value: Any, source: str) -> dict[str, tuple[float, float, float]]:
    out: dict[str, tuple[float, float, float]] = {}
    for label, xyz in _target_items(value, source):
        if xyz is None:
            if label not in TARGETS:
                raise ScenarioError(
                    f"{source}: field 'targets': unknown target {label!r}; accepted: "
                    f"{', '.join(TARGETS)} or a table label = [x, y, z]"
                )
            xyz = TARGETS[label]
        if str(label) in out:
            raise ScenarioError(f"{source}: field 'targets': label {label!r} given twice")
        if (
            not isinstance(xyz, (list, tuple))
            or len(xyz) != 3
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xyz)
            or not all(math.isfinite(v) for v in xyz)
        ):
            raise ScenarioError(
                f"{source}: field 'targets.{label}' must be 3 finite numbers, got {xyz!r}"
            )
        out[str(label)] = tuple(float(v) for v in xyz)
        floor_warning(out[str(label)], f"{source}: targets.{label}")
    if not out:
        raise ScenarioError(f"{source}: field 'targets' is empty; give at least one target")
    return out


def _check_ranges(values: dict[str, Any], source: str) -> None:
    checks = {
        "repetitions": (values["repetitions"] >= 1, ">= 1"),
        "jitter": (0 <= values["jitter"] <= 10, "between 0 and 10 m"),
        "duration": (0 < values["duration"] <= 3600, "in (0, 3600] s"),
        "control_dt": (0.005 <= values["control_dt"] <= 1.0, "in [0.005, 1] s"),
        "success_tol": (0 < values["success_tol"] <= 1.0, "in (0, 1] m"),
        "seed": (values["seed"] >= 0, ">= 0"),
    }
    for key, (ok, accepted) in checks.items():
        if not ok or (isinstance(values[key], float) and not math.isfinite(values[key])):
            raise ScenarioError(
                f"{source}: field {key!r} = {values[key]!r} out of range; accepted: {accepted}"
            )
    if not values["conditions"]:
        raise ScenarioError(f"{source}: field 'conditions' is empty")
    if not values["controllers"]:
        raise ScenarioError(f"{source}: field 'controllers' is empty")


__all__ = ["ConfigError", "EpisodeSpec", "Scenario", "available_scenarios", "load_scenario"]
