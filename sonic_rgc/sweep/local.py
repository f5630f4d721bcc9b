"""The local launcher: a pool of ``max_parallel`` threads, each driving one run's subprocesses.

Threads are enough: the work happens in the train/evaluate subprocesses, a thread only waits on them.
"""

from __future__ import annotations

import concurrent.futures
from collections.abc import Callable, Sequence
from typing import TypeVar

from sonic_rgc.sweep.runner import RunResult, Stop, execute_run

Task = TypeVar("Task")


def launch_local(
    tasks: Sequence[Task],
    max_parallel: int,
    on_result: Callable[[RunResult], None],
    execute: Callable[[Task], RunResult] = execute_run,
    on_start: Callable[[Task], None] | None = None,
    stop: Stop | None = None,
) -> None:
    """Execute ``tasks``, at most ``max_parallel`` at once; ``on_result`` is called as each finishes,
    ``on_start`` (from the pool's thread) as each starts. Each task is ``execute(task)``: a
    Figure 2 sweep's run by default, a controls agent for that track.

    Once ``stop`` is requested no further task starts (the pool's shutdown would otherwise start
    every queued one); the running ones end as their ``execute`` returns, which stops its subprocesses
    through the same ``stop``.
    """

    def start_and_execute(task: Task) -> RunResult | None:
        if stop is not None and stop.requested:
            return None
        if on_start is not None:
            on_start(task)
        return execute(task)

    with concurrent.futures.ThreadPoolExecutor(max_workers=max_parallel, thread_name_prefix="sweep") as pool:
        futures = [pool.submit(start_and_execute, task) for task in tasks]
        for future in concurrent.futures.as_completed(futures):
            result = future.result()
            if result is not None:
                on_result(result)
