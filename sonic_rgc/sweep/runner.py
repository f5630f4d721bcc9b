"""One run of a sweep, the same under every launcher: train (fresh or resumed), then evaluate.

Everything happens in real subprocesses of ``sys.executable -m sonic_rgc.cli.train`` /
``sonic_rgc.cli.evaluate``; their output goes to ``runs/<name>/sweep.log``. Whatever is already on
disk is not redone, so calling this again after a crash picks up where the run stopped.

Every subprocess is started through a :class:`Stop`, which is how a sweep stops when told (SIGINT or
SIGTERM, see :func:`stop_on_signals`): no new subprocess starts, the running ones are asked to stop
(SIGINT: the trainer and the evaluator stop cleanly and stay resumable) and their process groups are
killed if they have not within ``STOP_GRACE_S``.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import IO, Any

import sonic_rgc
from sonic_rgc.rundir import RunDir
from sonic_rgc.sweep.spec import RunSpec, SweepPlan
from sonic_rgc.sweep.status import DiskState, EvalJob, disk_state, eval_jobs

TAIL_LINES = 20
"""Lines of a failed run's log kept in status.json."""


@dataclass(frozen=True)
class RunTask:
    """Everything one run needs (picklable, so a Ray worker can execute it)."""

    sweep_dir: Path
    plan: SweepPlan
    run: RunSpec
    torch_threads: int | None = None
    """--torch-threads for the trainer (and OMP_NUM_THREADS for evaluation); None: their defaults."""
    restart_interrupted: bool = False
    """Train an interrupted run afresh (--force) instead of resuming it (see SweepConfig)."""


@dataclass(frozen=True)
class RunResult:
    """How a run ended: done, failed or interrupted (stopped by a signal to the sweep), with the
    seconds spent and, if it failed, why."""

    name: str
    state: str
    seconds: float
    skipped: bool = False
    error: str | None = None


STOP_GRACE_S = 20.0
"""How long a subprocess asked to stop (SIGINT) may take before its process group is killed."""

GROUP_LINGER_S = 2.0
"""How long what is left of a finished subprocess's process group may take to exit by itself before
it is killed: the env workers of a killed trainer exit within a fraction of a second, and the resource
tracker then removes the shared memory the trainer left (a kill would leave it in /dev/shm)."""

PR_SET_PDEATHSIG = 1
"""Linux prctl option: the signal a process gets when its parent dies."""


def _load_prctl() -> Callable[..., int] | None:
    """libc's prctl, loaded here rather than in the forked child; None where there is none (not Linux)."""
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _load_prctl()


