"""How a fleet run's logs are grouped into Dask tasks (guided self-scheduling, bounded
by count and by bytes).  No Dask here: the ``batch`` command reads the defaults for
its help without importing the fleet extra."""

from __future__ import annotations

import os
from collections.abc import Sequence

from frictionlab.fleet.inputs import LogJob

MAX_LOGS_PER_TASK = 64
"""Most logs in one task.  Each task costs the scheduler and the client a few ms of CPU
(its states, messages, the result); on a local cluster they share the cores with the
workers, so that one log per task (10-25 ms of work for a 10-s log) kept two workers
at 1.5-1.6x one (bench/fleet.py, docs/fleet.md "Speed").  A task is also bounded by
the size of its files (:data:`MAX_TASK_BYTES`), which is the bound that applies to
logs longer than a few seconds."""
MAX_TASK_BYTES = 4 << 20
"""Most bytes of log files in one task (at least one log): about 0.15 s of work for
the short simulated logs of ``bench/fleet.py`` (23 of 180 kB as Parquet, 11 as CSV),
so that a killed worker loses little and the last tasks still balance; a 1-hour log
(about 50 MB as Parquet) is a task of its own.  Half the client's and scheduler's CPU
per log of eight logs per task (0.2 against 0.4 ms, bench/fleet.py)."""
TAIL_TASKS_PER_THREAD = 2
"""Tasks per worker thread of the logs that remain, below which tasks get smaller (down
to one log): the workers finish together instead of one of them waiting for another's
last large task.  Two: a worker thread holds two tasks at a time (the one it runs and
the next, Dask's ``worker-saturation``), so each task is at most half of what remains
per thread.  300 logs on two threads, at most eight per task: 44 tasks, the last four
of one log (four per thread, rounded down, gave 57, the last 15 of one log; a task
costs the client and the scheduler 2-5 ms of CPU, see :data:`MAX_LOGS_PER_TASK`)."""



def task_sizes(n_logs: int, n_threads: int, max_logs: int = MAX_LOGS_PER_TASK,
               log_bytes: Sequence[int] | None = None,
               max_bytes: int = MAX_TASK_BYTES) -> list[int]:
    """Logs per task, in submission order (guided self-scheduling).

    Each task takes the remaining logs divided by ``TAIL_TASKS_PER_THREAD * n_threads``,
    rounded up, at most ``max_logs``, and with ``log_bytes`` no more logs than fit in
    ``max_bytes`` of files (at least one): large tasks while many logs remain, smaller
    ones towards the end, down to one log.

    Parameters
    ----------
    n_logs : logs of the run
    n_threads : worker threads of the cluster (at least one is assumed)
    max_logs : most logs in a task (1: one task per log)
    log_bytes : the size [bytes] of each log's file, in submission order (0 where it is
        not known: the file is only on the workers, or missing)
    max_bytes : most bytes of files in a task

    Returns
    -------
    list of int
        Sizes summing to ``n_logs``.
    """
    per = TAIL_TASKS_PER_THREAD * max(1, n_threads)
    sizes, left, i = [], n_logs, 0
    while left > 0:
        size = max(1, min(max_logs, -(-left // per)))
        if log_bytes is not None:
            total, fit = 0, 0
            while fit < size and (fit == 0 or total + log_bytes[i + fit] <= max_bytes):
                total += log_bytes[i + fit]
                fit += 1
            size = fit
        sizes.append(size)
        left -= size
        i += size
    return sizes


def file_bytes(job: LogJob) -> int:
    """Size of a log's file as this process sees it, 0 if it cannot (the workers read the
    file; it may be on their file system only)."""
    try:
        return os.stat(job.path).st_size
    except OSError:
        return 0


__all__ = ["MAX_LOGS_PER_TASK", "MAX_TASK_BYTES", "TAIL_TASKS_PER_THREAD", "file_bytes",
           "task_sizes"]
