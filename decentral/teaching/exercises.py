"""Checks for the tutorials' exercises: right or wrong, and why, never the answer.

Every ``check_*`` function returns a :class:`Verdict`; ``print`` it in the notebook.
A wrong answer gets a hint that names the step to look at, not the value. The answers
are on the solutions page (``docs/tutorials/solutions.md``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from decentral.teaching.robot_exercises import (
    OPTIMUM_CHANGES,
    check_disabled_arm_optimum,
    check_gap_ratio,
    check_ladder_signals,
    check_largest_gap,
    check_optimum_depends,
    check_separated_settings,
)
from decentral.teaching.verdict import Verdict, close, compare_choices, hinted, number

__all__ = [
    "EXERCISE_GAIN",
    "OPTIMUM_CHANGES",
    "Verdict",
    "check_best_controller",
    "check_controller",
    "check_disabled_arm_optimum",
    "check_disk_margin_phase",
    "check_fixed_mode_gain",
    "check_gap_ratio",
    "check_joint_ratio",
    "check_ladder_signals",
    "check_largest_gap",
    "check_local_loss",
    "check_niederlinski",
    "check_optimum_depends",
    "check_pairing",
    "check_prop1_shipped",
    "check_separated_settings",
    "check_theorem1_scope",
    "check_two_agent_effect",
    "check_vacuous_until",
]

#: Steady-state gains of the pairing exercise (decentralized_pi.md, exercise 2).
EXERCISE_GAIN = np.array([[1.0, 2.0], [1.5, 1.0]])


# --- decentralized_pi.md ---------------------------------------------------------------


def _wood_berry_gain() -> np.ndarray:
    from decentral.teaching import mimo_pi as mp

    return mp.dc_gain(mp.WOOD_BERRY)


def check_niederlinski(value: float) -> Verdict:
    """Exercise 1: the Niederlinski index of the off-diagonal Wood--Berry pairing."""
    k = _wood_berry_gain()
    swapped = k[:, ::-1]
    truth = np.linalg.det(swapped) / np.prod(np.diag(swapped))
    diagonal = np.linalg.det(k) / np.prod(np.diag(k))
    return hinted(
        number(value),
        truth,
        {
            "that is the diagonal pairing's index; reorder the inputs first": diagonal,
            "that is 1/NI of the diagonal pairing (lambda_11), not an index": 1 / diagonal,
            "right size, wrong sign: which product goes in the denominator?": -truth,
            "that is lambda_11 of the paired plant; NI = det K / product of the paired gains": 1
            / truth,
        },
        "recompute det K and the product of the two *paired* gains (k12 and k21)",
    )


def check_pairing(choice: str) -> Verdict:
    """Exercise 2: which pairing of :data:`EXERCISE_GAIN` is DIC."""
    k = EXERCISE_GAIN
    lam11 = k[0, 0] * k[1, 1] / np.linalg.det(k)
    truth = "diagonal" if lam11 > 0 else "off-diagonal"
    choice = str(choice).strip().lower()
    if choice not in ("diagonal", "off-diagonal"):
        return Verdict(False, "answer 'diagonal' or 'off-diagonal'")
    if choice == truth:
        return Verdict(True, "the RGA element of that pairing is positive, so it is DIC (2x2)")
    return Verdict(False, "compute lambda_11 = k11 k22 / det K: what does its sign say?")


def check_fixed_mode_gain(gain: np.ndarray) -> Verdict:
    """Exercise 3: a 2x2 output-feedback gain that stabilizes the fixed-mode example."""
    from decentral.teaching.decentralized_theory import FIXED_MODE_EXAMPLE

    gain = np.asarray(gain, dtype=float)
    if gain.shape != (2, 2):
        return Verdict(
            False, f"the gain maps 2 outputs to 2 inputs: shape (2, 2), not {gain.shape}"
        )
    worst = float(np.linalg.eigvals(FIXED_MODE_EXAMPLE.closed_loop(gain)).real.max())
    if worst < 0:
        return Verdict(True, "every closed-loop eigenvalue is in the left half plane")
    if np.allclose(gain, np.diag(np.diag(gain))):
        return Verdict(
            False,
            "a diagonal gain leaves an eigenvalue at +1 whatever its entries: which agent "
            "sees the unstable state, and which one can act on it?",
        )
    return Verdict(False, f"largest real part is still {worst:.3g}: check the signs")


def check_disk_margin_phase(alpha: float, degrees: float) -> Verdict:
    """The phase change (degrees) that a symmetric disk margin ``alpha`` guarantees."""
    truth = float(np.degrees(2 * np.arctan(alpha / 2)))
    return hinted(
        number(degrees),
        truth,
        {
            "that is arctan(alpha): the disk maps delta to (2+delta)/(2-delta)": float(
                np.degrees(np.arctan(alpha))
            ),
            "that is in radians: the check wants degrees": float(2 * np.arctan(alpha / 2)),
        },
        "take f = (2 + j alpha) / (2 - j alpha): what is its phase?",
    )


# --- proposition1.md -------------------------------------------------------------------

_PROP1_CHOICES = {
    "observations": "every shipped sarl and marl-global actor reads the global set",
    "factorization": "both use diagonal Gaussians per action dimension",
    "gamma": "read PPOConfig(algo=...).gamma for both algorithms",
    "parameters": "",
    "ppo": "",
}


def check_prop1_shipped(failed: Iterable[str]) -> Verdict:
    """Which hypotheses of Proposition 1 fail for the shipped ``sarl`` vs ``marl-global``.

    Choices: ``observations``, ``factorization``, ``gamma``, ``parameters`` (tied or
    disjoint), ``ppo`` (vanilla policy gradient).
    """
    chosen = {str(c).strip().lower() for c in failed}
    unknown = chosen - set(_PROP1_CHOICES)
    if unknown:
        return Verdict(
            False, f"unknown choices {sorted(unknown)}; pick from {list(_PROP1_CHOICES)}"
        )
    return compare_choices(
        chosen,
        {"parameters", "ppo"},
        "those are the hypotheses the shipped pair does not meet",
        lambda wrong: f"{wrong} holds for the shipped pair: {_PROP1_CHOICES[wrong]}",
        lambda missing: (
            f"{missing} more hypothesis fails: compare the training "
            "algorithm and the networks' layout with the proposition's statement"
        ),
    )


def check_local_loss(dim: int, correlation: float, value: float) -> Verdict:
    """The loss floor of local observations in ``CoupledTask(dim, correlation)``."""
    truth = 2 * dim * (1 - correlation**2)
    return hinted(
        number(value),
        truth,
        {
            "that is one agent's share; both agents miss what they cannot see": dim
            * (1 - correlation**2),
            "that is the variance the agent *can* explain; the floor is the rest": 2
            * dim
            * correlation**2,
        },
        "the floor is the conditional variance of the unseen state given the seen one, "
        "summed over entries and agents",
    )


def check_joint_ratio(
    agent_ratio: float, n_agents: int, clip: float, joint: float, central_learns: bool
) -> Verdict:
    """PPO: the joint ratio of ``n_agents`` agents with equal ratios, and whether a
    centralized clipped objective still learns from the sample (advantage > 0)."""
    truth = agent_ratio**n_agents
    if not close(number(joint), truth):
        if close(number(joint), agent_ratio * n_agents):
            return Verdict(False, "the joint ratio of a factorized policy is not a sum")
        return Verdict(False, "the joint probability is a product of the agents' ones")
    learns = truth < 1 + clip
    if bool(central_learns) != learns:
        return Verdict(False, "the joint ratio is right; compare it with 1 + clip for A > 0")
    return Verdict(True, "joint ratio and clipping both right")


# --- theorem1.md -----------------------------------------------------------------------


def check_two_agent_effect(gamma: float, value: float) -> Verdict:
    """Two agents, ``r_bar = 1``: the exact worst-case change of ``J`` when agent 2 alone
    is perturbed at ``t = 0``."""
    from decentral.teaching import networked_mdp as nm

    truth = nm.distance_bound([1], 2, gamma)
    return hinted(
        number(value),
        truth,
        {
            "that is c rho^(kappa+1), the proof's last line: the perturbed agent's own "
            "reward changes from t = 0": gamma / (1 - gamma),
            "that is the trivial bound r_bar/(1-gamma): agent 1 is unchanged at t = 0": 1
            / (1 - gamma),
            "that is the bound as printed": gamma / (1 - gamma) ** 2,
        },
        "average the two agents' worst cases: agent 2 from t = 0, agent 1 from t = 1",
    )


def check_vacuous_until(gamma: float, kappa: int) -> Verdict:
    """The largest ``kappa`` for which the printed global bound is at least ``r_bar/(1-gamma)``."""
    from decentral.teaching import networked_mdp as nm

    truth = nm.stated_bound_vacuous_until(gamma)
    if int(kappa) == truth:
        return Verdict(True, "that is the last vacuous kappa")
    if int(kappa) == truth + 1:
        return Verdict(False, "off by one: the bound has gamma^(kappa+1), not gamma^kappa")
    return Verdict(False, "solve gamma^(kappa+1) >= 1 - gamma for the largest integer kappa")


_SCOPE = {
    "a": (True, "a one-time change of a far agent's initial state"),
    "b": (False, "a permanently disabled arm"),
    "c": (True, "a one-time change of a far agent's initial action"),
    "d": (False, "a reward that is not a sum of per-agent rewards"),
}


def check_theorem1_scope(covered: Iterable[str]) -> Verdict:
    """Which of ``_SCOPE``'s situations (a-d) Theorem 1, as stated, covers."""
    chosen = {str(c).strip().lower() for c in covered}
    if not chosen <= set(_SCOPE):
        return Verdict(False, f"pick from {sorted(_SCOPE)}")
    return compare_choices(
        chosen,
        {k for k, (ok, _) in _SCOPE.items() if ok},
        "those are the situations the statement covers",
        lambda extra: (
            f"({extra}) {_SCOPE[extra][1]}: is that what (s,a) vs "
            "(s',a') with the same dynamics and rewards describes?"
        ),
        lambda _missing: (
            "the statement compares two initial (state, action) pairs; look "
            "again at which choices are of that form"
        ),
    )


