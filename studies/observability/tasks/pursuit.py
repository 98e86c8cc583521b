"""PettingZoo SISL pursuit with an observation window of range k (the observability sweep).

N pursuers (controlled) chase M evaders (moving at random) on an ``x_size`` by ``y_size`` grid
with one rectangular obstacle in the middle (the package's ``rectangle_map``). Two
implementations of the same task:

* the **package** -- PettingZoo's SISL ``pursuit`` ``parallel_env`` itself (``_v6``, or ``_v5``
  before PettingZoo 1.28: :mod:`~decentral.studies.observability.tasks.upstream`)
  (:func:`make_package_env`, :func:`evaluate_package`);
* the **twin** -- :class:`~decentral.studies.observability.tasks.pursuit_twin.VecPursuit`,
  E environments stepped at once in numpy: the package's
  own ``Pursuit`` class (``pursuit_base``) draws every reset, and the package's generator of
  each environment draws the evaders' random moves, in the package's order; the moves,
  catches, rewards and observations are written out again, vectorized over environments and
  agents. ``tests/studies/test_pursuit.py`` checks it against ``parallel_env`` step for
  step.

Why a twin: ``parallel_env`` steps about 70-90 times a second on one core whatever the
wrapper (the bare ``Pursuit`` class is barely faster): the package recomputes every pursuer's
tag reward after *each* pursuer's move (N times per cycle, two ``np.clip`` per pursuer) and
finds catches with per-evader Python loops; the AEC-to-parallel wrapper adds one wasted
observation per pursuer per cycle.

Coordinates are the package's: a cell is ``(x, y)`` with ``0 <= x < x_size``,
``0 <= y < y_size``; the map, the pursuers' and the evaders' arrays are indexed ``[x, y]``.

Observation of a pursuer at ``(x_p, y_p)`` (``obs_size = 3 k^2``; :func:`observation_layout`)
-- the package's ``(k, k, 3)`` float32 array flattened in C order::

    obs[(i * k + j) * 3 + c]  =  window[i, j, c],   i = y - y_p + o,  j = x - x_p + o,
    o = (k - 1) // 2   (rows i are y, columns j are x -- the package swaps axes 0 and 2)

    channel c = 0  "wall":      1 where the cell is outside the grid or an obstacle, else 0
    channel c = 1  "pursuers":  the number of pursuers on the cell (the observer included)
    channel c = 2  "evaders":   the number of evaders still in the game on the cell

The pursuer sits at row and column ``o``: the centre for odd k. For **even k** the package
reads only the ``2o + 1 = k - 1`` cells around the pursuer (``o = 4`` for k = 10, ``o = 6`` for
k = 14); its last row ``i = k - 1`` and last column ``j = k - 1`` are always
``(wall, pursuers, evaders) = (1, 0, 0)``, whatever is on the grid there. So k = 10 sees
what k = 9 sees, k = 14 what k = 13 sees, plus a constant border. Any k >= 1 works, also
past the grid's size (the cells outside are walls).

Global state for the centralized critic (``state_size = 3 * x_size * y_size``;
:func:`state_layout`) -- the package's ``state()``, ``(y_size, x_size, 3)`` float32
flattened in C order::

    state[(y * x_size + x) * 3 + c]   with the three channels above over the whole grid
                                      (no outside cells: the wall channel is the obstacle)

Actions (Discrete(5), the package's): 0 x-1, 1 x+1, 2 y+1, 3 y-1, 4 stay; a move off the
grid or into the obstacle stays. Evaders move the same way with a uniform random action each
(``freeze_evaders``: they stay).

One cycle (all N pursuers act, then the evaders), as the package computes it:

1. pursuers ``0, 1, ..., N-1`` move one after the other; after pursuer i has moved, every
   pursuer j is paid ``tag_reward * (evaders on its 4 neighbour cells, clipped to the grid --
   at the border the clipped neighbour is its own cell) / N``;
2. an evader is caught when every one of its 4 neighbour cells that ``need_to_surround``
   counts as open holds a pursuer (``surround``), or when ``n_catch`` pursuers share its
   cell (not ``surround``); the caught evaders leave the game and each pursuer on a cell
   that caught one (a neighbour cell, or the evader's own) gets ``catch_reward``;
3. the remaining evaders move (one ``integers(5)`` from the environment's generator each);
4. every pursuer gets ``urgency_reward``; with ``shared_reward`` every pursuer's reward for
   the cycle is the mean over pursuers, else its own.

The episode ends after ``max_cycles`` cycles (truncated) or when every evader is caught
(terminated; on the last cycle the package calls it truncated even then).

Returns: an episode's return is ``sum_t mean_i r_i(t)``.

Seeds: episode ``j`` of environment ``e`` of ``VecPursuit(config, E, seed)`` is the package
environment reset with ``seed=episode_seed(seed, e, j)``; episode ``j`` of
``evaluate_package(..., seed)`` with ``episode_seed(seed, 0, j, evaluation=True)`` (a
separate stream, so evaluation never replays a training episode).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from decentral.errors import ConfigError
from decentral.studies.observability.tasks import is_whole, package_returns
from decentral.studies.observability.tasks.upstream import PURSUIT_MODULES, make_parallel_env

__all__ = [
    "CHANNELS",
    "NUM_ACTIONS",
    "GridTables",
    "PursuitConfig",
    "episode_seed",
    "evaluate_package",
    "grid_tables",
    "make_package_env",
    "observation_layout",
    "observe_positions",
    "package_kwargs",
    "state_layout",
]

#: pursuit's discrete moves: x-1, x+1, y+1, y-1, stay
NUM_ACTIONS = 5
#: the three channels of every observation and state cell, in order
CHANNELS = ("wall", "pursuers", "evaders")
# the package's DiscreteAgent.motion_range and Pursuit.surround_mask (checked in the tests)
_MOVES = np.array([[-1, 0], [1, 0], [0, 1], [0, -1], [0, 0]], dtype=np.int64)
_SURROUND = np.array([[-1, 0], [1, 0], [0, 1], [0, -1]], dtype=np.int64)


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


@dataclass(frozen=True)
class PursuitConfig:
    """One pursuit setting: the package's ``pursuit`` arguments (its defaults, except
    ``obs_range``, the swept k). Rendering and custom controllers are left out."""

    #: k, the side of each pursuer's square observation window (any k >= 1; even k: see the
    #: module docstring -- the last row and column are a constant wall)
    obs_range: int = 7
    #: cycles per episode, then truncation
    max_cycles: int = 500
    #: N, the number of (controlled) pursuers
    n_pursuers: int = 8
    #: M, the number of (randomly moving) evaders
    n_evaders: int = 30
    #: grid width (x runs over 0..x_size-1)
    x_size: int = 16
    #: grid height (y runs over 0..y_size-1)
    y_size: int = 16
    #: pursuers needed on an evader's cell to catch it (only when ``surround`` is False)
    n_catch: int = 2
    #: True: catch by occupying all open neighbour cells; False: by ``n_catch`` on the cell
    surround: bool = True
    #: evaders stay put instead of moving at random
    freeze_evaders: bool = False
    #: paid per evader on a neighbour cell, per pursuer move, divided by N
    tag_reward: float = 0.01
    #: paid to each pursuer that took part in a catch
    catch_reward: float = 5.0
    #: paid to every pursuer every cycle
    urgency_reward: float = -0.1
    #: every pursuer gets the mean reward over pursuers (else its own)
    shared_reward: bool = True
    #: side of the spawn box, as a fraction of the grid (1.0: anywhere), in (0, 1]
    constraint_window: float = 1.0

    def __post_init__(self) -> None:
        for name in (
            "obs_range",
            "max_cycles",
            "n_pursuers",
            "n_evaders",
            "x_size",
            "y_size",
            "n_catch",
        ):
            value = getattr(self, name)
            if not is_whole(value) or value < 1:
                raise ConfigError(
                    f"{name}={value!r} is not a positive whole number (pursuit cannot take it); "
                    "accepted: 1, 2, ..."
                )
        for name in ("surround", "freeze_evaders", "shared_reward"):
            value = getattr(self, name)
            if not isinstance(value, (bool, np.bool_)):
                raise ConfigError(f"{name}={value!r} is not a bool; accepted: True, False")
        for name in ("tag_reward", "catch_reward", "urgency_reward"):
            value = getattr(self, name)
            if not _is_real(value) or not math.isfinite(value):
                raise ConfigError(
                    f"{name}={value!r} is not a finite number; accepted: any finite float"
                )
        cw = self.constraint_window
        if not _is_real(cw) or not 0.0 < cw <= 1.0:
            raise ConfigError(
                f"constraint_window={cw!r} is not in (0, 1]; accepted: 0 < constraint_window <= 1"
            )
        free = _smallest_spawn_box(self)
        if free == 0:
            raise ConfigError(
                f"constraint_window={cw} can give an empty or obstacle-only spawn box on a "
                f"{self.x_size}x{self.y_size} grid; accepted: a larger constraint_window"
            )
        for name in ("n_pursuers", "n_evaders"):
            n = getattr(self, name)
            if 5 * n - 4 > free:
                raise ConfigError(
                    f"{name}={n} may not fit: the package spawns them on non-adjacent free cells "
                    f"and loops forever when none is left; accepted: 5 * {name} - 4 <= {free}, the "
                    "free cells of the smallest spawn box (a larger grid or fewer agents)"
                )

    @property
    def obs_size(self) -> int:
        """``3 k^2``."""
        return 3 * self.obs_range**2

    @property
    def state_size(self) -> int:
        """``3 * x_size * y_size``."""
        return 3 * self.x_size * self.y_size

    @property
    def obs_offset(self) -> int:
        """``o = (k - 1) // 2``: the pursuer's row and column in its window."""
        return (self.obs_range - 1) // 2


