"""Real measurement files -> a canonical :class:`~frictionlab.io.record.Log` plus quality flags.

One entry point, :func:`load_measurements`, reads CSV, Parquet or MDF4 (through
:mod:`frictionlab.io.mdf`), applies a :class:`~frictionlab.io.channels.ChannelMap` (vendor
channel names and units -> canonical SI columns), checks the values, aligns channels of
different rates on one time base, bridges short runs of missing samples and marks long
ones. The result carries per-sample flags that :meth:`frictionlab.runtime.api.Estimator.run`
turns into the estimator's ``hold`` and ``reset`` flags.

Policy (``docs/log-format.md``, "Bad input", is the user-facing description):

- a missing sample is NaN: an empty CSV cell, ``nan``, a Parquet null, or a time stamp of
  the common time base that a channel does not cover;
- a run of missing samples of a channel no longer than `max_bridge` [s] is bridged by
  linear interpolation between the valid neighbours and flagged ``bridged``;
- a longer run, a time gap, or a stretch before a channel's first / after its last sample
  stays NaN in the log and is flagged ``hold`` (the estimator freezes mu_hat and reports
  ``open_loop``); the first sample after it is flagged ``reset`` (filters restart,
  mu_hat kept);
- isolated spikes -- a few ``+-inf`` or out-of-range samples jumping out of the range and
  back (:func:`~frictionlab.io.validation.spike_mask`: at most 1 % of a channel, runs of
  at most 3 samples) -- are rejected, bridged like missing samples and counted in one
  warning;
- plausibility cross-checks between channels (wheel speed x radius against vx, ay against
  vx r, delta against r / vx, channels stuck while their partner moves;
  :mod:`frictionlab.io.validation`) raise a :class:`~frictionlab.io.record.LogError` for a
  channel the requested use needs and warn otherwise;
- structural problems (empty file, missing required column, non-numeric cell, a channel
  infinite or out of range beyond a few spikes, non-monotonic time) raise
  :class:`~frictionlab.io.record.LogError`.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.io import mdf
from frictionlab.io.channels import ChannelMap, ChannelSpec, identity_map, load_channel_map
from frictionlab.io.input_files import excerpt
from frictionlab.io.readers import TableFile
from frictionlab.io.record import ExtraColumnsWarning, Log, LogError
from frictionlab.io.validation import (
    MAX_RATE,
    MIN_RATE,
    Finding,
    check_range,
    check_stuck,
    check_time,
    check_time_base,
    check_wheel_speeds,
    check_yaw,
    constant_runs,
    first_run,
    format_value,
    median,
    plausible_range,
    spike_mask,
    value_range,
)
from frictionlab.models.signals import (
    CANONICAL_COLUMNS,
    METHOD_SENSORS,
    REQUIREMENTS,
    USES,
)

__all__ = [
    "DEFAULT_MAX_BRIDGE",
    "QUALITY_COLUMNS",
    "ChannelInfo",
    "DataQualityWarning",
    "Finding",
    "IngestResult",
    "Quality",
    "gap_free_log",
    "load_measurements",
    "refuse_implausible",
]

DEFAULT_MAX_BRIDGE = 0.1
"""Longest run of missing samples bridged by interpolation [s] (10 samples at 100 Hz)."""

STUCK_AFTER = 1.0
"""A measured channel repeating exactly the same value this long [s] is reported as stuck."""

LOW_SPEED = 3.0
"""Speed [m/s] below which a warning says the estimators hold (their ``min_speed`` default)."""

MAX_GRID_SAMPLES = 50_000_000
"""Refuse a common time base longer than this (a rate or time unit mistake)."""

QUALITY_COLUMNS = ("vx", "ax", "ay", "r", "delta", "tau_s", "tau_m", "omega_fl", "omega_fr",
                   "omega_rl", "omega_rr", "delta_dot", "grade")
"""Columns the estimator consumes (its measurement vector); a gap in any of them holds it.
Gaps in reference columns (``vy_ref``, ``mu_ref``, ...) only leave NaN in the log."""

_MDF_SUFFIXES = (".mf4", ".mdf")
_TABLE_SUFFIXES = (".csv", ".parquet")


class DataQualityWarning(UserWarning):
    """Bridged, held or rejected samples, a stuck channel, a failed cross-check of a channel
    the use does not require, low speed: the data were usable but imperfect."""


def _readonly(a: np.ndarray, dtype: type = bool) -> np.ndarray:
    a = np.array(a, dtype=dtype)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Quality:
    """Per-sample quality flags of an ingested log (read-only bool arrays of equal length).

    Attributes
    ----------
    bridged : ndarray of bool
        A measured channel was interpolated over a short run of missing samples.
    hold : ndarray of bool
        A measured channel has no data (long NaN run, time gap, outside its span):
        the estimator must hold mu_hat (mode ``open_loop``).
    reset : ndarray of bool
        First valid sample after a hold or a time gap: the estimator restarts its
        filters from it, keeping mu_hat.
    """

    bridged: np.ndarray
    hold: np.ndarray
    reset: np.ndarray

    def __post_init__(self) -> None:
        for name in ("bridged", "hold", "reset"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))
        n = {self.bridged.shape, self.hold.shape, self.reset.shape}
        if len(n) != 1 or self.hold.ndim != 1:
            raise UserInputError(f"quality flags must be 1-D of equal length, got shapes {n}")

    @classmethod
    def clean(cls, n: int) -> Quality:
        """Flags of `n` perfect samples."""
        z = np.zeros(n, dtype=bool)
        return cls(z, z, z)

    def __len__(self) -> int:
        return int(self.hold.shape[0])

    def summary(self) -> str:
        """``'bridged 3, hold 250, reset 2 (of 7201 samples)'``."""
        return (f"bridged {int(self.bridged.sum())}, hold {int(self.hold.sum())}, "
                f"reset {int(self.reset.sum())} (of {len(self)} samples)")


@dataclass(frozen=True)
class ChannelInfo:
    """What was read for one canonical column (for ``frictionlab inspect``).

    Attributes
    ----------
    column, source : str
        Canonical column and source channel.
    conversion : str
        The map's conversion, e.g. ``"'VehSpd' [km/h]"``.
    n_samples : int
        Source samples (rows or MDF samples).
    rate : float
        Source rate [Hz] from the median interval of its valid samples (0 if < 2).
    t_first, t_last : float
        First and last valid source time stamps [s].
    minimum, maximum : float
        Range of the valid values [canonical SI unit].
    n_missing : int
        Source samples that were NaN / empty (rejected spikes not counted).
    n_bridged, n_held : int
        Samples of the common time base bridged / left NaN for this channel.
    n_rejected : int
        Source samples rejected as isolated spikes (``+-inf`` or out of range).
    """

    column: str
    source: str
    conversion: str
    n_samples: int
    rate: float
    t_first: float
    t_last: float
    minimum: float
    maximum: float
    n_missing: int
    n_bridged: int
    n_held: int
    n_rejected: int = 0


@dataclass(frozen=True)
class IngestResult:
    """The outcome of :func:`load_measurements`.

    Attributes
    ----------
    log : Log
        Canonical columns on the common time base (NaN where a channel has no data).
    quality : Quality
        Per-sample flags for the estimator.
    warnings : tuple of str
        Data-quality notes (also issued as :class:`DataQualityWarning`).
    channel_map : ChannelMap
        The map used (:func:`~frictionlab.io.channels.identity_map` without one).
    rate : float or None
        Rate of the common time base [Hz] if the channels were resampled, else None
        (the file's own time stamps were kept).
    channels : tuple of ChannelInfo
        Per canonical column, what was read.
    findings : tuple of Finding
        Failed plausibility cross-checks that were warnings (their channels were not
        required), and the rejected spikes (check ``"outliers"``); each is also in
        `warnings`.
    """

    log: Log
    quality: Quality
    warnings: tuple[str, ...]
    channel_map: ChannelMap
    rate: float | None
    channels: tuple[ChannelInfo, ...]
    findings: tuple[Finding, ...] = ()

    @property
    def suspect_columns(self) -> tuple[str, ...]:
        """Columns a failed cross-check blames (rejected spikes aside), in canonical order:
        e.g. a dead ``tau_s`` a method uses only when present, better left out."""
        blamed = {c for f in self.findings if f.check != "outliers" for c in f.columns}
        return tuple(c for c in CANONICAL_COLUMNS if c in blamed)


# ----------------------------------------------------------------------------- reading


def _uses(require: str | Iterable[str]) -> tuple[str, ...]:
    uses = (require,) if isinstance(require, str) else tuple(require)
    for use in uses:
        if use not in REQUIREMENTS and use not in METHOD_SENSORS:
            raise UserInputError(f"unknown log use {use!r} (known: {', '.join(USES)}, or an "
                                 f"estimation method: {', '.join(METHOD_SENSORS)})")
    return uses


def _needs(use: str) -> tuple[str, ...]:
    # a method of the sensor table and a use of the same name require the same columns
    return REQUIREMENTS[use] if use in REQUIREMENTS else METHOD_SENSORS[use].required


def _required(uses: Iterable[str]) -> tuple[str, ...]:
    """Columns the uses (and every use: ``t``) require, in canonical order."""
    needed = {c for u in ("any", *uses) for c in _needs(u)}
    return tuple(c for c in CANONICAL_COLUMNS if c in needed)


def _listed(names: Iterable[str]) -> str:
    names = list(names)
    text = ", ".join(excerpt(n, 40) for n in names[:30])
    return text + (f", ... ({len(names)} in all)" if len(names) > 30 else "") or "nothing"


def _read_table_source(path: Path, cmap: ChannelMap | None, notes: list[str]
                       ) -> tuple[ChannelMap, dict[str, tuple[np.ndarray, np.ndarray]],
                                  np.ndarray | None]:
    with TableFile(path) as table:  # opened once for the header and the data
        header = table.header
        if cmap is None:
            cmap = identity_map(header)
            extras = [h for h in dict.fromkeys(header) if h not in CANONICAL_COLUMNS]
            if extras:
                warnings.warn(f"{path}: ignoring non-canonical column(s) {_listed(extras)}",
                              ExtraColumnsWarning, stacklevel=3)
        t_spec = cmap.spec("t") or ChannelSpec("t", "t", "s")
        if t_spec.source not in header:
            how = (f"the channel map {cmap.name} names {t_spec.source!r}" if cmap.spec("t")
                   else "map 't' to the time column in the channel map")
            raise LogError(f"no time column {t_spec.source!r} ({how}); the file has: "
                           f"{_listed(header)}", path, column="t", located=False)
        for col, spec in cmap.channels.items():
            if spec.source not in header:
                raise LogError(f"source channel {spec.source!r} for {col!r} (channel map "
                               f"{cmap.name}) is not in the file; the file has: "
                               f"{_listed(header)}", path, column=col, located=False)
        data = table.read([t_spec.source, *(s.source for s in cmap.channels.values())])
    t = t_spec.convert(data[t_spec.source])
    _check_time_column(t, path, "t")
    check_time_base(t, path)
    raw = {col: (t, spec.convert(data[spec.source]))
           for col, spec in cmap.channels.items() if col != "t"}
    return cmap, raw, t


def _read_mdf_source(path: Path, cmap: ChannelMap | None, notes: list[str]
                     ) -> tuple[ChannelMap, dict[str, tuple[np.ndarray, np.ndarray]],
                                np.ndarray | None]:
    if cmap is None:
        cmap = identity_map(mdf.channel_names(path))
    if cmap.spec("t") is not None:
        notes.append(f"channel map {cmap.name}: 't' ignored for an MDF file (each channel "
                     "group's master channel gives the time)")
    specs = {c: s for c, s in cmap.channels.items() if c != "t"}
    signals = mdf.read_signals(path, [s.source for s in specs.values()])
    raw = {}
    for col, spec in specs.items():
        t, v = signals[spec.source]
        _check_time_column(t, path, spec.source)
        raw[col] = (t, spec.convert(v))
    return cmap, raw, None


def _check_time_column(t: np.ndarray, path: Path, name: str) -> None:
    bad = ~np.isfinite(t)
    if bad.any():
        first, last, total = first_run(bad)
        raise LogError(f"missing or non-finite time stamps ({total} in all)", path,
                       column=name, rows=(first, last))
    try:
        check_time(t, path)
    except LogError as exc:
        raise LogError(exc.problem, path, column=name, rows=exc.rows) from None


def _check_values(col: str, spec: ChannelSpec, values: np.ndarray, path: Path,
                  cmap: ChannelMap, finite: bool = False) -> None:
    """Refuse infinite values (unless ``finite``: known to be all finite) and values
    outside the plausible range, naming the map's source channel."""
    mapped = cmap.source is not None
    via = f" (source {spec.describe()}, channel map {cmap.name})" if mapped else ""
    inf = None if finite else np.isinf(values)
    if inf is not None and inf.any():
        first, last, total = first_run(inf)
        raise LogError(f"infinite value(s) ({total} in all; a magnitude beyond float64 "
                       f"reads as inf){via}", path, column=col, rows=(first, last))
    try:
        check_range(col, values, path)
    except LogError as exc:
        raise LogError(exc.problem + via, path, column=col, rows=exc.rows) from None


def _check_required(raw: Mapping[str, object], uses: tuple[str, ...], path: Path,
                    cmap: ChannelMap) -> None:
    present = set(raw) | {"t"}
    missing = [c for c in _required(uses) if c not in present]
    if not missing:
        return
    groups: dict[tuple[str, ...], list[str]] = {}
    for col in missing:
        needers = tuple(u for u in uses if u != "any" and col in _needs(u))
        groups.setdefault(needers or ("every use",), []).append(col)
    parts = [f"{', '.join(map(repr, cols))} (needed for {', '.join(n)})"
             for n, cols in groups.items()]
    where = (f"the channel map {cmap.name} does not name it" if cmap.source is not None
             else f"the file has: {_listed(sorted(present, key=CANONICAL_COLUMNS.index))}")
    raise LogError(f"missing required column(s) {'; '.join(parts)}; {where}", path,
                   column=missing[0], located=False)


# ----------------------------------------------------------------------------- alignment


def _period(t: np.ndarray) -> float:
    return median(np.diff(t)) if t.shape[0] > 1 else 0.0


def _align(ts: np.ndarray, vs: np.ndarray, grid: np.ndarray, max_bridge: float,
           on_grid: bool = False, period: float | None = None,
           grid_resets: np.ndarray | None = None, finite: bool = False
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One channel onto the grid: ``(values, bridged, hold, reset)``.

    `on_grid`: `ts` equals `grid` (the file's own time stamps), which spares the
    searches; `grid_resets` are then the indices after the gaps of `grid`, used when
    every sample of the channel is valid. `period`: the median interval of the valid
    samples if the caller has it. `finite`: every value of `vs` is known to be finite.

    Linear interpolation between consecutive valid samples whose interval is at most
    ``max_bridge + period`` (``period``: the median interval of the valid samples);
    grid points inside a longer interval, or more than one period outside the channel's
    valid span (within one period the edge value is held), are NaN and flagged ``hold``;
    the first grid point at or after the end of such an interval is flagged ``reset``.
    Points inside an interval longer than 1.5 periods but short
    enough to bridge are flagged ``bridged``.
    """
    n = grid.shape[0]
    valid = None if finite else np.isfinite(vs)
    all_valid = finite or bool(valid.all())
    tv, vv = (ts, vs) if all_valid else (ts[valid], vs[valid])
    bridged = np.zeros(n, dtype=bool)
    reset = np.zeros(n, dtype=bool)
    if tv.shape[0] == 0:
        return np.full(n, np.nan), bridged, np.ones(n, dtype=bool), reset
    period = period if period is not None else _period(tv)
    tol = 1e-9 * max(period, 1e-9)
    if on_grid and all_valid:  # nothing to interpolate: only the time gaps reset
        reset[grid_resets if grid_resets is not None else
              np.flatnonzero(np.diff(tv) > max_bridge + period + tol) + 1] = True
        return vs, bridged, bridged.copy(), reset
    values = np.interp(grid, tv, vv)
    # up to one period beyond the first/last valid sample the edge value is held (as a
    # sample-and-hold would show it: a slow channel's last sample is still current)
    outside = (grid < tv[0] - period - tol) | (grid > tv[-1] + period + tol)
    hold = outside.copy()
    if tv.shape[0] > 1:
        d = np.diff(tv)
        # index of the last valid sample at or before each grid point
        k = (np.cumsum(valid) - 1 if on_grid else np.searchsorted(tv, grid, side="right") - 1)
        kk = np.clip(k, 0, d.shape[0] - 1)
        inside = (k >= 0) & (k < d.shape[0]) & (grid > tv[kk] + tol)
        length = d[kk]
        long_ = length > max_bridge + period + tol
        bridged = inside & ~long_ & (length > 1.5 * period)
        hold |= inside & long_
        after = np.searchsorted(grid, tv[np.flatnonzero(d > max_bridge + period + tol) + 1]
                                - tol, side="left")
        reset[after[after < n]] = True
    first_in = int(np.searchsorted(grid, tv[0] - period - tol, side="left"))
    if 0 < first_in < n:
        reset[first_in] = True
    values[hold] = np.nan
    return values, bridged, hold, reset & ~hold


def _spike_finding(rejected: Mapping[str, np.ndarray], values: Mapping[str, np.ndarray],
                   rows: bool) -> Finding:
    """One finding for every channel's rejected spikes (row or sample indices, values)."""
    parts = []
    for col, idx in rejected.items():
        shown = ", ".join(f"{'row' if rows else 'sample'} {int(i)}: {format_value(float(x))}"
                          for i, x in zip(idx[:3], values[col][:3], strict=False))
        parts.append(f"{col} {idx.size} ({shown}{', ...' if idx.size > 3 else ''})")
    total = sum(idx.size for idx in rejected.values())
    return Finding(
        "outliers", tuple(rejected),
        f"rejected {total} isolated implausible sample(s) (+-inf, or a jump out of the "
        "plausible range and back; at most 1 % of a channel, runs of at most 3) and bridged "
        f"them like missing samples: {'; '.join(parts)}", fatal=False)


def _runs_text(mask: np.ndarray, t: np.ndarray) -> str:
    first, last, total = first_run(mask)
    return (f"{total} sample(s), first t = {format_value(float(t[first]))}-"
            f"{format_value(float(t[last]))} s (rows {first}-{last})")


# ----------------------------------------------------------------------------- entry point


def load_measurements(
    path: str | os.PathLike[str],
    channel_map: ChannelMap | str | os.PathLike[str] | None = None,
    require: str | Iterable[str] = ("lateral",),
    rate: float | None = None,
    max_bridge: float | None = None,
    wheel_radius: float | None = None,
    wheelbase: float | None = None,
) -> IngestResult:
    """Read a measurement file into a canonical log with per-sample quality flags.

    Parameters
    ----------
    path : str or Path
        ``.csv``, ``.parquet`` or ``.mf4``/``.mdf`` (MDF needs ``frictionlab[mdf]``).
    channel_map : ChannelMap, str or Path, optional
        The map, or a map file (or packaged map name) for
        :func:`~frictionlab.io.channels.load_channel_map`. Without one, the file's
        canonical columns are read in SI units (other columns ignored with an
        :class:`~frictionlab.io.record.ExtraColumnsWarning`).
    require : str or iterable of str
        Uses (keys of :data:`~frictionlab.models.signals.REQUIREMENTS`) or estimation
        methods (keys of :data:`~frictionlab.models.signals.METHOD_SENSORS`) whose
        required columns must be present and plausible. Columns other uses need are
        optional: e.g. without wheel speeds the log still serves lateral estimation.
        A failed plausibility cross-check of a required column is an error; of an
        optional one, a warning.
    rate : float, optional
        Common time base [Hz]; overrides the map's ``rate``. Without either, the
        file's time stamps are kept when all channels share them (CSV, Parquet, an
        MDF file with one channel group), else the fastest channel's rate is used.
    max_bridge : float, optional
        Longest run of missing samples bridged by interpolation [s]; overrides the
        map's ``max_bridge``; default :data:`DEFAULT_MAX_BRIDGE`.
    wheel_radius : float, optional
        The vehicle's rolling radius R [m] for the wheel-speed check (``vx`` against
        ``omega R``); without it R may be anywhere in 0.2-0.5 m.
    wheelbase : float, optional
        The vehicle's wheelbase ``a + b`` [m] for the steer-angle check (``delta``
        against ``r / vx``); without it 2-4 m.

    Returns
    -------
    IngestResult

    Raises
    ------
    LogError
        The file is missing, of an unknown type, unreadable, empty or header-only; a
        source channel named by the map or a required column is missing (the message
        names it and the use that needs it); a cell is non-numeric (row named); a
        value is infinite or outside the plausible range after conversion (with the
        unit hint, e.g. "looks like degrees") beyond a few isolated spikes; time stamps
        are missing, duplicated or go back (rows named); a required column has no valid
        sample at all; a plausibility cross-check of a required column failed (naming
        the column, the check and the likely cause, e.g. "vx looks like km/h").
    ConfigError
        The channel-map file is invalid (naming the key).
    UserInputError
        An MDF file without asammdf installed (names the extra ``mdf``).
    UserInputError
        An unknown use in `require`, or `rate` / `max_bridge` out of range (a ValueError).
    """
    path = Path(path)
    uses = _uses(require)
    if rate is not None and not (np.isfinite(rate) and MIN_RATE <= rate <= MAX_RATE):
        raise UserInputError(f"rate must be {MIN_RATE:g}-{MAX_RATE:g} Hz, got {rate!r}")
    if max_bridge is not None and not (np.isfinite(max_bridge) and max_bridge >= 0):
        raise UserInputError(f"max_bridge must be >= 0 s, got {max_bridge!r}")
    for name, x in (("wheel_radius", wheel_radius), ("wheelbase", wheelbase)):
        if x is not None and not (np.isfinite(x) and x > 0):
            raise UserInputError(f"{name} must be > 0 m, got {x!r}")
    cmap = (channel_map if isinstance(channel_map, ChannelMap) or channel_map is None
            else load_channel_map(channel_map))
    notes: list[str] = []
    suffix = path.suffix.lower()
    if suffix in _MDF_SUFFIXES:
        cmap, raw, t_table = _read_mdf_source(path, cmap, notes)
    elif suffix in _TABLE_SUFFIXES:
        cmap, raw, t_table = _read_table_source(path, cmap, notes)
    else:
        raise LogError(f"unsupported file extension {path.suffix!r} (expected .csv, .parquet "
                       f"or .mf4)", path)
    _check_required(raw, uses, path, cmap)
    needed = set(_required(uses))
    rejected: dict[str, np.ndarray] = {}
    rejected_values: dict[str, np.ndarray] = {}
    had_nan: set[str] = set()
    finite: dict[str, bool] = {}  # columns with every sample finite (most of them)
    ranges: dict[str, tuple[float, float]] = {}  # their minimum and maximum, when known
    for col, (t, v) in raw.items():
        lo, hi = value_range(v)
        if plausible_range(col, lo, hi):  # the common case: no gap, spike or bad value
            finite[col] = True
            ranges[col] = (lo, hi)
            continue
        finite[col] = math.isfinite(lo) and math.isfinite(hi)  # a NaN makes both NaN
        if not finite[col] and np.isnan(v).any():
            had_nan.add(col)
        spikes = spike_mask(col, v)
        if spikes.any():
            rejected[col] = np.flatnonzero(spikes)
            rejected_values[col] = v[spikes]
            v = np.where(spikes, np.nan, v)
            raw[col] = (t, v)
            finite[col] = False
        _check_values(col, cmap.channels[col], v, path, cmap, finite[col])
        if col in needed and not finite[col] and not np.isfinite(v).any():
            raise LogError("no valid sample (every value is missing)", path, column=col)
    findings: list[Finding] = []
    if rejected:
        findings.append(_spike_finding(rejected, rejected_values, t_table is not None))

    # ---- common time base
    bridge = (max_bridge if max_bridge is not None else
              cmap.max_bridge if cmap.max_bridge is not None else DEFAULT_MAX_BRIDGE)
    grid_rate = rate if rate is not None else cmap.rate
    stamps = [t for t, _ in raw.values()] or ([t_table] if t_table is not None else [])
    if not stamps:
        raise LogError("no channels to read", path)
    shared = all(s is stamps[0] or np.array_equal(s, stamps[0]) for s in stamps[1:])
    on_grid = grid_rate is None and shared
    if on_grid:
        grid = stamps[0]
        used_rate = None
        if t_table is None:  # MDF, one time base (a table's 't' was checked when read)
            check_time_base(grid, path, advice="check the MDF master (time) channel")
    else:
        if grid_rate is None:
            periods = [_period(t[np.isfinite(v)]) for t, v in raw.values()]
            periods = [p for p in periods if p > 0]
            if not periods:
                raise LogError("cannot infer a sample rate (fewer than two samples per "
                               "channel); give 'rate' in the channel map", path)
            grid_rate = 1.0 / min(periods)
            if not MIN_RATE * (1 - 1e-6) <= grid_rate <= MAX_RATE * (1 + 1e-6):
                raise LogError(f"the fastest channel is sampled at {grid_rate:.3g} Hz, "
                               f"outside the plausible {MIN_RATE:g} Hz-{MAX_RATE / 1000:g} "
                               "kHz: check the time stamps, or give 'rate' in the channel "
                               "map", path, column="t")
            notes.append(f"channels have different time stamps: aligned on "
                         f"{grid_rate:.6g} Hz (the fastest channel; set 'rate' in the map)")
        t0 = min(float(t[0]) for t in stamps)
        t1 = max(float(t[-1]) for t in stamps)
        count = int(np.floor((t1 - t0) * grid_rate + 1e-6)) + 1
        if count > MAX_GRID_SAMPLES:
            raise LogError(f"a {grid_rate:g} Hz time base over t = {format_value(t0)}-"
                           f"{format_value(t1)} s "
                           f"would have {count} samples (check the time unit and the rate)",
                           path, column="t")
        grid = t0 + np.arange(count) / grid_rate
        used_rate = float(grid_rate)
    n = grid.shape[0]
    grid_period = _period(grid) if on_grid else None
    grid_resets = (np.flatnonzero(np.diff(grid) > bridge + grid_period
                                  + 1e-9 * max(grid_period, 1e-9)) + 1 if on_grid else None)

    # ---- per-channel alignment and global flags
    columns: dict[str, np.ndarray] = {"t": grid}
    hold = np.zeros(n, dtype=bool)
    bridged = np.zeros(n, dtype=bool)
    reset = np.zeros(n, dtype=bool)
    infos = []
    longest: dict[str, tuple[float, float, float]] = {}
    stuck_notes: dict[str, str] = {}
    grid_resets_used = False  # a column on the grid without gaps resets only there
    for col, (t, v) in raw.items():
        all_ok = finite[col]
        n_rejected = int(rejected[col].size) if col in rejected else 0
        spec = cmap.channels[col]
        if on_grid and all_ok:
            # the common case (the file's own time stamps, every sample valid): the values
            # as they are, nothing bridged or held, a reset after each time gap of the grid
            # -- what _align gives, without its flag arrays (a dozen numpy calls a column)
            tv, vv = t, v
            columns[col] = v
            period = grid_period
            lo, hi = ranges[col] if col in ranges else (float(v.min()), float(v.max()))
            if col in QUALITY_COLUMNS:
                grid_resets_used = True
            infos.append(ChannelInfo(
                col, spec.source, spec.describe(), int(v.shape[0]),
                1.0 / period if period > 0 else 0.0, float(t[0]), float(t[-1]), lo, hi,
                0, 0, 0, n_rejected))
        else:
            if all_ok:
                tv, vv = t, v
            else:
                ok = np.isfinite(v)
                tv, vv = t[ok], v[ok]
            period = grid_period if on_grid and all_ok else _period(tv)
            values, b, h, r = _align(t, v, grid, bridge, on_grid, period, grid_resets, all_ok)
            columns[col] = values
            if col in QUALITY_COLUMNS:
                hold |= h
                bridged |= b
                reset |= r
            infos.append(ChannelInfo(
                col, spec.source, spec.describe(), int(v.shape[0]),
                1.0 / period if period > 0 else 0.0,
                float(tv[0]) if tv.size else np.nan, float(tv[-1]) if tv.size else np.nan,
                float(vv.min()) if vv.size else np.nan, float(vv.max()) if vv.size else np.nan,
                int(v.shape[0] - tv.shape[0]) - n_rejected, int(b.sum()), int(h.sum()),
                n_rejected))
            if col in QUALITY_COLUMNS and b.any() and col in had_nan:  # spikes alone: one note
                notes.append(f"column {col!r}: short run(s) of missing samples bridged by "
                             f"interpolation: {_runs_text(b, grid)}")
            if col in QUALITY_COLUMNS and h.any():
                notes.append(f"column {col!r}: no data for {_runs_text(h, grid)}: the "
                             "estimator holds mu_hat there (open_loop) and restarts its "
                             "filters after")
        if col != "grade" and col != "mu_ref":
            s0, s1, val = constant_runs(tv, vv, STUCK_AFTER, finite=True)
            if s0.size:
                i = int(np.argmax(s1 - s0))
                longest[col] = (float(s0[i]), float(s1[i]), float(val[i]))
            if col in QUALITY_COLUMNS and s0.size and not (
                    s0.size == 1 and s0[0] == tv[0] and s1[0] == tv[-1]):
                stuck_notes[col] = (
                    f"column {col!r}: constant at {format_value(longest[col][2])} for "
                    f"{format_value(round(longest[col][1] - longest[col][0], 6))} s "
                    f"(t = {format_value(longest[col][0])}-{format_value(longest[col][1])} s"
                    f"{f'; {s0.size} such runs' if s0.size > 1 else ''}) — a stuck sensor?")

    if grid_resets_used:
        reset[grid_resets] = True

    # ---- plausibility cross-checks (a required channel: error; else a warning)
    stuck = check_stuck(columns, longest)
    dead = {f.columns[0] for f in stuck}
    # a dead channel fails the ratio checks too: say it once, as dead
    findings += stuck + [f for f in (*check_wheel_speeds(columns, wheel_radius),
                                     *check_yaw(columns, wheelbase))
                         if not set(f.columns) <= dead]
    notes += [note for col, note in stuck_notes.items() if col not in dead]
    for f in findings:
        culprits = [c for c in f.columns if c in needed]
        if f.fatal and culprits:  # the rule of refuse_implausible
            raise LogError(f"{f.check}: {f.problem}", path, column=culprits[0])
    notes += [f.message for f in findings]
    prev_hold = np.r_[False, hold[:-1]]
    reset = (reset | (prev_hold & ~hold)) & ~hold
    if n:
        reset[0] = False
    bridged &= ~hold
    if "vx" in columns:
        vx = columns["vx"]
        slow = np.isfinite(vx) & (vx < LOW_SPEED)
        if slow.any():
            back = int((vx[np.isfinite(vx)] < 0).sum())
            notes.append(f"vx below {format_value(LOW_SPEED)} m/s for {_runs_text(slow, grid)}"
                         f"{f', negative in {back}' if back else ''}: the estimators hold "
                         "mu_hat there (low-speed guard, open_loop)")
    for note in notes:
        warnings.warn(f"{path}: {note}", DataQualityWarning, stacklevel=2)
    log = Log.adopt(columns, source=path)  # arrays made here or the reader's, read-only
    return IngestResult(log, Quality(bridged, hold, reset), tuple(notes), cmap, used_rate,
                        tuple(infos), tuple(findings))


def refuse_implausible(result: IngestResult, require: str | Iterable[str]) -> None:
    """Raise the first failed cross-check of a column that `require` needs.

    For a caller that reads a log leniently (``require="any"``) and picks the method from
    the columns it finds: the same rule as :func:`load_measurements` with that `require`.

    Parameters
    ----------
    result : IngestResult
        From :func:`load_measurements`.
    require : str or iterable of str
        Uses or estimation methods, as for :func:`load_measurements`.

    Raises
    ------
    LogError
        Naming the column, the check and the likely cause.
    UserInputError
        An unknown use.
    """
    needed = set(_required(_uses(require)))
    for f in result.findings:
        culprits = [c for c in f.columns if c in needed]
        if f.fatal and culprits:
            raise LogError(f"{f.check}: {f.problem}", result.log.source, column=culprits[0])


def gap_free_log(path: str | os.PathLike[str],
                 channel_map: ChannelMap | str | os.PathLike[str] | None = None,
                 require: str | Iterable[str] = ("any",),
                 checked_uses: Iterable[str] = ()) -> Log:
    """A log for the identification: as :func:`load_measurements`, but without held samples.

    The identification fits dynamics over contiguous samples and must not see
    invented data, so a long gap (a ``hold`` sample) is an error rather than a flag;
    short runs are bridged as usual.

    Parameters
    ----------
    path, channel_map, require
        As for :func:`load_measurements`.
    checked_uses : iterable of str
        Uses (:data:`~frictionlab.models.signals.REQUIREMENTS`) held to the plausibility
        cross-checks although not required: those whose columns the log has
        (:func:`refuse_implausible`); a log may feed one fit and lack another's columns.

    Returns
    -------
    Log

    Raises
    ------
    LogError
        As :func:`load_measurements`, and naming the first held rows when the log has
        a long gap (cut the log at the gap, or identify on the pieces).
    """
    res = load_measurements(path, channel_map, require=require)
    fed = [u for u in checked_uses if u in res.log.available_uses()]
    if fed:
        refuse_implausible(res, fed)
    hold = res.quality.hold
    if hold.any():
        first, last, total = first_run(hold)
        raise LogError(f"long gap or dropout without data ({total} sample(s) in all): the "
                       "identification needs gap-free logs; cut the log at the gap",
                       res.log.source, rows=(first, last))
    return res.log