# --- write_your_controller.md ----------------------------------------------------------


def check_controller(factory: Callable[[], Any], agent: str) -> Verdict:
    """A controller for ``agent`` that acts on its declared observation set only."""
    from decentral.control.observability import SIGNALS, Observation, get_observation_set
    from decentral.errors import ObservationError

    try:
        ctrl = factory()
    except Exception as exc:  # a student's constructor: report, do not crash
        return Verdict(False, f"constructing it failed: {exc!r}")
    if tuple(getattr(ctrl, "agents", ())) != (agent,):
        return Verdict(False, f"declare agents = ({agent!r},)")
    try:
        obs_set = get_observation_set(getattr(ctrl, "observation_set", "?"))
    except Exception as exc:
        return Verdict(False, f"declare a known observation_set: {exc}")
    commands = []
    for seed in (0, 1):
        rng = np.random.default_rng(seed)
        signals = {name: rng.normal(size=size) for name, (size, _) in SIGNALS.items()}
        try:
            out = ctrl.act({agent: Observation(signals, obs_set, agent)})
        except ObservationError as exc:
            return Verdict(False, f"reads outside its declared set: {exc}")
        except Exception as exc:
            return Verdict(False, f"act raised {exc!r}")
        if set(out) != {agent}:
            return Verdict(False, f"act must return {{{agent!r}: command}}, got keys {sorted(out)}")
        command = np.asarray(out[agent], dtype=float)
        if not np.all(np.isfinite(command)):
            return Verdict(False, "the command has non-finite entries")
        commands.append(command)
    if np.allclose(commands[0], commands[1]):
        return Verdict(
            False,
            "the command does not change with the observation: a feedback law reads its signals",
        )
    return Verdict(True, f"drives {agent} from {obs_set.name!r} only")


def check_best_controller(
    summary: Sequence[Mapping[str, Any]], condition: str, answer: str
) -> Verdict:
    """The controller with the smallest mean ``gap_to_optimum`` under ``condition``."""
    rows = [r for r in summary if r["condition"] == condition]
    if not rows:
        return Verdict(False, f"no rows for condition {condition!r} in this summary")
    names = {r["controller"] for r in rows}
    if answer not in names:
        return Verdict(False, f"{answer!r} is not in the summary; pick from {sorted(names)}")
    best = min(rows, key=lambda r: r["gap_to_optimum"])
    if answer == best["controller"]:
        return Verdict(True, "smallest gap to the optimum under that condition")
    return Verdict(False, "compare the gap_to_optimum column, not final_distance")
