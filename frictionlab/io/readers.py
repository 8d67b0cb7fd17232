"""Reading logs: :func:`read_log` (canonical, validated), :func:`read_table` (raw
vendor columns, missing cells as NaN) and :func:`log_header`, for ``.csv`` and
``.parquet`` files.

Every problem with a file is reported as a :class:`~frictionlab.io.record.LogError`
naming the file, the column and the rows concerned; a file is opened only after
:func:`check_log_path` (a regular file within the size limit).

``pyarrow.compute`` and ``pyarrow.csv`` are imported by the CSV readers that use them:
a Parquet log needs neither (their import is 40-70 ms of ``frictionlab estimate``).
"""

from __future__ import annotations

import codecs
import csv
import os
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import NoReturn

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from frictionlab.io.input_files import InputFileError, check_log_file
from frictionlab.io.record import ExtraColumnsWarning, Log, LogError, log_format
from frictionlab.io.validation import first_run, rows_in_total, validate_columns
from frictionlab.models.signals import CANONICAL_COLUMNS, REQUIREMENTS, required_columns

__all__ = ["MAX_HEADER_BYTES", "TableFile", "check_log_path", "log_header", "read_log",
           "read_table"]


def _uses_of(require: str | Iterable[str]) -> tuple[str, ...]:
    uses = (require,) if isinstance(require, str) else tuple(require)
    required_columns(uses)  # ValueError on an unknown use
    return uses


def _shorten(text: str, limit: int = 40) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _classify_header(
    names: list[str], uses: tuple[str, ...], path: Path
) -> tuple[dict[str, int], list[str]]:
    """Map canonical names to header positions, list the extras, check requirements."""
    positions: dict[str, list[int]] = {}
    extras: list[str] = []
    for i, name in enumerate(names):
        if name in CANONICAL_COLUMNS:
            positions.setdefault(name, []).append(i)
        elif name not in extras:
            extras.append(name)
    for name, where in positions.items():
        if len(where) > 1:
            raise LogError(
                f"appears {len(where)} times in the header "
                f"(positions {', '.join(str(i) for i in where)})",
                path,
                column=name,
            )
    missing = [c for c in required_columns(("any", *uses)) if c not in positions]
    if missing:
        groups: dict[tuple[str, ...], list[str]] = {}
        for col in missing:
            needers = tuple(u for u in uses if u != "any" and col in REQUIREMENTS[u])
            needers = needers or ("every use",)
            groups.setdefault(needers, []).append(col)
        parts = [
            f"{', '.join(map(repr, cols))} (needed for {', '.join(needers)})"
            for needers, cols in groups.items()
        ]
        lowered = {e.lower(): e for e in extras}
        near = [f"{lowered[c.lower()]!r}" for c in missing if c.lower() in lowered]
        note = f"; column names are case-sensitive (the file has {', '.join(near)})" if near else ""
        if len(names) == 1 and any(sep in names[0] for sep in ";\t|"):
            note += "; the header has a single column: the separator must be a comma"
        listed = ", ".join(_shorten(n) or "''" for n in names[:30])
        if len(names) > 30:
            listed += f", ... ({len(names)} columns)"
        raise LogError(
            f"missing required column(s) {'; '.join(parts)}; the file has: {listed or 'nothing'}"
            + note,
            path,
            column=missing[0],
            located=False,
        )
    return {name: where[0] for name, where in positions.items()}, extras


MAX_HEADER_BYTES = 1 << 20
"""Longest CSV header line [bytes] (1 MiB: some 30 000 channel names)."""


def check_log_path(path: str | os.PathLike[str]) -> None:
    """Refuse a log path that is not a regular file within the size limit.

    See :mod:`frictionlab.io.input_files`: a missing file, a directory, a FIFO, a device
    (a symlink to ``/dev/zero``), a socket, or a file larger than
    :func:`~frictionlab.io.input_files.max_log_bytes` (4 GiB unless
    ``FRICTIONLAB_MAX_LOG_BYTES`` says otherwise).

    Raises
    ------
    LogError
        Naming the file and the problem.
    """
    try:
        check_log_file(path)
    except InputFileError as exc:
        raise LogError(exc.problem, path) from None


