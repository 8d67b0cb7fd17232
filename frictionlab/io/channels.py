"""Channel maps: from a logger's vendor channels to frictionlab's canonical columns.

A channel map is a small YAML file naming, per canonical column, the source channel
of a measurement file and how to convert it to SI::

    channels:                     # canonical name -> source channel
      vx:    {source: VehSpd, unit: km/h}
      ay:    {source: AccLat, unit: g}
      r:     {source: YawRate, unit: deg/s}
      delta: {source: SteerWhlAng, unit: deg, scale: 0.0625}   # 16:1 steering ratio
      omega_rl: {source: WhlSpdRL, unit: rpm}
    rate: 100                     # Hz, the common time base

The canonical value is ``convert(raw, unit -> SI) * scale + offset`` (``scale`` 1 and
``offset`` 0 by default); ``steering_ratio: 16`` (for ``delta`` and ``delta_dot``)
divides by the ratio as well. See ``docs/real-logs.md``.

Units come from the explicit table :data:`UNITS` rather than a units library (pint,
astropy): the set a vehicle logger uses is small, the factors are exact and
reviewable in one place, each unit carries its dimension so that a speed channel
declared in ``deg`` is refused, and frictionlab gains no dependency.
"""

from __future__ import annotations

import difflib
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from frictionlab.io.input_files import excerpt
from frictionlab.io.yaml_files import ConfigError, load_dataclass
from frictionlab.models.signals import CANONICAL_COLUMNS, channel

__all__ = [
    "UNITS",
    "ChannelMap",
    "ChannelSpec",
    "Unit",
    "identity_map",
    "load_channel_map",
    "unit",
]


@dataclass(frozen=True)
class Unit:
    """A unit of the table: ``SI value = raw * factor + offset``.

    Parameters
    ----------
    name : str
        Spelling in a channel map.
    dimension : str
        Physical dimension (``"speed"``, ``"angle"``, ...); must match the
        canonical column's.
    factor : float
        Multiplier to the SI unit of the dimension.
    offset : float
        Added after the multiplication (0 for every unit in the table so far).
    """

    name: str
    dimension: str
    factor: float
    offset: float = 0.0


_DEG = math.pi / 180.0
_UNIT_LIST = (
    Unit("s", "time", 1.0), Unit("ms", "time", 1e-3), Unit("us", "time", 1e-6),
    Unit("m/s", "speed", 1.0), Unit("km/h", "speed", 1.0 / 3.6), Unit("kph", "speed", 1.0 / 3.6),
    Unit("mph", "speed", 0.44704),
    Unit("m/s^2", "acceleration", 1.0), Unit("m/s2", "acceleration", 1.0),
    Unit("g", "acceleration", 9.80665),
    Unit("rad", "angle", 1.0), Unit("deg", "angle", _DEG), Unit("mrad", "angle", 1e-3),
    Unit("rad/s", "angular_rate", 1.0), Unit("deg/s", "angular_rate", _DEG),
    Unit("rpm", "angular_rate", 2.0 * math.pi / 60.0),
    Unit("rad/s^2", "angular_acceleration", 1.0), Unit("deg/s^2", "angular_acceleration", _DEG),
    Unit("N*m", "torque", 1.0), Unit("Nm", "torque", 1.0), Unit("N m", "torque", 1.0),
    Unit("N.m", "torque", 1.0), Unit("kN*m", "torque", 1e3),
    Unit("-", "dimensionless", 1.0), Unit("1", "dimensionless", 1.0),
    Unit("%", "dimensionless", 0.01),
)
UNITS: Mapping[str, Unit] = MappingProxyType({u.name: u for u in _UNIT_LIST})
"""Accepted unit spellings (case-sensitive: ``g`` is not ``G``)."""

