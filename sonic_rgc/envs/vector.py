"""N environments in N subprocesses (stable-retro allows one emulator per process).

The trainer tells each worker the level of its next episode at reset and steps any subset of the
workers at once; the workers run in parallel and the call returns when all of them answered. A
worker that dies (emulator crash, killed process) or stops answering is restarted and its step is
reported as ``failed`` with the episode ended, so the trainer discards that episode instead of
hanging or silently losing it. An env that raises inside ``reset`` or ``step`` is not a death: a
restart would only raise again, so the call raises (an EnvFault naming the level and the worker).
A worker ends itself when the process that started it dies, even by SIGKILL (see ``_watch_parent``).
"""

from __future__ import annotations

import atexit
import multiprocessing as mp
import os
import pickle
import select
import threading
import time
import traceback
import weakref
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from multiprocessing import shared_memory
from multiprocessing.connection import Connection, wait
from typing import Any

import cv2
import gymnasium as gym
import numpy as np

from sonic_rgc.errors import EnvFault, SonicRgcError, check_choice, check_positive_int
from sonic_rgc.levels import Level
from sonic_rgc.seeding import derive_seed

EnvBuilder = Callable[[Level, int], gym.Env]
"""What builds a worker's env: a picklable ``(level, seed) -> env`` such as ``sonic_rgc.envs.EnvFactory``."""


@dataclass(frozen=True)
class StepResult:
    """One worker's answer to a step. ``failed``: the worker died or hung; discard the episode."""

    obs: np.ndarray
    reward: float
    terminated: bool
    truncated: bool
    info: dict[str, Any]
    failed: bool = False

    @property
    def done(self) -> bool:
        """Whether the episode ended (the worker then waits for a reset)."""
        return self.terminated or self.truncated


def worker_seed(seed: int, index: int, generation: int, build: int) -> int:
    """Seed of the ``build``-th env of worker ``index`` in its ``generation``-th process."""
    return derive_seed(seed, "worker", index, generation, build)


TRANSPORTS = ("shm", "pipe")
"""How step observations travel from a worker to the caller: ``shm`` writes them into an array
shared with the caller (one per worker) and sends only the rest of the step through the pipe;
``pipe`` pickles them through it (see ``scripts/bench.py transport`` for what each costs)."""


class _SharedObs:
    """The caller's end of one worker's shared observation array, sized from the worker's reset
    observation. The caller creates and unlinks it, so a killed worker leaks nothing."""

    def __init__(self, like: np.ndarray) -> None:
        self._shm = shared_memory.SharedMemory(create=True, size=max(1, like.nbytes))
        self._array: np.ndarray | None = np.ndarray(like.shape, like.dtype, buffer=self._shm.buf)
        self.spec = (self._shm.name, like.shape, like.dtype.str)
        """What the worker needs to attach: name, shape, dtype."""

    def fits(self, obs: np.ndarray) -> bool:
        return self._array is not None and obs.shape == self._array.shape and obs.dtype == self._array.dtype

    def read(self) -> np.ndarray:
        """A copy of the worker's last observation (the worker overwrites the array at its next step)."""
        assert self._array is not None
        return self._array.copy()

    def release(self) -> None:
        self._array = None
        self._shm.close()
        self._shm.unlink()


class _WorkerObs:
    """The worker's end of its shared observation array (absent until the caller sends ``attach``)."""

    def __init__(self) -> None:
        self._shm: shared_memory.SharedMemory | None = None
        self._array: np.ndarray | None = None

    def attach(self, spec: tuple[str, tuple[int, ...], str]) -> None:
        """Map the caller's array; if that fails, observations keep travelling through the pipe."""
        self.close()
        name, shape, dtype = spec
        try:
            self._shm = shared_memory.SharedMemory(name=name)
        except OSError:
            return
        self._array = np.ndarray(shape, np.dtype(dtype), buffer=self._shm.buf)

    def put(self, obs: Any) -> Any:
        """Write ``obs`` into the shared array and return None, or return ``obs`` for the pipe when
        there is no array or it does not fit."""
        array = self._array
        fits = array is not None and isinstance(obs, np.ndarray) and obs.shape == array.shape
        if not fits or obs.dtype != array.dtype:
            return obs
        array[...] = obs
        return None

    def close(self) -> None:
        if self._shm is not None:
            self._array = None
            self._shm.close()
            self._shm = None


PARENT_POLL_S = 0.5
"""How often a worker without pidfds (not Linux >= 5.3) checks that its caller is alive."""