def _read_csv_header(path: Path) -> tuple[list[str], int]:
    """Header names (stripped) and the length in bytes of the first line (0: nothing follows)."""
    try:
        with open(path, "rb") as f:
            first = f.readline(MAX_HEADER_BYTES + 1)
    except OSError as exc:
        raise LogError(f"cannot read the file: {exc.strerror or exc}", path) from None
    if not first:
        raise LogError("the file is empty", path)
    if len(first) > MAX_HEADER_BYTES:
        raise LogError(f"the header line (line 1) is longer than {MAX_HEADER_BYTES >> 20} MiB; "
                       "is this a CSV file?", path)
    line = first.split(b"\n", 1)[0].split(b"\r", 1)[0]
    terminated = len(line) < len(first)  # else the file is a single line without a line end
    if line.startswith(codecs.BOM_UTF8):
        line = line[len(codecs.BOM_UTF8) :]
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError:
        raise LogError("the header line (line 1) is not valid UTF-8 text", path) from None
    if not text.strip():
        raise LogError("line 1 is blank; expected a header line with the column names", path)
    try:
        names = next(csv.reader([text]))
    except (csv.Error, StopIteration) as exc:
        raise LogError(f"cannot parse the header line: {exc}", path) from None
    return [name.strip() for name in names], len(first) if terminated else 0


def _diagnose_csv(path: Path, names: list[str], where: dict[str, int], exc: Exception) -> NoReturn:
    """Locate the row of a CSV parse failure reported by pyarrow, then raise."""
    n = len(names)
    row = -1
    reader = None
    try:
        with open(path, encoding="utf-8-sig", errors="surrogateescape", newline="") as f:
            reader = csv.reader(f)
            next(reader, None)
            for fields in reader:
                if not fields:  # blank line: skipped, as pyarrow does
                    continue
                row += 1
                if len(fields) != n:
                    raise LogError(
                        f"has {len(fields)} field(s), the header has {n}", path, rows=(row, row)
                    )
                for name, i in where.items():
                    try:
                        fields[i].encode("utf-8")
                    except UnicodeEncodeError:
                        raise LogError(
                            f"non-numeric value {_shorten(fields[i])!r} (not valid UTF-8)",
                            path,
                            column=name,
                            rows=(row, row),
                        ) from None
    except csv.Error as err:
        line = f" near line {reader.line_num}" if reader is not None else ""
        raise LogError(f"cannot parse the CSV{line}: {err}", path) from None
    except OSError as err:
        raise LogError(f"cannot read the file: {err.strerror or err}", path) from None
    raise LogError(f"cannot parse the CSV: {exc}", path) from None


def _first_unparsable(values: pa.Array) -> int:
    """Index of the first string that pyarrow cannot cast to float64 (bisection)."""
    import pyarrow.compute as pc

    lo, hi = 0, len(values)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        try:
            pc.cast(values.slice(lo, mid - lo), pa.float64())
        except pa.ArrowInvalid:
            hi = mid
        else:
            lo = mid
    return lo


def _arrow_read_csv(path: Path, names: list[str], where: dict[str, int],
                    first_line_bytes: int, column_type: pa.DataType,
                    **convert) -> tuple[pa.Table, list[str]]:
    """The wanted columns of a CSV (those in ``where``) read by pyarrow as
    ``column_type``, keyed ``c0, c1, ...`` by position: ``(table, keys)``.  ``convert``
    adds to pyarrow's ``ConvertOptions``; raises what pyarrow raises."""
    import pyarrow.csv as pacsv

    keys = [f"c{i}" for i in range(len(names))]
    wanted = [keys[i] for i in sorted(set(where.values()))]
    # pyarrow needs the skipped header line to fit in one block
    block_size = max(1 << 20, 2 * first_line_bytes)
    table = pacsv.read_csv(
        path,
        read_options=pacsv.ReadOptions(column_names=keys, skip_rows=1, block_size=block_size),
        convert_options=pacsv.ConvertOptions(
            column_types={k: column_type for k in wanted}, include_columns=wanted,
            strings_can_be_null=False, **convert))
    return table, keys


