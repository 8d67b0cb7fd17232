"""The client side of a fleet run: builds, tasks, progress, summary and report.

:func:`run_batch` takes a ``dask.distributed`` client (of a local cluster or an existing
scheduler), ships the run to the workers (:class:`~frictionlab.fleet.worker.FleetPlugin`),
submits the logs as tasks of a few logs each (:func:`task_sizes`) and collects each log's
summary row as its task finishes.  Faults:

- a log that cannot be estimated fails alone: its row says ``failed`` with the one-line
  error (:func:`frictionlab.fleet.tasks.process_log` never raises for a log);
- a worker that dies mid-run loses only the logs it was running: Dask's scheduler
  hands their task to another worker (up to ``distributed.scheduler.allowed-failures``
  times, default 3); the logs of a task that failed so are submitted again one task
  each, so that only the log that kills its workers is ``failed`` (with that reason);
  every finished log's estimate is already on disk with its record (the task run again
  finds it);
- a rerun with the same inputs skips the logs already done (their record's key), so an
  interrupted run resumes.
"""

from __future__ import annotations

import contextlib
import logging
import secrets
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cloudpickle
import dask
from distributed import LocalCluster, as_completed

from frictionlab.estimate_job import EstimateConfigs
from frictionlab.fleet.builds import package_build, prepare_builds
from frictionlab.fleet.grouping import (  # noqa: F401 - re-exported
    MAX_LOGS_PER_TASK,
    MAX_TASK_BYTES,
    TAIL_TASKS_PER_THREAD,
    file_bytes,
    task_sizes,
)
from frictionlab.fleet.inputs import LogJob
from frictionlab.fleet.report import write_fleet_report
from frictionlab.fleet.summary import write_summary
from frictionlab.fleet.tasks import RunSpec, run_key
from frictionlab.fleet.worker import FleetPlugin, run_task, task_rows
from frictionlab.io.channels import ChannelMap

log = logging.getLogger(__name__)

GATHER_INTERVAL = 0.5
"""Least time [s] between two fetches of finished tasks' rows during a run: the rows of
the tasks finished meanwhile are fetched together when a task finishes this long after
the last fetch (the progress bar's update interval); the run's last rows, and a task
whose workers died, at once.  One fetch is a round trip to each worker holding rows."""
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}
"""Dask settings of a local cluster (:func:`local_cluster`).  Dask's defaults sample each
worker's stack every 10 ms (the dashboard's profile), check each process's event loop
every 20 ms and its CPU and memory every 0.5 s: an idle cluster of two workers took 13 %
of a core (the client and scheduler 4-6 %, each worker 3-5 %), 1-2 % with these, on the
cores that the workers share with the client and the scheduler.  The memory limits
(spill, pause, restart) are checked every 1 s instead of 0.1 s (each nanny, in the
client's process, reads its worker's memory through a new ``psutil.Process`` each time):
an idle cluster of two workers took 1.0-1.1 % of a core instead of 2.3-2.4 % in the
client and scheduler, 0.4 % instead of 0.9-1.0 % in each worker."""


KEEP_FREED_MEMORY = "MALLOC_TRIM_THRESHOLD_"
"""The environment variable a local cluster's workers are started without.  Dask's
nanny sets it to 64 KiB (``distributed.nanny.pre-spawn-environ``), so that glibc gives
freed memory back to the system at once -- for workers that hold large, short-lived
arrays.  A fleet worker holds one log at a time (0.2 MB here) and allocates and frees
buffers of the same sizes for every log: with the setting they were fresh pages each
time, 130 page faults a log, also because glibc then keeps its ``mmap`` threshold at
128 KiB (the estimator's arrays of a log of more than about 1260 samples came from
``mmap`` each time); without it, 3-7 (docs/fleet.md "Speed")."""


def local_cluster(n_workers: int) -> LocalCluster:
    """A local Dask cluster for a fleet run: ``n_workers`` processes of one thread each
    (the estimator and the readers hold the GIL in parts), with
    :data:`LOCAL_CLUSTER_CONFIG`, the nanny's environment for the workers without
    :data:`KEEP_FREED_MEMORY` (the rest as configured: one BLAS and OpenMP thread), the
    dashboard on a free local port (8787 may be another cluster's) and Dask's own log
    messages at ERROR."""
    environ = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ",
                                                default={}).items()
               if k != KEEP_FREED_MEMORY}
    settings = {**LOCAL_CLUSTER_CONFIG, "distributed.nanny.pre-spawn-environ": environ}
    with dask.config.set(settings):  # the nannies keep it for restarted workers
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)