def _die_with(parent: int) -> None:
    """(In a new child, before exec.) Have the kernel send the child SIGTERM when ``parent`` dies, so a
    sweep killed by SIGKILL or the OOM killer leaves no trainer behind; ``parent`` is checked again
    after, in case it died first. The signal comes when the *thread* that started the child ends, so
    the thread must wait for the child (:meth:`Stop.running` does)."""
    if _PRCTL is not None:
        _PRCTL(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:
            os._exit(1)


class StopRequested(Exception):
    """A subprocess was not started because the sweep is stopping (internal: the run reports it as
    interrupted)."""


class Stop:
    """A request to stop, and the subprocesses it stops: those started by :meth:`running`.

    :meth:`request` may be called from a signal handler, so it only records the signal and sets events;
    a watcher thread (started with the first subprocess) sends each running subprocess SIGINT, waits up
    to ``grace_s`` (a second request cuts the wait short) and kills the process groups still there.
    Each subprocess leads its own process group (its env workers and fork server are in it), so the
    terminal's Ctrl-C reaches the sweep alone and the sweep decides how its children stop.
    """

    def __init__(self, grace_s: float = STOP_GRACE_S) -> None:
        self.grace_s = grace_s
        self.signum: int | None = None
        """The signal that asked for the stop (None: not requested)."""
        self._requested = threading.Event()
        self._hurry = threading.Event()
        self._lock = threading.Lock()
        self._children: set[subprocess.Popen[Any]] = set()
        self._watcher: threading.Thread | None = None

    @property
    def requested(self) -> bool:
        return self._requested.is_set()

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signum).name if self.signum is not None else "none"

    @property
    def exit_status(self) -> int:
        """The shell's status for a process ended by the signal (130 for SIGINT, 143 for SIGTERM)."""
        return 128 + (self.signum or 0)

    def request(self, signum: int = signal.SIGINT) -> None:
        """Stop: start nothing more, stop the running subprocesses; called again, kill them now."""
        if self._requested.is_set():
            self._hurry.set()
            return
        self.signum = signum
        self._requested.set()

    @contextlib.contextmanager
    def running(self, cmd: list[str], **kwargs: Any) -> Iterator[subprocess.Popen[Any]]:
        """``cmd`` (``subprocess.Popen`` arguments) as the leader of a new process group that dies with
        this process (Linux), waited for at the end of the block, after which what is left of its
        group (the workers of a killed trainer) is given ``GROUP_LINGER_S`` to exit, then killed.
        Raises StopRequested instead of starting it once a stop is requested."""
        parent = os.getpid()
        # no terminal input: a process group other than the terminal's would be stopped reading it
        kwargs.setdefault("stdin", subprocess.DEVNULL)
        with self._lock:
            if self.requested:
                raise StopRequested(f"{shlex.join(cmd)}: not started, stopping ({self.signal_name})")
            proc = subprocess.Popen(cmd, process_group=0, preexec_fn=lambda: _die_with(parent), **kwargs)
            self._children.add(proc)
            if self._watcher is None:
                self._watcher = threading.Thread(target=self._watch, name="sweep-stop", daemon=True)
                self._watcher.start()
        try:
            yield proc
        except KeyboardInterrupt:  # how Ray cancels the task running this: stop the child before leaving
            self.request(signal.SIGINT)
            raise
        finally:
            proc.wait()
            with self._lock:
                self._children.discard(proc)
            if proc.stdout is not None:
                proc.stdout.close()
            deadline = time.monotonic() + GROUP_LINGER_S
            while _group_exists(proc.pid) and time.monotonic() < deadline:
                time.sleep(0.05)
            _kill_group(proc.pid)

    def _watch(self) -> None:
        self._requested.wait()
        with self._lock:
            for proc in self._children:
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGINT)
        self._hurry.wait(self.grace_s)
        with self._lock:
            for proc in self._children:
                _kill_group(proc.pid)


