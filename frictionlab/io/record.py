"""The log record: :class:`Log`, an immutable table of canonical columns, and :class:`LogError`.

A log is a table of time samples whose columns follow
:mod:`frictionlab.models.signals` (names, SI units, signs, plausible ranges). The
record checks names, shapes and lengths; the values are checked by
:mod:`frictionlab.io.validation`, files are read by :mod:`frictionlab.io.readers` and
written by :mod:`frictionlab.io.writer`. ``docs/log-format.md`` is the user-facing
description.

Row numbers in messages and in :attr:`LogError.rows` are 0-based indices of
data rows: row 0 is the first record after the header; blank lines of a CSV
file are not counted.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.models.signals import CANONICAL_COLUMNS, REQUIREMENTS, USES

__all__ = ["LOG_FORMATS", "ExtraColumnsWarning", "Log", "LogError", "MissingColumnError",
           "log_format"]

LOG_FORMATS = {".csv": "csv", ".parquet": "parquet"}
"""File extension (lower case) -> format of a log file."""


# --------------------------------------------------------------------------- errors


class LogError(UserInputError):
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

    def at(self, path: str | os.PathLike[str] | None) -> LogError:
        """The same problem (column, rows, wording) located in the file `path`."""
        return type(self)(self.problem, path, self.column, self.rows, self._located)


class MissingColumnError(LogError, KeyError):
    """A column a caller asked a :class:`Log` for is not in it.

    A :class:`LogError` (user input: the log lacks a channel) and a ``KeyError`` (the
    :class:`~collections.abc.Mapping` protocol: ``log.get(name)`` and ``name in log``).
    """

    __str__ = BaseException.__str__  # the message, not KeyError's repr of it


class ExtraColumnsWarning(UserWarning):
    """A log file has columns outside the canonical schema; they were ignored."""



def log_format(path: Path) -> str:
    """``"csv"`` or ``"parquet"`` from the extension of `path`.

    Raises
    ------
    LogError
        On any other extension.
    """
    fmt = LOG_FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise LogError(
            f"unsupported file extension {path.suffix!r} (expected .csv or .parquet)", path
        )
    return fmt


# --------------------------------------------------------------------------- Log


class _Adopted(dict):
    """Columns handed over to a :class:`Log` (:meth:`Log.adopt`): not copied."""


def _as_columns(
    mapping: Mapping[str, Any], path: str | os.PathLike[str] | None
) -> dict[str, np.ndarray]:
    """Validate shapes and names; return read-only float64 copies in canonical order
    (the arrays themselves, made read-only, for :meth:`Log.adopt`)."""
    convert = np.asarray if isinstance(mapping, _Adopted) else np.array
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
            arr = convert(mapping[name], dtype=np.float64)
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

    @classmethod
    def adopt(
        cls, columns: Mapping[str, np.ndarray], source: str | os.PathLike[str] | None = None
    ) -> Log:
        """A log of arrays the caller hands over: checked as by :meth:`from_columns`, but
        float64 arrays are not copied, only made read-only.

        For a reader that has just made the arrays (a 1-hour 100 Hz log is 17 columns of
        2.9 MB each); the caller must keep no writable reference to them.
        """
        return cls(_Adopted(columns), source=Path(source) if source is not None else None)

    # Mapping protocol ----------------------------------------------------------
    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise MissingColumnError(
                f"log has no column {name!r} (it has: {', '.join(self.columns)})",
                self.source, column=str(name), located=False,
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
        UserInputError
            If ``t1 < t0`` (a ValueError).
        """
        if t0 is not None and t1 is not None and t1 < t0:
            raise UserInputError(f"slice_time: t1 = {t1} < t0 = {t0}")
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