_SI_DIMENSION = MappingProxyType({
    "s": "time", "m/s": "speed", "m/s^2": "acceleration", "rad": "angle",
    "rad/s": "angular_rate", "rad/s^2": "angular_acceleration", "N m": "torque",
    "-": "dimensionless",
})
"""Dimension of each SI unit spelled in :mod:`frictionlab.models.signals`."""

_RATIO_COLUMNS = ("delta", "delta_dot")
_SPEC_KEYS = ("source", "unit", "scale", "offset", "steering_ratio")
_TOP_KEYS = ("channels", "rate", "max_bridge")
_NAME_RE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")

MAX_FACTOR = 1e9
"""Largest ``|scale|`` and ``|offset|`` of a channel (and smallest ``|scale|``, 1e-9): keeps
the converted values finite and meaningful."""

MIN_STEERING_RATIO, MAX_STEERING_RATIO = 1.0, 100.0
"""Accepted ``steering_ratio`` range [-]."""

MAX_SOURCE_NAME = 256
"""Longest source channel name [characters]."""


def unit(name: str) -> Unit:
    """The :class:`Unit` spelled `name`.

    Raises
    ------
    KeyError
        If the unit is not in :data:`UNITS` (the message lists the known ones).
    """
    try:
        return UNITS[name]
    except KeyError:
        raise KeyError(f"unknown unit {name!r} (known: {', '.join(UNITS)})") from None


def dimension_of(column: str) -> str:
    """Physical dimension of a canonical column (from its SI unit)."""
    return _SI_DIMENSION[channel(column).unit]


@dataclass(frozen=True)
class ChannelSpec:
    """How one canonical column is obtained from a source channel.

    Parameters
    ----------
    column : str
        Canonical column name.
    source : str
        Channel name in the measurement file.
    unit : str
        Unit of the source channel (a key of :data:`UNITS`), of the column's dimension.
    scale : float
        Applied after the unit conversion (e.g. ``1/16`` for a 16:1 steering ratio).
    offset : float
        Added after `scale`, in the canonical SI unit.
    steering_ratio : float or None
        Steering-wheel to road-wheel ratio [-] when the source is a steering-wheel
        angle or rate (``delta``, ``delta_dot`` only); divides the value.
    """

    column: str
    source: str
    unit: str
    scale: float = 1.0
    offset: float = 0.0
    steering_ratio: float | None = None

    @property
    def gain(self) -> float:
        """Total factor from the raw value to SI: ``unit.factor * scale / steering_ratio``."""
        g = UNITS[self.unit].factor * self.scale
        return g / self.steering_ratio if self.steering_ratio else g

    @property
    def bias(self) -> float:
        """Total offset [SI]: ``unit.offset * scale / steering_ratio + offset``."""
        b = UNITS[self.unit].offset * self.scale
        b = b / self.steering_ratio if self.steering_ratio else b
        return b + self.offset

    def convert(self, raw: Any) -> Any:
        """Canonical SI values of raw samples: ``raw * gain + bias`` (NaN stays NaN).

        A float64 array in SI already (gain 1, bias 0: every canonical column without a
        channel map) is returned as it is, not copied; callers do not write into it.
        """
        gain, bias = self.gain, self.bias
        if isinstance(raw, np.ndarray) and raw.dtype == np.float64:
            if gain == 1.0 and bias == 0.0:
                return raw
            out = raw * gain
            out += bias  # in place: one array of the log's length, not two
            return out
        return raw * gain + bias

    def describe(self) -> str:
        """One line: ``'VehSpd' [km/h]`` plus scale/offset/ratio when not neutral."""
        parts = [f"{self.source!r} [{self.unit}]"]
        if self.scale != 1.0:
            parts.append(f"x {self.scale:g}")
        if self.steering_ratio:
            parts.append(f"/ {self.steering_ratio:g} (steering ratio)")
        if self.offset:
            parts.append(f"{self.offset:+g}")
        return " ".join(parts)