def _group_exists(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # a member under another user: still there
        pass
    return True


def _kill_group(pgid: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, signal.SIGKILL)


@contextlib.contextmanager
def stop_on_signals(grace_s: float = STOP_GRACE_S) -> Iterator[Stop]:
    """A :class:`Stop` that SIGINT and SIGTERM request while the block runs (in the main thread; the
    previous handlers are put back after). A command checks ``stop.requested`` at the end and exits
    with ``stop.exit_status``."""
    stop = Stop(grace_s)

    def handler(signum: int, _frame: FrameType | None) -> None:
        stop.request(signum)

    previous = {signum: signal.signal(signum, handler) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


def package_root() -> Path:
    """The folder holding the imported ``sonic_rgc`` package (the repository root when not installed)."""
    return Path(sonic_rgc.__file__).resolve().parents[1]


def subprocess_env(torch_threads: int | None) -> dict[str, str]:
    """This process's environment, with the package importable and the thread count applied."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(package_root()), env.get("PYTHONPATH")]))
    env["PYTHONUNBUFFERED"] = "1"
    if torch_threads is not None:
        env.setdefault("OMP_NUM_THREADS", str(torch_threads))
    return env


class RunLog:
    """Appends to ``runs/<name>/sweep.log`` (never overwrites it: each attempt's commands and output
    follow the earlier ones), keeping the last lines for the error report.

    The trainer treats a folder holding only this log (and the lock) as empty, and ``--force`` keeps
    it, so the log can be open before the trainer creates the run.
    """

    def __init__(self, root: Path) -> None:
        self.root = root
        self.path = RunDir(root).sweep_log
        self.tail: collections.deque[str] = collections.deque(maxlen=TAIL_LINES)
        self.file: IO[str] | None = None

    def write(self, text: str) -> None:
        self.tail.extend(text.splitlines())
        if self.file is None:
            self.root.mkdir(parents=True, exist_ok=True)
            # line-buffered: a sweep killed mid-run keeps its log up to the last line
            self.file = open(self.path, "a", buffering=1, encoding="utf-8")  # noqa: SIM115
        self.file.write(text)

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None


def train_command(task: RunTask, state: DiskState) -> list[str]:
    """train.py arguments: --resume for an interrupted run (unless the task restarts those), else a
    fresh run (forced over a husk or a restarted run)."""
    root = task.run.root(task.sweep_dir)
    base = [sys.executable, "-m", "sonic_rgc.cli.train"]
    if state is DiskState.INTERRUPTED and not task.restart_interrupted:
        return [*base, "--resume", str(root)]
    plan, run = task.plan, task.run
    cmd = [*base, "--split", run.split, *run.spec().train_args(), "--seed", str(run.seed)]
    cmd += ["--total-steps", str(plan.total_steps), "--run-dir", str(root)]
    if state in (DiskState.EMPTY, DiskState.INTERRUPTED):
        cmd.append("--force")
    if plan.curve_points:
        cmd += ["--checkpoint-interval-steps", str(plan.checkpoint_interval_steps)]
        cmd += ["--keep-checkpoints", str(plan.curve_points)]
    if task.torch_threads is not None:
        cmd += ["--torch-threads", str(task.torch_threads)]
    return [*cmd, *plan.train_args]


def eval_command(task: RunTask, job: EvalJob) -> list[str]:
    """evaluate.py arguments for one evaluation job."""
    source = job.checkpoint if job.checkpoint is not None else task.run.root(task.sweep_dir)
    return [
        *(sys.executable, "-m", "sonic_rgc.cli.evaluate", str(source)),
        *("--levels", job.levels, "--episodes", str(task.plan.eval_episodes), "--out-dir", str(job.out_dir)),
        *task.plan.eval_args,
    ]


def _call(cmd: list[str], log: RunLog, cwd: Path, env: dict[str, str], stop: Stop) -> int:
    """Run ``cmd`` (through ``stop``), streaming its output into the log; its exit status."""
    log.write(f"[sweep] {time.strftime('%Y-%m-%d %H:%M:%S')} $ {shlex.join(cmd)}\n")
    pipe = {"stdout": subprocess.PIPE, "stderr": subprocess.STDOUT, "text": True, "errors": "replace"}
    with stop.running(cmd, cwd=cwd, env=env, **pipe) as proc:
        assert proc.stdout is not None
        for line in proc.stdout:
            log.write(line)
    log.write(f"[sweep] exit status {proc.returncode}\n")
    return proc.returncode


def execute_run(task: RunTask, stop: Stop | None = None) -> RunResult:
    """Bring one run to done (train, then evaluate), skipping what is on disk; never raises for a
    failing subprocess: the result says what failed, with the end of its log. Once ``stop`` is
    requested nothing more starts and the run ends ``interrupted`` unless it got done."""
    stop = Stop() if stop is None else stop
    started = time.monotonic()
    name, curve_points = task.run.name, task.plan.curve_points
    root = task.run.root(task.sweep_dir)
    state = disk_state(task.sweep_dir, task.run, curve_points)
    if state is DiskState.DONE:
        return RunResult(name, "done", 0.0, skipped=True)
    env = subprocess_env(task.torch_threads)
    log = RunLog(root)
    error = None
    try:
        if state is not DiskState.TRAINED and _call(
            train_command(task, state), log, task.sweep_dir, env, stop
        ):
            error = "training failed"
        for job in [] if error else eval_jobs(root, curve_points):
            if not job.is_done() and _call(eval_command(task, job), log, task.sweep_dir, env, stop):
                error = f"evaluation {job.out_dir.name} failed"
                break
        if error is None and disk_state(task.sweep_dir, task.run, curve_points) is not DiskState.DONE:
            error = "the commands succeeded but the run's DONE marker or evaluation results are missing"
    except StopRequested:
        error = "interrupted"
    except OSError as exc:
        error = f"could not run the commands: {exc}"
    finally:
        if error is not None and stop.requested:
            error = f"interrupted ({stop.signal_name}); run the sweep again to resume it"
        if error is not None:
            log.write(f"[sweep] {error}\n")
        log.close()
    seconds = time.monotonic() - started
    if error is None:
        return RunResult(name, "done", seconds)
    if stop.requested:
        return RunResult(name, "interrupted", seconds, error=error)
    return RunResult(name, "failed", seconds, error="\n".join(log.tail))
