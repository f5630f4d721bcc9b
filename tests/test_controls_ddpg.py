"""DDPG for the controls track: the original's architecture and hyperparameters, the update against a
plain eager version of it, exact state round trips, and learning the default pendulum."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from sonic_rgc.bench.ddpg import PlainDDPGUpdate, filled_agent
from sonic_rgc.controls.ddpg import DDPGAgent, DDPGConfig, Replay
from sonic_rgc.controls.envs import MassPendulumEnv
from sonic_rgc.errors import CheckpointError, ConfigError


@pytest.fixture(autouse=True)
def one_thread() -> object:
    """One torch thread, as the bench and a training loop run DDPG; the suite's settings come back
    (the thread count, and subnormal flushing, which the agent turns on and a fresh process has off)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
    torch.set_flush_denormal(False)


def test_architecture_and_initialisation_are_the_originals() -> None:
    agent = DDPGAgent(6, 2, seed=0)
    critic, actor = agent.critic, agent.actor
    sizes = (actor.fc1.in_features, actor.fc1.out_features, actor.fc2.out_features, actor.out.out_features)
    assert sizes == (6, 400, 300, 2)
    assert critic.fc1.in_features == 6 and critic.fc2.in_features == 400 + 2  # the action at layer 2
    for layer in (actor.out, critic.out):
        for p in (layer.weight, layer.bias):
            assert p.abs().max() <= 3e-3 and p.abs().max() > 1e-3  # uniform in [-3e-3, 3e-3]
    assert actor.fc1.weight.abs().max() <= 1 / np.sqrt(6) and critic.fc2.weight.abs().max() <= 1 / np.sqrt(
        402
    )
    for online, target in ((actor, agent.actor_target), (critic, agent.critic_target)):
        for p, tp in zip(online.parameters(), target.parameters(), strict=True):
            assert torch.equal(p, tp)
    groups = agent.critic_optimizer.param_groups
    assert [g["weight_decay"] for g in groups] == [1e-2, 0.0] and len(groups[0]["params"]) == 3
    assert agent.actor_optimizer.param_groups[0]["lr"] == 1e-4 and groups[0]["lr"] == 1e-3
    assert agent.config.replay_capacity == 1_000_000 and agent.config.batch_size == 64
    # Seeded: the same seed builds the same networks, another seed others.
    assert torch.equal(DDPGAgent(6, 2, seed=0).actor.fc1.weight, actor.fc1.weight)
    assert not torch.equal(DDPGAgent(6, 2, seed=1).actor.fc1.weight, actor.fc1.weight)


def test_update_equals_a_plain_eager_ddpg_update() -> None:
    """The fused update (one gather, autograd.grad for the actor, fused Adam, foreach soft updates)
    computes the same thing as the textbook version, up to float rounding, over several updates."""
    agent, replay = filled_agent(size=500)
    plain = PlainDDPGUpdate(agent, replay)
    for _ in range(4):
        ours = agent.update(replay)["critic_loss"]
        theirs = plain.update()
        assert ours == pytest.approx(theirs, rel=1e-5)
    pairs = [
        (agent.actor, plain.actor), (agent.critic, plain.critic),
        (agent.actor_target, plain.actor_target), (agent.critic_target, plain.critic_target),
    ]  # fmt: skip
    moved = 0.0
    for ours_net, plain_net in pairs:
        for p, q in zip(ours_net.parameters(), plain_net.parameters(), strict=True):
            torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-6)
    fresh, _ = filled_agent(size=500)
    for p, q in zip(agent.critic.parameters(), fresh.critic.parameters(), strict=True):
        moved = max(moved, float((p - q).abs().max()))
    assert moved > 1e-4  # the updates changed the critic, so the comparison compared something


@pytest.mark.parametrize("penalty", [0.0, 0.1])
def test_preactivation_penalty_pulls_the_actor_to_zero_where_q_ignores_the_action(penalty: float) -> None:
    """With the critic's output weights zero and frozen, Q is the same for every action, so the actor's
    only gradient is the penalty's: none without it (the actor stays put), towards ``z = 0`` with it."""
    config = DDPGConfig(hidden=(32, 16), actor_lr=1e-2, actor_preactivation_penalty=penalty)
    agent, replay = filled_agent(config, size=500)
    with torch.no_grad():
        agent.critic.out.weight.zero_()
        agent.actor.out.bias.fill_(2.0)  # start near saturation: tanh(2) = 0.96
    for group in agent.critic_optimizer.param_groups:
        group["lr"] = 0.0  # the critic stays as set
    obs = torch.from_numpy(replay.rows[:200, : agent.obs_dim])
    before = agent.actor.preactivation(obs).detach()
    for _ in range(100):
        assert np.isfinite(agent.update(replay)["actor_loss"])
    after = agent.actor.preactivation(obs).detach()
    if penalty:
        assert after.abs().mean() < 0.5 * before.abs().mean()
    else:
        torch.testing.assert_close(after, before)


def _transitions(n: int, seed: int) -> Replay:
    """A pendulum-sized replay of ``n`` random transitions."""
    replay = Replay(3, 1, 1_000)
    rng = np.random.default_rng(seed)
    for _ in range(n):
        replay.add(rng.normal(size=3), rng.uniform(-1, 1, 1), float(rng.normal()), rng.normal(size=3),
                   bool(rng.random() < 0.1))  # fmt: skip
    return replay


