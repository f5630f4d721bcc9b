"""RainbowAgent: acting, the learn step, the schedule, seeding, checkpoints, devices."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from rainbow import RainbowAgent, RainbowConfig, RainbowError


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """One torch thread: on a shared 2-core machine, OpenMP threads waiting for each other cost more
    than a second thread gains on these tiny networks."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


SMALL = RainbowConfig(
    encoder="small",
    hidden_size=32,
    num_atoms=21,
    v_min=-5.0,
    v_max=5.0,
    learning_rate=1e-3,
    replay_capacity=500,
    learning_starts_steps=0,
    batch_size=16,
    max_grad_norm=10.0,
)


def random_obs(rng, n):
    return rng.integers(0, 256, (n, 4, 84, 84), dtype=np.uint8)


def filled_agent(config=SMALL, seed=0, transitions=60):
    agent = RainbowAgent(config, num_actions=4, device="cpu", seed=seed)
    rng = np.random.default_rng(123)
    handle = agent.replay.start_episode(random_obs(rng, 1)[0], staged=False)
    for t in range(transitions):
        done = t % 20 == 19
        agent.replay.add(handle, t % 4, float(rng.normal()), random_obs(rng, 1)[0], done, False)
        if done:
            handle = agent.replay.start_episode(random_obs(rng, 1)[0], staged=False)
    return agent


def test_act_is_batched_and_greedy_is_deterministic():
    agent = filled_agent()
    obs = random_obs(np.random.default_rng(0), 5)
    actions = agent.act(obs)
    assert actions.shape == (5,) and actions.dtype == np.int64 and ((actions >= 0) & (actions < 4)).all()
    greedy = agent.act(obs, greedy=True)
    agent.act(obs)
    np.testing.assert_array_equal(agent.act(obs, greedy=True), greedy)
    assert agent.online.training


def test_epsilon_greedy_explores_when_noisy_is_off():
    agent = RainbowAgent(SMALL.replace(noisy=False, epsilon_start=1.0), num_actions=4, device="cpu")
    obs = np.repeat(random_obs(np.random.default_rng(0), 1), 400, axis=0)
    assert len(np.unique(agent.act(obs))) == 4
    assert len(np.unique(agent.act(obs, greedy=True))) == 1
    agent.steps = SMALL.epsilon_decay_steps
    assert agent.epsilon() == pytest.approx(SMALL.epsilon_final)


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"distributional": False},
        {"double_q": False, "dueling": False},
        {"n_step": 1, "prioritized": False},
    ],
)
def test_learn_lowers_the_loss_on_a_fixed_batch(changes):
    agent = filled_agent(SMALL.replace(noisy=False, **changes))
    batch = agent.replay.sample(16)
    first = agent.learn(batch)["loss"]
    for _ in range(20):
        last = agent.learn(batch)["loss"]
    if agent.config.distributional:
        assert last < first - 0.1, "cross-entropy (its floor is the target's entropy) did not fall"
    else:
        assert last < 0.8 * first
    assert agent.updates == 21


def test_learn_updates_priorities_of_the_sampled_transitions():
    agent = filled_agent()
    before = agent.replay.tree.total
    agent.learn()
    assert agent.replay.tree.total != before
    assert agent.replay.max_priority >= 1.0


def test_step_follows_the_update_and_target_schedule():
    config = SMALL.replace(learning_starts_steps=10, update_period_steps=4, target_update_steps=8)
    agent = filled_agent(config)
    counts = [len(agent.step(3)) for _ in range(6)]
    # agent steps 3, 6, 9, 12, 15, 18: updates at 12 and 16 (from step 10 on, every 4)
    assert counts == [0, 0, 0, 1, 0, 1]
    assert agent.steps == 18 and agent.updates == 2
    synced = filled_agent(config)
    synced.step(7)
    synced.learn()
    assert not torch.equal(synced.online.hidden.weight_mu, synced.target.hidden.weight_mu)
    synced.step(1)
    assert torch.equal(synced.online.hidden.weight_mu, synced.target.hidden.weight_mu)


def test_same_seed_gives_same_actions_and_updates():
    runs = []
    for _ in range(2):
        agent = filled_agent(seed=5)
        obs = random_obs(np.random.default_rng(1), 3)
        runs.append(([agent.act(obs) for _ in range(3)], [agent.learn()["loss"] for _ in range(3)]))
    np.testing.assert_array_equal(np.array(runs[0][0]), np.array(runs[1][0]))
    assert runs[0][1] == runs[1][1]


def test_state_dict_round_trips_exactly_with_weights_only_load():
    agent = filled_agent(seed=1)
    for _ in range(3):
        agent.learn()
    obs = random_obs(np.random.default_rng(2), 6)
    agent.act(obs)
    buffer = io.BytesIO()
    torch.save(agent.state_dict(include_replay=True), buffer)
    buffer.seek(0)
    restored = RainbowAgent(SMALL, num_actions=4, device="cpu", seed=99)
    restored.load_state_dict(torch.load(buffer, weights_only=True))
    np.testing.assert_array_equal(restored.act(obs, greedy=True), agent.act(obs, greedy=True))
    np.testing.assert_array_equal(restored.act(obs), agent.act(obs))
    assert restored.learn() == agent.learn()
    assert (restored.steps, restored.updates) == (agent.steps, agent.updates)


def test_checkpoint_for_another_action_count_is_rejected():
    state = filled_agent().state_dict()
    with pytest.raises(RainbowError, match="actions"):
        RainbowAgent(SMALL, num_actions=6, device="cpu").load_state_dict(state)


def test_wrong_observation_shape_is_a_clear_error():
    agent = RainbowAgent(SMALL, num_actions=4, device="cpu")
    with pytest.raises(RainbowError, match=r"shape \(N, 4, 84, 84\), got uint8 of shape \(2, 84, 84\)"):
        agent.act(np.zeros((2, 84, 84), dtype=np.uint8))


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_cuda_request_without_cuda_says_so():
    with pytest.raises(RainbowError, match="CUDA is not available"):
        RainbowAgent(SMALL, num_actions=4, device="cuda")
    assert RainbowAgent(SMALL, num_actions=4, device="auto").device.type == "cpu"


def test_bf16_autocast_switch_stays_close_to_fp32():
    fp32 = filled_agent(SMALL.replace(noisy=False))
    bf16 = filled_agent(SMALL.replace(noisy=False, amp_bf16=True))
    batch = fp32.replay.sample(16)
    assert bf16.learn(batch)["loss"] == pytest.approx(fp32.learn(batch)["loss"], rel=0.02)
    assert not RainbowConfig().amp_bf16, "the default must stay fp32"


def test_random_warmup_acts_uniformly_until_learning_starts() -> None:
    config = SMALL.replace(noisy=False, epsilon_start=0.0, epsilon_final=0.0, learning_starts_steps=50)
    obs = random_obs(np.random.default_rng(0), 1)
    warm = RainbowAgent(config, num_actions=4, device="cpu", seed=0)
    counts = np.bincount(np.concatenate([warm.act(obs) for _ in range(400)]), minlength=4)
    assert counts.min() > 60, counts  # uniform: about 100 each
    warm.step(50)
    assert len({int(warm.act(obs)[0]) for _ in range(50)}) == 1  # learning has started: greedy
    cold = RainbowAgent(config.replace(random_warmup=False), num_actions=4, device="cpu", seed=0)
    assert len({int(cold.act(obs)[0]) for _ in range(50)}) == 1
