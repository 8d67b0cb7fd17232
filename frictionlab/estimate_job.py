"""One log's estimate: read the log, pick the method, run the estimator, write the file.

The one code path of ``frictionlab estimate`` and of every task of ``frictionlab batch``
(:mod:`frictionlab.fleet`), so that a fleet's estimates equal the single-log command's
bit for bit and a change of the method selection reaches both.  The configs come in as
loaded records (:class:`EstimateConfigs`), not file names: a worker of a cluster is
sent the records, it need not see the files.

An :class:`Estimators` holds the estimators of a process (or thread), one per method,
each created once -- the C library verified and loaded once -- and reset before every
log; without one, :func:`estimate_log` creates the estimator and closes it after the
log, as the single-log command does.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from frictionlab.estimates import write_estimate
from frictionlab.io.channels import ChannelMap
from frictionlab.io.ingest import load_measurements, refuse_implausible
from frictionlab.models.parameters import ObserverGains, VehicleParameters
from frictionlab.runtime.api import EstimateResult, Estimator, create_estimator, resolve_method
from frictionlab.runtime.codegen import BuildInfo
from frictionlab.runtime.settings import EKFSettings, EstimatorSettings
from frictionlab.runtime.step import step_kind


@dataclass(frozen=True)
class EstimateConfigs:
    """Everything an estimate depends on besides the log.

    Parameters
    ----------
    vehicle, gains, settings : the vehicle, observer gains and estimator settings
    ekf : the EKF's noise settings for the EKF methods (``ekf``, ``force``); None: the
        packaged ``estimator/ekf``
    backend : ``"c"`` (the generated library) or ``"casadi"``
    build_dir : build folder of the C backend (None: the cache, keyed by the build hash)
    build_dirs : build folder per step kind (``integrated``, ``ekf``, ``ekf_force``),
        taking precedence over ``build_dir`` (a fleet worker's verified builds)
    """

    vehicle: VehicleParameters
    gains: ObserverGains
    settings: EstimatorSettings
    ekf: EKFSettings | None = None
    backend: str = "c"
    build_dir: Path | None = None
    build_dirs: Mapping[str, Path] = field(default_factory=dict)

    def build_folder(self, method: str) -> Path | None:
        """The build folder for ``method`` (None: the cache)."""
        return self.build_dirs.get(step_kind(method), self.build_dir)


class Estimators:
    """The estimators of one thread, by method: each created on first use, then reset
    before every log (:meth:`Estimator.reset`), so that a log's estimate does not depend
    on the logs before it.  Not thread-safe: one per thread.  Close it (or use ``with``).
    """

    def __init__(self, configs: EstimateConfigs) -> None:
        self.configs = configs
        self._open: dict[str, Estimator] = {}

    def get(self, method: str) -> Estimator:
        """The estimator of ``method``, at its initial memory."""
        est = self._open.get(method)
        if est is None:
            c = self.configs
            est = create_estimator(c.vehicle, c.gains, c.settings, backend=c.backend,
                                   build_dir=c.build_folder(method), method=method,
                                   ekf_settings=c.ekf)
            self._open[method] = est
        else:
            est.reset()
        return est

    def close(self) -> None:
        """Release every estimator (their libraries)."""
        for est in self._open.values():
            est.close()
        self._open.clear()

    def __enter__(self) -> Estimators:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class EstimateOutcome:
    """What :func:`estimate_log` did.

    Attributes
    ----------
    result : the estimate
    method : the method that ran (the requested one, or its fallback:
        :func:`frictionlab.runtime.api.resolve_method`)
    path : the estimate file written
    backend : ``"c"`` or ``"casadi"``
    build : the C build used (None on the ``casadi`` backend)
    read_s, run_s, write_s : wall time [s] of reading the log, running the estimator and
        writing the file (creating an estimator, a build perhaps, is in none of them)
    """

    result: EstimateResult
    method: str
    path: Path
    backend: str
    build: BuildInfo | None
    read_s: float
    run_s: float
    write_s: float

    @property
    def n_samples(self) -> int:
        """Samples estimated."""
        return len(self.result.t)


def estimate_log(log: str | os.PathLike[str], out: str | os.PathLike[str],
                 configs: EstimateConfigs, *, method: str | None = None,
                 channel_map: ChannelMap | str | os.PathLike[str] | None = None,
                 estimators: Estimators | None = None,
                 notify: Callable[[str], object] | None = None,
                 before_write: Callable[[], object] | None = None,
                 fsync: bool = True) -> EstimateOutcome:
    """Estimate mu over one log and write the estimate file (CSV or Parquet by suffix).

    Parameters
    ----------
    log : a measurement file (``.csv``, ``.parquet``, ``.mf4``), read by
        :func:`frictionlab.io.ingest.load_measurements`
    out : the estimate file (:func:`frictionlab.estimates.write_estimate`)
    configs : the configs and the build folders
    method : the method asked for (None: ``integrated``); the log's columns may turn it
        into its fallback (:func:`~frictionlab.runtime.api.resolve_method`)
    channel_map : a channel map, a map file or packaged map name, or None
    estimators : the caller's estimators (reused, reset before the log); None: one is
        created for this log and closed afterwards
    notify : receives each notice of the method selection (default: ignored)
    before_write : called just before the file is written (a last check of ``out``)
    fsync : sync the estimate file before it is renamed into place
        (:func:`frictionlab.estimates.write_estimate`)

    Python warnings of reading and estimating (data quality, the glitch gate) are issued
    as they happen; the caller records or prints them.

    Raises
    ------
    UserInputError
        A log, channel map or config that cannot be used (one line naming it).
    FrictionlabFailure
        A build that failed or whose library was modified.
    """
    if estimators is None:
        with Estimators(configs) as own:
            return estimate_log(log, out, configs, method=method, channel_map=channel_map,
                                estimators=own, notify=notify, before_write=before_write,
                                fsync=fsync)
    t0 = time.perf_counter()
    ingested = load_measurements(log, channel_map, require=("any",))
    t_read = time.perf_counter() - t0
    chosen, notes = resolve_method(method, list(ingested.log))
    refuse_implausible(ingested, (chosen,))  # a failed cross-check of a needed column
    for note in notes:
        if notify is not None:
            notify(note)
    est = estimators.get(chosen)
    t0 = time.perf_counter()
    result = est.run(ingested.log, ingested.quality)
    t_run = time.perf_counter() - t0
    if before_write is not None:
        before_write()
    t0 = time.perf_counter()
    path = write_estimate(result, out, fsync=fsync)
    return EstimateOutcome(result, chosen, path, est.backend, est.build, t_read, t_run,
                           time.perf_counter() - t0)
