"""Checks of log columns: finite values, increasing time, plausible ranges, time base,
and the plausibility cross-checks between channels.

The single place where a column's values are judged (:func:`validate_columns` runs them
all as :func:`frictionlab.io.readers.read_log` does; :mod:`frictionlab.io.ingest` uses
the single checks). Every problem is a :class:`~frictionlab.io.record.LogError` naming
the column and the first run of offending rows.

The cross-checks (:func:`spike_mask`, :func:`check_wheel_speeds`, :func:`check_yaw`,
:func:`check_stuck`) judge channels against each other through physics that holds for
any car (``v = omega R``, ``ay = vx r`` in steady turning, ``delta ~ L r / vx``, a sensor
moves when what it measures moves). They return :class:`Finding` records; the caller
(:func:`frictionlab.io.ingest.load_measurements`) decides whether a finding is an error
(a channel the chosen use requires) or a warning.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from frictionlab.io.record import LogError
from frictionlab.models.signals import CANONICAL_COLUMNS, Channel, channel

__all__ = [
    "MAX_RATE",
    "MIN_RATE",
    "Finding",
    "check_finite",
    "check_range",
    "check_stuck",
    "check_time",
    "check_time_base",
    "check_wheel_speeds",
    "check_yaw",
    "constant_runs",
    "first_run",
    "format_value",
    "median",
    "nominal_rate",
    "plausible_range",
    "rows_in_total",
    "spike_mask",
    "validate_columns",
    "value_range",
]


def format_value(x: float) -> str:
    """`x` in messages: 6 significant digits, always recognisable as a float (``150.0``)."""
    s = f"{x:.6g}"
    if all(ch not in s for ch in ".eni"):  # not 1.5, 1e+07, nan, inf
        s += ".0"
    return s


def median(values: np.ndarray) -> float:
    """``float(np.median(values))`` of a 1-D array, the same value without numpy's
    general machinery (axes, output arrays, the mean of a slice: 30-50 us a call, and a
    log's checks take several).

    The middle order statistic of the samples, or the mean ``(a + b) / 2`` of the two
    middle ones, summed from 0.0 (what ``np.median`` computes, to the bit, signed zeros
    included); NaN if any sample is NaN.
    Anything but a non-empty 1-D float64 array goes to ``np.median`` itself.
    """
    a = np.asarray(values)
    n = a.shape[0] if a.ndim == 1 else 0
    if n == 0 or a.dtype != np.float64:
        return float(np.median(a))
    h = n // 2
    # the last position too: NaN sorts last, and np.median returns NaN for any NaN
    part = np.partition(a, (h - 1, h, n - 1) if n % 2 == 0 else (h, n - 1))
    if math.isnan(part[n - 1]):
        return math.nan
    # np.median's mean sums from 0.0 (so that a median of -0.0 is 0.0, as there)
    if n % 2:
        return 0.0 + float(part[h])
    lo, hi = float(part[h - 1]), float(part[h])
    total = 0.0 + lo + hi
    if math.isinf(total) and math.isfinite(lo) and math.isfinite(hi):
        return float(np.median(a))  # an overflow: numpy's value and its warning
    return total / 2.0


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
    dt = median(np.diff(t))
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


def _finite_in_range(ch: Channel, values: np.ndarray) -> bool:
    """True if every value is finite and within the plausible range of channel ``ch``.

    Told by the minimum and maximum (two reductions over the column) instead of a mask
    per bound; a NaN makes both NaN, so a column with missing samples gives False and
    the caller looks at its values one by one.
    """
    if values.size == 0:
        return False
    lo, hi = float(np.min(values)), float(np.max(values))
    return (math.isfinite(lo) and math.isfinite(hi) and ch.plausible_min <= lo
            and hi <= ch.plausible_max)


def plausible_everywhere(name: str, values: np.ndarray) -> bool:
    """True if every value of channel `name` is finite and within its plausible range:
    then neither :func:`spike_mask` nor :func:`check_range` finds anything (two
    reductions over the column answer it)."""
    return plausible_range(name, *value_range(values))


def value_range(values: np.ndarray) -> tuple[float, float]:
    """``(minimum, maximum)`` of a column (NaN for both if it has a NaN or no sample)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return math.nan, math.nan
    return float(np.min(values)), float(np.max(values))


def plausible_range(name: str, lo: float, hi: float) -> bool:
    """:func:`plausible_everywhere` from the column's :func:`value_range` ``(lo, hi)``,
    for a caller that keeps the two (the same answer)."""
    ch = channel(name)
    return (math.isfinite(lo) and math.isfinite(hi) and ch.plausible_min <= lo
            and hi <= ch.plausible_max)


def check_range(name: str, values: np.ndarray, path: str | os.PathLike[str] | None = None) -> None:
    """Reject values outside the channel's plausible range (NaN is ignored here)."""
    ch = channel(name)
    if not ch.bounded or _finite_in_range(ch, values):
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


# ----------------------------------------------------------------------------- cross-checks

SPIKE_MAX_FRACTION = 0.01
"""At most this fraction of a channel's samples may be rejected as spikes [-]."""

SPIKE_MAX_RUN = 3
"""Longest run of consecutive implausible samples that is still a spike (a corrupted
frame or two) rather than a stretch of wrong data [samples]."""

CHECK_MIN_SPEED = 5.0
"""Cross-checks use only samples above this speed [m/s] (ratios to vx blow up near 0)."""

CHECK_MIN_SAMPLES = 50
"""A cross-check needs this many qualifying samples, else it is not made (0.5 s at 100 Hz)."""

WHEEL_RADIUS_RANGE = (0.2, 0.5)
"""Plausible rolling radius of a road or track tire [m], when the vehicle's is not given."""

RATIO_TOLERANCE = 0.15
"""Accepted relative deviation of a ratio from its expected value (vx against omega R
with a given radius, a unit factor) [-]: the median slip, tire growth and a few percent
of radius error stay inside it, no unit factor does."""

ODD_WHEEL_FACTOR = 1.5
"""A wheel whose apparent radius differs from the others' median by more than this
factor is reported [-]: a driven wheel spinning at 40 % slip for most of a log stays
inside it; rpm (9.5), rev/s (6.3) or deg/s (57) do not."""

AY_RATIO_RANGE = (0.35, 2.5)
"""Plausible amplitude ratio of ay to vx r over turning samples [-] (:func:`_amplitude_ratio`):
1 in steady turning; in fast transients ay = vx (r + beta_dot) lags and shrinks against
vx r, measured 0.47 (Brush truth, lateral excitation), 0.57 (steering chirp), 0.80-1.0
(Magic-Formula truth), 1.02 on the Stanford track log; a median of the sample ratios fell
to 0.32-0.37 on the first two and refused them as km/h. km/h (1/3.6 on a steady log), g
(1/9.81), deg/s (1/57.3) and a sign flip fall out; mph (1/2.24) does not (the wheel-speed
check catches it)."""

WHEELBASE_RANGE = (2.0, 4.0)
"""Plausible wheelbase of a car [m], when the vehicle's is not given."""

APPARENT_WHEELBASE_FACTORS = (0.5, 3.75)
"""The apparent wheelbase ``delta vx / r`` (wheelbase plus understeer ``K vx^2``) may lie
between these multiples of the wheelbase [-]: 2.5-3.0 m on the simulated 2.9 m car, 4.1 m
on the 2.4 m Stanford car at 16-61 m/s; degrees (x 57) and a steering-wheel angle (x 10-25)
fall out."""

DEAD_FRACTION = 0.5
"""A channel constant for at least this fraction of the log while its partner moves is
dead (an error when required) rather than briefly stuck (a warning) [-]."""

MIN_TURN_ACCEL = 1.0
"""Turning samples for ``ay`` against ``vx r``: ``|vx r|`` above this [m/s^2]."""

MIN_YAW_RATE = 0.03
"""Turning samples for ``delta`` against ``r / vx``: ``|r|`` above this [rad/s]."""

MIN_CURVATURE = 0.002
"""... and ``|r / vx|`` above this [1/m] (a radius below 500 m)."""

_KMH = 3.6
_MPH = 3600.0 / 1609.344
_G = 9.80665
_DEG = 180.0 / math.pi
_RPM = 30.0 / math.pi
_FT = 1.0 / 0.3048
_WHEELS = ("omega_fl", "omega_fr", "omega_rl", "omega_rr")


@dataclass(frozen=True)
class Finding:
    """One failed plausibility cross-check.

    Attributes
    ----------
    check : str
        The check, e.g. ``"wheel speed x radius against vx"``.
    columns : tuple of str
        The channel(s) judged wrong.
    problem : str
        What was measured and the likely cause (names the channels itself).
    fatal : bool
        Whether the finding is an error when one of `columns` is required by the
        chosen use (else always a warning).
    """

    check: str
    columns: tuple[str, ...]
    problem: str
    fatal: bool = True

    @property
    def message(self) -> str:
        """``"column 'vx': ay against vx*r: ..."`` (channels, check, problem)."""
        return f"column {', '.join(map(repr, self.columns))}: {self.check}: {self.problem}"


def _half_span(name: str) -> float:
    """Half the plausible span of a channel (0 for an open range: only +-inf is a jump)."""
    ch = channel(name)
    span = ch.plausible_max - ch.plausible_min
    return 0.5 * span if math.isfinite(span) else 0.0


def spike_mask(name: str, values: np.ndarray, max_fraction: float = SPIKE_MAX_FRACTION,
               max_run: int = SPIKE_MAX_RUN) -> np.ndarray:
    """Samples of one channel to reject as isolated spikes (all False if there are none).

    A sample is implausible if it is ``+-inf`` or outside the channel's plausible range
    (:func:`check_range`). The implausible samples are spikes -- to be rejected and
    bridged like missing samples -- only if all of these hold:

    - they are at most `max_fraction` of the channel's non-NaN samples;
    - no run of consecutive implausible samples is longer than `max_run`;
    - each differs from the nearest plausible sample before it and after it (where
      there is one) by more than half the plausible span: a jump out of the range and
      back, as a corrupted frame gives, not a signal that crosses the bound.

    Otherwise nothing is rejected, and :func:`check_range` (or the infinity check)
    reports the channel as wrong throughout.

    Parameters
    ----------
    name : str
        Canonical column name (its plausible range is used).
    values : ndarray
        Samples in the canonical SI unit; NaN is missing (never a spike).
    max_fraction : float
        Largest share of spikes [-].
    max_run : int
        Longest run of spikes [samples].

    Returns
    -------
    ndarray of bool
        True at the samples to reject.
    """
    v = np.asarray(values, dtype=np.float64)
    ch = channel(name)
    if _finite_in_range(ch, v):  # the common case: nothing implausible at all
        return np.zeros(v.shape, dtype=bool)
    bad = np.isinf(v)
    if ch.bounded:
        bad |= (v > ch.plausible_max) | (v < ch.plausible_min)
    mask = np.zeros(v.shape, dtype=bool)
    n_bad = int(np.count_nonzero(bad))
    if n_bad == 0 or n_bad > max_fraction * np.count_nonzero(~np.isnan(v)):
        return mask
    edges = np.diff(np.r_[0, bad.view(np.int8), 0])
    if int(np.max(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1))) > max_run:
        return mask
    good = np.flatnonzero(np.isfinite(v) & ~bad)
    if good.size == 0:
        return mask
    idx = np.flatnonzero(bad)
    k = np.searchsorted(good, idx)
    before = np.where(k > 0, v[good[np.maximum(k - 1, 0)]], np.nan)
    after = np.where(k < good.size, v[good[np.minimum(k, good.size - 1)]], np.nan)
    x = v[idx]
    half = _half_span(name)
    with np.errstate(invalid="ignore"):
        far = ((np.isnan(before) | (np.abs(x - before) > half))
               & (np.isnan(after) | (np.abs(x - after) > half)))
    if far.all():
        mask[idx] = True
    return mask


