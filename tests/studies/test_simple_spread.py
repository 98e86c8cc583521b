"""simple_spread with k-nearest observations: the wrapper's layout, the twin against mpe2."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from decentral.errors import ConfigError
from decentral.studies.observability.tasks import MultiAgentTask
from decentral.studies.observability.tasks import simple_spread as ss
from decentral.studies.observability.tasks.upstream import SPREAD_MODULES, make_parallel_env

pytest.importorskip("mpe2")
from mpe2.simple_spread.simple_spread import Scenario

torch.set_num_threads(1)

# a hand-built world: N = 4, dyadic numbers so every expected value is exact
POS = [(0.0, 0.0), (0.5, 0.0), (0.0, -0.5), (-1.0, 1.0)]
VEL = [(0.25, 0.0), (0.0, 0.5), (-0.75, 0.0), (0.125, -0.25)]
LANDMARKS = [(1.0, 1.0), (-0.5, 0.25), (0.0, 0.0), (0.75, -1.0)]
# k = 2. Agent 0 sees 1 and 2 (tied at d^2 = 0.25: index order); agent 3 sees 0 (d^2 = 2) and
# then 1, not 2 (tied at d^2 = 3.25 on the cut-off: the lower index wins)
EXPECTED_K2 = [
    # v_i         p_i          l_0 - p_i   l_1 - p_i     l_2 - p_i   l_3 - p_i     nearest two
    [0.25, 0.0, 0.0, 0.0, 1.0, 1.0, -0.5, 0.25, 0.0, 0.0, 0.75, -1.0, 0.5, 0.0, 0.0, -0.5],
    [0.0, 0.5, 0.5, 0.0, 0.5, 1.0, -1.0, 0.25, -0.5, 0.0, 0.25, -1.0, -0.5, 0.0, -0.5, -0.5],
    [-0.75, 0.0, 0.0, -0.5, 1.0, 1.5, -0.5, 0.75, 0.0, 0.5, 0.75, -0.5, 0.0, 0.5, 0.5, 0.5],
    [0.125, -0.25, -1.0, 1.0, 2.0, 0.0, 0.5, -0.75, 1.0, -1.0, 1.75, -2.0, 1.0, -1.0, 1.5, -1.0],
]


def hand_world():
    world = Scenario().make_world(len(POS))
    for agent, p, v in zip(world.agents, POS, VEL, strict=True):
        agent.state.p_pos, agent.state.p_vel = np.array(p), np.array(v)
    for landmark, p in zip(world.landmarks, LANDMARKS, strict=True):
        landmark.state.p_pos, landmark.state.p_vel = np.array(p), np.zeros(2)
    return world


def test_layouts_name_every_entry():
    cfg = ss.SpreadConfig(num_agents=10, k=4)
    assert ss.observation_layout(cfg) == [
        ("self_vel", 2),
        ("self_pos", 2),
        ("landmark_rel_pos", 20),
        ("nearest_agents_rel_pos", 8),
    ]
    assert sum(size for _, size in ss.observation_layout(cfg)) == cfg.obs_size == 32
    assert ss.state_layout(cfg) == [("agent_pos", 20), ("agent_vel", 20), ("landmark_pos", 20)]
    assert sum(size for _, size in ss.state_layout(cfg)) == cfg.state_size == 60


def test_wrapper_gives_the_documented_layout_on_a_hand_built_world():
    world = hand_world()
    obs = ss.observe_k_nearest(world, k=2)
    assert obs.dtype == np.float64
    np.testing.assert_array_equal(obs, np.array(EXPECTED_K2))
    # k = 3: everyone, nearest first (agent 0: 1, 2 tied, then 3; agent 3: 0, then 1, 2 tied)
    full = ss.observe_k_nearest(world, k=3)
    np.testing.assert_array_equal(full[:, :16], obs)
    np.testing.assert_array_equal(full[0, 16:], [-1.0, 1.0])  # p_3 - p_0
    np.testing.assert_array_equal(full[3, 12:], [1.0, -1.0, 1.5, -1.0, 1.0, -1.5])
    np.testing.assert_array_equal(
        ss.package_state(world), np.concatenate([np.ravel(POS), np.ravel(VEL), np.ravel(LANDMARKS)])
    )
    with pytest.raises(ConfigError, match=r"accepted: 1\.\.3"):
        ss.observe_k_nearest(world, k=4)


def test_twin_observes_the_hand_built_world_the_same():
    cfg = ss.SpreadConfig(num_agents=4, k=2)
    twin = ss.BatchedSpread(cfg, num_envs=2, seed=0)
    twin.load_from_package(1, hand_world())
    obs = twin.observe()
    assert obs.dtype == torch.float64 and obs.shape == (2, 4, cfg.obs_size)
    np.testing.assert_array_equal(obs[1].numpy(), np.array(EXPECTED_K2))
    np.testing.assert_array_equal(twin.global_state()[1].numpy(), ss.package_state(hand_world()))


def test_the_package_constants_are_the_twins():
    env = ss.make_package_env(ss.SpreadConfig())
    env.reset(seed=0)
    world = env.unwrapped.world
    assert (world.dt, world.damping, world.dim_p) == (ss.DT, ss.DAMPING, 2)
    assert (world.contact_force, world.contact_margin) == (ss.CONTACT_FORCE, ss.CONTACT_MARGIN)
    for agent in world.agents:
        assert (agent.size, agent.mass, agent.movable, agent.collide) == (
            ss.AGENT_SIZE,
            ss.MASS,
            True,
            True,
        )
        assert agent.accel is None and agent.max_speed is None and agent.u_noise is None
        assert agent.silent and not agent.state.c.any()
    assert all(not lm.collide and not lm.movable for lm in world.landmarks)
    assert all(env.action_space(a).n == ss.NUM_ACTIONS for a in env.possible_agents)
    env.close()


def _overlap(world, rng) -> None:
    """Push a few agents onto others (softplus contact forces and collision penalties)."""
    for a, b in ((0, 1), (2, 3), (4, 5)):
        offset = rng.uniform(-0.12, 0.12, 2)
        world.agents[b].state.p_pos = world.agents[a].state.p_pos + offset


@pytest.mark.parametrize("local_ratio", [0.5, 0.3])
def test_twin_matches_the_package_step_for_step(local_ratio):
    cfg = ss.SpreadConfig(num_agents=10, k=4, local_ratio=local_ratio)
    seeds = [0, 1, 2, 3]
    envs = [ss.make_package_env(cfg) for _ in seeds]
    names = envs[0].possible_agents
    twin = ss.BatchedSpread(cfg, num_envs=len(seeds), seed=0)
    rng = np.random.default_rng(123)
    for e, (env, seed) in enumerate(zip(envs, seeds, strict=True)):
        env.reset(seed=seed)
        if e % 2 == 0:
            _overlap(env.unwrapped.world, rng)
        twin.load_from_package(e, env.unwrapped.world)
    collisions = 0
    for t in range(cfg.max_cycles):
        if t in (8, 16):  # overlaps mid-episode too, copied into the twin
            for e, env in enumerate(envs):
                _overlap(env.unwrapped.world, rng)
                twin.load_from_package(e, env.unwrapped.world)
        actions = rng.integers(0, ss.NUM_ACTIONS, (len(seeds), cfg.num_agents))
        rewards = []
        for env, row in zip(envs, actions, strict=True):
            _, reward, _, trunc, _ = env.step({n: int(a) for n, a in zip(names, row, strict=True)})
            rewards.append([reward[n] for n in names])
            assert all(trunc.values()) == (t == cfg.max_cycles - 1)
        twin.physics_step(torch.as_tensor(actions))
        twin_rewards = twin.rewards().numpy()
        for e, env in enumerate(envs):
            world = env.unwrapped.world
            pos, vel, landmarks = ss._world_arrays(world)
            np.testing.assert_allclose(twin.pos[e].numpy(), pos, rtol=0, atol=1e-9)
            np.testing.assert_allclose(twin.vel[e].numpy(), vel, rtol=0, atol=1e-9)
            np.testing.assert_array_equal(twin.landmarks[e].numpy(), landmarks)
            np.testing.assert_allclose(
                twin.observe()[e].numpy(), ss.observe_k_nearest(world, cfg.k), rtol=0, atol=1e-9
            )
            np.testing.assert_allclose(twin_rewards[e], rewards[e], rtol=0, atol=1e-9)
        touching = torch.cdist(twin.pos, twin.pos) < 2 * ss.AGENT_SIZE
        collisions += int(touching.sum()) - touching.shape[0] * cfg.num_agents
    assert collisions > 0  # the collision penalty was exercised
    for env in envs:
        assert not env.agents  # the package truncated after max_cycles
        env.close()


def test_the_wrapper_is_the_packages_own_partial_observation_without_comms():
    """mpe2's ``num_agent_neighbors=k`` observation is ours plus 2k zero comm slots."""
    n, k = 10, 4
    env = make_parallel_env(SPREAD_MODULES, N=n, max_cycles=5, num_agent_neighbors=k)
    obs, _ = env.reset(seed=7)
    rng = np.random.default_rng(0)
    while env.agents:
        ours = ss.observe_k_nearest(env.unwrapped.world, k)
        for i, name in enumerate(env.possible_agents):
            theirs = obs[name]
            assert theirs.shape == (ours.shape[1] + 2 * k,)
            np.testing.assert_array_equal(theirs[: ours.shape[1]], ours[i].astype(np.float32))
            assert not theirs[ours.shape[1] :].any()
        obs, *_ = env.step({a: int(rng.integers(0, 5)) for a in env.agents})
    env.close()