@dataclass(frozen=True)
class _MapFile:
    """Top level of a channel-map file (validated by :func:`load_dataclass`)."""

    channels: Any = field(metadata={"free_mapping": True, "doc": "canonical -> source"})
    rate: float | None = field(default=None, metadata={"ge": 10.0, "le": 5000.0,
                                                       "unit": "Hz"})
    max_bridge: float | None = field(default=None, metadata={"ge": 0.0, "le": 60.0,
                                                             "unit": "s"})


@dataclass(frozen=True)
class ChannelMap:
    """A validated channel map.

    Parameters
    ----------
    channels : Mapping[str, ChannelSpec]
        Canonical column -> spec, in canonical order.
    rate : float or None
        Common time base [Hz]; None: keep the file's time stamps when all channels
        share them, else the fastest channel's rate.
    max_bridge : float or None
        Longest run of missing samples bridged by interpolation [s]; None for the
        default of :func:`frictionlab.io.ingest.load_measurements`.
    source : Path or None
        The file the map was read from (for messages).
    """

    channels: Mapping[str, ChannelSpec]
    rate: float | None = None
    max_bridge: float | None = None
    source: Path | None = None

    def __post_init__(self) -> None:
        ordered = {c: self.channels[c] for c in CANONICAL_COLUMNS if c in self.channels}
        object.__setattr__(self, "channels", MappingProxyType(ordered))

    def spec(self, column: str) -> ChannelSpec | None:
        """The spec of a canonical column, or None when the map does not name it."""
        return self.channels.get(column)

    def sources(self) -> dict[str, str]:
        """Canonical column -> source channel name."""
        return {c: s.source for c, s in self.channels.items()}

    @property
    def name(self) -> str:
        """The map file for messages (``'<identity>'`` for :func:`identity_map`)."""
        return str(self.source) if self.source is not None else "<identity>"


def identity_map(columns: Any, rate: float | None = None) -> ChannelMap:
    """A map reading canonical columns as they are (SI units, same names).

    Parameters
    ----------
    columns : iterable of str
        Names; the canonical ones are kept, others ignored.
    rate : float, optional
        Common time base [Hz].
    """
    specs = {c: ChannelSpec(c, c, channel(c).unit) for c in columns if c in CANONICAL_COLUMNS}
    return ChannelMap(specs, rate=rate)


