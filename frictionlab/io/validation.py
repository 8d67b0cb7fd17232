"""Checks of log columns: finite values, increasing time, plausible ranges, time base.

The single place where a column's values are judged (:func:`validate_columns` runs them
all as :func:`frictionlab.io.readers.read_log` does; :mod:`frictionlab.io.ingest` uses
the single checks). Every problem is a :class:`~frictionlab.io.record.LogError` naming
the column and the first run of offending rows.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from frictionlab.io.record import LogError
from frictionlab.models.signals import CANONICAL_COLUMNS, channel

__all__ = [
    "MAX_RATE",
    "MIN_RATE",
    "check_finite",
    "check_range",
    "check_time",
    "check_time_base",
    "first_run",
    "format_value",
    "nominal_rate",
    "rows_in_total",
    "validate_columns",
]


def format_value(x: float) -> str:
    """`x` in messages: 6 significant digits, always recognisable as a float (``150.0``)."""
    s = f"{x:.6g}"
    if all(ch not in s for ch in ".eni"):  # not 1.5, 1e+07, nan, inf
        s += ".0"
    return s


def first_run(mask: np.ndarray) -> tuple[int, int, int]:
    """``(first, last, total)`` of the first run of True in a non-empty-True mask."""
    idx = np.flatnonzero(mask)
    first = int(idx[0])
    ends = np.flatnonzero(~mask[first:])
    last = first + int(ends[0]) - 1 if ends.size else mask.shape[0] - 1
    return first, last, int(idx.size)


def rows_in_total(run: int, total: int, what: str) -> str:
    """`` (<total> <what> rows in total)`` when the first run is not all of them, else ``""``."""
    return f" ({total} {what} rows in total)" if total > run else ""


def check_finite(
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
    first, last, total = first_run(bad)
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
        + rows_in_total(last - first + 1, total, "non-finite"),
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
    held by :mod:`frictionlab.io.ingest`), not a change of rate.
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


def check_time(t: np.ndarray, path: str | os.PathLike[str] | None = None) -> None:
    """Require strictly increasing time stamps."""
    if t.shape[0] < 2:
        return
    bad = ~(np.diff(t) > 0.0)
    if not bad.any():
        return
    i = int(np.argmax(bad))
    what = ("duplicate timestamp" if t[i + 1] == t[i]
            else f"goes back by {format_value(t[i] - t[i + 1])} s")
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


def check_range(name: str, values: np.ndarray, path: str | os.PathLike[str] | None = None) -> None:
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
        first, last, total = first_run(high)
        peak = float(np.max(np.abs(values[first : last + 1])))
        problem = (f"|{name}| up to {format_value(peak)} > "
                   f"{format_value(ch.plausible_max)}{unit}{hint}")
    else:
        high = values > ch.plausible_max
        low = values < ch.plausible_min
        if not (high.any() or low.any()):
            return
        first_high = int(np.argmax(high)) if high.any() else values.shape[0]
        first_low = int(np.argmax(low)) if low.any() else values.shape[0]
        if first_high <= first_low:
            first, last, total = first_run(high)
            peak = float(np.max(values[first : last + 1]))
            problem = (f"{name} up to {format_value(peak)} > "
                       f"{format_value(ch.plausible_max)}{unit}{hint}")
        else:
            first, last, total = first_run(low)
            peak = float(np.min(values[first : last + 1]))
            problem = (
                f"{name} down to {format_value(peak)} < {format_value(ch.plausible_min)}{unit}"
                " — below the plausible range (check the unit and the sign convention)"
            )
    raise LogError(
        problem + rows_in_total(last - first + 1, total, "out-of-range"),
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
        check_finite(name, values, path, allow_nan=allow_nan)
        if name == "t":
            check_time(values, path)
        check_range(name, values, path)