def greedy(obs: np.ndarray) -> np.ndarray:
    """Head for landmark 0 along its larger axis (deterministic, any N)."""
    rel = obs[:, 4:6]
    horizontal = np.abs(rel[:, 0]) >= np.abs(rel[:, 1])
    x = np.where(rel[:, 0] < 0, 1, 2)
    y = np.where(rel[:, 1] < 0, 3, 4)
    return np.where(horizontal, x, y).astype(np.int64)


def test_evaluate_package_is_seeded_and_matches_the_twins_episode_returns():
    cfg = ss.SpreadConfig(num_agents=6, k=2, max_cycles=25)
    first = ss.evaluate_package(greedy, cfg, episodes=2, seed=11)
    assert first == ss.evaluate_package(greedy, cfg, episodes=2, seed=11)
    assert first != ss.evaluate_package(greedy, cfg, episodes=2, seed=12)
    assert len(first) == 2 and first[0] != first[1]
    # the twin, started from the package's first episode, returns the same episode return
    env = ss.make_package_env(cfg)
    env.reset(seed=11)
    twin = ss.BatchedSpread(cfg, num_envs=1, seed=0)
    twin.load_from_package(0, env.unwrapped.world)
    env.close()
    obs = twin.observe().float()
    for t in range(cfg.max_cycles):
        out = twin.step(torch.as_tensor(greedy(obs[0].numpy())).unsqueeze(0))
        obs = out.obs
        assert bool(out.done[0]) == (t == cfg.max_cycles - 1)
    assert out.truncated.tolist() == [True]
    assert out.episode_returns == pytest.approx([first[0]], abs=1e-9)
    with pytest.raises(ConfigError, match="accepted: shape"):
        ss.evaluate_package(lambda obs: np.full(len(obs), 7), cfg, episodes=1, seed=0)


