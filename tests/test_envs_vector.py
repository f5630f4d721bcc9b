"""Subprocess workers: parallel reset/step, level switching, dead and hung workers, clean close."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from sonic_rgc.envs import make_env
from sonic_rgc.envs.airstriker import TestIntegration, build_test_integration
from sonic_rgc.envs.vector import EnvWorkers, worker_seed
from sonic_rgc.errors import EnvFault, LevelError
from sonic_rgc.levels import Level
from tests.scripted_envs import ScriptedEnvFactory

GAME_A = Level("ScriptedGame-Genesis", "Level1")
GAME_A2 = Level("ScriptedGame-Genesis", "Level2")
GAME_B = Level("OtherScriptedGame-Genesis", "Level1")


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_worker_seeds_differ_per_worker_and_build() -> None:
    seeds = {worker_seed(0, i, g, b) for i in range(4) for g in range(2) for b in range(2)}
    assert len(seeds) == 16
    assert worker_seed(3, 1, 0, 0) == worker_seed(3, 1, 0, 0) != worker_seed(4, 1, 0, 0)


def test_reset_and_step_subsets_then_close_cleanly() -> None:
    with EnvWorkers(ScriptedEnvFactory(terminate_at_frame=12), num_envs=3, seed=0) as workers:
        pids = workers.pids
        obs = workers.reset({0: GAME_A, 2: GAME_A2})
        assert sorted(obs) == [0, 2] and obs[0].shape == (4, 84, 84) and obs[0].dtype == np.uint8
        results = workers.step({0: 1, 2: 3})
        assert sorted(results) == [0, 2]
        assert results[0].reward == 4.0 and not results[0].failed
        assert results[2].info["level"] == GAME_A2 and results[2].info["x"] == 4
        workers.step({0: 1})
        assert workers.step({2: 1})[2].info["x"] == 8
        ended = workers.step({0: 1})[0]
        assert ended.terminated and ended.done and ended.info["episode"] == {"return": 12.0, "length": 3}
        with pytest.raises(RuntimeError, match="must be reset"):
            workers.step({0: 1})
        with pytest.raises(RuntimeError, match="must be reset"):
            workers.step({1: 1})
        workers.reset({0: GAME_A2, 1: GAME_B})
        results = workers.step({0: 0, 1: 0})
        assert results[0].info["level"] == GAME_A2 and results[1].info["level"] == GAME_B
        assert results[0].info["x"] == 4
    assert all(_gone(pid) for pid in pids)
    with pytest.raises(RuntimeError, match="closed"):
        workers.step({0: 1})


def test_killed_worker_is_restarted_and_its_episode_fails() -> None:
    with EnvWorkers(ScriptedEnvFactory(), num_envs=2, seed=0) as workers:
        workers.reset({0: GAME_A, 1: GAME_A})
        workers.step({0: 1, 1: 1})
        victim = workers.pids[1]
        os.kill(victim, signal.SIGKILL)
        results = workers.step({0: 1, 1: 1})
        assert not results[0].failed and results[0].info["x"] == 8
        failed = results[1]
        assert failed.failed and failed.truncated and not failed.terminated
        assert failed.info["level"] == GAME_A and failed.obs.shape == (4, 84, 84)
        assert workers.restarts == 1 and workers.pids[1] != victim and _gone(victim)
        with pytest.raises(RuntimeError, match="must be reset"):
            workers.step({1: 1})
        workers.reset({1: GAME_A2})
        info = workers.step({1: 1})[1].info
        assert info == {"x": 4, "lives": 3, "state": "Level2", "level": GAME_A2, "contest_return": 4.0}


def test_step_async_lets_the_caller_work_while_workers_step() -> None:
    with EnvWorkers(ScriptedEnvFactory(), num_envs=2, seed=0) as workers:
        workers.reset({0: GAME_A, 1: GAME_A2})
        workers.step_async({0: 1, 1: 1})
        with pytest.raises(RuntimeError, match="twice"):
            workers.step_async({0: 1})
        results = workers.step_wait()
        assert sorted(results) == [0, 1] and results[1].info["level"] == GAME_A2
        with pytest.raises(RuntimeError, match="without step_async"):
            workers.step_wait()
        assert workers.step({0: 1})[0].info["x"] == 8


def test_worker_killed_while_idle_fails_its_next_step_and_reset_recovers() -> None:
    with EnvWorkers(ScriptedEnvFactory(), num_envs=1, seed=0) as workers:
        workers.reset({0: GAME_A})
        os.kill(workers.pids[0], signal.SIGKILL)
        time.sleep(0.2)
        assert workers.step({0: 1})[0].failed
        os.kill(workers.pids[0], signal.SIGKILL)
        time.sleep(0.2)
        assert workers.reset({0: GAME_A})[0].shape == (4, 84, 84)  # retried on a fresh worker
        assert workers.restarts == 2


def test_an_env_that_raises_stops_the_caller_naming_level_and_worker() -> None:
    with EnvWorkers(ScriptedEnvFactory(raise_at_frame=6), num_envs=2, seed=0) as workers:
        workers.reset({0: GAME_A, 1: GAME_A2})
        workers.step({0: 1})  # worker 0 at frame 4: its next step reaches frame 6 and raises
        with pytest.raises(EnvFault) as raised:
            workers.step({0: 1, 1: 1})
        message = str(raised.value)
        assert "\n" not in message
        assert str(GAME_A) in message and "env worker 0" in message
        assert "RuntimeError: scripted fault at frame 6" in message
        assert "Traceback" in raised.value.worker_traceback
        assert workers.restarts == 0, "a fault of the env is not a death: no restart"


def test_hung_worker_times_out_instead_of_hanging() -> None:
    with EnvWorkers(ScriptedEnvFactory(hang_at_frame=6), num_envs=2, seed=0, timeout_s=1.5) as workers:
        workers.reset({0: GAME_A, 1: GAME_A})
        workers.step({1: 1})  # worker 1 is at frame 4, worker 0 at frame 0
        start = time.monotonic()
        results = workers.step({0: 1, 1: 1})  # worker 1 hangs at its frame 6
        assert 1.4 < time.monotonic() - start < 10
        assert results[1].failed and "no answer" in results[1].info["failure"]
        assert not results[0].failed and results[0].info["x"] == 4
        assert workers.restarts == 1
        workers.reset({1: GAME_A})
        assert workers.step({1: 1})[1].info["x"] == 4


def test_atexit_hook_and_repeated_close() -> None:
    workers = EnvWorkers(ScriptedEnvFactory(), num_envs=1, seed=0)
    pid = workers.pids[0]
    workers.close()
    workers.close()
    assert _gone(pid)


@pytest.fixture(scope="module")
def two_games(test_integration: TestIntegration) -> tuple[TestIntegration, TestIntegration]:
    """The session's test game plus a second game in the same custom-integrations folder."""
    return test_integration, build_test_integration(test_integration.path, "SonicTestGameB-Genesis-v0")


