"""The local launcher: a pool of ``max_parallel`` threads, each driving one run's subprocesses.

Threads are enough: the work happens in the train/evaluate subprocesses, a thread only waits on them.
"""

from __future__ import annotations

import concurrent.futures
from collections.abc import Callable, Sequence

from sonic_rgc.sweep.runner import RunResult, RunTask, execute_run


def launch_local(tasks: Sequence[RunTask], max_parallel: int, on_result: Callable[[RunResult], None]) -> None:
    """Execute ``tasks``, at most ``max_parallel`` at once; ``on_result`` is called as each finishes."""
    with concurrent.futures.ThreadPoolExecutor(max_workers=max_parallel, thread_name_prefix="sweep") as pool:
        futures = [pool.submit(execute_run, task) for task in tasks]
        for future in concurrent.futures.as_completed(futures):
            on_result(future.result())
