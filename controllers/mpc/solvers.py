"""The MPC's solvers: names, checks and the casadi plug-in option presets.

``solver`` (the MPCs' argument) is one of

* ``"rti-hpipm"`` (default) -- real-time iteration: one Gauss-Newton SQP step per control step
  (``iterations=k`` for ``k``), its convex QP solved by HPIPM's Riccati-based interior point
  directly on the QP's stage structure (:mod:`.structured`; mode ``speed_abs``, at most 50
  iterations; casadi's ``hpipm`` plug-in where that cannot be built);
* ``"rti-osqp"`` -- the same QP solved by OSQP on its sparse KKT system (eps 1e-4, no
  polishing, one scaling pass; this OSQP build has no time-limit setting); the faster choice on
  models without acceleration limits;
* ``"rti-<qp>"`` -- the same with another casadi QP plug-in (``qrqp``, ``piqp``, ...): not
  tuned here, for experiments (see ``docs/mpc.md``);
* ``"ipopt"`` -- the exact NLP solved to convergence (tol 1e-8), warm started primal and dual;
* ``"fatrop"`` -- the same NLP with fatrop, which exploits the OCP's stage structure (it stalls
  on the wheel-budget rows of the limits: ``docs/mpc.md``).

Options passed by the user (``solver_options``) replace the preset's top-level keys, e.g.
``{"osqp": {...}}`` replaces the whole OSQP dictionary.

The RTI solvers run compiled (generated C, :mod:`.compiled`) by default where a C compiler is
found (:func:`compiled_default`; the MPCs' ``compiled=`` picks per controller); the NLP
solvers always run interpreted.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import casadi as ca

from decentral.errors import ConfigError

DEFAULT_SOLVER = "rti-hpipm"
RTI_PREFIX = "rti-"
NLP_SOLVERS = ("ipopt", "fatrop")
#: what :func:`check_solver` accepts, as the error message lists it
ACCEPTED = ("rti-hpipm", "rti-osqp", "rti-qrqp", "rti-<casadi QP plug-in>", *NLP_SOLVERS)


def is_rti(name: str) -> bool:
    """Whether ``name`` is a real-time-iteration solver (a QP per Gauss-Newton step)."""
    return name.startswith(RTI_PREFIX)


def qp_plugin(name: str) -> str:
    """The casadi QP plug-in of an RTI solver name (``"rti-osqp"`` -> ``"osqp"``)."""
    return name[len(RTI_PREFIX) :]


def check_solver(name: str) -> str:
    """``name`` if it is a known solver, else :class:`~decentral.errors.ConfigError` listing
    the accepted names (an ``rti-`` name must name a QP plug-in this casadi has)."""
    if isinstance(name, str) and (
        name in NLP_SOLVERS or (is_rti(name) and qp_plugin(name) and ca.has_conic(qp_plugin(name)))
    ):
        return name
    raise ConfigError(f"unknown MPC solver {name!r}; accepted: {', '.join(ACCEPTED)}")


def qp_options(
    plugin: str,
    horizon: int,
    nz: int,
    nu: int,
    n_stage_rows: int,
    overrides: Mapping | None = None,
) -> dict[str, Any]:
    """casadi ``conic`` options of ``plugin`` for an OCP of ``horizon`` stages with stage state
    ``nz``, ``nu`` commands and ``n_stage_rows`` inequality rows per stage (rate limits, wheel
    budget; hpipm needs them)."""
    options: dict[str, Any] = {"error_on_fail": False}
    if plugin == "osqp":
        options["osqp"] = {
            "verbose": False,
            "eps_abs": 1e-4,
            "eps_rel": 1e-4,
            "max_iter": 4000,
            "scaling": 1,
            "polish": False,
        }
    elif plugin == "qrqp":
        options.update(print_iter=False, print_header=False, print_info=False)
    elif plugin == "hpipm":
        options.update(
            N=horizon,
            nx=[nz] * (horizon + 1),
            nu=[nu] * horizon + [0],
            ng=[n_stage_rows] * horizon + [0],
        )
        options["hpipm"] = {"iter_max": 50, "mode": "speed"}
    options.update(overrides or {})
    return options


def nlp_options(
    solver: str,
    time_limit: float | None = None,
    equality: Sequence[bool] = (),
    overrides: Mapping | None = None,
) -> dict[str, Any]:
    """casadi ``nlpsol`` options of ``ipopt`` or ``fatrop``; ``time_limit`` [s] becomes ipopt's
    ``max_wall_time``; ``equality`` (per constraint row) tells fatrop which rows are equalities."""
    options: dict[str, Any] = {"print_time": False, "error_on_fail": False}
    if solver == "ipopt":
        options["ipopt"] = {
            "print_level": 0,
            "tol": 1e-8,
            "max_iter": 200,
            "warm_start_init_point": "yes",
            "warm_start_bound_push": 1e-8,
            "warm_start_mult_bound_push": 1e-8,
            "mu_init": 1e-5,
            "sb": "yes",
        }
        if time_limit:
            options["ipopt"]["max_wall_time"] = float(time_limit)
    else:
        options["structure_detection"] = "auto"
        options["equality"] = list(equality)
        options["expand"] = True
        options["fatrop"] = {"print_level": 0, "tol": 1e-8, "mu_init": 1e-5}
    options.update(overrides or {})
    return options


def compiled_default() -> bool:
    """Whether an MPC built without ``compiled=`` runs its RTI phases as generated C: yes,
    unless ``DECENTRAL_MPC_COMPILED=0`` (a missing compiler falls back with a notice)."""
    return os.environ.get("DECENTRAL_MPC_COMPILED", "1").strip().lower() not in ("0", "false", "no")
