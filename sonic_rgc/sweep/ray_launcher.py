"""The Ray launcher: one Ray task per run, on a local cluster started here or on an existing one.

Each task executes :func:`sonic_rgc.sweep.runner.execute_run` on the worker node it is placed on, so
the sweep directory must be on a file system every node sees at the same path (and so must the
repository, when sonic-rgc is not installed on the nodes: the tasks get its folder on PYTHONPATH).
The driver (this process) gathers the results as they finish and keeps status.json.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable, Sequence
from types import ModuleType

from sonic_rgc.errors import ConfigError, SonicRgcError
from sonic_rgc.sweep.runner import RunResult, RunTask, execute_run, package_root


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


def launch_ray(
    tasks: Sequence[RunTask],
    *,
    address: str | None,
    max_parallel: int,
    cpus_per_run: int,
    gpus_per_run: float,
    on_result: Callable[[RunResult], None],
) -> None:
    """Execute ``tasks`` as Ray tasks of ``cpus_per_run`` CPUs and ``gpus_per_run`` GPUs each.

    ``address`` None starts a local cluster of ``max_parallel * cpus_per_run`` CPUs (so at most
    ``max_parallel`` runs at once); otherwise the cluster at ``address`` decides how many run at once.
    """
    ray = import_ray()
    runtime_env = {"env_vars": worker_env()}
    try:
        if address is None:
            ray.init(
                num_cpus=max_parallel * cpus_per_run,
                include_dashboard=False,
                runtime_env=runtime_env,
                log_to_driver=False,
            )
        else:
            ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"connect to the Ray cluster at {address!r}" if address else "start a local Ray cluster"
        raise SonicRgcError(
            f"could not {where}: {exc}; check --ray-address (auto on a cluster node)"
        ) from None
    try:
        remote = ray.remote(num_cpus=cpus_per_run, num_gpus=gpus_per_run, max_retries=0)(execute_run)
        pending = {remote.remote(task): task for task in tasks}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            task = pending.pop(ready[0])
            try:
                result = ray.get(ready[0])
            except ray.exceptions.RayError as exc:
                result = RunResult(task.run.name, "failed", 0.0, error=f"the Ray task failed: {exc}")
            on_result(result)
    finally:
        ray.shutdown()