def _smallest_spawn_box(config: PursuitConfig) -> int:
    """The fewest obstacle-free cells any spawn box of the package's ``reset`` can hold
    (the box starts at a uniform fraction in [0, 1 - constraint_window] of each side)."""
    from pettingzoo.sisl.pursuit.utils.two_d_maps import rectangle_map

    free = rectangle_map(config.x_size, config.y_size) != -1
    cw = float(config.constraint_window)

    def boxes(size: int) -> set[tuple[int, int]]:
        top = 1.0 - cw
        cuts = (
            {0.0, top}
            | {m / size for m in range(size + 1)}
            | {m / size - cw for m in range(size + 1)}
        )
        cuts = sorted(c for c in cuts if 0.0 <= c <= top)
        starts = cuts + [(a + b) / 2 for a, b in itertools.pairwise(cuts)]
        return {(int(size * s), int(size * (s + cw))) for s in starts}

    return min(
        int(free[x0:x1, y0:y1].sum()) if x1 > x0 and y1 > y0 else 0
        for x0, x1 in boxes(config.x_size)
        for y0, y1 in boxes(config.y_size)
    )


def observation_layout(config: PursuitConfig) -> list[tuple[str, int]]:
    """Every entry of one pursuer's flat observation in order, as ``(name, 1)``: the name is
    ``"dy=+a,dx=+b:channel"`` for the cell at offset ``(x - x_p, y - y_p) = (b, a)``
    (row-major over dy, then dx, then the channel); on even k the always-wall last row and
    column are named ``"pad:channel"``."""
    k, o = config.obs_range, config.obs_offset
    names = []
    for i in range(k):
        for j in range(k):
            cell = "pad" if max(i, j) > 2 * o else f"dy={i - o:+d},dx={j - o:+d}"
            names.extend((f"{cell}:{c}", 1) for c in CHANNELS)
    return names


