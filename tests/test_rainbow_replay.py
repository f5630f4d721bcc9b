"""ReplayBuffer: frame stacks and n-step returns at episode boundaries, eviction, PER, reward scale."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from rainbow import RainbowError, ReplayBuffer

SHAPE = (4, 6, 6)
GAMMA = 0.9


def frame_value(episode: int, t: int) -> int:
    """Pixel value of the frame seen at step t of an episode (t = 0 is the reset frame)."""
    return episode * 40 + t + 1


def reward(episode: int, t: int) -> float:
    return float(episode + 1) + 0.01 * t


def stack(episode: int, t: int) -> np.ndarray:
    """The FrameStack observation at step t: the last four frames, the reset frame repeated."""
    values = [frame_value(episode, max(0, t - k)) for k in (3, 2, 1, 0)]
    return np.stack([np.full(SHAPE[1:], v, dtype=np.uint8) for v in values])


def decode(obs: np.ndarray) -> tuple[int, int]:
    """(episode, t) of an observation built by stack(), checking that it is a genuine stack."""
    newest = int(obs[-1, 0, 0])
    episode, t = (newest - 1) // 40, (newest - 1) % 40
    np.testing.assert_array_equal(obs, stack(episode, t), err_msg="stack leaks frames or is out of order")
    return episode, t


def run_episode(replay, episode, length, end="terminated"):
    handle = replay.start_episode(stack(episode, 0))
    for t in range(length):
        last = t == length - 1
        replay.add(
            handle,
            t % 3,
            reward(episode, t),
            stack(episode, t + 1),
            terminated=last and end == "terminated",
            truncated=last and end == "truncated",
        )
    return handle


def expected(episode, t, length, end, n, bootstrap_on_truncation=True):
    """Brute-force n-step return, discount and bootstrap step of transition t."""
    m = min(n, length - t)
    ret = sum(GAMMA**k * reward(episode, t + k) for k in range(m))
    ended = t + m == length and end != "open"
    terminal = ended and (end == "terminated" or not bootstrap_on_truncation)
    return ret, 0.0 if terminal else GAMMA**m, t + m


def sample_all(replay, draws=4000):
    batch = replay.sample(draws)
    seen = {}
    for i in range(draws):
        seen[int(batch.indices[i])] = (
            batch.obs[i],
            batch.actions[i],
            batch.returns[i],
            batch.discounts[i],
            batch.next_obs[i],
            batch.weights[i],
        )
    return seen


def make(capacity=1000, n_step=3, **kwargs):
    kwargs.setdefault("prioritized", False)
    return ReplayBuffer(capacity, SHAPE, n_step=n_step, gamma=GAMMA, seed=0, **kwargs)


@pytest.mark.parametrize("end", ["terminated", "truncated"])
@pytest.mark.parametrize("bootstrap", [True, False])
def test_n_step_returns_and_stacks_are_exact_at_episode_ends(end, bootstrap):
    replay = make(bootstrap_on_truncation=bootstrap)
    lengths = {0: 7, 1: 2, 2: 1, 3: 5}
    for episode, length in lengths.items():
        run_episode(replay, episode, length, end=end)
    assert len(replay) == sum(lengths.values()), "a transition at the end of an episode was lost"
    seen = sample_all(replay)
    assert len(seen) == len(replay)
    for obs, action, ret, disc, next_obs, weight in seen.values():
        episode, t = decode(obs)
        want_ret, want_disc, boot_t = expected(episode, t, lengths[episode], end, 3, bootstrap)
        assert action == t % 3 and weight == 1.0
        assert ret == pytest.approx(want_ret, rel=1e-6)
        assert disc == pytest.approx(want_disc, rel=1e-6)
        assert decode(next_obs) == (episode, boot_t)


def test_truncation_bootstraps_and_terminal_does_not():
    replay = make(n_step=1)
    run_episode(replay, 0, 1, end="terminated")
    run_episode(replay, 1, 1, end="truncated")
    by_episode = {decode(v[0])[0]: v[3] for v in sample_all(replay, 200).values()}
    assert by_episode == {0: 0.0, 1: pytest.approx(GAMMA)}


def test_interleaved_write_through_episodes_never_mix_frames():
    replay = make(n_step=3)
    handles = {e: replay.start_episode(stack(e, 0)) for e in range(3)}
    lengths = {0: 9, 1: 4, 2: 6}
    for t in range(max(lengths.values())):
        for e, h in handles.items():
            if t < lengths[e]:
                last = t == lengths[e] - 1
                replay.add(h, 0, reward(e, t), stack(e, t + 1), terminated=last, truncated=False)
    assert len(replay) == sum(lengths.values())
    for obs, _, ret, disc, next_obs, _ in sample_all(replay).values():
        e, t = decode(obs)
        want_ret, want_disc, boot_t = expected(e, t, lengths[e], "terminated", 3)
        assert (ret, disc) == (pytest.approx(want_ret, rel=1e-6), pytest.approx(want_disc, rel=1e-6))
        assert decode(next_obs) == (e, boot_t)


def test_write_through_transitions_wait_for_their_n_step_window():
    replay = make(n_step=3)
    handle = replay.start_episode(stack(0, 0))
    for t in range(5):
        replay.add(handle, 0, 1.0, stack(0, t + 1), False, False)
        assert len(replay) == max(0, t + 1 - 2)
    replay.add(handle, 0, 1.0, stack(0, 6), True, False)
    assert len(replay) == 6


def test_rewards_are_stored_scaled():
    replay = make(n_step=1, reward_scale=0.01)
    run_episode(replay, 0, 3)
    returns = {decode(v[0])[1]: v[2] for v in sample_all(replay, 300).values()}
    assert returns == pytest.approx({t: 0.01 * reward(0, t) for t in range(3)})


def test_a_first_observation_with_distinct_frames_is_stored_whole():
    replay = make(n_step=1)
    first = np.stack([np.full(SHAPE[1:], v, dtype=np.uint8) for v in (200, 201, 202, 203)])
    handle = replay.start_episode(first)
    second = np.concatenate([first[1:], np.full((1, *SHAPE[1:]), 204, dtype=np.uint8)])
    replay.add(handle, 1, 1.0, second, True, False)
    batch = replay.sample(4)
    np.testing.assert_array_equal(batch.obs[0], first)
    np.testing.assert_array_equal(batch.next_obs[0], second)


def test_overwritten_frames_never_leak_into_stacks():
    replay = make(capacity=40, n_step=3)
    lengths = [int(x) for x in np.random.default_rng(0).integers(1, 12, size=30)]
    for e, length in enumerate(lengths):
        run_episode(replay, e % 6, length, end="terminated" if e % 2 else "truncated")
        assert len(replay) <= replay.capacity
        for obs, _, _, _, next_obs, _ in sample_all(replay, 300).values():
            decode(obs)
            decode(next_obs)
    assert len(replay) > 0


def test_prioritized_sampling_follows_updated_priorities():
    replay = make(prioritized=True, alpha=1.0, beta=1.0, priority_epsilon=0.0)
    run_episode(replay, 0, 10)
    first = replay.sample(10)
    np.testing.assert_allclose(first.weights, 1.0)
    everything = np.arange(replay.capacity)[replay.slots["sampleable"]]
    losses = np.full(everything.size, 1.0)
    losses[0] = 9.0
    replay.update_priorities(everything, losses)
    batch = replay.sample(9000)
    share = np.mean(batch.indices == everything[0])
    assert share == pytest.approx(9.0 / 18.0, abs=0.02)
    heavy = batch.indices == everything[0]
    assert batch.weights[heavy].max() < batch.weights[~heavy].min()
    run_episode(replay, 1, 1)
    assert replay.tree.get(np.array([replay.slots["sampleable"].nonzero()[0][-1]]))[0] == 9.0


def test_beta_anneals_linearly():
    replay = make(prioritized=True, beta=0.4, beta_final=1.0, beta_anneal_steps=100)
    assert [replay.beta_at(s) for s in (0, 50, 100, 1000)] == pytest.approx([0.4, 0.7, 1.0, 1.0])


def test_wrong_observation_shape_names_both_shapes():
    replay = make()
    with pytest.raises(RainbowError, match=r"shape \(4, 6, 6\), got uint8 of shape \(3, 6, 6\)"):
        replay.start_episode(np.zeros((3, 6, 6), dtype=np.uint8))
    handle = replay.start_episode(stack(0, 0))
    with pytest.raises(RainbowError, match="float32"):
        replay.add(handle, 0, 0.0, np.zeros(SHAPE, dtype=np.float32), False, False)
    with pytest.raises(RainbowError, match="capacity"):
        ReplayBuffer(0, SHAPE)
    with pytest.raises(RainbowError, match="no sampleable"):
        make().sample(4)
    with pytest.raises(RainbowError, match="batch_size must be positive"):
        replay.sample(0)


def test_memory_for_500k_transitions_is_under_3_6_gb():
    assert ReplayBuffer.planned_nbytes(500_000) < 3.6e9
    small = ReplayBuffer(1000, (4, 84, 84))
    assert small.nbytes == ReplayBuffer.planned_nbytes(1000)
    assert small.frames.shape == (1000, 84, 84), "one frame per slot, not a stack"


def test_state_dict_round_trips_through_weights_only_load():
    replay = make(prioritized=True)
    for e in range(4):
        run_episode(replay, e, 6)
    replay.update_priorities(np.arange(10), np.linspace(0, 3, 10))
    buffer = io.BytesIO()
    torch.save(replay.state_dict(), buffer)
    buffer.seek(0)
    restored = make(prioritized=True)
    restored.load_state_dict(torch.load(buffer, weights_only=True))
    a, b = replay.sample(16), restored.sample(16)
    for field in ("obs", "actions", "returns", "discounts", "next_obs", "weights", "indices"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    run_episode(replay, 5, 3)
    run_episode(restored, 5, 3)
    assert len(replay) == len(restored)
    with pytest.raises(RainbowError, match="capacity"):
        make(capacity=500).load_state_dict(replay.state_dict())