def _watch_parent(caller: int) -> None:
    """End this worker as soon as process ``caller`` (the trainer that started it) exits.

    A worker notices a closed pipe only when it reads it, not while it builds or steps an env, and a
    parent-death signal would not do: under ``forkserver`` the worker's parent is the fork server,
    which lives as long as any worker holds its pipe. So when the trainer is SIGKILLed (an OOM kill)
    its workers, and with them the fork server and the resource tracker, would outlive it. A daemon
    thread waits on a pidfd of the caller (it becomes readable when the caller exits, reaped or not),
    or polls its pid where pidfds are missing, and exits the process.
    """
    try:
        pidfd: int | None = os.pidfd_open(caller)
    except ProcessLookupError:
        os._exit(1)
    except (AttributeError, OSError):
        pidfd = None

    def watch() -> None:
        if pidfd is not None:
            select.select([pidfd], [], [])
        else:
            while _is_alive(caller):
                time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="env-worker-watchdog", daemon=True).start()


def _is_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, under another user
        pass
    return True


def _worker_main(
    conn: Connection, factory: EnvBuilder, seed: int, index: int, generation: int, caller: int
) -> None:
    """Serve ``reset``/``step``/``close`` commands; build a new env when the game changes; exit with
    ``caller``, the process that started this worker."""
    _watch_parent(caller)
    cv2.setNumThreads(1)  # one worker per core: OpenCV's own thread pool would only oversubscribe
    env: gym.Env | None = None
    game: str | None = None
    builds = 0
    shared_obs = _WorkerObs()
    try:
        while True:
            try:
                command, payload = conn.recv()
            except EOFError:
                return
            if command == "close":
                return
            if command == "attach":  # no answer: the step that follows answers
                shared_obs.attach(payload)
                continue
            try:
                if command == "reset":
                    level, episode_seed = payload
                    if env is None or game != level.game:
                        if env is not None:
                            env.close()
                            env = None
                        env = factory(level, worker_seed(seed, index, generation, builds))
                        game = level.game
                        builds += 1
                        obs, _ = env.reset(seed=episode_seed)
                    else:
                        obs, _ = env.reset(seed=episode_seed, options={"level": level})
                    conn.send(("ok", obs))
                elif command == "step":
                    assert env is not None
                    obs, reward, terminated, truncated, info = env.step(payload)
                    obs = shared_obs.put(obs)
                    conn.send(("ok", (obs, float(reward), bool(terminated), bool(truncated), info)))
            except Exception as error:
                conn.send(("error", _portable(error, command)))
    except (BrokenPipeError, KeyboardInterrupt):
        return
    finally:
        shared_obs.close()
        if env is not None:
            env.close()


@dataclass(frozen=True)
class _EnvRaised:
    """What a worker sends back when its env raised: a project error travels as itself (its message
    is for the user); any other exception as its type, message and traceback text."""

    command: str
    error: SonicRgcError | None
    summary: str
    traceback_text: str


def _portable(error: Exception, command: str) -> _EnvRaised:
    text = "".join(traceback.format_exception(error))
    first_line = (str(error).strip().splitlines() or [""])[0]
    summary = f"{type(error).__name__}: {first_line}" if first_line else type(error).__name__
    project = error if isinstance(error, SonicRgcError) else None
    if project is not None:
        try:
            pickle.loads(pickle.dumps(project))
        except Exception:
            project = None
    return _EnvRaised(command, project, summary, text)


def env_fault(raised: _EnvRaised, index: int, level: Level | None) -> SonicRgcError:
    """The error that stops the run when worker ``index``'s env raised on ``level``."""
    if raised.error is not None:
        return raised.error
    fault = EnvFault(
        f"the environment raised in {raised.command} on level {level} (env worker {index}): "
        f"{raised.summary}; this is a fault of the environment, not a crash, so the run stops"
    )
    fault.worker_traceback = raised.traceback_text
    return fault


class _WorkerDied(Exception):
    """The worker process exited, broke its pipe or did not answer in time."""