def state_layout(config: PursuitConfig) -> list[tuple[str, int]]:
    """Every entry of the flat global state in order, as ``(name, 1)`` with the name
    ``"y=a,x=b:channel"`` (row-major over y, then x, then the channel)."""
    return [
        (f"y={y},x={x}:{c}", 1)
        for y in range(config.y_size)
        for x in range(config.x_size)
        for c in CHANNELS
    ]


def episode_seed(seed: int, env_index: int, episode: int, evaluation: bool = False) -> int:
    """The package seed (0 <= s < 2**32) of episode ``episode`` of environment ``env_index``
    (``numpy.random.SeedSequence(seed, spawn_key=(evaluation, env_index, episode))``)."""
    for name, value in (("seed", seed), ("env_index", env_index), ("episode", episode)):
        if not is_whole(value) or value < 0:
            raise ConfigError(f"{name}={value!r} is not a whole number >= 0; accepted: 0, 1, ...")
    sequence = np.random.SeedSequence(
        int(seed), spawn_key=(int(evaluation), int(env_index), int(episode))
    )
    return int(sequence.generate_state(1, dtype=np.uint32)[0])


# -- the package ---------------------------------------------------------------------------


def package_kwargs(config: PursuitConfig) -> dict[str, Any]:
    """``config`` as keyword arguments of ``pursuit_v6`` / ``_v5`` (and of
    ``pursuit_base.Pursuit``)."""
    return asdict(config)