@dataclass(frozen=True)
class BatchOutcome:
    """A finished fleet run.

    Attributes
    ----------
    rows : the summary rows, in the order of the logs
    seconds : wall time of the tasks, from the first submission to the last result [s]
    setup_s : wall time of the builds and of shipping them before that [s]
    client_cpu_s : CPU time of this process meanwhile (the client and, on a local
        cluster, the scheduler) [s]
    summary, report : the files written
    """

    rows: tuple[dict, ...]
    seconds: float
    setup_s: float
    client_cpu_s: float
    summary: Path
    report: Path

    def count(self, status: str) -> int:
        """Logs of a status (``ok``, ``failed``, ``skipped``)."""
        return sum(r["status"] == status for r in self.rows)

    @property
    def samples(self) -> int:
        """Samples estimated in this run (``ok`` logs)."""
        return sum(int(r.get("n_samples") or 0) for r in self.rows if r["status"] == "ok")


class _Progress:
    """Logs done / failed and samples per second on stderr (tqdm; silent off a terminal)."""

    def __init__(self, total: int, enabled: bool | None) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=total, unit="log", desc="batch", file=sys.stderr,
                         disable=(not enabled) if enabled is not None else None,
                         dynamic_ncols=True)
        self._t0 = time.perf_counter()
        self._failed = self._skipped = self._samples = 0

    def update(self, rows: Sequence[dict]) -> None:
        """Count the rows of logs just done (one refresh for all)."""
        if not rows:
            return
        for row in rows:
            self._failed += row["status"] == "failed"
            self._skipped += row["status"] == "skipped"
            if row["status"] == "ok":
                self._samples += int(row.get("n_samples") or 0)
        rate = self._samples / max(time.perf_counter() - self._t0, 1e-9)
        self._bar.set_postfix_str(f"failed {self._failed}, skipped {self._skipped}, "
                                  f"{rate:.3g} samples/s", refresh=False)
        self._bar.update(len(rows))

    def close(self) -> None:
        self._bar.close()


def _lost(job: LogJob, exc: BaseException) -> dict:
    """The row of a log whose task did not return (its workers died, or Dask failed)."""
    name = type(exc).__name__
    if name == "KilledWorker":
        why = ("the workers running it died each time (distributed.scheduler.allowed-"
               "failures); it may need more memory than a worker has")
    else:
        why = f"{name}: {' '.join(str(exc).split())}"
    return {"log": job.given, "partition": f"log={job.partition}", "status": "failed",
            "message": f"failed: {why}"}


def _gather(client, batch: list) -> list:
    """The results of finished futures, in order; a future that erred (a task whose
    workers died) or was cancelled gives its exception instead.  A future not finished
    now (its result was lost with its worker, and the task runs again) is waited for."""
    done = [f for f in batch if f.status == "finished"]
    results = dict(zip(done, client.gather(done), strict=True))
    out: list = []
    for f in batch:
        if f in results:
            out.append(results[f])
            continue
        try:
            exc = f.exception()  # waits for the future
            out.append(exc if exc is not None else f.result())
        except Exception as exc:  # cancelled, or erred meanwhile
            out.append(exc)
    return out


