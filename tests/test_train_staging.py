"""StagedEpisode: a training episode kept outside the replay, then written whole or dropped."""

from __future__ import annotations

import numpy as np

from rainbow import ReplayBuffer
from sonic_rgc.train.staging import StagedEpisode

SHAPE = (4, 6, 6)


def frame(value: int) -> np.ndarray:
    return np.full(SHAPE[1:], value, dtype=np.uint8)


def stack(values: list[int]) -> np.ndarray:
    return np.stack([frame(v) for v in values])


def play(first: int, length: int, ended: bool = True):
    """Feed the same episode to a write-through replay and to a StagedEpisode."""
    direct = ReplayBuffer(200, SHAPE, n_step=2, gamma=0.9, prioritized=False, seed=0)
    staged = StagedEpisode(stack([first] * 4))
    handle = direct.start_episode(stack([first] * 4))
    frames = [first] * 4
    for t in range(length):
        frames = [*frames[1:], first + t + 1]
        last = ended and t == length - 1
        direct.add(handle, t % 3, float(t), stack(frames), last, False)
        staged.add(t % 3, float(t), stack(frames), last, False)
    if not ended:
        direct.discard(handle)
    return direct, staged


def everything(replay: ReplayBuffer):
    batch = replay.sample(400)
    order = np.argsort(batch.indices, kind="stable")
    keys = sorted(set(batch.indices.tolist()))
    seen = {}
    for i in order:
        seen.setdefault(
            int(batch.indices[i]), (batch.obs[i], batch.actions[i], batch.returns[i], batch.next_obs[i])
        )
    return [seen[k] for k in keys]


def test_a_staged_episode_enters_the_replay_only_when_written_and_then_as_if_played() -> None:
    direct, staged = play(10, 5)
    replay = ReplayBuffer(200, SHAPE, n_step=2, gamma=0.9, prioritized=False, seed=0)
    assert len(staged) == 5 and staged.ended and len(replay) == 0 and replay.writes == 0
    assert staged.write_to(replay) == 5
    assert len(replay) == len(direct) == 5 and replay.open_episodes == 0
    for a, b in zip(everything(replay), everything(direct), strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_an_unended_staged_episode_keeps_only_its_complete_windows() -> None:
    direct, staged = play(50, 4, ended=False)
    replay = ReplayBuffer(200, SHAPE, n_step=2, gamma=0.9, prioritized=False, seed=0)
    assert not staged.ended
    staged.write_to(replay)
    assert len(replay) == len(direct) == 3 and replay.open_episodes == 0


def test_staging_copies_the_frames_it_keeps() -> None:
    obs = stack([1, 1, 1, 2])
    staged = StagedEpisode(stack([1] * 4))
    staged.add(0, 1.0, obs, True, False)
    obs[:] = 99
    replay = ReplayBuffer(100, SHAPE, n_step=1, gamma=0.9, prioritized=False, seed=0)
    staged.write_to(replay)
    assert int(replay.sample(1).next_obs[0, -1, 0, 0]) == 2


def test_a_restart_writes_the_next_learners_episode_after_a_terminal():
    """A lost life (ALE) cuts the learner's episode inside one staged game: two replay episodes."""
    direct = ReplayBuffer(200, SHAPE, n_step=3, gamma=0.9, prioritized=False, seed=0)
    staged = StagedEpisode(stack([1] * 4))
    handle = direct.start_episode(stack([1] * 4))
    frames = [1] * 4
    for t in range(8):
        frames = [*frames[1:], t + 2]
        cut, last = t == 3, t == 7
        direct.add(handle, 0, 1.0, stack(frames), cut or last, False)
        staged.add(0, 1.0, stack(frames), cut or last, False)
        if cut:
            handle = direct.start_episode(stack(frames))
            staged.restart(stack(frames))
    assert staged.learner_episodes == 2
    replay = ReplayBuffer(200, SHAPE, n_step=3, gamma=0.9, prioritized=False, seed=0)
    assert staged.write_to(replay) == 8
    assert replay.open_episodes == 0 and len(replay) == len(direct) == 8
    for a, b in zip(everything(replay), everything(direct), strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    batch = replay.transitions(replay.sampleable_indices())
    # 3-step windows end at each life's terminal: returns of 1, 1+0.9 and 1+0.9+0.81 do not bootstrap
    assert int((batch.discounts == 0).sum()) == 6
    ends = np.sort(batch.returns[batch.discounts == 0])
    np.testing.assert_allclose(ends, [1, 1, 1.9, 1.9, 2.71, 2.71], rtol=1e-6)