def _read_csv_strings(path: Path, names: list[str], where: dict[str, int],
                      first_line_bytes: int) -> tuple[pa.Table, list[str]]:
    """The wanted columns of a CSV as strings (cells are parsed and diagnosed later).

    Columns are keyed ``c0, c1, ...`` by position; raises :class:`LogError` for a file
    without data rows or one pyarrow cannot read (diagnosed by :func:`_diagnose_csv`).
    """
    if not first_line_bytes:
        raise LogError("no data rows (the file has a header only)", path)
    try:
        table, keys = _arrow_read_csv(path, names, where, first_line_bytes, pa.string())
    except (pa.ArrowException, UnicodeError, OSError, ValueError) as exc:
        _diagnose_csv(path, names, where, exc)
    if table.num_rows == 0:
        raise LogError("no data rows (the file has a header only)", path)
    return table, keys


def _read_csv(path: Path, uses: tuple[str, ...]) -> tuple[dict[str, np.ndarray], list[str]]:
    import pyarrow.compute as pc

    names, first_line_bytes = _read_csv_header(path)
    where, extras = _classify_header(names, uses, path)
    table, keys = _read_csv_strings(path, names, where, first_line_bytes)
    columns: dict[str, np.ndarray] = {}
    for name in CANONICAL_COLUMNS:
        if name not in where:
            continue
        raw = table.column(keys[where[name]]).combine_chunks()
        text = pc.utf8_trim_whitespace(raw)
        empty = pc.equal(text, "").to_numpy(zero_copy_only=False)
        if empty.any():
            first, last, total = first_run(empty)
            noun = "cell" if first == last else "cells"
            raise LogError(
                f"empty {noun}" + rows_in_total(last - first + 1, total, "empty"),
                path,
                column=name,
                rows=(first, last),
            )
        try:
            values = pc.cast(text, pa.float64())
        except pa.ArrowInvalid:
            i = _first_unparsable(text)
            cell = raw[i].as_py()
            raise LogError(
                f"non-numeric value {_shorten(cell)!r}", path, column=name, rows=(i, i)
            ) from None
        columns[name] = values.to_numpy()
    return columns, extras


def _valid(arr: pa.Array) -> np.ndarray:
    """The validity of each entry of an Arrow array as a bool array (False: null), from
    its validity bitmap."""
    if not arr.null_count:
        return np.ones(len(arr), dtype=bool)
    bits = np.unpackbits(np.frombuffer(arr.buffers()[0], dtype=np.uint8),
                         count=arr.offset + len(arr), bitorder="little")
    return bits[arr.offset:].astype(bool)


def _single_array(col: pa.ChunkedArray | pa.Array) -> pa.Array:
    """The column as one Arrow array: a column of one chunk (a Parquet file of one row
    group) as that chunk itself, since ``combine_chunks`` copies even a single chunk."""
    if not isinstance(col, pa.ChunkedArray):
        return col
    return col.chunk(0) if col.num_chunks == 1 else col.combine_chunks()


