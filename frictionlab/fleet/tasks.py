"""One task of a fleet run: one log read, estimated and written on a worker.

No Dask here (:mod:`frictionlab.fleet.worker` is the glue): :func:`process_log` is a
plain function of a :class:`LogJob`, the run's :class:`RunSpec` and the worker's
estimators, tested without a cluster.

A log's estimate goes to ``DIR/estimates/log=<partition>/part-0.parquet``
(:func:`frictionlab.estimate_job.estimate_log`, the code path of ``frictionlab
estimate``); then the partition's record :data:`RECORD` (JSON, signed: the summary row
and the log's key) says it is complete.  A rerun skips a log whose record carries the
same key -- the sha256 of the log's bytes and of the run's key (configs, method,
channel map, code; :func:`run_key`) -- and whose estimate file is the one recorded (its
size and sha256); anything else is estimated again.  Every file is written atomically;
a record is written only after its estimate file, so an interrupted task leaves a
partition that the next run redoes.  Neither is synced to the disk one by one (3 ms of a
25-ms task): a power cut may lose the last partitions written or leave an estimate
empty, and the sha256 in its record makes the next run redo those.
"""

from __future__ import annotations

import hashlib
import json
import os
import threading
import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from frictionlab.errors import FrictionlabFailure, UserInputError
from frictionlab.estimate_job import EstimateConfigs, Estimators, estimate_log
from frictionlab.estimates import ESTIMATE_COLUMNS, EXTRA_COLUMNS, mode_fractions
from frictionlab.fleet.builds import BuildPackage
from frictionlab.fleet.inputs import LogJob
from frictionlab.io.channels import ChannelMap
from frictionlab.io.input_files import check_log_file
from frictionlab.io.output_files import json_kind, sign_json, write_text_atomic
from frictionlab.io.version import __version__
from frictionlab.runtime.api import EstimateResult
from frictionlab.runtime.step import content_hash

PART = "part-0.parquet"
"""The estimate file of a partition."""
RECORD = "_frictionlab.json"
"""The record of a finished partition (a leading ``_``: dataset readers skip it)."""
RECORD_KIND = "fleet-log"

STATUSES = ("ok", "failed", "skipped")
QUANTILES = (5, 25, 50, 75, 95)
"""Percentiles of ``mu_hat`` kept per log (the report's distribution per log)."""


@dataclass(frozen=True)
class RunSpec:
    """What every task of a run shares (sent to each worker once).

    Attributes
    ----------
    configs : the configs (the worker adds its verified build folders)
    method : the method asked for (None: ``integrated``)
    channel_map : the channel map, loaded on the client (None: canonical columns)
    estimates : absolute path of ``DIR/estimates``
    key : the run's key (:func:`run_key`)
    packages : the C builds the run may need
    run_id : this run's id (a log whose record this very run wrote -- a task Dask ran
        again because the worker holding its result died -- is ``ok``, not ``skipped``)
    """

    configs: EstimateConfigs
    method: str | None
    channel_map: ChannelMap | None
    estimates: str
    key: str
    packages: tuple[BuildPackage, ...] = ()
    run_id: str = ""