@pytest.mark.slow
def test_emulator_workers_switch_levels_rebuild_games_and_survive_kills(two_games: tuple) -> None:
    first, second = two_games
    a0, a1, a2 = first.levels[:3]
    factory = first.env_builder()
    with EnvWorkers(factory, num_envs=2, seed=1) as workers:
        obs = workers.reset({0: a0, 1: a1})
        for step in range(25):
            results = workers.step({0: step % 7, 1: (step + 3) % 7})
            assert all(r.reward == 4.0 and not r.done for r in results.values())
        obs = workers.reset({0: a2, 1: a0})
        assert workers.step({0: 1, 1: 1})[0].info["level"] == a2
        os.kill(workers.pids[0], signal.SIGKILL)
        results = workers.step({0: 1, 1: 1})
        assert results[0].failed and not results[1].failed and results[1].info["level"] == a0
        obs = workers.reset({0: a1})
        assert workers.step({0: 2})[0].info["level"] == a1
        with pytest.raises(LevelError, match="no state 'Nope'"):
            workers.reset({1: Level(first.game, "Nope")})
    second_factory = second.env_builder()
    with EnvWorkers(second_factory, num_envs=1, seed=1) as workers:
        workers.reset({0: first.levels[0]})
        obs = workers.reset({0: second.levels[2]})  # another game: the worker builds a new emulator
        assert workers.step({0: 1})[0].info["level"] == second.levels[2]
    local = make_env(second.levels[2], backend="retro", seed=0)
    try:
        np.testing.assert_array_equal(local.reset()[0], obs[0])
    finally:
        local.close()


@pytest.mark.slow
def test_emulator_workers_are_reproducible(test_integration: TestIntegration) -> None:
    def run() -> list[np.ndarray]:
        with EnvWorkers(test_integration.env_builder(), num_envs=2, seed=7) as workers:
            workers.reset({0: test_integration.levels[0], 1: test_integration.levels[0]})
            frames = []
            for step in range(40):
                results = workers.step({0: step % 7, 1: step % 7})
                frames += [results[0].obs, results[1].obs]
            return frames

    first, second = run(), run()
    assert all(np.array_equal(a, b) for a, b in zip(first, second, strict=True))
    assert not all(np.array_equal(a, b) for a, b in zip(first[::2], first[1::2], strict=True))
