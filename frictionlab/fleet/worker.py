"""The Dask side of a worker: the run's plugin and the task function.

:class:`FleetPlugin` is registered with the client once per run; Dask sends it to every
worker, also to one that joins or is restarted later (a nanny replacing a killed
worker), and runs :meth:`FleetPlugin.setup` there: the run's specification is
unpickled, every shipped C build installed and verified
(:func:`frictionlab.fleet.builds.install_build`), so that each worker thread loads the
estimator once and reuses it for all its logs (:class:`frictionlab.estimate_job.Estimators`).
A task (:func:`run_task`) is a few logs, estimated one after the other: it only gets their
:class:`~frictionlab.fleet.inputs.LogJob` (a few paths each) and returns their summary
rows (pickled, :func:`task_rows`); the logs' data never pass the scheduler.
"""

from __future__ import annotations

import pickle
import threading
from dataclasses import replace

import cloudpickle
from distributed import WorkerPlugin, get_worker

from frictionlab.errors import FrictionlabFailure, UserInputError
from frictionlab.estimate_job import Estimators
from frictionlab.fleet.builds import install_build
from frictionlab.fleet.inputs import LogJob
from frictionlab.fleet.tasks import RunSpec, process_log


class FleetPlugin(WorkerPlugin):
    """A fleet run's state on one worker.

    Parameters
    ----------
    spec : the run's :class:`~frictionlab.fleet.tasks.RunSpec`, pickled with cloudpickle
        on the client (the configs hold read-only mappings, which plain pickle refuses)
    """

    def __init__(self, spec: bytes) -> None:
        self.spec_bytes = spec
        self.spec: RunSpec | None = None
        self.error = ""
        self._local = threading.local()
        self._all: list[Estimators] = []
        self._lock = threading.Lock()

    def __getstate__(self) -> dict:
        return {"spec_bytes": self.spec_bytes}  # what a worker needs; nothing of its state

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["spec_bytes"])

    def setup(self, worker) -> None:
        """Unpickle the run and install its builds (an error is kept for the tasks)."""
        spec: RunSpec = cloudpickle.loads(self.spec_bytes)
        try:
            dirs = {p.kind: install_build(p, spec.configs) for p in spec.packages}
        except (UserInputError, FrictionlabFailure, OSError) as exc:
            self.error = f"failed: worker {worker.address}: {' '.join(str(exc).split())}"
            dirs = {}
        self.spec = replace(spec, configs=replace(spec.configs, build_dirs=dirs))

    def estimators(self) -> Estimators:
        """This thread's estimators (created on its first log)."""
        est = getattr(self._local, "estimators", None)
        if est is None:
            est = self._local.estimators = Estimators(self.spec.configs)
            with self._lock:
                self._all.append(est)
        return est

    def teardown(self, worker) -> None:
        """Release every loaded library."""
        with self._lock:
            for est in self._all:
                est.close()
            self._all.clear()


def run_task(jobs: tuple[LogJob, ...], plugin: str) -> bytes:
    """Logs on this worker, one after the other (one in memory at a time): their summary
    rows (:func:`frictionlab.fleet.tasks.process_log`, which never raises for a log),
    pickled (:func:`task_rows` reads them).

    One ``bytes`` object, not the list of dicts: Dask measures a task's result when it
    is stored and again when it is sent (``sizeof``, which samples a dict's items at
    random), 0.3 ms each time for the eight rows of a task, and a bytes object it sends
    as it is: Dask's share of a worker's CPU went from 10 % to 4 % (py-spy, docs/fleet.md
    "Speed").
    """
    worker = get_worker()
    state: FleetPlugin = worker.plugins[plugin]
    if state.error:
        rows = [{"log": job.given, "partition": f"log={job.partition}", "status": "failed",
                 "message": state.error, "worker": worker.address} for job in jobs]
    else:
        estimators = state.estimators()
        rows = [process_log(job, state.spec, estimators, worker.address) for job in jobs]
    return pickle.dumps(rows, protocol=pickle.HIGHEST_PROTOCOL)


def task_rows(result: bytes) -> list[dict]:
    """The summary rows of a finished task (the result of :func:`run_task`)."""
    rows = pickle.loads(result)  # noqa: S301 -- our own task's result, from our cluster
    if not isinstance(rows, list):
        raise FrictionlabFailure(f"a task's result holds {type(rows).__name__}, not its "
                                 "summary rows (a worker of another frictionlab version?)")
    return rows
