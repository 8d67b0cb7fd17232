"""A worker plugin for the fleet tests: kill a worker once, while it runs a given task.

Kept apart from the test module: Dask pickles the plugin by reference, so the workers
import this module (found on the sys.path they inherit), which imports nothing heavy.
"""

from __future__ import annotations

import os

from distributed import WorkerPlugin


class KillOnce(WorkerPlugin):
    """``os._exit`` the worker (as ``kill -9`` would) when the task of log ``index`` (its
    key ends in ``-<index>``) starts executing, the first time only (``flag`` is created
    then, holding the worker's process id)."""

    def __init__(self, flag: str, index: int) -> None:
        self.flag, self.index = flag, index

    def transition(self, key, start, finish, **kwargs) -> None:
        if finish != "executing" or str(key).rsplit("-", 1)[-1] != str(self.index):
            return
        try:
            fd = os.open(self.flag, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        os._exit(1)
