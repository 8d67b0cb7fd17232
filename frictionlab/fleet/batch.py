"""The client side of a fleet run: builds, tasks, progress, summary and report.

:func:`run_batch` takes a ``dask.distributed`` client (of a local cluster or an existing
scheduler), ships the run to the workers (:class:`~frictionlab.fleet.worker.FleetPlugin`),
submits one task per log and collects each log's summary row as it finishes.  Faults:

- a log that cannot be estimated fails alone: its row says ``failed`` with the one-line
  error (:func:`frictionlab.fleet.tasks.process_log` never raises for a log);
- a worker that dies mid-run loses only the logs it was running: Dask's scheduler
  hands them to another worker (up to ``distributed.scheduler.allowed-failures`` times,
  default 3, then the log is ``failed`` with that reason); every finished log's
  estimate is already on disk with its record;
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
from distributed import as_completed

from frictionlab.estimate_job import EstimateConfigs
from frictionlab.fleet.builds import package_build, prepare_builds
from frictionlab.fleet.inputs import LogJob
from frictionlab.fleet.report import write_fleet_report
from frictionlab.fleet.summary import write_summary
from frictionlab.fleet.tasks import RunSpec, run_key
from frictionlab.fleet.worker import FleetPlugin, run_task
from frictionlab.io.channels import ChannelMap

log = logging.getLogger(__name__)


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

    def update(self, row: dict) -> None:
        self._failed += row["status"] == "failed"
        self._skipped += row["status"] == "skipped"
        if row["status"] == "ok":
            self._samples += int(row.get("n_samples") or 0)
        rate = self._samples / max(time.perf_counter() - self._t0, 1e-9)
        self._bar.set_postfix_str(f"failed {self._failed}, skipped {self._skipped}, "
                                  f"{rate:.3g} samples/s", refresh=False)
        self._bar.update(1)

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
    workers died) or was cancelled gives its exception instead."""
    done = [f for f in batch if f.status == "finished"]
    results = dict(zip(done, client.gather(done), strict=True))
    out: list = []
    for f in batch:
        if f in results:
            out.append(results[f])
            continue
        try:
            out.append(f.exception() or RuntimeError(f"task {f.status}"))
        except Exception as exc:  # cancelled: exception() itself raises
            out.append(exc)
    return out


def run_batch(jobs: Sequence[LogJob], out: Path, configs: EstimateConfigs, client, *,
              method: str | None = None, channel_map: ChannelMap | None = None,
              progress: bool | None = None, facts: Sequence[tuple[str, str]] = ()
              ) -> BatchOutcome:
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
        keys = [f"frictionlab-log-{run_id}-{i}" for i in range(len(jobs))]
        futures = {f: i for i, f in enumerate(client.map(run_task, list(jobs),
                                                         [plugin] * len(jobs), key=keys,
                                                         pure=False))}
        # the rows of all logs finished meanwhile in one gather (a round trip per worker,
        # not per log: the client shares the cores with the workers on a small machine)
        for batch in as_completed(futures).batches():
            for fut, result in zip(batch, _gather(client, batch), strict=True):
                i = futures[fut]
                row = result if isinstance(result, dict) else _lost(jobs[i], result)
                rows[i] = row
                bar.update(row)
                fut.release()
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