def code_fingerprint_of_estimates() -> str:
    """sha256 of the sources between a log and its estimate outside ``models`` and
    ``runtime`` (those are in the build key): ``frictionlab.io``, the estimate job and
    the estimate writer.  A change there redoes a rerun's logs."""
    import frictionlab.estimate_job as job
    import frictionlab.estimates as est
    import frictionlab.io as io_pkg

    files = sorted(Path(io_pkg.__file__).parent.glob("*.py")) + [Path(job.__file__),
                                                                 Path(est.__file__)]
    digest = hashlib.sha256()
    for f in files:
        digest.update(f.name.encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()


def run_key(build_keys: dict[str, str], method: str | None,
            channel_map: ChannelMap | None, backend: str) -> str:
    """The key of a run's settings: the build keys (configs, model and runtime code,
    versions, platform), the method, the channel map, the backend, the reading and
    writing code and the estimate columns."""
    text = json.dumps({"builds": build_keys, "method": method, "backend": backend,
                       "channel_map": None if channel_map is None else
                       content_hash(replace(channel_map, source=None)),
                       "code": code_fingerprint_of_estimates(), "frictionlab": __version__,
                       "columns": list(ESTIMATE_COLUMNS + EXTRA_COLUMNS)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


_HASH_BLOCK = 1 << 16
_scratch = threading.local()
"""Each thread's read buffer for :func:`file_sha256`, made once: a buffer per call (a
1-MiB ``read``) is fresh memory each time, 70 page faults a log on a Dask worker,
whose ``MALLOC_TRIM_THRESHOLD_`` gives freed memory back to the system at once."""


def file_sha256(path: str | os.PathLike[str]) -> str:
    """sha256 of a log file's bytes (a regular file within the log size limit)."""
    check_log_file(path)
    buf = getattr(_scratch, "buf", None)
    if buf is None:
        buf = _scratch.buf = memoryview(bytearray(_HASH_BLOCK))
    digest = hashlib.sha256()
    with open(path, "rb", buffering=0) as fh:
        while n := fh.readinto(buf):
            digest.update(buf[:n])
    return digest.hexdigest()


def log_key(run: str, path: str | os.PathLike[str]) -> str:
    """The key of one log's estimate: the run's key and the log's content."""
    return hashlib.sha256(f"{run}:{file_sha256(path)}".encode()).hexdigest()


def log_stats(result: EstimateResult) -> dict:
    """``mu_hat`` percentiles (:data:`QUANTILES`) and mode fractions of an estimate."""
    stats: dict = {}
    finite = np.asarray(result.mu_hat, dtype=float)
    finite = finite[np.isfinite(finite)]
    qs = np.percentile(finite, QUANTILES) if finite.size else np.full(len(QUANTILES), np.nan)
    for q, v in zip(QUANTILES, qs, strict=True):
        stats["mu_hat_median" if q == 50 else f"mu_hat_p{q:02d}"] = float(v)
    for name, f in mode_fractions(result).items():
        stats[f"mode_{name}"] = f
    return stats


def _read_record(folder: Path) -> dict | None:
    path = folder / RECORD
    if json_kind(path) != RECORD_KIND:
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _remove_partition(folder: Path) -> None:
    """Remove the tool's own files of a partition (record first, then the estimate)."""
    for name in (RECORD, PART):
        try:
            os.unlink(folder / name)
        except FileNotFoundError:
            pass
    try:
        folder.rmdir()
    except OSError:  # not empty (a file the tool did not write) or gone
        pass


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def process_log(job: LogJob, spec: RunSpec, estimators: Estimators, worker: str = "") -> dict:
    """Estimate one log (or skip it when its partition is complete); never raises for a
    bad log.

    Returns
    -------
    dict
        The summary row (:data:`frictionlab.fleet.summary.COLUMNS`): ``status`` ``ok``,
        ``skipped`` (the record's numbers) or ``failed`` (``message`` is the one-line
        error, as ``frictionlab estimate`` prints it after ``frictionlab estimate: ``).
    """
    t0 = time.perf_counter()
    folder = Path(spec.estimates) / f"log={job.partition}"
    row: dict = {"log": job.given, "partition": f"log={job.partition}", "worker": worker}
    try:
        key = log_key(spec.key, job.path)
        row["key"] = key
        done = _read_record(folder)
        part = folder / PART
        if (done is not None and done.get("key") == key and part.is_file()
                and part.stat().st_size == done.get("part_bytes")
                and file_sha256(part) == done.get("part_sha256")):
            row.update({k: v for k, v in done.items()
                        if k not in ("key", "part_bytes", "part_sha256", "written_by", "log",
                                     "partition", "run_id")})
            ours = bool(spec.run_id) and done.get("run_id") == spec.run_id
            row.update(status="ok" if ours else "skipped", worker=worker, message="")
            return row
        if done is not None:  # an estimate of other content or settings: not valid now
            os.unlink(folder / RECORD)
        notes: list[str] = []
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            outcome = estimate_log(job.path, part, spec.configs, method=spec.method,
                                   channel_map=spec.channel_map, estimators=estimators,
                                   notify=lambda n: notes.append(f"notice: {_one_line(n)}"),
                                   fsync=False)
        notes += [f"warning: {_one_line(w.message)}" for w in caught]
        rejected = outcome.result.rejection_counts()
        if rejected:
            notes.append(f"warning: the glitch gate replaced {sum(rejected.values())} "
                         "implausible sample value(s)")
        row.update(n_samples=outcome.n_samples, method=outcome.method,
                   read_s=outcome.read_s, run_s=outcome.run_s, write_s=outcome.write_s,
                   notes=" | ".join(dict.fromkeys(notes)), **log_stats(outcome.result))
        row["seconds"] = time.perf_counter() - t0
        record = {k: v for k, v in row.items() if k not in ("worker",)}
        record.update(part_bytes=part.stat().st_size, part_sha256=file_sha256(part),
                      run_id=spec.run_id)
        # no fsync (nor of the estimate): a record lost in a crash, or one whose estimate
        # did not reach the disk (its sha256 differs), only makes the next run redo the log
        write_text_atomic(folder / RECORD,
                          json.dumps(sign_json(record, RECORD_KIND), indent=1) + "\n",
                          fsync=False)
        row.update(status="ok", message="")
        return row
    except UserInputError as exc:
        message = f"error: {_one_line(exc)}"
    except FrictionlabFailure as exc:
        message = f"failed: {_one_line(exc)}"
    except OSError as exc:
        message = (f"failed: {exc.strerror or exc}"
                   + (f": {exc.filename}" if exc.filename else ""))
    except Exception as exc:  # a bug: the log fails alone, named as one
        message = f"internal error (please report): {type(exc).__name__}: {_one_line(exc)}"
    try:
        _remove_partition(folder)  # an earlier run's estimate of this log is not valid now
    except OSError:
        pass
    row.update(status="failed", message=message, seconds=time.perf_counter() - t0)
    return row