def arrow_float64(col: pa.ChunkedArray | pa.Array) -> np.ndarray:
    """A numeric Arrow column as float64 numpy values, nulls as NaN.

    Read from the Arrow buffers (shared where there are no nulls; read-only), not by
    ``to_numpy`` or ``fill_null``: pyarrow's first such call imports pandas, 0.5 s of
    ``frictionlab estimate`` on a 1-hour log that needs none of it.  A float64 column
    of one chunk is not copied at all.
    """
    arr = _single_array(col)
    if arr.type != pa.float64():
        import pyarrow.compute as pc

        arr = pc.cast(arr, pa.float64())
    if len(arr) == 0:
        return np.zeros(0)
    values = np.frombuffer(arr.buffers()[1], dtype=np.float64, count=len(arr),
                           offset=8 * arr.offset)
    if arr.null_count:
        values = values.copy()
        values[~_valid(arr)] = np.nan
    values.flags.writeable = False  # as ``to_numpy`` gave them
    return values


def _read_parquet(path: Path, uses: tuple[str, ...]) -> tuple[dict[str, np.ndarray], list[str]]:
    try:
        pfile = pq.ParquetFile(path)
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise LogError(f"not a readable Parquet file: {exc}", path) from None
    try:
        return _read_parquet_file(pfile, path, uses)
    finally:
        pfile.close()


def _read_parquet_file(
    pfile: pq.ParquetFile, path: Path, uses: tuple[str, ...]
) -> tuple[dict[str, np.ndarray], list[str]]:
    schema = pfile.schema_arrow
    names = list(schema.names)
    where, extras = _classify_header(names, uses, path)
    for name, i in where.items():
        typ = schema.field(i).type
        if not (pa.types.is_integer(typ) or pa.types.is_floating(typ)):
            raise LogError(
                f"has type {typ}; expected a numeric (float64) column", path, column=name
            )
    try:
        table = pfile.read(columns=sorted(where, key=where.__getitem__))
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise LogError(f"cannot read the Parquet data: {exc}", path) from None
    if table.num_rows == 0:
        raise LogError("no data rows", path)
    columns: dict[str, np.ndarray] = {}
    for name in CANONICAL_COLUMNS:
        if name not in where:
            continue
        col = _single_array(table.column(name))
        if col.null_count:
            first, last, total = first_run(~_valid(col))
            raise LogError(
                "missing (null) values" + rows_in_total(last - first + 1, total, "null"),
                path,
                column=name,
                rows=(first, last),
            )
        columns[name] = arrow_float64(col)
    return columns, extras


def read_log(path: str | os.PathLike[str], require: str | Iterable[str] = ("lateral",)) -> Log:
    """Read and validate a log file.

    Parameters
    ----------
    path : str or Path
        A ``.csv`` file (header line with column names, then one row per sample)
        or a ``.parquet`` file with numeric columns.
    require : str or iterable of str
        Uses the log must support (keys of
        :data:`~frictionlab.models.signals.REQUIREMENTS`); their columns must be
        present. ``t`` is always required.

    Returns
    -------
    Log
        The canonical columns of the file, as read-only float64 arrays. Other
        columns are ignored, listed in :attr:`Log.extra_columns` and reported by
        one :class:`ExtraColumnsWarning`.

    Raises
    ------
    LogError
        If the file is missing, unreadable, empty or header-only; has an
        unsupported extension; lacks a required column; has a duplicate
        canonical column, a ragged row, an empty or non-numeric cell, a
        non-finite value, time stamps that are not strictly increasing or a
        value outside the plausible range of its channel.
    ValueError
        If `require` names an unknown use.
    """
    path = Path(path)
    fmt = log_format(path)
    uses = _uses_of(require)
    check_log_path(path)
    if fmt == "csv":
        columns, extras = _read_csv(path, uses)
    else:
        columns, extras = _read_parquet(path, uses)
    validate_columns(columns, path)
    if extras:
        shown = ", ".join(repr(_shorten(e)) for e in extras[:30])
        if len(extras) > 30:
            shown += f", ... ({len(extras)} in all)"
        warnings.warn(
            f"{path}: ignoring non-canonical column(s) {shown}",
            ExtraColumnsWarning,
            stacklevel=2,
        )
    return Log(columns, source=path, extra_columns=tuple(extras))


# --------------------------------------------------------------------------- raw tables