def test_a_steps_reward_does_not_depend_on_its_own_action():
    """mpe2 moves positions with the pre-step velocity: actions act one step late."""
    cfg = ss.SpreadConfig(num_agents=6, k=2)
    twins = [ss.BatchedSpread(cfg, num_envs=4, seed=9) for _ in range(2)]
    for twin in twins:
        twin.reset()
    gen = torch.Generator().manual_seed(1)
    first = twins[0].step(torch.randint(0, 5, (4, 6), generator=gen))
    second = twins[1].step(torch.randint(0, 5, (4, 6), generator=gen))
    assert torch.equal(first.reward, second.reward)
    assert not torch.equal(first.state, second.state)  # the velocities differ


def test_twin_steps_and_resets_as_the_protocol_says():
    cfg = ss.SpreadConfig(num_agents=5, k=3, max_cycles=4)
    twin = ss.BatchedSpread(cfg, num_envs=8, seed=3)
    for name in MultiAgentTask.__annotations__:
        assert isinstance(getattr(twin, name), int)
    assert (twin.num_envs, twin.num_agents, twin.num_actions) == (8, 5, 5)
    obs, state = twin.reset()
    assert obs.shape == (8, 5, cfg.obs_size) and obs.dtype == torch.float32
    assert state.shape == (8, cfg.state_size) and state.dtype == torch.float32
    gen = torch.Generator().manual_seed(0)
    total = torch.zeros(8, dtype=torch.float64)
    for t in range(cfg.max_cycles):
        before = twin.global_state()
        actions = torch.randint(0, 5, (8, 5), generator=gen)
        out = twin.step(actions)
        assert out.reward.shape == (8, 5) and out.reward.dtype == torch.float32
        total += out.reward.double().mean(dim=1)
        last = t == cfg.max_cycles - 1
        assert out.done.tolist() == [last] * 8 and out.truncated.tolist() == [last] * 8
        if not last:
            assert out.episode_returns == []
            torch.testing.assert_close(out.final_state, out.state)
    assert out.episode_returns == pytest.approx(total.tolist(), abs=1e-5)
    assert not torch.equal(out.final_state, out.state)
    assert not torch.equal(out.final_state[:, :10], before[:, :10].float())  # it moved
    n = cfg.num_agents
    assert not out.state[:, 2 * n : 4 * n].any()  # fresh episodes start at rest
    assert twin.steps.tolist() == [0] * 8
    with pytest.raises(ConfigError, match=r"accepted: 0\.\.4"):
        twin.step(torch.full((8, 5), 5))
    with pytest.raises(ConfigError, match=r"accepted: \(8, 5\)"):
        twin.step(torch.zeros(8, 4, dtype=torch.long))


