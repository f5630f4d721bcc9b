"""The Ray launcher: one Ray task per run, on a local cluster started here or on an existing one.

Each task executes :func:`sonic_rgc.sweep.runner.execute_run` on the worker node it is placed on, so
the sweep directory must be on a file system every node sees at the same path (and so must the
repository, when sonic-rgc is not installed on the nodes: the tasks get its folder on PYTHONPATH).
The driver (this process) gathers the results as they finish and keeps status.json.

A local cluster started here listens on the loopback interface only: an unauthenticated Ray cluster
reachable from the network runs any job sent to it. Ray binds its servers (GCS, raylet, workers,
runtime-env agent) to the node's IP, and on Linux it resolves even 127.0.0.1 to the machine's network
address unless its switch for single-machine clusters (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, what Ray
does on macOS and Windows) is off; :func:`launch_ray` sets it for the cluster it starts and refuses to go
on if the node still came up on another address. Joining a cluster (``address``) uses that cluster as
its operator configured it.
"""

from __future__ import annotations

import importlib
import os
import time
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any, TypeVar

from sonic_rgc.errors import ConfigError, SonicRgcError
from sonic_rgc.sweep.runner import RunResult, Stop, execute_run, package_root

Task = TypeVar("Task")


def import_ray() -> ModuleType:
    """Ray, imported only when the Ray launcher is chosen."""
    try:
        return importlib.import_module("ray")
    except ImportError:
        raise ConfigError(
            "--launcher ray needs Ray, which is not installed: pip install -e .[ray] "
            "(or use --launcher local)"
        ) from None


def worker_env() -> dict[str, str]:
    """Environment variables of the Ray workers: the package importable (installed or not)."""
    path = os.pathsep.join(filter(None, [str(package_root()), os.environ.get("PYTHONPATH")]))
    return {"PYTHONPATH": path}


LOCAL_ONLY_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
"""Ray's switch for multi-machine clusters; "0" makes the node use 127.0.0.1 (Ray reads it at import)."""


def start_local_cluster(*, num_cpus: int, runtime_env: dict[str, object]) -> ModuleType:
    """``ray.init`` a single-machine cluster whose every server listens on 127.0.0.1; returns ``ray``.

    The switch is in the environment before Ray is imported (the servers Ray spawns inherit it) and is
    also applied to an already imported Ray; a node that still reports another address is shut down
    with an error rather than left reachable from the network.
    """
    previous = os.environ.get(LOCAL_ONLY_ENV)
    os.environ[LOCAL_ONLY_ENV] = "0"
    try:
        ray = import_ray()
        constants = importlib.import_module("ray._private.ray_constants")
        constants.ENABLE_RAY_CLUSTER = False  # read at call time by Ray's node-IP lookup
        ray.init(
            num_cpus=num_cpus,
            include_dashboard=False,
            dashboard_host="127.0.0.1",
            runtime_env=runtime_env,
            log_to_driver=False,
        )
    finally:
        if previous is None:
            os.environ.pop(LOCAL_ONLY_ENV, None)
        else:
            os.environ[LOCAL_ONLY_ENV] = previous
    node_ip = ray.util.get_node_ip_address()
    if node_ip != "127.0.0.1":
        ray.shutdown()
        raise SonicRgcError(
            f"the local Ray cluster came up on {node_ip}, not on 127.0.0.1 only (this Ray version, "
            f"{getattr(ray, '__version__', '?')}, ignores {LOCAL_ONLY_ENV}=0), so it was shut down rather "
            "than left reachable from the network; use --launcher local, or start a cluster you have "
            "secured yourself and pass --ray-address"
        )
    return ray


STOP_POLL_S = 0.5
"""How often the driver, waiting on its Ray tasks, checks whether it was told to stop."""

STOP_MARGIN_S = 10.0
"""How long past the stop's grace the driver waits for its cancelled tasks before shutting Ray down
(which kills their workers; their subprocesses die with them)."""


def _sweep_run_name(task: Any) -> str:
    return task.run.name


def launch_ray(
    tasks: Sequence[Task],
    *,
    address: str | None,
    max_parallel: int,
    cpus_per_run: int,
    gpus_per_run: float,
    on_result: Callable[[RunResult], None],
    execute: Callable[[Task], RunResult] = execute_run,
    name: Callable[[Task], str] = _sweep_run_name,
    on_start: Callable[[Task], None] | None = None,
    stop: Stop | None = None,
) -> None:
    """Execute ``tasks`` as Ray tasks of ``cpus_per_run`` CPUs and ``gpus_per_run`` GPUs each.

    ``address`` None starts a local cluster of ``max_parallel * cpus_per_run`` CPUs (so at most
    ``max_parallel`` runs at once); otherwise the cluster at ``address`` decides how many run at once.
    Each task is ``execute(task)`` (a Figure 2 sweep's run by default; the controls track passes its
    agents); a Ray task that dies is reported as a failed ``RunResult`` named ``name(task)``.

    On a local cluster the driver hands Ray at most ``max_parallel`` tasks at a time, one as another
    ends, and calls ``on_start`` as it does; on a cluster of your own every task is queued at once and
    the cluster places them, so the driver cannot tell when one starts and ``on_start`` is not called.

    Once ``stop`` is requested no task is handed to Ray any more and the running ones are cancelled
    (``ray.cancel``: a KeyboardInterrupt in the task, on which the runner stops its subprocess); a
    cancelled task is reported ``interrupted``. The driver waits for them a bounded time.
    """
    runtime_env = {"env_vars": worker_env()}
    try:
        if address is None:
            ray = start_local_cluster(num_cpus=max_parallel * cpus_per_run, runtime_env=runtime_env)
        else:
            ray = import_ray()
            ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"connect to the Ray cluster at {address!r}" if address else "start a local Ray cluster"
        raise SonicRgcError(
            f"could not {where}: {exc}; check --ray-address (auto on a cluster node)"
        ) from None
    try:
        remote = ray.remote(num_cpus=cpus_per_run, num_gpus=gpus_per_run, max_retries=0)(execute)
        queue = list(tasks)
        window = max_parallel if address is None else len(queue)
        pending: dict[Any, Task] = {}
        deadline: float | None = None
        while queue or pending:
            if stop is not None and stop.requested and deadline is None:
                queue.clear()
                for ref in pending:
                    ray.cancel(ref)
                deadline = time.monotonic() + stop.grace_s + STOP_MARGIN_S
            while queue and len(pending) < window:
                task = queue.pop(0)
                if on_start is not None and address is None:
                    on_start(task)
                pending[remote.remote(task)] = task
            if deadline is not None and (not pending or time.monotonic() > deadline):
                break
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=STOP_POLL_S)
            if not ready:
                continue
            task = pending.pop(ready[0])
            try:
                result = ray.get(ready[0])
            except ray.exceptions.TaskCancelledError:
                result = RunResult(name(task), "interrupted", 0.0, error="its Ray task was cancelled")
            except ray.exceptions.RayError as exc:
                result = RunResult(name(task), "failed", 0.0, error=f"the Ray task failed: {exc}")
            on_result(result)
        for task in pending.values():  # still running past the deadline: shutting Ray down ends them
            on_result(RunResult(name(task), "interrupted", 0.0, error="its Ray task did not stop in time"))
    finally:
        ray.shutdown()
