"""``DIR/summary.parquet``: one row per input log of a fleet run.

Pinned columns, in this order (:data:`COLUMNS`): ``log`` (the path as given, or as
found in a given folder), ``status`` (``ok``, ``failed``, ``skipped``), ``n_samples``,
``seconds`` (wall time of the log's task on its worker: hashing, reading, estimating,
writing; for a skipped log, of the run that made its estimate), ``mu_hat_median`` [-],
the mode fractions ``mode_<name>`` (share of the samples in each mode of
:data:`frictionlab.runtime.modes.MODES`, 0..1) and ``message`` (the one-line error of
a failed log, else empty).  Then :data:`EXTRA_COLUMNS`: the method that ran, the
partition of its estimates, the ``mu_hat`` percentiles 5, 25, 75, 95, the times of
reading, estimating and writing [s], the warnings and notices of the log, the worker,
and the log's key (resumption).  Readers take the columns by name.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa

from frictionlab.io.output_files import atomic_file
from frictionlab.io.version import __version__
from frictionlab.runtime.modes import MODES

MODE_COLUMNS = tuple(f"mode_{m}" for m in MODES)
COLUMNS = ("log", "status", "n_samples", "seconds", "mu_hat_median", *MODE_COLUMNS, "message")
"""The pinned columns, in this order."""
EXTRA_COLUMNS = ("method", "partition", "mu_hat_p05", "mu_hat_p25", "mu_hat_p75",
                 "mu_hat_p95", "read_s", "run_s", "write_s", "notes", "worker", "key")
"""Columns after the pinned ones."""

_STRING = ("log", "status", "message", "method", "partition", "notes", "worker", "key")
SCHEMA = pa.schema([(c, pa.string() if c in _STRING else
                     pa.int64() if c == "n_samples" else pa.float64())
                    for c in COLUMNS + EXTRA_COLUMNS],
                   metadata={b"frictionlab": json.dumps({"kind": "fleet-summary",
                                                         "version": __version__}).encode()})
"""The summary's Arrow schema (strings, ``n_samples`` int64, the rest float64)."""


def summary_table(rows: Sequence[dict]) -> pa.Table:
    """The summary of ``rows`` (a failed log's numbers are null; ``n_samples`` 0)."""
    cols = {}
    for field in SCHEMA:
        c = field.name
        if c in _STRING:
            cols[c] = pa.array([str(r.get(c) or "") for r in rows], pa.string())
        elif c == "n_samples":
            cols[c] = pa.array([int(r.get(c) or 0) for r in rows], pa.int64())
        else:
            vals = [r.get(c) for r in rows]
            cols[c] = pa.array([None if v is None or not np.isfinite(v) else float(v)
                                for v in vals], pa.float64())
    return pa.table(cols, schema=SCHEMA)


def write_summary(rows: Sequence[dict], path: str | os.PathLike[str]) -> Path:
    """Write ``summary.parquet`` atomically."""
    import pyarrow.parquet as pq

    with atomic_file(path, "wb") as fh:
        pq.write_table(summary_table(rows), fh)
    return Path(path)


def read_summary(path: str | os.PathLike[str]) -> pa.Table:
    """A summary written by :func:`write_summary`."""
    import pyarrow.parquet as pq

    return pq.read_table(path)