def run_batch(jobs: Sequence[LogJob], out: Path, configs: EstimateConfigs, client, *,
              method: str | None = None, channel_map: ChannelMap | None = None,
              progress: bool | None = None, facts: Sequence[tuple[str, str]] = (),
              max_logs_per_task: int = MAX_LOGS_PER_TASK) -> BatchOutcome:
    """Estimate every log of ``jobs`` on the cluster of ``client``; write the summary and
    the report into ``out``.

    Parameters
    ----------
    jobs : the logs (:func:`frictionlab.fleet.inputs.log_jobs`)
    out : the run folder (prepared by the caller: :func:`prepare_output_folder`, kind
        ``fleet``); estimates go to ``out/estimates/log=<partition>/``
    configs : the configs; ``configs.build_dir`` is the requested method's build folder
    client : a ``distributed.Client``
    method : the method asked for (None: ``integrated``)
    channel_map : the loaded channel map, or None
    progress : show the progress bar (None: only on a terminal)
    facts : lines for the report's header (configs, cluster)
    max_logs_per_task : most logs in one task (:func:`task_sizes`; 1: one task per log)

    Raises
    ------
    FrictionlabFailure
        A build that cannot be made (no compiler) or a modified library on the client.
    """
    t_setup = time.perf_counter()
    builds = prepare_builds(configs, method)
    packages = tuple(package_build(kind, b) for kind, b in builds.items())
    key = run_key({k: b.manifest["build_key"] for k, b in builds.items()}, method,
                  channel_map, configs.backend)
    estimates = (out / "estimates").resolve()
    estimates.mkdir(parents=True, exist_ok=True)
    run_id = secrets.token_hex(4)
    spec = RunSpec(configs, method, channel_map, str(estimates), key, packages, run_id)
    plugin = f"frictionlab-fleet-{run_id}"
    client.register_plugin(FleetPlugin(cloudpickle.dumps(spec)), name=plugin)
    rows: list[dict | None] = [None] * len(jobs)
    bar = _Progress(len(jobs), progress)
    t0, cpu0 = time.perf_counter(), time.process_time()
    setup_s = t0 - t_setup
    try:
        threads = sum(client.nthreads().values())
        groups, i0 = [], 0
        for size in task_sizes(len(jobs), threads, max_logs_per_task,
                               [file_bytes(job) for job in jobs]):
            groups.append(tuple(range(i0, i0 + size)))
            i0 += size
        # a task's key ends in the index of its first log
        keys = [f"frictionlab-log-{run_id}-{g[0]}" for g in groups]
        futures = dict(zip(client.map(run_task, [tuple(jobs[i] for i in g) for g in groups],
                                      [plugin] * len(groups), key=keys, pure=False),
                           groups, strict=True))
        pending = as_completed(futures)
        held: list = []  # finished futures whose rows are not fetched yet
        last = time.perf_counter()
        for batch in pending.batches():
            held += batch
            # one gather for all tasks finished meanwhile, at most every GATHER_INTERVAL
            # (a round trip per worker, not per task: on a small machine the client and
            # the scheduler share the cores with the workers); at once for a task that
            # failed (its logs are resubmitted) and for the run's last results
            if (pending.count() and time.perf_counter() - last < GATHER_INTERVAL
                    and all(f.status == "finished" for f in batch)):
                continue
            last = time.perf_counter()
            done_now: list[dict] = []
            for fut, result in zip(held, _gather(client, held), strict=True):
                group = futures.pop(fut)
                fut.release()
                if isinstance(result, bytes):
                    done_rows = task_rows(result)
                elif len(group) > 1:  # its workers died: each log again, in a task of its own
                    for i in group:
                        single = client.submit(run_task, (jobs[i],), plugin, pure=False,
                                               key=f"frictionlab-log1-{run_id}-{i}")
                        futures[single] = (i,)
                        pending.add(single)
                    continue
                else:
                    done_rows = [_lost(jobs[group[0]], result)]
                for i, row in zip(group, done_rows, strict=True):
                    rows[i] = row
                done_now += done_rows
            bar.update(done_now)
            held = []
    finally:
        bar.close()
        with contextlib.suppress(Exception):  # a cluster already gone: nothing to undo
            client.unregister_worker_plugin(plugin)
    seconds, client_cpu_s = time.perf_counter() - t0, time.process_time() - cpu0
    done = tuple(r for r in rows if r is not None)
    summary = write_summary(done, out / "summary.parquet")
    n_ok = sum(r["status"] == "ok" for r in done)
    samples = sum(int(r.get("n_samples") or 0) for r in done if r["status"] == "ok")
    header = [*facts,
              ("logs", f"{len(done)}: {n_ok} ok, "
                       f"{sum(r['status'] == 'skipped' for r in done)} skipped (done before), "
                       f"{sum(r['status'] == 'failed' for r in done)} failed"),
              ("time", f"{seconds:.1f} s for the tasks ({samples / max(seconds, 1e-9):.3g} "
                       f"samples/s estimated), {setup_s:.1f} s to build and ship the "
                       "estimator")]
    report = write_fleet_report(done, out / "report.html", "frictionlab fleet run", header)
    return BatchOutcome(done, seconds, setup_s, client_cpu_s, summary, report)