class EnvWorkers:
    """``num_envs`` subprocess workers, each with one env built by ``env_builder``.

    ``start_method`` is ``forkserver`` (or ``spawn``): never a plain fork of a process that may
    have imported torch. ``timeout_s`` bounds every reset/step wait; a worker over it is killed
    and restarted.
    """

    def __init__(
        self,
        env_builder: EnvBuilder,
        num_envs: int,
        seed: int,
        *,
        start_method: str = "forkserver",
        timeout_s: float = 120.0,
        transport: str = "shm",
    ) -> None:
        check_positive_int("num_envs", num_envs)
        check_choice("start_method", start_method, ("forkserver", "spawn"))
        self.transport = check_choice("transport", transport, TRANSPORTS)
        self._shared: list[_SharedObs | None] = [None] * num_envs
        self._attached = [False] * num_envs
        self._ctx = mp.get_context(start_method)
        self._builder = env_builder
        self._seed = seed
        self.num_envs = num_envs
        self.timeout_s = timeout_s
        self._procs: list[Any] = [None] * num_envs
        self._conns: list[Connection | None] = [None] * num_envs
        self._generations = [0] * num_envs
        self._levels: list[Level | None] = [None] * num_envs
        self._last_obs: list[np.ndarray | None] = [None] * num_envs
        self._needs_reset = [True] * num_envs
        self._in_flight: tuple[list[int], list[int]] | None = None
        self.restarts = 0
        """How many times a dead or hung worker was restarted."""
        self._closed = False
        for index in range(num_envs):
            self._start(index)
        atexit.register(_close_at_exit, weakref.ref(self))

    @property
    def pids(self) -> list[int]:
        """Process ids of the workers (for monitoring, and tests that kill one)."""
        return [proc.pid for proc in self._procs]

    def _start(self, index: int) -> None:
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(
            target=_worker_main,
            args=(child, self._builder, self._seed, index, self._generations[index], os.getpid()),
            name=f"env-worker-{index}",
            daemon=True,
        )
        proc.start()
        child.close()
        self._procs[index] = proc
        self._conns[index] = parent
        self._needs_reset[index] = True
        self._attached[index] = False

    def _restart(self, index: int) -> None:
        self._kill(index)
        self._generations[index] += 1
        self.restarts += 1
        self._start(index)

    def _kill(self, index: int) -> None:
        proc, conn = self._procs[index], self._conns[index]
        if conn is not None:
            conn.close()
        if proc is not None:
            if proc.is_alive():
                proc.kill()
            proc.join(timeout=5)
        self._procs[index] = None
        self._conns[index] = None

    def _gather(self, indices: list[int]) -> dict[int, tuple[str, Any] | _WorkerDied]:
        """Wait for one answer from each of ``indices``; a dead or silent worker gets _WorkerDied."""
        answers: dict[int, tuple[str, Any] | _WorkerDied] = {}
        owner: dict[Any, int] = {self._conns[i]: i for i in indices}
        owner.update({self._procs[i].sentinel: i for i in indices})
        deadline = time.monotonic() + self.timeout_s
        while len(answers) < len(indices):
            waiting = [i for i in indices if i not in answers]
            handles = [self._conns[i] for i in waiting] + [self._procs[i].sentinel for i in waiting]
            ready = wait(handles, max(0.0, deadline - time.monotonic()))
            if not ready:
                answers.update({i: _WorkerDied(f"no answer within {self.timeout_s:g} s") for i in waiting})
                break
            for handle in ready:
                index = owner[handle]
                if index in answers:
                    continue
                conn = self._conns[index]
                if conn.poll():
                    try:
                        answers[index] = conn.recv()
                    except (EOFError, OSError):
                        answers[index] = _WorkerDied("its pipe closed")
                elif handle is not conn:
                    answers[index] = _WorkerDied(f"its process exited (code {self._procs[index].exitcode})")
        return answers

    def _send(self, index: int, message: tuple[str, Any]) -> bool:
        try:
            self._conns[index].send(message)
        except (BrokenPipeError, OSError):
            return False
        return True

    def reset(
        self, assignments: Mapping[int, Level], seeds: Mapping[int, int] | None = None
    ) -> dict[int, np.ndarray]:
        """Reset the given workers in parallel, each on its level; returns their first observations.

        ``seeds`` reseeds the env of some workers at this reset (``env.reset(seed=...)``: the sticky
        actions' draws), so two episodes with the same seed, level and actions play alike; the others
        continue their env's random stream. A worker whose env is of another game rebuilds it. A
        worker that dies during reset is restarted and retried once; an env that raises stops the
        caller with the project error it raised, or an EnvFault naming the level and the worker.
        """
        self._check_open()
        indices = self._indices(assignments)
        seeds = dict(seeds or {})
        result: dict[int, np.ndarray] = {}
        for attempt in range(2):
            died = [i for i in indices if not self._send(i, ("reset", (assignments[i], seeds.get(i))))]
            answers = self._gather([i for i in indices if i not in died])
            retry = list(died)
            errors = []
            for index, answer in sorted(answers.items()):
                if isinstance(answer, _WorkerDied):
                    retry.append(index)
                    continue
                status, payload = answer
                if status == "error":
                    errors.append(env_fault(payload, index, assignments[index]))
                    continue
                result[index] = payload
                self._levels[index] = assignments[index]
                self._last_obs[index] = payload
                self._share(index, payload)
                self._needs_reset[index] = False
            for index in retry:
                self._restart(index)
            if errors:
                raise errors[0]
            if not retry:
                return result
            if attempt == 1:
                raise SonicRgcError(
                    f"env workers {sorted(retry)} died twice while resetting; see their stderr"
                )
            indices = retry
        return result

    def step(self, actions: Mapping[int, int]) -> dict[int, StepResult]:
        """Step the given workers in parallel; a worker whose episode ended must be reset first."""
        self.step_async(actions)
        return self.step_wait()

    def step_async(self, actions: Mapping[int, int]) -> None:
        """Send the actions and return at once; the workers emulate while the caller works (e.g. the
        learner's update). Collect the results with :meth:`step_wait`."""
        self._check_open()
        if self._in_flight is not None:
            raise RuntimeError("step_async called twice without step_wait")
        indices = self._indices(actions)
        waiting = [i for i in indices if self._needs_reset[i]]
        if waiting:
            raise RuntimeError(f"env workers {waiting} must be reset before stepping (their episode ended)")
        for index in indices:
            self._attach(index)
        died = [i for i in indices if not self._send(i, ("step", int(actions[i])))]
        self._in_flight = (indices, died)

    def _share(self, index: int, obs: np.ndarray) -> None:
        """Give worker ``index`` a shared array that fits ``obs`` (a new one if the shape changed)."""
        if self.transport != "shm" or not isinstance(obs, np.ndarray):
            return
        shared = self._shared[index]
        if shared is not None and shared.fits(obs):
            return
        if shared is not None:
            shared.release()
        self._shared[index] = _SharedObs(obs)
        self._attached[index] = False

    def _attach(self, index: int) -> None:
        """Tell a worker that has not mapped its shared array yet to map it (before its step)."""
        shared = self._shared[index]
        if shared is not None and not self._attached[index]:
            self._attached[index] = self._send(index, ("attach", shared.spec))

    def step_wait(self) -> dict[int, StepResult]:
        """The results of the last :meth:`step_async`, by worker index."""
        if self._in_flight is None:
            raise RuntimeError("step_wait called without step_async")
        indices, died = self._in_flight
        self._in_flight = None
        answers: dict[int, Any] = {i: _WorkerDied("the pipe closed") for i in died}
        answers.update(self._gather([i for i in indices if i not in died]))
        faults = [
            env_fault(answers[i][1], i, self._levels[i])
            for i in indices
            if not isinstance(answers[i], _WorkerDied) and answers[i][0] == "error"
        ]
        if faults:
            raise faults[0]
        results = {}
        for index in indices:
            answer = answers[index]
            if isinstance(answer, _WorkerDied):
                reason = str(answer)
                self._restart(index)
                info = {"level": self._levels[index], "failure": reason}
                results[index] = StepResult(self._last_obs[index], 0.0, False, True, info, failed=True)
                continue
            obs, reward, terminated, truncated, info = answer[1]
            if obs is None:  # written into the shared array
                obs = self._shared[index].read()
            self._last_obs[index] = obs
            self._needs_reset[index] = terminated or truncated
            results[index] = StepResult(obs, reward, terminated, truncated, info)
        return results

    def _indices(self, mapping: Mapping[int, Any]) -> list[int]:
        indices = sorted(mapping)
        bad = [i for i in indices if not 0 <= i < self.num_envs]
        if bad:
            raise SonicRgcError(f"no env workers {bad}: indices run from 0 to {self.num_envs - 1}")
        return indices

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("EnvWorkers is closed")

    def close(self) -> None:
        """Stop every worker (ask, then kill what does not exit); idempotent."""
        if self._closed:
            return
        self._closed = True
        for index in range(self.num_envs):
            if self._conns[index] is not None:
                self._send(index, ("close", None))
        for index in range(self.num_envs):
            proc = self._procs[index]
            if proc is not None:
                proc.join(timeout=5)
            self._kill(index)
        for index, shared in enumerate(self._shared):
            if shared is not None:
                shared.release()
                self._shared[index] = None

    def __enter__(self) -> EnvWorkers:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            self.close()


def _close_at_exit(ref: weakref.ref[EnvWorkers]) -> None:
    workers = ref()
    if workers is not None:
        workers.close()
