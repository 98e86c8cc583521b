"""SISL pursuit for the observability sweep: layouts, the twin against the package, errors."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
import torch

from decentral.errors import ConfigError
from decentral.studies.observability.tasks import MultiAgentTask
from decentral.studies.observability.tasks import pursuit as P
from decentral.studies.observability.tasks.pursuit_twin import VecPursuit

pytest.importorskip("pettingzoo.sisl")
torch.set_num_threads(1)
# pettingzoo 1.27 warns on its own `pettingzoo.sisl.pursuit_v5` import path (1.28 no longer does)
pytestmark = pytest.mark.filterwarnings(
    "ignore:The old environment creation API:DeprecationWarning"
)


def _package_world(config: P.PursuitConfig, pursuers, evaders):
    """A package env whose pursuers and evaders are placed by hand at ``(x, y)`` cells."""
    env = P.make_package_env(config)
    env.reset(seed=0)
    raw = env.unwrapped
    base = raw.env
    for i, (x, y) in enumerate(pursuers):
        base.pursuer_layer.set_position(i, x, y)
    for i, (x, y) in enumerate(evaders):
        base.evader_layer.set_position(i, x, y)
    base.model_state[1] = base.pursuer_layer.get_state_matrix()
    base.model_state[2] = base.evader_layer.get_state_matrix()
    return env, raw, base


def _names(config: P.PursuitConfig) -> list[str]:
    return [name for name, _ in P.observation_layout(config)]


def test_constants_are_the_packages():
    from pettingzoo.sisl.pursuit.pursuit_base import Pursuit
    from pettingzoo.sisl.pursuit.utils.discrete_agent import DiscreteAgent

    base = Pursuit()
    agent = DiscreteAgent(4, 4, np.zeros((4, 4)), np.random.default_rng(0))
    assert np.array_equal(P._MOVES, agent.motion_range)
    assert np.array_equal(P._SURROUND, base.surround_mask)
    assert base.action_space[0].n == P.NUM_ACTIONS
    # the config's defaults are the package's (obs_range 7 is also the package's default)
    defaults = {n: p.default for n, p in inspect.signature(Pursuit.__init__).parameters.items()}
    for name, value in P.package_kwargs(P.PursuitConfig()).items():
        assert defaults[name] == value, name


def test_layouts_have_the_sizes_and_unique_names():
    for k in (7, 10, 14):
        config = P.PursuitConfig(obs_range=k)
        names = _names(config)
        assert len(names) == config.obs_size == 3 * k * k
        border = 2 * k - 1 if k % 2 == 0 else 0  # even k: the cells of the last row and column
        assert len(set(names)) == 3 * (k * k - border) + (3 if border else 0)
        assert names[(config.obs_offset * k + config.obs_offset) * 3 + 1] == "dy=+0,dx=+0:pursuers"
    state = P.state_layout(P.PursuitConfig())
    assert len(state) == P.PursuitConfig().state_size == 768
    assert state[(3 * 16 + 5) * 3 + 2] == ("y=3,x=5:evaders", 1)


def test_odd_window_on_a_hand_built_state():
    config = P.PursuitConfig(obs_range=7, n_pursuers=2, n_evaders=3)
    pursuers, evaders = [(3, 5), (4, 6)], [(2, 5), (2, 5), (0, 0)]
    env, raw, base = _package_world(config, pursuers, evaders)
    obs = raw.observe("pursuer_0").reshape(-1)
    expected = np.zeros((7, 7, 3), dtype=np.float32)  # [i = dy + 3, j = dx + 3, channel]
    expected[2:7, 5:7, 0] = 1.0  # the obstacle: x 5..11, y 4..12 (window rows y 2..8, cols x 0..6)
    expected[3, 3, 1] = 1.0  # the observer itself
    expected[4, 4, 1] = 1.0  # pursuer 1 at dx = +1, dy = +1
    expected[3, 2, 2] = 2.0  # two evaders at dx = -1, dy = 0; the one at (0, 0) is out of sight
    assert np.array_equal(obs, expected.reshape(-1))
    names = _names(config)
    assert obs[names.index("dy=+0,dx=-1:evaders")] == 2.0
    assert obs[names.index("dy=+1,dx=+1:pursuers")] == 1.0
    assert obs[names.index("dy=-1,dx=+2:wall")] == 1.0
    # the twin's observation and state of the same positions
    twin_obs, twin_state = P.observe_positions(
        config, base.map_matrix, np.array([pursuers]), np.array([evaders]), np.ones((1, 3), bool)
    )
    package_obs = np.stack([raw.observe(a).reshape(-1) for a in raw.possible_agents])
    assert np.array_equal(twin_obs[0], package_obs)
    assert np.array_equal(twin_state[0], env.state().reshape(-1))
    state_names = [n for n, _ in P.state_layout(config)]
    assert twin_state[0][state_names.index("y=5,x=2:evaders")] == 2.0
    assert twin_state[0][state_names.index("y=4,x=5:wall")] == 1.0
    assert twin_state[0][state_names.index("y=3,x=5:wall")] == 0.0
    env.close()


def test_even_window_reads_k_minus_1_cells_and_a_constant_border():
    config = P.PursuitConfig(obs_range=10, n_pursuers=2, n_evaders=3)
    assert config.obs_offset == 4
    pursuers, evaders = [(0, 0), (4, 4)], [(3, 2), (4, 5), (5, 0)]
    env, raw, base = _package_world(config, pursuers, evaders)
    obs = raw.observe("pursuer_0").reshape(-1)
    expected = np.zeros((10, 10, 3), dtype=np.float32)
    expected[:4, :, 0] = expected[:, :4, 0] = 1.0  # y < 0 or x < 0: outside the grid
    expected[9, :, 0] = expected[:, 9, 0] = 1.0  # the always-wall last row and column
    expected[4, 4, 1] = 1.0  # the observer at row and column o = 4
    expected[8, 8, 1] = 1.0  # pursuer 1 at dx = dy = +4
    expected[6, 7, 2] = 1.0  # the evader at (3, 2); (4, 5) and (5, 0) fall on the border: unseen
    assert np.array_equal(obs, expected.reshape(-1))
    names = _names(config)
    assert names[(9 * 10 + 0) * 3] == "pad:wall" and names[(0 * 10 + 9) * 3 + 2] == "pad:evaders"
    assert obs[names.index("dy=+2,dx=+3:evaders")] == 1.0
    twin_obs, twin_state = P.observe_positions(
        config, base.map_matrix, np.array([pursuers]), np.array([evaders]), np.ones((1, 3), bool)
    )
    package_obs = np.stack([raw.observe(a).reshape(-1) for a in raw.possible_agents])
    assert np.array_equal(twin_obs[0], package_obs)
    assert np.array_equal(twin_state[0], env.state().reshape(-1))
    assert twin_state[0].reshape(16, 16, 3)[:, :, 2].sum() == 3.0  # the state sees all three
    env.close()


TWIN_CASES = {
    # surround catches on a small grid (random pursuers catch there)
    "surround": (
        P.PursuitConfig(obs_range=7, x_size=5, y_size=5, n_pursuers=5, n_evaders=2, max_cycles=30),
        70,
    ),
    # n_catch on the cell, own rewards, even k: catches end episodes early
    "on-cell": (
        P.PursuitConfig(
            obs_range=10, x_size=8, y_size=8, n_pursuers=3, n_evaders=4, max_cycles=40,
            surround=False, n_catch=1, shared_reward=False,
        ),
        70,
    ),
    # the paper's grid and agents with the largest k, short episodes
    "paper-k14": (P.PursuitConfig(obs_range=14, max_cycles=12), 26),
    "paper-k7": (P.PursuitConfig(obs_range=7, max_cycles=12), 26),
    # frozen evaders, a spawn box, two on a cell to catch
    "frozen": (
        P.PursuitConfig(
            obs_range=7, x_size=8, y_size=8, n_pursuers=4, n_evaders=3, max_cycles=30,
            surround=False, n_catch=2, freeze_evaders=True, constraint_window=0.8,
        ),
        40,
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(TWIN_CASES))
def test_twin_equals_parallel_env_step_for_step(case):
    config, steps = TWIN_CASES[case]
    num_envs = 3
    twin = VecPursuit(config, num_envs, seed=11)
    obs, state = twin.reset()
    envs = [P.make_package_env(config) for _ in range(num_envs)]
    names = list(envs[0].possible_agents)

    def package_obs(o):
        return np.stack([o[n].reshape(-1) for n in names])

    returns = np.zeros(num_envs)
    for e, env in enumerate(envs):
        o, _ = env.reset(seed=int(twin.episode_seeds[e]))
        assert np.array_equal(obs[e].numpy(), package_obs(o))
        assert np.array_equal(state[e].numpy(), env.state().reshape(-1))
    rng = np.random.default_rng(5)
    catches = terminations = 0
    no_catch = (
        config.urgency_reward + 4 * config.n_evaders * config.tag_reward
    )  # tags alone: at most
    for _ in range(steps):
        actions = rng.integers(P.NUM_ACTIONS, size=(num_envs, config.n_pursuers))
        out = twin.step(torch.from_numpy(actions))
        ended = []
        for e, env in enumerate(envs):
            o, r, term, trunc, _ = env.step(
                {n: int(a) for n, a in zip(names, actions[e], strict=True)}
            )
            reward = np.array([r[n] for n in names])
            np.testing.assert_allclose(out.reward[e].numpy(), reward, rtol=0, atol=1e-6)
            returns[e] += reward.mean()
            catches += int(reward.max() > no_catch + 1e-9)
            done = bool(term[names[0]] or trunc[names[0]])
            assert bool(out.done[e]) == done
            assert bool(out.truncated[e]) == bool(trunc[names[0]])
            assert np.array_equal(out.final_state[e].numpy(), env.state().reshape(-1))
            if done:
                terminations += bool(term[names[0]])
                ended.append(returns[e])
                returns[e] = 0.0
                o, _ = env.reset(seed=int(twin.episode_seeds[e]))
            assert np.array_equal(out.obs[e].numpy(), package_obs(o))
            assert np.array_equal(out.state[e].numpy(), env.state().reshape(-1))
        np.testing.assert_allclose(out.episode_returns, ended, rtol=0, atol=1e-9)
    assert twin.episodes.min() >= 2  # every environment went through an auto-reset
    if case in ("surround", "on-cell"):
        assert catches > 0
    if case == "on-cell":
        assert terminations > 0
    for env in envs:
        env.close()


def test_vecpursuit_is_a_seeded_multiagent_task():
    config = P.PursuitConfig(
        obs_range=10, x_size=8, y_size=8, n_pursuers=3, n_evaders=4, max_cycles=5
    )
    task: MultiAgentTask = VecPursuit(config, 4, seed=3)
    assert (task.num_envs, task.num_agents, task.num_actions) == (4, 3, 5)
    assert (task.obs_size, task.state_size) == (300, 192)
    with pytest.raises(ConfigError, match="before reset"):
        task.step(torch.zeros(4, 3, dtype=torch.long))
    obs, state = task.reset()
    assert obs.shape == (4, 3, 300) and obs.dtype == torch.float32
    assert state.shape == (4, 192) and state.dtype == torch.float32
    assert len(set(task.episode_seeds.tolist())) == 4
    other = VecPursuit(config, 4, seed=3)
    other.reset()
    rng = np.random.default_rng(0)
    for t in range(5):  # noqa: B007 (t is checked after the loop)
        actions = torch.from_numpy(rng.integers(5, size=(4, 3)))
        a, b = task.step(actions), other.step(actions)
        for field in ("obs", "state", "reward", "done", "truncated", "final_state"):
            assert torch.equal(getattr(a, field), getattr(b, field)), field
        assert a.reward.shape == (4, 3) and a.done.dtype == torch.bool
    assert bool(a.done.all()) and bool(a.truncated.all()) and len(a.episode_returns) == 4
    assert t == config.max_cycles - 1
    assert not torch.equal(a.final_state, a.state)
    with pytest.raises(ConfigError, match=r"outside 0\.\.4"):
        task.step(torch.full((4, 3), 5))
    with pytest.raises(ConfigError, match="shape"):
        task.step(torch.zeros(4, 2, dtype=torch.long))
    assert P.episode_seed(3, 0, 0) != P.episode_seed(3, 0, 0, evaluation=True)


def test_evaluate_package_is_reproducible():
    config = P.PursuitConfig(
        obs_range=7, x_size=8, y_size=8, n_pursuers=3, n_evaders=4, max_cycles=15
    )

    def policy(obs: np.ndarray) -> np.ndarray:
        assert obs.shape == (3, config.obs_size) and obs.dtype == np.float32
        return (obs.sum(axis=1).astype(np.int64) * 7 + np.arange(3)) % 5

    first = P.evaluate_package(policy, config, 3, seed=4)
    assert len(first) == 3 and all(np.isfinite(first))
    assert first == P.evaluate_package(policy, config, 3, seed=4)
    assert first != P.evaluate_package(policy, config, 3, seed=5)
    with pytest.raises(ConfigError, match="accepted"):
        P.evaluate_package(lambda obs: np.zeros(2, dtype=np.int64), config, 1, seed=0)


def test_even_and_large_ranges_are_accepted():
    for k in (1, 2, 10, 14, 40):
        assert P.PursuitConfig(obs_range=k).obs_size == 3 * k * k


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"obs_range": 0}, "obs_range"),
        ({"obs_range": -3}, "obs_range"),
        ({"obs_range": 7.0}, "obs_range"),
        ({"obs_range": True}, "obs_range"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"n_pursuers": 0}, "n_pursuers"),
        ({"x_size": 0}, "x_size"),
        ({"n_evaders": 60}, "n_evaders"),
        ({"n_pursuers": 4, "x_size": 4, "y_size": 4}, "n_pursuers"),
        ({"constraint_window": 0.0}, "constraint_window"),
        ({"constraint_window": 1.5}, "constraint_window"),
        ({"constraint_window": 0.05}, "constraint_window"),
        ({"tag_reward": float("nan")}, "tag_reward"),
        ({"surround": "yes"}, "surround"),
    ],
)
def test_config_errors_are_one_line(kwargs, field):
    with pytest.raises(ConfigError) as info:
        P.PursuitConfig(**kwargs)
    message = str(info.value)
    assert "\n" not in message and field in message and "accepted" in message


def test_other_errors_are_config_errors():
    with pytest.raises(ConfigError, match="num_envs"):
        VecPursuit(P.PursuitConfig(), 0)
    with pytest.raises(ConfigError, match="seed"):
        VecPursuit(P.PursuitConfig(), 2, seed=-1)


@pytest.mark.parametrize(("max_cycles", "truncated"), [(1, True), (2, False)])
def test_the_last_catch_ends_the_episode_as_the_package_says(max_cycles, truncated):
    # one pursuer steps onto the one (frozen) evader: caught on cycle 1; on the time limit's
    # own cycle the package reports a truncation, not a termination
    config = P.PursuitConfig(
        x_size=5, y_size=5, n_pursuers=1, n_evaders=1, max_cycles=max_cycles,
        surround=False, n_catch=1, freeze_evaders=True,
    )  # fmt: skip
    env, _, _ = _package_world(config, [(1, 0)], [(0, 0)])
    _, r, term, trunc, _ = env.step({"pursuer_0": 0})
    twin = VecPursuit(config, 1, seed=0)
    twin.reset()
    twin.pursuer_cells[0], twin.evader_cells[0] = 1 * 5 + 0, 0
    out = twin.step(torch.zeros(1, 1, dtype=torch.long))
    assert (trunc["pursuer_0"], term["pursuer_0"]) == (truncated, not truncated)
    assert bool(out.done[0]) and bool(out.truncated[0]) == truncated
    # the catch, the urgency and two tags: in the corner both clipped neighbours (-1, 0) and
    # (0, -1) are the pursuer's own cell, where the evader is
    assert (
        out.reward[0, 0].item()
        == pytest.approx(r["pursuer_0"])
        == pytest.approx(5.0 + 2 * 0.01 - 0.1)
    )
    assert out.episode_returns == pytest.approx([r["pursuer_0"]])
    env.close()