def test_state_round_trip_is_exact() -> None:
    """After saving the agent and its replay -> torch.load(weights_only=True) -> loading them into an
    agent built with another seed and a fresh replay, the next noisy actions, updates and parameters
    are bit-identical to the original's."""
    original, replay = DDPGAgent(3, 1, seed=0), _transitions(200, seed=1)
    for _ in range(5):
        original.update(replay)
        original.act(np.ones(3), explore=True)
    buffer = io.BytesIO()
    torch.save({"agent": original.state_dict(), "replay": replay.state_dict()}, buffer)
    buffer.seek(0)
    saved = torch.load(buffer, weights_only=True)
    restored, restored_replay = DDPGAgent(3, 1, seed=99), Replay(3, 1, 1_000)
    restored.load_state_dict(saved["agent"])
    restored_replay.load_state_dict(saved["replay"])
    assert (restored_replay.size, restored_replay.position) == (200, 200)
    obs = np.array([0.3, -0.2, 0.5])
    for _ in range(3):
        np.testing.assert_array_equal(original.act(obs, explore=True), restored.act(obs, explore=True))
        assert original.update(replay) == restored.update(restored_replay)
    for net in ("actor", "critic", "actor_target", "critic_target"):
        for p, q in zip(
            getattr(original, net).parameters(), getattr(restored, net).parameters(), strict=True
        ):
            assert torch.equal(p, q)
    assert restored.updates == original.updates == 8


def test_load_refuses_another_config_or_size() -> None:
    state = DDPGAgent(3, 1, seed=0).state_dict()
    with pytest.raises(CheckpointError, match="dims"):
        DDPGAgent(3, 2, seed=0).load_state_dict(state)
    with pytest.raises(CheckpointError, match="config"):
        DDPGAgent(3, 1, DDPGConfig(tau=0.01), seed=0).load_state_dict(state)
    with pytest.raises(CheckpointError, match="version"):
        DDPGAgent(3, 1, seed=0).load_state_dict({**state, "version": 0})


def test_ou_noise_is_the_discrete_ornstein_uhlenbeck_process() -> None:
    """x' = (1 - theta) x + sigma N(0, 1): stationary std sigma / sqrt(1 - (1 - theta)^2) = 0.38 and
    lag-1 autocorrelation 1 - theta = 0.85. Greedy actions draw nothing."""
    agent = DDPGAgent(3, 1, seed=0)
    obs = np.zeros(3)
    greedy = agent.act(obs, explore=False)
    before = agent.rng.bit_generator.state
    np.testing.assert_array_equal(agent.act(obs, explore=False), greedy)
    assert agent.rng.bit_generator.state == before
    noise = []
    for _ in range(20_000):
        agent.act(obs, explore=True)
        noise.append(agent.noise[0])
    x = np.array(noise[100:])
    assert x.std() == pytest.approx(0.2 / np.sqrt(1 - 0.85**2), rel=0.08)
    assert np.corrcoef(x[:-1], x[1:])[0, 1] == pytest.approx(0.85, abs=0.03)
    agent.reset_noise()
    assert np.all(agent.noise == 0.0)
    action = agent.act(obs, explore=True)
    assert action.dtype == np.float32 and np.all(np.abs(action) <= 1.0)


def test_config_errors_name_the_field_and_update_needs_a_batch() -> None:
    for field, value in (
        ("tau", 0.0),
        ("gamma", 1.5),
        ("batch_size", 0),
        ("actor_lr", -1.0),
        ("hidden", (400,)),
        ("actor_preactivation_penalty", -0.1),
    ):
        with pytest.raises(ConfigError, match=field):
            DDPGConfig(**{field: value})
    agent = DDPGAgent(3, 1, seed=0)
    with pytest.raises(RuntimeError, match="fewer than a batch"):
        agent.update(_transitions(63, seed=0))


def _evaluate(agent: DDPGAgent, seeds: range) -> float:
    env = MassPendulumEnv()
    total = 0.0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(agent.act(obs, explore=False))
            total += reward
            done = terminated or truncated
    return total / len(seeds)


@pytest.mark.slow
def test_ddpg_learns_the_default_pendulum() -> None:
    """12 training episodes (3,600 steps, an update per step once the replay holds one episode) on the
    default pendulum (mass 1, the track's torque limit 24) with the original hyperparameters, then the
    greedy mean return over 5 fixed test episodes.

    Measured first with this exact procedure (this 2-core machine, loaded by other jobs, 14-20 s per
    run), greedy mean return over the 5 test episodes: agent seed 0 scored -86.6 after 8 episodes,
    -27.6 after 10 and -18.7 after 12; seed 1 -82.6, -87.8 and -20.7; untrained, -1542 and -1875.
    The threshold, -150, sits well below what was measured after 12 episodes (and below the 8-episode
    scores, so a run that learns a few episodes later still passes) and far above an untrained agent,
    which the test checks too.
    """
    agent, replay = DDPGAgent(3, 1, seed=0), Replay(3, 1, 10_000)
    test_seeds = range(10**6, 10**6 + 5)
    untrained = _evaluate(agent, test_seeds)
    env = MassPendulumEnv()
    for episode in range(12):
        obs, _ = env.reset(seed=episode)
        agent.reset_noise()
        done = False
        while not done:
            action = agent.act(obs, explore=True)
            next_obs, reward, terminated, truncated, _ = env.step(action)
            replay.add(obs, action, reward, next_obs, terminated)
            obs, done = next_obs, terminated or truncated
            if replay.size >= 300:
                agent.update(replay)
    trained = _evaluate(agent, test_seeds)
    assert untrained < -500
    assert trained > -150, f"greedy mean return {trained:.1f} after 12 episodes (untrained {untrained:.1f})"


def test_agent_flushes_subnormals_only_when_configured() -> None:
    tiny = torch.tensor([1e-40])  # subnormal in float32
    DDPGAgent(3, 1, DDPGConfig(flush_denormal=False), seed=0)
    assert float(tiny * 1.0) != 0.0
    DDPGAgent(3, 1, seed=0)
    assert float(tiny * 1.0) == 0.0
