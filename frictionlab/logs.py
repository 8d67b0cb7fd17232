"""Reading, validating and writing vehicle logs in the canonical schema.

A log is a table of time samples whose columns follow
:mod:`frictionlab.models.signals` (names, SI units, signs, plausible ranges).
:func:`read_log` reads ``.csv`` or ``.parquet`` files, checks them and returns
an immutable :class:`Log`; :func:`write_log` writes one atomically. Every problem
with a file is reported as a :class:`LogError` naming the file, the column and
the rows concerned. ``docs/log-format.md`` is the user-facing description.

Row numbers in messages and in :attr:`LogError.rows` are 0-based indices of
data rows: row 0 is the first record after the header; blank lines of a CSV
file are not counted.
"""

from __future__ import annotations

import codecs
import csv
import os
import warnings
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import IO, Any, NoReturn

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from frictionlab.input_files import InputFileError, check_log_file
from frictionlab.models.signals import (
    CANONICAL_COLUMNS,
    REQUIREMENTS,
    USES,
    channel,
    required_columns,
)

__all__ = [
    "ExtraColumnsWarning",
    "Log",
    "LogError",
    "log_header",
    "read_log",
    "read_table",
    "validate_columns",
    "write_log",
]

_FORMATS = {".csv": "csv", ".parquet": "parquet"}


# --------------------------------------------------------------------------- errors


class LogError(ValueError):
    """A log file (or a set of log columns) is unusable.

    Parameters
    ----------
    problem : str
        What is wrong, without the location prefix.
    path : str or Path, optional
        The file concerned.
    column : str, optional
        The column concerned.
    rows : tuple of int, optional
        ``(first, last)`` 0-based data-row indices (inclusive) of the problem.
    located : bool
        Whether the message shows `column` and `rows` before `problem` (False
        when `problem` names them itself).

    Attributes
    ----------
    path : Path or None
    column : str or None
    rows : tuple of (int, int) or None
    problem : str

    Notes
    -----
    The message reads ``<path>: column '<column>' rows <first>-<last>: <problem>``,
    with the parts that are unknown left out, e.g.
    ``d.csv: column 'delta' rows 120-180: |delta| up to 30.1 > 1.0 rad — looks like degrees``.
    """

    def __init__(
        self,
        problem: str,
        path: str | os.PathLike[str] | None = None,
        column: str | None = None,
        rows: tuple[int, int] | None = None,
        located: bool = True,
    ) -> None:
        self.problem = problem
        self.path = Path(path) if path is not None else None
        self.column = column
        self.rows = (int(rows[0]), int(rows[1])) if rows is not None else None
        self._located = located
        super().__init__(self._message())

    def _message(self) -> str:
        where = []
        if self._located and self.column is not None:
            where.append(f"column {self.column!r}")
        if self._located and self.rows is not None:
            first, last = self.rows
            where.append(f"row {first}" if first == last else f"rows {first}-{last}")
        shown = str(self.path) if self.path is not None else None
        if shown is not None and not shown.isprintable():  # a newline must not split the line
            shown = repr(shown)
        parts = [shown] if shown is not None else []
        if where:
            parts.append(" ".join(where))
        parts.append(self.problem)
        return ": ".join(parts)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.problem, self.path, self.column, self.rows, self._located))


class ExtraColumnsWarning(UserWarning):
    """A log file has columns outside the canonical schema; they were ignored."""


# --------------------------------------------------------------------------- Log