def _resolve(path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    if p.exists():
        return p
    text = str(path)
    if _NAME_RE.fullmatch(text):
        folder = resources.files("frictionlab.configs") / "channel_maps"
        candidate = folder / f"{text.removesuffix('.yaml')}.yaml"
        if candidate.is_file():
            return Path(str(candidate))
    return p  # load_dataclass reports "file not found"


def _number(value: Any, shown: str, key: str, *, positive: bool = False,
            limit: float = MAX_FACTOR) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(shown, key, f"expected a number, got {excerpt(value)}")
    try:
        num = float(value)
    except OverflowError:
        raise ConfigError(shown, key, f"must be a finite number, got {excerpt(value, 40)}"
                          ) from None
    if not math.isfinite(num):
        raise ConfigError(shown, key, f"must be a finite number, got {num!r}")
    if positive and num <= 0.0:
        raise ConfigError(shown, key, f"must be > 0, got {num!r}")
    if not abs(num) <= limit:
        raise ConfigError(shown, key, f"|value| must be <= {limit:g}, got {num!r}")
    return num


def _spec(column: str, data: Any, shown: str) -> ChannelSpec:
    key = f"channels.{column}"
    if column not in CANONICAL_COLUMNS:
        close = difflib.get_close_matches(str(column), CANONICAL_COLUMNS, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise ConfigError(shown, key, f"unknown canonical column {excerpt(column, 40)} "
                                      f"(canonical columns: {', '.join(CANONICAL_COLUMNS)}){hint}")
    if isinstance(data, str):  # short form: `vx: VehSpd` (SI unit)
        data = {"source": data}
    if not isinstance(data, Mapping):
        raise ConfigError(shown, key, f"expected a mapping with 'source' and 'unit', got "
                                      f"{excerpt(data)}")
    for k in data:
        if k not in _SPEC_KEYS:
            raise ConfigError(shown, f"{key}.{str(k)[:40]}",
                              f"unknown key (expected one of: {', '.join(_SPEC_KEYS)})")
    src = data.get("source")
    if not isinstance(src, str) or not src.strip():
        raise ConfigError(shown, f"{key}.source", f"missing or empty source channel name, "
                                                  f"got {excerpt(src)}")
    if len(src.strip()) > MAX_SOURCE_NAME or not src.isprintable():
        raise ConfigError(shown, f"{key}.source", f"a channel name must be printable and at "
                                                  f"most {MAX_SOURCE_NAME} characters, got "
                                                  f"{excerpt(src)}")
    si = channel(column).unit
    unit_name = data.get("unit", si)
    if not isinstance(unit_name, str) or unit_name not in UNITS:
        raise ConfigError(shown, f"{key}.unit",
                          f"unknown unit {excerpt(unit_name, 40)} (known: {', '.join(UNITS)})")
    want = dimension_of(column)
    if UNITS[unit_name].dimension != want:
        raise ConfigError(shown, f"{key}.unit",
                          f"unit {unit_name!r} measures "
                          f"{UNITS[unit_name].dimension.replace('_', ' ')}, but {column!r} "
                          f"measures {want.replace('_', ' ')} (in {si})")
    scale = _number(data.get("scale", 1.0), shown, f"{key}.scale")
    if abs(scale) < 1.0 / MAX_FACTOR:
        raise ConfigError(shown, f"{key}.scale", f"must not be 0 (|scale| >= "
                                                 f"{1.0 / MAX_FACTOR:g}), got {scale!r}")
    offset = _number(data.get("offset", 0.0), shown, f"{key}.offset")
    ratio = data.get("steering_ratio")
    if ratio is not None:
        if column not in _RATIO_COLUMNS:
            raise ConfigError(shown, f"{key}.steering_ratio",
                              f"only for {', '.join(_RATIO_COLUMNS)} (a steering-wheel angle "
                              "or rate); use 'scale' for other columns")
        ratio = _number(ratio, shown, f"{key}.steering_ratio", positive=True)
        if not MIN_STEERING_RATIO <= ratio <= MAX_STEERING_RATIO:
            raise ConfigError(shown, f"{key}.steering_ratio",
                              f"must be {MIN_STEERING_RATIO:g}-{MAX_STEERING_RATIO:g} (a "
                              f"steering-wheel to road-wheel ratio), got {ratio!r}")
    return ChannelSpec(column, src.strip(), unit_name, scale, offset, ratio)


def load_channel_map(path: str | os.PathLike[str]) -> ChannelMap:
    """Load and validate a channel-map YAML file (always with :func:`yaml.safe_load`).

    Parameters
    ----------
    path : str or Path
        A file, or the name of a packaged map in ``configs/channel_maps/``.

    Returns
    -------
    ChannelMap

    Raises
    ------
    ConfigError
        Naming the file and the key: missing/unreadable/invalid YAML, an unknown
        top-level key, an unknown canonical column, a missing source, an unknown
        unit or one of the wrong dimension, a non-finite or zero scale, a
        steering ratio on a column other than ``delta``/``delta_dot``.
    """
    resolved = _resolve(path)
    shown = str(path)
    top = load_dataclass(resolved, _MapFile)
    if not isinstance(top.channels, Mapping) or not top.channels:
        raise ConfigError(shown, "channels", "expected a non-empty mapping of canonical "
                                             "column -> {source, unit}")
    specs = {str(c): _spec(str(c), d, shown) for c, d in top.channels.items()}
    return ChannelMap(specs, rate=top.rate, max_bridge=top.max_bridge, source=resolved)