class TableFile:
    """An open CSV or Parquet log: its header at once, then named columns
    (:meth:`read`).

    What :func:`log_header` and :func:`read_table` do, for a caller that looks at the
    header before it reads (:func:`frictionlab.io.ingest.load_measurements`): the file
    is checked and opened once -- a Parquet file's footer parsed once, a CSV header line
    read once -- instead of once for the header and again for the data.  Use it as a
    context manager (or :meth:`close` it).

    Parameters
    ----------
    path : str or Path
        A ``.csv`` or ``.parquet`` file.

    Attributes
    ----------
    path : Path
    header : list of str
        The column names, in file order (CSV: stripped of surrounding spaces).

    Raises
    ------
    LogError
        As :func:`log_header`: the file is missing, a directory, unreadable, empty, not
        a readable Parquet file, or has an unsupported extension.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._format = log_format(self.path)
        check_log_path(self.path)
        self._pfile: pq.ParquetFile | None = None
        if self._format == "csv":
            self.header, self._first_line_bytes = _read_csv_header(self.path)
            return
        self._pfile = _open_parquet(self.path)
        try:
            self.header = list(self._pfile.schema_arrow.names)
        except BaseException:
            self.close()
            raise

    def read(self, names: Iterable[str]) -> dict[str, np.ndarray]:
        """Named numeric columns, missing cells as NaN (see :func:`read_table`)."""
        where = _positions(self.path, self.header, names)
        if self._format == "csv":
            return _read_csv_lenient(self.path, self.header, where, self._first_line_bytes)
        if self._pfile is None:
            raise LogError(f"{self.path}: the file was closed before its columns were read")
        return _read_parquet_lenient(self._pfile, self.path, where)

    def close(self) -> None:
        """Close the file (a Parquet file's handle; a CSV file is not held open)."""
        if self._pfile is not None:
            self._pfile.close()
            self._pfile = None

    def __enter__(self) -> TableFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def log_header(path: str | os.PathLike[str]) -> list[str]:
    """Column names of a CSV or Parquet file, in file order, without reading the data.

    Parameters
    ----------
    path : str or Path
        A ``.csv`` or ``.parquet`` file.

    Returns
    -------
    list of str
        The header names (CSV: stripped of surrounding spaces).

    Raises
    ------
    LogError
        If the file is missing, a directory, unreadable, empty, or has an
        unsupported extension.
    """
    with TableFile(path) as table:
        return table.header


def _positions(path: Path, header: list[str], names: Iterable[str]) -> dict[str, int]:
    """Header position of each wanted name (once each, in the order given)."""
    where: dict[str, int] = {}
    for name in dict.fromkeys(names):
        hits = [i for i, h in enumerate(header) if h == name]
        if not hits:
            listed = ", ".join(_shorten(n) or "''" for n in header[:30])
            raise LogError(f"no column {name!r}; the file has: {listed or 'nothing'}",
                           path, column=name, located=False)
        if len(hits) > 1:
            raise LogError(f"appears {len(hits)} times in the header", path, column=name)
        where[name] = hits[0]
    return where


def read_table(path: str | os.PathLike[str], names: Iterable[str],
               header: list[str] | None = None) -> dict[str, np.ndarray]:
    """Read named numeric columns of a CSV or Parquet file, keeping missing cells as NaN.

    Unlike :func:`read_log`, the column names are free (vendor channel names) and a
    missing value (an empty CSV cell, a Parquet null, ``nan``) is NaN instead of an
    error, as in a multi-rate export where a slow channel fills every n-th row. Values
    are not range-checked: the caller converts units first.  A caller that needs the
    header first opens the file once with :class:`TableFile`.

    Parameters
    ----------
    path : str or Path
        A ``.csv`` or ``.parquet`` file.
    names : iterable of str
        Columns to read; each must appear exactly once in the header.
    header : list of str, optional
        The file's header (:func:`log_header`) if the caller has read it: its names are
        looked up instead of the file's.

    Returns
    -------
    dict of str to ndarray
        Name -> float64 samples (raw, in the file's units), one per data row.

    Raises
    ------
    LogError
        On a missing, empty or header-only file; a name absent from the header or
        duplicated in it; a ragged CSV row; a non-numeric cell (naming the row); a
        non-numeric Parquet column.
    """
    path = Path(path)
    if header is None:
        with TableFile(path) as table:
            return table.read(names)
    check_log_path(path)
    where = _positions(path, header, names)
    if log_format(path) == "csv":
        return _read_csv_lenient(path, header, where, _read_csv_header(path)[1])
    pfile = _open_parquet(path)
    try:
        return _read_parquet_lenient(pfile, path, where)
    finally:
        pfile.close()


def _open_parquet(path: Path) -> pq.ParquetFile:
    try:
        return pq.ParquetFile(path)
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise LogError(f"not a readable Parquet file: {exc}", path) from None


def _read_csv_floats(path: Path, names: list[str], where: dict[str, int],
                     first_line_bytes: int) -> dict[str, np.ndarray] | None:
    """The wanted columns parsed to float64 in the CSV reader itself (empty cells as
    NaN), or None if any of their cells is not a plain number, or pyarrow cannot read
    the file: the caller then reads them as strings and parses each column
    (:func:`_read_csv_lenient`), which names what is wrong.

    Both parse with Arrow's float parser after trimming blanks, so what this accepts
    gets the same value either way (tested cell by cell in ``tests/test_fleet.py``); a
    cell only the second accepts (``" "``, a non-breaking space around a number) falls
    back to it.  Four to five compute calls per column fewer: 2 ms of a 1250-row log.
    """
    if not first_line_bytes:
        return None
    try:
        table, keys = _arrow_read_csv(path, names, where, first_line_bytes, pa.float64(),
                                      null_values=[""])
    except (pa.ArrowException, UnicodeError, OSError, ValueError):
        return None
    if table.num_rows == 0:
        return None
    # writable copies, as the string path gives
    return {name: np.array(arrow_float64(table.column(keys[i]))) for name, i in where.items()}


def _read_csv_lenient(path: Path, names: list[str], where: dict[str, int],
                      first_line_bytes: int) -> dict[str, np.ndarray]:
    import pyarrow.compute as pc

    fast = _read_csv_floats(path, names, where, first_line_bytes)
    if fast is not None:
        return fast
    table, keys = _read_csv_strings(path, names, where, first_line_bytes)
    columns: dict[str, np.ndarray] = {}
    for name, i in where.items():
        raw = table.column(keys[i]).combine_chunks()
        text = pc.utf8_trim_whitespace(raw)
        empty = pc.equal(text, "")
        text = pc.if_else(empty, pa.scalar("nan"), text)
        try:
            values = pc.cast(text, pa.float64())
        except pa.ArrowInvalid:
            j = _first_unparsable(text)
            raise LogError(f"non-numeric value {_shorten(raw[j].as_py())!r}", path,
                           column=name, rows=(j, j)) from None
        columns[name] = values.to_numpy(zero_copy_only=False).astype(np.float64)
    return columns


def _read_parquet_lenient(pfile: pq.ParquetFile, path: Path,
                          where: dict[str, int]) -> dict[str, np.ndarray]:
    schema = pfile.schema_arrow
    for name, i in where.items():
        typ = schema.field(i).type
        if not (pa.types.is_integer(typ) or pa.types.is_floating(typ)):
            raise LogError(f"has type {typ}; expected a numeric column", path, column=name)
    try:
        table = pfile.read(columns=list(where))
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise LogError(f"cannot read the Parquet data: {exc}", path) from None
    if table.num_rows == 0:
        raise LogError("no data rows", path)
    columns: dict[str, np.ndarray] = {}
    for name in where:
        columns[name] = arrow_float64(table.column(name))
    return columns