def make_package_env(config: PursuitConfig, render_mode: str | None = None) -> Any:
    """The real PettingZoo SISL ``pursuit`` ``parallel_env`` for ``config``."""
    return make_parallel_env(PURSUIT_MODULES, **package_kwargs(config), render_mode=render_mode)


def evaluate_package(
    policy: Callable[[np.ndarray], np.ndarray], config: PursuitConfig, episodes: int, seed: int
) -> list[float]:
    """Run ``policy`` on the real ``parallel_env`` for ``episodes`` episodes; return each
    episode's ``sum_t mean_i r_i(t)`` with the package's own rewards.

    ``policy(obs)`` gets the ``(N, 3 k^2)`` float32 observations (pursuers in order, layout of
    :func:`observation_layout`) and returns ``(N,)`` integer actions in 0..4. Episode ``j`` is
    reset with ``episode_seed(seed, 0, j, evaluation=True)``: reproducible for a
    deterministic policy.
    """
    if not is_whole(episodes) or episodes < 0:
        raise ConfigError(f"episodes={episodes!r} is not a whole number >= 0; accepted: 0, 1, ...")
    env = make_package_env(config)
    names = list(env.possible_agents)

    def observe(obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.stack([np.asarray(obs[n], dtype=np.float32).reshape(-1) for n in names])

    return package_returns(
        env, observe, policy, episodes,
        lambda j: episode_seed(seed, 0, j, evaluation=True), NUM_ACTIONS,
    )  # fmt: skip


# -- the twin ------------------------------------------------------------------------------


class GridTables:
    """Per-cell lookup tables of one grid (cells numbered ``x * y_size + y``)."""

    def __init__(self, config: PursuitConfig, map_matrix: np.ndarray, need: np.ndarray) -> None:
        xs, ys = map_matrix.shape
        o, k = config.obs_offset, config.obs_range
        self.shape = (xs, ys)
        self.cells = xs * ys
        self.padded = (xs + 2 * o, ys + 2 * o)
        self.w = 2 * o + 1
        self.k = k
        x, y = np.divmod(np.arange(self.cells), ys)
        free = (map_matrix != -1).ravel()

        def cell(cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
            return np.clip(cx, 0, xs - 1) * ys + np.clip(cy, 0, ys - 1)

        def inside(cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
            return (cx >= 0) & (cx < xs) & (cy >= 0) & (cy < ys)

        # DiscreteAgent.step: a move off the grid or into the obstacle stays
        tx, ty = x[:, None] + _MOVES[:, 0], y[:, None] + _MOVES[:, 1]
        ok = inside(tx, ty) & free[cell(tx, ty)]
        self.move = np.where(ok, cell(tx, ty), np.arange(self.cells)[:, None])
        # the 4 neighbours: clipped to the grid (Pursuit.reward), and whether on the grid
        nx, ny = x[:, None] + _SURROUND[:, 0], y[:, None] + _SURROUND[:, 1]
        self.neighbour = cell(nx, ny)
        self.neighbour_inside = inside(nx, ny)
        self.need = need.ravel()
        # the observation window of a pursuer on each cell, as cells of the padded grid
        pys = self.padded[1]
        i, j = np.arange(self.w)[:, None], np.arange(self.w)[None, :]
        self.window = (x[:, None, None] + j) * pys + (y[:, None, None] + i)  # (cells, i, j)
        self.pad_cell = (x + o) * pys + (y + o)
        self.wall_padded = np.pad(
            np.abs(map_matrix).astype(np.float32), o, constant_values=1.0
        ).ravel()
        self.wall_state = np.abs(map_matrix).astype(np.float32).T.ravel()  # (y, x) order

    def counts(self, cells: np.ndarray, weight: np.ndarray | None, padded: bool) -> np.ndarray:
        """How many of the ``(E, n)`` cells (weighted) fall on each cell, ``(E, cells)``."""
        e = cells.shape[0]
        size = self.padded[0] * self.padded[1] if padded else self.cells
        flat = np.arange(e)[:, None] * size + (self.pad_cell[cells] if padded else cells)
        w = None if weight is None else weight.ravel()
        return np.bincount(flat.ravel(), w, minlength=e * size).reshape(e, size)

    def observe(self, pursuers: np.ndarray, evaders: np.ndarray, alive: np.ndarray) -> np.ndarray:
        """Every pursuer's flat observation, ``(E, N, 3 k^2)`` float32."""
        e, n = pursuers.shape
        grid = np.empty((e, self.wall_padded.size, 3), dtype=np.float32)
        grid[..., 0] = self.wall_padded
        grid[..., 1] = self.counts(pursuers, None, True)
        grid[..., 2] = self.counts(evaders, alive.astype(np.float32), True)
        window = grid[np.arange(e)[:, None, None, None], self.window[pursuers]]  # (E, N, i, j, 3)
        if self.w < self.k:  # even k: the package leaves the last row and column at (1, 0, 0)
            full = np.zeros((e, n, self.k, self.k, 3), dtype=np.float32)
            full[..., 0] = 1.0
            full[:, :, : self.w, : self.w] = window
            window = full
        return window.reshape(e, n, -1)

    def state(self, pursuers: np.ndarray, evaders: np.ndarray, alive: np.ndarray) -> np.ndarray:
        """The global state, ``(E, 3 X Y)`` float32 in ``(y, x, channel)`` order."""
        e = pursuers.shape[0]
        xs, ys = self.shape
        state = np.empty((e, self.cells, 3), dtype=np.float32)
        state[..., 0] = self.wall_state
        for c, (cells, weight) in ((1, (pursuers, None)), (2, (evaders, alive.astype(np.float32)))):
            state[..., c] = (
                self.counts(cells, weight, False)
                .reshape(e, xs, ys)
                .transpose(0, 2, 1)
                .reshape(e, -1)
            )
        return state.reshape(e, -1)


def grid_tables(config: PursuitConfig, map_matrix: np.ndarray) -> GridTables:
    from pettingzoo.sisl.pursuit.pursuit_base import Pursuit

    if map_matrix.shape != (config.x_size, config.y_size):
        raise ConfigError(
            f"a map of shape {map_matrix.shape}; accepted: ({config.x_size}, {config.y_size}), "
            "the config's grid"
        )
    package = Pursuit(**package_kwargs(config))
    package.map_matrix = map_matrix
    package.model_state[0] = map_matrix
    xs, ys = map_matrix.shape
    # need_to_surround is the package's own (quirks and all), read off for every cell
    need = np.array([[package.need_to_surround(x, y) for y in range(ys)] for x in range(xs)])
    return GridTables(config, map_matrix, need)


def observe_positions(
    config: PursuitConfig,
    map_matrix: np.ndarray,
    pursuers: np.ndarray,
    evaders: np.ndarray,
    alive: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Every pursuer's observation ``(E, N, 3 k^2)`` and the global state ``(E, 3 X Y)``,
    float32, from positions ``pursuers (E, N, 2)``, ``evaders (E, M, 2)`` (integer ``(x, y)``),
    ``alive (E, M)`` bool and the package's ``map_matrix (X, Y)`` (-1: obstacle)."""
    tables = grid_tables(config, np.asarray(map_matrix))
    ys = config.y_size
    p = np.asarray(pursuers)[..., 0] * ys + np.asarray(pursuers)[..., 1]
    v = np.asarray(evaders)[..., 0] * ys + np.asarray(evaders)[..., 1]
    a = np.asarray(alive, dtype=bool)
    return tables.observe(p, v, a), tables.state(p, v, a)