def _as_columns(
    mapping: Mapping[str, Any], path: str | os.PathLike[str] | None
) -> dict[str, np.ndarray]:
    """Validate shapes and names; return read-only float64 copies in canonical order."""
    unknown = [name for name in mapping if name not in CANONICAL_COLUMNS]
    if unknown:
        raise LogError(
            f"unknown column(s) {', '.join(map(repr, unknown))} "
            f"(canonical columns: {', '.join(CANONICAL_COLUMNS)})",
            path,
            column=str(unknown[0]),
            located=False,
        )
    if "t" not in mapping:
        raise LogError("a log needs a time column 't'", path, column="t")
    columns: dict[str, np.ndarray] = {}
    for name in CANONICAL_COLUMNS:
        if name not in mapping:
            continue
        try:
            arr = np.array(mapping[name], dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise LogError(f"cannot convert to float64: {exc}", path, column=name) from None
        if arr.ndim != 1:
            raise LogError(f"must be one-dimensional, got shape {arr.shape}", path, column=name)
        arr.flags.writeable = False
        columns[name] = arr
    n = columns["t"].shape[0]
    for name, arr in columns.items():
        if arr.shape[0] != n:
            raise LogError(f"has {arr.shape[0]} samples, 't' has {n}", path, column=name)
    return columns


@dataclass(frozen=True, eq=False, repr=False)
class Log(Mapping[str, np.ndarray]):
    """An immutable vehicle log: canonical columns of equal length.

    A ``Log`` is a read-only mapping from canonical column name to a read-only
    one-dimensional float64 array, iterated in canonical column order. It
    always has a time column ``t``. Construct it with :meth:`from_columns` or
    :func:`read_log`; the constructor copies and checks its input the same way.

    Parameters
    ----------
    columns : Mapping[str, array_like]
        Canonical column name -> samples. Must contain ``t``; all columns must
        have the same length.
    source : Path, optional
        File the log was read from.
    extra_columns : tuple of str
        Non-canonical columns of the source file, which were ignored.

    Raises
    ------
    LogError
        On an unknown column name, a missing ``t``, a value that is not
        convertible to float64, a column that is not one-dimensional or a length
        mismatch.

    Notes
    -----
    The constructor does not check values (finiteness, monotonic time, plausible
    ranges); :func:`read_log` does, and :func:`validate_columns` can be called on
    columns from elsewhere (a simulation, for instance).
    """

    columns: Mapping[str, np.ndarray]
    source: Path | None = None
    extra_columns: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        source = Path(self.source) if self.source is not None else None
        object.__setattr__(self, "source", source)
        object.__setattr__(self, "columns", MappingProxyType(_as_columns(self.columns, source)))
        object.__setattr__(self, "extra_columns", tuple(str(c) for c in self.extra_columns))

    @classmethod
    def from_columns(
        cls, mapping: Mapping[str, Any], source: str | os.PathLike[str] | None = None
    ) -> Log:
        """Build a log from a mapping of canonical column name -> samples.

        Parameters
        ----------
        mapping : Mapping[str, array_like]
            Must contain ``t``; all columns of equal length.
        source : str or Path, optional
            File the data came from, kept for messages.

        Returns
        -------
        Log

        Raises
        ------
        LogError
            See :class:`Log`.
        """
        return cls(mapping, source=Path(source) if source is not None else None)

    # Mapping protocol ----------------------------------------------------------
    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(
                f"log has no column {name!r} (it has: {', '.join(self.columns)})"
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self.columns)

    def __len__(self) -> int:
        return len(self.columns)

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Log):
            return NotImplemented
        return list(self) == list(other) and all(
            np.array_equal(self[k], other[k], equal_nan=True) for k in self
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        span = f"{self.t[0]:g}..{self.t[-1]:g} s" if self.n_samples else "empty"
        return (
            f"Log(n_samples={self.n_samples}, t={span}, columns={list(self)}, "
            f"source={str(self.source) if self.source else None!r})"
        )

    # Convenience ---------------------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        """Time stamps [s]."""
        return self.columns["t"]

    @property
    def n_samples(self) -> int:
        """Number of samples (rows)."""
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` [s]; 0.0 for fewer than two samples."""
        return float(self.t[-1] - self.t[0]) if self.n_samples > 1 else 0.0

    def has(self, *names: str) -> bool:
        """Whether every one of `names` is a column of this log."""
        return all(name in self.columns for name in names)

    def available_uses(self) -> tuple[str, ...]:
        """Uses (keys of :data:`~frictionlab.models.signals.REQUIREMENTS`) this log satisfies.

        Returns
        -------
        tuple of str
            In the order of :data:`~frictionlab.models.signals.USES`, e.g.
            ``("tire_identification", "any")`` for a log without steering torques
            and wheel speeds.
        """
        return tuple(use for use in USES if self.has(*REQUIREMENTS[use]))

    def slice_time(self, t0: float | None = None, t1: float | None = None) -> Log:
        """Samples with ``t0 <= t <= t1``.

        Parameters
        ----------
        t0, t1 : float, optional
            Inclusive bounds [s]; ``None`` for an open end. The time column must
            be increasing (as :func:`read_log` guarantees).

        Returns
        -------
        Log
            A new log (possibly with no samples) with the same source and extra
            columns.

        Raises
        ------
        ValueError
            If ``t1 < t0``.
        """
        if t0 is not None and t1 is not None and t1 < t0:
            raise ValueError(f"slice_time: t1 = {t1} < t0 = {t0}")
        i0 = 0 if t0 is None else int(np.searchsorted(self.t, t0, side="left"))
        i1 = self.n_samples if t1 is None else int(np.searchsorted(self.t, t1, side="right"))
        return Log(
            {k: v[i0:i1] for k, v in self.columns.items()},
            source=self.source,
            extra_columns=self.extra_columns,
        )

    def with_columns(self, **arrays: Any) -> Log:
        """A new log with columns added or replaced.

        Parameters
        ----------
        **arrays : array_like
            Canonical column name -> samples, of the same length as ``t``
            (unless ``t`` itself is replaced, in which case all must agree).

        Returns
        -------
        Log

        Raises
        ------
        LogError
            On an unknown name or a length mismatch.
        """
        merged: dict[str, Any] = dict(self.columns)
        merged.update(arrays)
        return Log(merged, source=self.source, extra_columns=self.extra_columns)


# --------------------------------------------------------------------------- validation


def _fmt(x: float) -> str:
    s = f"{x:.6g}"
    if all(ch not in s for ch in ".eni"):  # not 1.5, 1e+07, nan, inf
        s += ".0"
    return s


def _first_run(mask: np.ndarray) -> tuple[int, int, int]:
    """``(first, last, total)`` of the first run of True in a non-empty-True mask."""
    idx = np.flatnonzero(mask)
    first = int(idx[0])
    ends = np.flatnonzero(~mask[first:])
    last = first + int(ends[0]) - 1 if ends.size else mask.shape[0] - 1
    return first, last, int(idx.size)


def _in_total(run: int, total: int, what: str) -> str:
    return f" ({total} {what} rows in total)" if total > run else ""


def _check_finite(
    name: str,
    values: np.ndarray,
    path: str | os.PathLike[str] | None = None,
    allow_nan: bool = False,
) -> None:
    """Reject non-finite values: the single place where finiteness is decided.

    Parameters
    ----------
    name : str
        Column name.
    values : ndarray
        Samples.
    path : str or Path, optional
        For the message.
    allow_nan : bool
        Accept NaN (gaps, to be bridged by a later stage) in every column except
        ``t``; infinities are always rejected.

    Raises
    ------
    LogError
        Naming the column and the first run of offending rows.
    """
    bad = np.isinf(values) if (allow_nan and name != "t") else ~np.isfinite(values)
    if not bad.any():
        return
    first, last, total = _first_run(bad)
    run = values[first : last + 1]
    kinds = [
        label
        for label, present in (
            ("NaN", np.isnan(run).any()),
            ("inf", (run == np.inf).any()),
            ("-inf", (run == -np.inf).any()),
        )
        if present
    ]
    noun = "value" if first == last else "values"
    raise LogError(
        f"non-finite {noun} ({', '.join(kinds)})"
        + _in_total(last - first + 1, total, "non-finite"),
        path,
        column=name,
        rows=(first, last),
    )


MIN_RATE = 10.0
"""Lowest plausible nominal sample rate of a log [Hz] (:func:`check_time_base`)."""

MAX_RATE = 5000.0
"""Highest plausible nominal sample rate of a log [Hz] (:func:`check_time_base`)."""

_TIME_UNITS = (
    ("milliseconds", 1e-3, "ms"),
    ("microseconds", 1e-6, "us"),
    ("nanoseconds", 1e-9, None),
    ("minutes", 60.0, None),
    ("hours", 3600.0, None),
)
"""Time units a mistaken ``t`` column is tested against: (name, seconds per unit,
channel-map unit spelling or None)."""


def nominal_rate(t: np.ndarray) -> float:
    """Nominal sample rate [Hz]: 1 / the median interval of `t` (0.0 for < 2 samples).

    The median ignores gaps: a single huge jump of the time stamps is a gap (bridged or
    held by :mod:`frictionlab.ingest`), not a change of rate.
    """
    t = np.asarray(t, dtype=np.float64)
    if t.shape[0] < 2:
        return 0.0
    dt = float(np.median(np.diff(t)))
    return 1.0 / dt if dt > 0.0 else float("inf")


def check_time_base(t: np.ndarray, path: str | os.PathLike[str] | None = None,
                    column: str = "t", advice: str | None = None) -> None:
    """Require a plausible nominal rate, :data:`MIN_RATE` to :data:`MAX_RATE` Hz.

    A rate outside that range almost always means ``t`` is not in seconds; the message
    names the likely unit (a median interval of 10 reads as milliseconds, 1e4 as
    microseconds, 2.8e-6 as hours). `t` must already be strictly increasing and
    finite; fewer than two samples are not checked. The rate comes from the median
    interval (:func:`nominal_rate`), so one huge jump in `t` is a gap, not a rate.

    Parameters
    ----------
    t : ndarray
        Time stamps, supposedly in seconds.
    path : str or Path, optional
        For the message.
    column : str
        Column named in the message.
    advice : str, optional
        What to do, in place of "convert it to seconds, or map 't' with unit: ms in a
        channel map".

    Raises
    ------
    LogError
        On column `column`, naming the nominal rate, the median interval and the likely
        unit.
    """
    rate = nominal_rate(t)
    if t.shape[0] < 2 or MIN_RATE * (1 - 1e-6) <= rate <= MAX_RATE * (1 + 1e-6):
        return
    # the units that would put the rate in range, the one nearest 100 Hz first
    guesses = sorted((abs(float(np.log10(rate / factor / 100.0))), name, factor, spelled)
                     for name, factor, spelled in _TIME_UNITS
                     if MIN_RATE <= rate / factor <= MAX_RATE)
    if guesses:
        _, name, factor, spelled = guesses[0]
        fix = advice or (f"convert it to seconds, or map 't' with unit: {spelled} in a "
                         "channel map" if spelled else "convert it to seconds")
        note = f"{column} looks like {name} ({rate / factor:.3g} Hz if it is); {fix}"
    else:
        note = advice or "check the time unit (expected seconds) and the sample rate"
    raise LogError(
        f"nominal sample rate {rate:.3g} Hz (median interval {1.0 / rate:.3g}) is outside "
        f"the plausible {MIN_RATE:g} Hz-{MAX_RATE / 1000:g} kHz: {note}",
        path,
        column=column,
    )


def _check_time(t: np.ndarray, path: str | os.PathLike[str] | None = None) -> None:
    """Require strictly increasing time stamps."""
    if t.shape[0] < 2:
        return
    bad = ~(np.diff(t) > 0.0)
    if not bad.any():
        return
    i = int(np.argmax(bad))
    what = "duplicate timestamp" if t[i + 1] == t[i] else f"goes back by {_fmt(t[i] - t[i + 1])} s"
    total = int(bad.sum())
    more = f"; {total} such steps in total" if total > 1 else ""
    raise LogError(
        f"time is not strictly increasing: t = {float(t[i])!r} at row {i}, "
        f"{float(t[i + 1])!r} at row {i + 1} "
        f"({what}{more})",
        path,
        column="t",
        rows=(i, i + 1),
    )


def _check_range(name: str, values: np.ndarray, path: str | os.PathLike[str] | None = None) -> None:
    """Reject values outside the channel's plausible range (NaN is ignored here)."""
    ch = channel(name)
    if not ch.bounded:
        return
    unit = "" if ch.unit == "-" else f" {ch.unit}"
    hint = f" — {ch.hint}" if ch.hint else ""
    if ch.symmetric:
        high = np.abs(values) > ch.plausible_max
        if not high.any():
            return
        first, last, total = _first_run(high)
        peak = float(np.max(np.abs(values[first : last + 1])))
        problem = f"|{name}| up to {_fmt(peak)} > {_fmt(ch.plausible_max)}{unit}{hint}"
    else:
        high = values > ch.plausible_max
        low = values < ch.plausible_min
        if not (high.any() or low.any()):
            return
        first_high = int(np.argmax(high)) if high.any() else values.shape[0]
        first_low = int(np.argmax(low)) if low.any() else values.shape[0]
        if first_high <= first_low:
            first, last, total = _first_run(high)
            peak = float(np.max(values[first : last + 1]))
            problem = f"{name} up to {_fmt(peak)} > {_fmt(ch.plausible_max)}{unit}{hint}"
        else:
            first, last, total = _first_run(low)
            peak = float(np.min(values[first : last + 1]))
            problem = (
                f"{name} down to {_fmt(peak)} < {_fmt(ch.plausible_min)}{unit}"
                " — below the plausible range (check the unit and the sign convention)"
            )
    raise LogError(
        problem + _in_total(last - first + 1, total, "out-of-range"),
        path,
        column=name,
        rows=(first, last),
    )


def validate_columns(
    columns: Mapping[str, np.ndarray],
    path: str | os.PathLike[str] | None = None,
    *,
    allow_nan: bool = False,
) -> None:
    """Check the values of canonical columns as :func:`read_log` does.

    For each column in canonical order: finite values (see `allow_nan`); for
    ``t``, strictly increasing; values inside the plausible range of
    :mod:`frictionlab.models.signals`. The first problem found is raised.

    Parameters
    ----------
    columns : Mapping[str, ndarray]
        Canonical column name -> float64 samples (a :class:`Log` will do).
    path : str or Path, optional
        File name for the messages.
    allow_nan : bool
        Accept NaN outside ``t`` (reserved for gap bridging); ``inf`` is never
        accepted.

    Raises
    ------
    LogError
        Naming the column and the first run of offending rows.
    """
    for name in CANONICAL_COLUMNS:
        if name not in columns:
            continue
        values = np.asarray(columns[name], dtype=np.float64)
        _check_finite(name, values, path, allow_nan=allow_nan)
        if name == "t":
            _check_time(values, path)
        _check_range(name, values, path)


# --------------------------------------------------------------------------- reading


def _format_of(path: Path) -> str:
    fmt = _FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise LogError(
            f"unsupported file extension {path.suffix!r} (expected .csv or .parquet)", path
        )
    return fmt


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

    See :mod:`frictionlab.input_files`: a missing file, a directory, a FIFO, a device
    (a symlink to ``/dev/zero``), a socket, or a file larger than
    :func:`~frictionlab.input_files.max_log_bytes` (4 GiB unless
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


def _read_csv_strings(path: Path, names: list[str], where: dict[str, int],
                      first_line_bytes: int) -> tuple[pa.Table, list[str]]:
    """The wanted columns of a CSV as strings (cells are parsed and diagnosed later).

    Columns are keyed ``c0, c1, ...`` by position; raises :class:`LogError` for a file
    without data rows or one pyarrow cannot read (diagnosed by :func:`_diagnose_csv`).
    """
    if not first_line_bytes:
        raise LogError("no data rows (the file has a header only)", path)
    keys = [f"c{i}" for i in range(len(names))]
    wanted = [keys[i] for i in sorted(set(where.values()))]
    # pyarrow needs the skipped header line to fit in one block
    block_size = max(1 << 20, 2 * first_line_bytes)
    try:
        table = pacsv.read_csv(
            path,
            read_options=pacsv.ReadOptions(column_names=keys, skip_rows=1, block_size=block_size),
            convert_options=pacsv.ConvertOptions(
                column_types={k: pa.string() for k in wanted},
                include_columns=wanted,
                strings_can_be_null=False,
            ),
        )
    except (pa.ArrowException, UnicodeError, OSError, ValueError) as exc:
        _diagnose_csv(path, names, where, exc)
    if table.num_rows == 0:
        raise LogError("no data rows (the file has a header only)", path)
    return table, keys


def _read_csv(path: Path, uses: tuple[str, ...]) -> tuple[dict[str, np.ndarray], list[str]]:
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
            first, last, total = _first_run(empty)
            noun = "cell" if first == last else "cells"
            raise LogError(
                f"empty {noun}" + _in_total(last - first + 1, total, "empty"),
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
        col = table.column(name).combine_chunks()
        if col.null_count:
            first, last, total = _first_run(col.is_null().to_numpy(zero_copy_only=False))
            raise LogError(
                "missing (null) values" + _in_total(last - first + 1, total, "null"),
                path,
                column=name,
                rows=(first, last),
            )
        columns[name] = pc.cast(col, pa.float64()).to_numpy()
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
    fmt = _format_of(path)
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
    path = Path(path)
    fmt = _format_of(path)
    check_log_path(path)
    if fmt == "csv":
        return _read_csv_header(path)[0]
    try:
        pfile = pq.ParquetFile(path)
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise LogError(f"not a readable Parquet file: {exc}", path) from None
    try:
        return list(pfile.schema_arrow.names)
    finally:
        pfile.close()


def read_table(path: str | os.PathLike[str], names: Iterable[str]) -> dict[str, np.ndarray]:
    """Read named numeric columns of a CSV or Parquet file, keeping missing cells as NaN.

    Unlike :func:`read_log`, the column names are free (vendor channel names) and a
    missing value (an empty CSV cell, a Parquet null, ``nan``) is NaN instead of an
    error, as in a multi-rate export where a slow channel fills every n-th row. Values
    are not range-checked: the caller converts units first.

    Parameters
    ----------
    path : str or Path
        A ``.csv`` or ``.parquet`` file.
    names : iterable of str
        Columns to read; each must appear exactly once in the header.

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
    wanted = list(dict.fromkeys(names))
    header = log_header(path)
    where: dict[str, int] = {}
    for name in wanted:
        hits = [i for i, h in enumerate(header) if h == name]
        if not hits:
            listed = ", ".join(_shorten(n) or "''" for n in header[:30])
            raise LogError(f"no column {name!r}; the file has: {listed or 'nothing'}",
                           path, column=name, located=False)
        if len(hits) > 1:
            raise LogError(f"appears {len(hits)} times in the header", path, column=name)
        where[name] = hits[0]
    if _format_of(path) == "csv":
        return _read_csv_lenient(path, header, where)
    return _read_parquet_lenient(path, where)


def _read_csv_lenient(path: Path, names: list[str], where: dict[str, int]) -> dict[str, np.ndarray]:
    _, first_line_bytes = _read_csv_header(path)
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


def _read_parquet_lenient(path: Path, where: dict[str, int]) -> dict[str, np.ndarray]:
    try:
        pfile = pq.ParquetFile(path)
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise LogError(f"not a readable Parquet file: {exc}", path) from None
    try:
        schema = pfile.schema_arrow
        for name, i in where.items():
            typ = schema.field(i).type
            if not (pa.types.is_integer(typ) or pa.types.is_floating(typ)):
                raise LogError(f"has type {typ}; expected a numeric column", path, column=name)
        try:
            table = pfile.read(columns=list(where))
        except (pa.ArrowException, OSError, ValueError) as exc:
            raise LogError(f"cannot read the Parquet data: {exc}", path) from None
    finally:
        pfile.close()
    if table.num_rows == 0:
        raise LogError("no data rows", path)
    columns: dict[str, np.ndarray] = {}
    for name in where:
        col = pc.cast(table.column(name).combine_chunks(), pa.float64())
        columns[name] = col.fill_null(float("nan")).to_numpy(zero_copy_only=False)
    return columns


# --------------------------------------------------------------------------- writing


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
    fmt = _format_of(path)
    if not isinstance(log, Log):
        try:
            log = Log.from_columns(log)
        except LogError as exc:
            raise LogError(exc.problem, path, exc.column, exc.rows, exc._located) from None
    from frictionlab.output_files import atomic_file

    with atomic_file(path, "wb", new_mode=0o644) as f:  # temp file removed on any failure
        if fmt == "csv":
            _write_csv(log, f)
        else:
            _write_parquet(log, f)
    return path