def test_twin_reset_distribution_is_the_packages():
    cfg = ss.SpreadConfig()
    twin = ss.BatchedSpread(cfg, num_envs=256, seed=5)
    twin.reset()
    start = torch.cat([twin.pos, twin.landmarks], dim=1)
    assert float(start.min()) >= -1.0 and float(start.max()) < 1.0
    assert not twin.vel.any()
    assert abs(float(start.mean())) < 0.03
    assert abs(float(start.std()) - (1 / 3) ** 0.5) < 0.02
    # the package's own resets: the same box
    env = ss.make_package_env(cfg)
    package = []
    for seed in range(20):
        env.reset(seed=seed)
        pos, vel, landmarks = ss._world_arrays(env.unwrapped.world)
        assert not vel.any()
        package.append(np.concatenate([pos, landmarks]))
    env.close()
    package = np.array(package)
    assert package.min() >= -1.0 and package.max() < 1.0
    assert abs(float(package.std()) - (1 / 3) ** 0.5) < 0.05
    # seeded: the same seed, the same episodes; another seed, others
    again = ss.BatchedSpread(cfg, num_envs=256, seed=5)
    again.reset()
    assert torch.equal(again.pos, twin.pos)
    other = ss.BatchedSpread(cfg, num_envs=256, seed=6)
    other.reset()
    assert not torch.equal(other.pos, twin.pos)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"k": 0}, "k=0 sees no other agent of simple-spread with N=10; accepted: 1..9"),
        (
            {"k": 10},
            "k=10 is more than the 9 other agents of simple-spread with N=10; accepted: 1..9",
        ),
        (
            {"k": 12},
            "k=12 is more than the 9 other agents of simple-spread with N=10; accepted: 1..9",
        ),
        ({"num_agents": 3, "k": 3}, "accepted: 1..2"),
        ({"num_agents": 1, "k": 1}, "accepted: 2, 3"),
        ({"k": 2.5}, "k=2.5 is not a whole number of other agents; accepted: 1..9"),
        ({"max_cycles": 0}, "accepted: 1, 2"),
        ({"local_ratio": 1.5}, "accepted: 0.0..1.0"),
    ],
)
def test_config_errors_are_one_line(kwargs, message):
    with pytest.raises(ConfigError) as err:
        ss.SpreadConfig(**kwargs)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_default_config_is_the_papers():
    cfg = ss.SpreadConfig()
    assert (cfg.num_agents, cfg.k, cfg.max_cycles, cfg.local_ratio) == (10, 4, 25, 0.5)
    for k in (2, 4, 6, 8):
        assert ss.SpreadConfig(k=k).obs_size == 24 + 2 * k