def constant_runs(t: np.ndarray, v: np.ndarray, min_duration: float, *,
                  finite: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs of identical valid values lasting at least `min_duration` [s] (> 0).

    NaN samples are skipped (a run may span a gap); `finite`: the caller knows there
    are none. Fewer than three valid samples give no runs.

    Returns
    -------
    t_start, t_end, value : ndarray
        Per run: first and last time stamp [s] and the repeated value.
    """
    if not finite:
        ok = np.isfinite(v)
        if not ok.all():
            t, v = t[ok], v[ok]
    empty = np.zeros(0)
    if t.shape[0] < 3:
        return empty, empty, empty
    same = v[1:] == v[:-1]
    if not same.any():
        return empty, empty, empty
    # runs of repeats are few even when the samples are many: find their edges only
    edges = np.diff(np.r_[0, same.view(np.int8), 0])
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)  # the last sample of a run is ends (one past in same)
    keep = t[ends] - t[starts] >= min_duration
    return t[starts[keep]], t[ends[keep]], v[starts[keep]]


def _closest_unit(factor: float, units: tuple[tuple[str, float], ...],
                  tolerance: float) -> tuple[str, float] | None:
    """The unit whose factor is nearest `factor` (in ratio), if within `tolerance` of it."""
    if not (np.isfinite(factor) and factor > 0):
        return None
    name, u = min(units, key=lambda x: abs(math.log(factor / x[1])))
    return (name, u) if abs(math.log(factor / u)) <= math.log1p(tolerance) else None


CHECK_MAX_SAMPLES = 20_000
"""A cross-check's median is taken over at most this many qualifying samples, evenly
spread (an hour at 100 Hz needs no more to judge a unit; it keeps the check fast)."""


def _median_ratio(num: np.ndarray, den: np.ndarray, mask: np.ndarray) -> tuple[float, int]:
    """``(median(num / den) over mask, count)``; NaN when fewer than CHECK_MIN_SAMPLES."""
    idx = np.flatnonzero(mask)
    n = idx.size
    if n < CHECK_MIN_SAMPLES:
        return math.nan, n
    idx = idx[:: -(-n // CHECK_MAX_SAMPLES)]
    return median(num[idx] / den[idx]), n


def _amplitude_ratio(num: np.ndarray, den: np.ndarray, mask: np.ndarray
                     ) -> tuple[float, int]:
    """``(sign * rms(num) / rms(den) over mask, count)``, the sign that of their
    correlation; NaN when fewer than CHECK_MIN_SAMPLES or ``den`` is all zero.

    Unlike a median of the sample ratios it does not depend on the phase between the
    two signals, only on their sizes (a unit factor scales it exactly).
    """
    idx = np.flatnonzero(mask)
    n = idx.size
    if n < CHECK_MIN_SAMPLES:
        return math.nan, n
    idx = idx[:: -(-n // CHECK_MAX_SAMPLES)]
    a, b = num[idx], den[idx]
    # einsum, not @: numpy's BLAS starts its thread pool on the first dot product
    # (10-45 ms of a single-log estimate on the loaded 2-core machine of 2026-12-17)
    bb = float(np.einsum("i,i->", b, b))
    if bb <= 0.0:
        return math.nan, n
    return math.copysign(math.sqrt(float(np.einsum("i,i->", a, a)) / bb),
                         float(np.einsum("i,i->", a, b))), n


def check_wheel_speeds(columns: Mapping[str, np.ndarray], wheel_radius: float | None = None
                       ) -> list[Finding]:
    """Wheel speed x radius against vx, and the wheels against each other.

    Per wheel, the apparent radius ``median(vx / omega)`` over samples with
    ``vx > CHECK_MIN_SPEED`` and ``omega > 1 rad/s`` (at least
    :data:`CHECK_MIN_SAMPLES`). With three or four wheels, a wheel more than
    :data:`ODD_WHEEL_FACTOR` off the median of all is reported (e.g. in rpm).
    The median radius of the agreeing wheels must then be within
    :data:`RATIO_TOLERANCE` of `wheel_radius`, or, without it, inside
    :data:`WHEEL_RADIUS_RANGE`. A mismatch that a km/h or mph factor explains blames
    ``vx`` (vx in km/h at 57-80 km/h passes every range check but gives 3.6 x R);
    any other blames the wheel speeds (their unit, or a wrong vehicle radius).

    Parameters
    ----------
    columns : Mapping[str, ndarray]
        Canonical columns on one time base (NaN where missing).
    wheel_radius : float, optional
        The vehicle's rolling radius R [m].

    Returns
    -------
    list of Finding
    """
    vx = columns.get("vx")
    wheels = [w for w in _WHEELS if w in columns]
    if vx is None or not wheels:
        return []
    with np.errstate(invalid="ignore", divide="ignore"):
        moving = vx > CHECK_MIN_SPEED
        radii = {}
        for w in wheels:
            om = columns[w]
            r_app, n = _median_ratio(vx, om, moving & (om > 1.0))
            if n >= CHECK_MIN_SAMPLES:
                radii[w] = (r_app, n)
    if not radii:
        return []
    findings = []
    r_med = median(np.array([r for r, _ in radii.values()]))
    odd = set()
    if len(radii) >= 3:  # two wheels have no majority
        for w, (r, _) in radii.items():
            f = r_med / r
            if abs(math.log(f)) <= math.log(ODD_WHEEL_FACTOR):
                continue
            odd.add(w)
            unit = _closest_unit(f, (("rpm", _RPM), ("deg/s", _DEG), ("rev/s", 0.5 / math.pi)),
                                 RATIO_TOLERANCE)
            findings.append(Finding(
                "wheel speeds against each other", (w,),
                f"{w} is {f:.3g} x the other wheels at the same vx (vx / {w} = {r:.3g} m, "
                f"the others {r_med:.3g} m)"
                + (f": {w} looks like {unit[0]}" if unit else
                   ": a wrong unit, scale or wheel position in the map?")))
        if len(odd) == len(radii):  # no majority after all: no reference for vx
            return [Finding("wheel speeds against each other", tuple(radii),
                            "the wheels disagree with each other at the same vx (vx / omega = "
                            + ", ".join(f"{w} {r:.3g} m" for w, (r, _) in radii.items())
                            + "): a wrong unit, scale or wheel position in the map?")]
        r_med = median(np.array([r for w, (r, _) in radii.items() if w not in odd]))
    n = max(n for w, (_, n) in radii.items() if w not in odd)
    over = f"median over {len(radii) - len(odd)} wheel(s), {n} samples above " \
           f"{CHECK_MIN_SPEED:g} m/s"
    lo, hi = WHEEL_RADIUS_RANGE
    if wheel_radius is not None:
        factor = r_med / wheel_radius
        if abs(factor - 1.0) <= RATIO_TOLERANCE:
            return findings
        what = f"vx / (omega x R) = {factor:.3g} with the vehicle's R = {wheel_radius:g} m ({over})"
        unit = _closest_unit(factor, (("km/h", _KMH), ("mph", _MPH)), RATIO_TOLERANCE)
    else:
        if lo <= r_med <= hi:
            return findings
        what = (f"vx / omega = {r_med:.3g} m ({over}), no plausible wheel radius "
                f"({lo:g}-{hi:g} m)")
        unit = next(((name, u) for name, u in (("km/h", _KMH), ("mph", _MPH))
                     if lo <= r_med / u <= hi), None)
    check = "wheel speed x radius against vx"
    if unit is not None:
        return [*findings, Finding(
            check, ("vx",),
            f"{what}: vx is {unit[1]:.3g} x omega x {r_med / unit[1]:.3g} m, vx looks like "
            f"{unit[0]} (convert it, or give unit: {unit[0]} in a channel map)")]
    ok_wheels = tuple(w for w in wheels if w in radii and w not in odd)
    radius = (f"the vehicle's wheel_radius ({wheel_radius:g} m) is wrong or "
              if wheel_radius is not None else "")
    return [*findings, Finding(
        check, ok_wheels,
        f"{what}: {radius}the wheel speeds are not in rad/s (the log implies "
        f"R = {r_med:.3g} m)")]


def check_yaw(columns: Mapping[str, np.ndarray], wheelbase: float | None = None
              ) -> list[Finding]:
    """``ay`` against ``vx r`` and ``delta`` against ``r / vx``: units and signs.

    In steady turning ``ay = vx r`` and ``delta = (L + K vx^2) r / vx`` (the wheelbase L
    and the understeer gradient K; bicycle model, Eqs. 1-2, small angles). Over the
    turning samples (``vx > CHECK_MIN_SPEED``; ``|vx r| > MIN_TURN_ACCEL``, resp.
    ``|r| > MIN_YAW_RATE`` and ``|r / vx| > MIN_CURVATURE``; at least
    :data:`CHECK_MIN_SAMPLES` of them) the amplitude ratio of ``ay`` to ``vx r``
    (:func:`_amplitude_ratio`, on samples where either exceeds ``MIN_TURN_ACCEL``: in
    transients ay lags vx r, which a median of sample ratios mistook for km/h) and the
    median of the apparent wheelbase ``delta vx / r`` must lie in :data:`AY_RATIO_RANGE` and in
    :data:`APPARENT_WHEELBASE_FACTORS` x `wheelbase` (or x :data:`WHEELBASE_RANGE`).
    The two checks share ``r`` and ``vx``, which tells a sign flip of ``r`` (both
    negative) from one of ``ay`` or ``delta``; the size of a scale error names the
    likely unit (km/h or mph in ``vx``, g in ``ay``, deg/s in ``r``, degrees or a
    steering-wheel angle in ``delta``).

    Parameters
    ----------
    columns : Mapping[str, ndarray]
        Canonical columns on one time base (NaN where missing).
    wheelbase : float, optional
        The vehicle's wheelbase ``a + b`` [m].

    Returns
    -------
    list of Finding
    """
    vx, ay, r, delta = (columns.get(c) for c in ("vx", "ay", "r", "delta"))
    if vx is None or r is None:
        return []
    with np.errstate(invalid="ignore", divide="ignore"):
        moving = vx > CHECK_MIN_SPEED
        q = lapp = math.nan
        if ay is not None:
            vr = vx * r
            q, n_q = _amplitude_ratio(ay, vr, moving & np.isfinite(ay) & np.isfinite(vr)
                                      & ((np.abs(vr) > MIN_TURN_ACCEL)
                                         | (np.abs(ay) > MIN_TURN_ACCEL)))
        if delta is not None:
            kappa = r / vx
            lapp, n_l = _median_ratio(delta, kappa, moving & (np.abs(r) > MIN_YAW_RATE)
                                      & (np.abs(kappa) > MIN_CURVATURE) & np.isfinite(delta))
    lo, hi = AY_RATIO_RANGE
    base = (wheelbase, wheelbase) if wheelbase is not None else WHEELBASE_RANGE
    lo_l, hi_l = APPARENT_WHEELBASE_FACTORS[0] * base[0], APPARENT_WHEELBASE_FACTORS[1] * base[1]
    ay_bad = np.isfinite(q) and not lo <= q <= hi
    d_bad = np.isfinite(lapp) and not lo_l <= lapp <= hi_l
    if ay_bad:
        ay_text = (f"ay / (vx r) = {q:.3g} (amplitude ratio) over {n_q} turning samples, expected "
                   f"{lo:g}-{hi:g} (steady turning: ay = vx r)")
    if np.isfinite(lapp):
        wb = f"the wheelbase {wheelbase:g} m" if wheelbase is not None else \
            f"a wheelbase of {base[0]:g}-{base[1]:g} m"
        d_text = (f"median delta vx / r = {lapp:.3g} m over {n_l} turning samples, expected "
                  f"{lo_l:.3g}-{hi_l:.3g} m ({wb} plus understeer)")
    findings = []
    if ay_bad and q < 0:
        if np.isfinite(lapp) and lapp < 0:
            return [Finding("ay and delta against r", ("r",),
                            f"r has the opposite sign of both ay ({ay_text}) and delta "
                            f"({d_text}): r looks sign-flipped (ISO 8855: + left)")]
        if np.isfinite(lapp):
            findings.append(Finding("ay against vx*r", ("ay",),
                                    f"{ay_text}; delta agrees with r: ay looks sign-flipped "
                                    "(ISO 8855: + left)"))
        else:
            findings.append(Finding("ay against vx*r", ("ay", "r"),
                                    f"{ay_text}: ay or r looks sign-flipped (ISO 8855: + left)"))
    elif ay_bad:
        blamed = {"vx looks like km/h": "vx", "vx looks like mph": "vx", "ay looks like g": "ay",
                  "r looks like deg/s": "r", "ay looks like ft/s^2": "ay"}
        guess = _closest_unit(q, (("vx looks like km/h", 1 / _KMH), ("vx looks like mph", 1 / _MPH),
                                  ("ay looks like g", 1 / _G), ("r looks like deg/s", 1 / _DEG),
                                  ("ay looks like ft/s^2", _FT)), 1.0)  # within a factor 2
        if guess is not None:
            why, col = guess[0], blamed[guess[0]]
            findings.append(Finding("ay against vx*r", (col,),
                                    f"{ay_text}: {why} (a factor of {1 / guess[1]:.3g})"))
            if col in ("vx", "r"):
                d_bad = False  # the same channel explains the apparent wheelbase
        else:
            findings.append(Finding("ay against vx*r", ("vx", "ay", "r"),
                                    f"{ay_text}: one of vx, ay, r has a wrong unit or scale"))
    if d_bad:
        ref = wheelbase if wheelbase is not None else 0.5 * sum(WHEELBASE_RANGE)
        if lapp < 0:
            who = "ay agrees with r: delta" if np.isfinite(q) and not ay_bad else "delta or r"
            problem = f"{d_text}; {who} looks sign-flipped (ISO 8855: + left)"
        elif lapp > hi_l:
            causes = []
            if lo_l <= lapp / _DEG <= hi_l:
                causes.append("degrees in a rad column (x 57.3)")
            if lo_l <= lapp / 10.0 and lapp / 25.0 <= hi_l:
                causes.append("a steering-wheel angle (divide by the steering ratio)")
            problem = (f"{d_text}: delta is {lapp / ref:.3g} x what r / vx implies"
                       + (f": {' or '.join(causes)}?" if causes else ""))
        else:
            problem = (f"{d_text}: delta is {ref / lapp:.3g} x smaller than r / vx implies "
                       "(divided by the steering ratio twice, or a wrong unit?)")
        findings.append(Finding("delta against r/vx", ("delta",), problem))
    return findings


def _partner(name: str, columns: Mapping[str, np.ndarray]) -> np.ndarray | None:
    """The signal a channel must follow when it works (None if the log lacks it)."""
    c = columns
    with np.errstate(invalid="ignore", divide="ignore"):
        if name in ("delta", "ay", "r", "vx") and name in c:
            return c[name]
        if name == "r/vx" and {"r", "vx"} <= set(c):
            return np.where(c["vx"] > CHECK_MIN_SPEED, c["r"] / c["vx"], np.nan)
        if name == "ay/vx" and {"ay", "vx"} <= set(c):
            return np.where(c["vx"] > CHECK_MIN_SPEED, c["ay"] / c["vx"], np.nan)
        if name == "vx*r" and {"vx", "r"} <= set(c):
            return c["vx"] * c["r"]
        wheels = [c[w] for w in _WHEELS if w in c]
        if name == "the wheel speeds" and wheels:
            return np.mean(wheels, axis=0)
    return None


_STEER = (("delta", 0.02, "rad"), ("ay", 2.0, "m/s^2"))
_PARTNERS: Mapping[str, tuple[tuple[str, float, str], ...]] = {
    "tau_s": _STEER,
    "tau_m": _STEER,
    "delta": (("r/vx", 0.01, "1/m"),),
    "r": (("ay/vx", 0.05, "rad/s"),),
    "ay": (("vx*r", 2.0, "m/s^2"),),
    "vx": (("the wheel speeds", 5.0, "rad/s"),),
    "ax": (("vx", 3.0, "m/s"),),
    **{w: (("vx", 3.0, "m/s"),) for w in _WHEELS},
    "delta_dot": (("delta", 0.02, "rad"),),
    "vy_ref": (("ay", 2.0, "m/s^2"),),
    "tau_a_ref": (("ay", 2.0, "m/s^2"),),
    "r_dot": (("r", 0.1, "rad/s"),),
}
"""Channel -> the signals that must move it when it works: (signal, least spread
(1st-99th percentile) that counts as moving, unit). ``grade`` and ``mu_ref`` may be
constant, so they have none."""


def check_stuck(columns: Mapping[str, np.ndarray],
                longest: Mapping[str, tuple[float, float, float]]) -> list[Finding]:
    """Channels constant (stuck, all zero) for most of the log while what they measure moves.

    A channel whose longest run of one repeated value lasts at least
    :data:`DEAD_FRACTION` of the log is dead if, during that run, a partner signal
    moves (:data:`_PARTNERS`: a steering torque with ``delta`` or ``ay``, ``delta`` with
    the path curvature ``r / vx``, ``ay`` with ``vx r``, a wheel speed with ``vx``, ...).
    A constant channel whose partners are constant too (a synthetic steady log) passes.
    ``tau_m`` may be zero on purpose (a car without steering assist): its finding is
    never fatal.

    Parameters
    ----------
    columns : Mapping[str, ndarray]
        Canonical columns on one time base, with ``t`` [s].
    longest : Mapping[str, tuple of float]
        Channel -> ``(t_start, t_end, value)`` of its longest constant run
        (:func:`constant_runs`).

    Returns
    -------
    list of Finding
    """
    t = columns["t"]
    duration = float(t[-1] - t[0]) if t.shape[0] > 1 else 0.0
    findings = []
    for col, (t0, t1, value) in longest.items():
        if duration <= 0.0 or t1 - t0 < DEAD_FRACTION * duration or col not in _PARTNERS:
            continue
        i0, i1 = np.searchsorted(t, [t0, t1 + 1e-9 * duration])
        for name, least, unit in _PARTNERS[col]:
            s = _partner(name, columns)
            if s is None:
                continue
            s = s[i0:i1]
            s = s[np.isfinite(s)]
            if s.shape[0] < CHECK_MIN_SAMPLES:
                continue
            p1, p99 = np.percentile(s, [1.0, 99.0])
            if p99 - p1 < least:
                continue
            whole = t0 <= t[0] and t1 >= t[-1]
            what = "all zero" if value == 0.0 and whole else \
                f"constant at {format_value(value)}"
            advice = ("; without steering assist 0 is right" if col == "tau_m" else
                      "; drop the torque columns to run the force-only estimator "
                      "(--method force)" if col == "tau_s" else "")
            findings.append(Finding(
                "stuck channel", (col,),
                f"{what} for {format_value(round(t1 - t0, 6))} s of the log's "
                f"{format_value(round(duration, 6))} s (t = {format_value(t0)}-"
                f"{format_value(t1)} s) while {name} moves by {p99 - p1:.3g} {unit} "
                f"(1st-99th percentile): a dead, stuck or unconnected sensor{advice}",
                fatal=col != "tau_m"))
            break
    return findings
