"""Writing logs: :func:`write_log`, atomically, as CSV or Parquet."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from frictionlab.io.output_files import atomic_file
from frictionlab.io.record import Log, LogError, log_format

__all__ = ["write_log"]


def _table(log: Log) -> pa.Table:
    return pa.table({name: pa.array(log[name], type=pa.float64()) for name in log})


def _write_csv(log: Log, f: IO[bytes]) -> None:
    f.write((",".join(log) + "\n").encode("ascii"))
    # pyarrow formats float64 as the shortest decimal that round-trips exactly
    # (like repr(float), but "150" for 150.0); tests check bit-exactness.
    pacsv.write_csv(_table(log), f, write_options=pacsv.WriteOptions(include_header=False))


def _write_parquet(log: Log, f: IO[bytes]) -> None:
    pq.write_table(_table(log), f)


def write_log(log: Log | Mapping[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write a log atomically as CSV or Parquet.

    Parameters
    ----------
    log : Log or Mapping[str, array_like]
        Canonical columns (a mapping is checked as by :meth:`Log.from_columns`).
    path : str or Path
        Destination; the extension (``.csv`` or ``.parquet``) selects the format.
        The directory must exist.

    Returns
    -------
    Path
        `path`.

    Raises
    ------
    LogError
        On an unsupported extension or invalid columns (nothing is written).
    OSError
        If the file cannot be written; a previous file at `path` is then left
        untouched and no temporary file remains.

    Notes
    -----
    Columns are written in canonical order, only those present, as float64:
    CSV with a header line and, for each value, the shortest decimal that reads
    back as the same float64 (``0.1``, ``150``, ``1e-7``, ``nan``, ``-inf``),
    ``\\n`` line ends; Parquet with float64 columns.
    The data go to a temporary file in the destination directory, which is
    synced and then renamed over `path` (:func:`os.replace`), so `path` is
    never half-written. A new file gets mode 0644; an existing file keeps its mode.
    """
    path = Path(path)
    fmt = log_format(path)
    if not isinstance(log, Log):
        try:
            log = Log.from_columns(log)
        except LogError as exc:
            raise exc.at(path) from None
    with atomic_file(path, "wb", new_mode=0o644) as f:  # temp file removed on any failure
        if fmt == "csv":
            _write_csv(log, f)
        else:
            _write_parquet(log, f)
    return path
