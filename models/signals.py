"""Canonical vehicle-log schema (pure data, no I/O).

Every frictionlab stage reads measured or simulated signals through one schema:
the channels below, their SI units and sign conventions (ISO 8855: x forward,
y left, z up; yaw rate, steer angle and moments about z positive to the left /
counter-clockwise seen from above), and plausible ranges that catch unit errors
(a steer angle in degrees, a speed in km/h, a wheel speed in rpm).

``docs/log-format.md`` renders this table for users; :mod:`frictionlab.logs`
reads and writes logs that follow it.

Groups
------
``lateral``
    Required for lateral estimation (the slip-angle / friction observer, Eq. 21).
``longitudinal``
    Wheel speeds, required (with ``t``, ``vx`` and ``ax``) for longitudinal
    estimation (Eqs. 30 and 33).
``optional``
    Used when present (references for validation, ``r_dot`` for Eq. 38, ...).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

__all__ = [
    "CANONICAL_COLUMNS",
    "CHANNELS",
    "GROUPS",
    "REQUIREMENTS",
    "USES",
    "METHOD_SENSORS",
    "Channel",
    "SensorNeeds",
    "channel",
    "missing_for",
    "required_columns",
]

GROUPS: tuple[str, ...] = ("lateral", "longitudinal", "optional")
"""Allowed values of :attr:`Channel.group`."""


@dataclass(frozen=True)
class Channel:
    """One column of the canonical log schema.

    Parameters
    ----------
    name : str
        Column name, exactly as it appears in a CSV header or Parquet schema.
    unit : str
        SI unit (ASCII spelling, e.g. ``"m/s^2"``); ``"-"`` for dimensionless.
    description : str
        Meaning, including the sign convention.
    group : str
        One of :data:`GROUPS`.
    plausible_min, plausible_max : float
        Plausible range of a value in this unit; a value outside it is rejected
        when a log is read, because it almost always means a unit or sign error.
        ``-inf`` / ``inf`` for no bound. A range with
        ``plausible_min == -plausible_max`` is *symmetric* and is checked as
        ``|value| <= plausible_max``.
    hint : str
        Likely cause, appended to the error message when a value exceeds
        ``plausible_max`` (or, for a symmetric range, when ``|value|`` does),
        e.g. ``"looks like degrees"``. Empty for no hint.
    """

    name: str
    unit: str
    description: str
    group: str
    plausible_min: float
    plausible_max: float
    hint: str = ""

    def __post_init__(self) -> None:
        if self.group not in GROUPS:
            raise ValueError(f"channel {self.name!r}: group {self.group!r} not in {GROUPS}")
        if not self.plausible_min < self.plausible_max:
            raise ValueError(f"channel {self.name!r}: empty plausible range")

    @property
    def symmetric(self) -> bool:
        """Whether the plausible range is ``|value| <= plausible_max``."""
        return math.isfinite(self.plausible_max) and self.plausible_min == -self.plausible_max

    @property
    def bounded(self) -> bool:
        """Whether any plausible bound is finite."""
        return math.isfinite(self.plausible_min) or math.isfinite(self.plausible_max)


_INF = math.inf

# fmt: off
CHANNELS: tuple[Channel, ...] = (
    # --- lateral --------------------------------------------------------------
    Channel("t", "s", "time, strictly increasing", "lateral", -_INF, _INF),
    Channel(
        "vx", "m/s", "longitudinal velocity at the CG, + forward", "lateral",
        -5.0, 100.0, "looks like km/h",
    ),
    Channel(
        "ax", "m/s^2", "longitudinal acceleration at the CG, + forward", "lateral",
        -40.0, 40.0, "looks like the wrong unit (expected m/s^2)",
    ),
    Channel(
        "ay", "m/s^2", "lateral acceleration at the CG, + left", "lateral",
        -40.0, 40.0, "looks like the wrong unit (expected m/s^2)",
    ),
    Channel(
        "r", "rad/s", "yaw rate, + left (counter-clockwise seen from above)", "lateral",
        -3.0, 3.0, "looks like deg/s",
    ),
    Channel(
        "delta", "rad", "front road-wheel steer angle, + left", "lateral",
        -1.0, 1.0, "looks like degrees",
    ),
    Channel(
        "tau_s", "N m", "driver torque referred to the kingpin axes, + steers left", "lateral",
        -5000.0, 5000.0, "looks like the wrong unit (expected N m at the kingpin axes)",
    ),
    Channel(
        "tau_m", "N m", "assist torque referred to the kingpin axes, + steers left", "lateral",
        -5000.0, 5000.0, "looks like the wrong unit (expected N m at the kingpin axes)",
    ),
    # --- longitudinal -----------------------------------------------------------
    Channel(
        "omega_fl", "rad/s", "front-left wheel speed, + rolling forward", "longitudinal",
        -50.0, 600.0, "looks like rpm",
    ),
    Channel(
        "omega_fr", "rad/s", "front-right wheel speed, + rolling forward", "longitudinal",
        -50.0, 600.0, "looks like rpm",
    ),
    Channel(
        "omega_rl", "rad/s", "rear-left wheel speed, + rolling forward", "longitudinal",
        -50.0, 600.0, "looks like rpm",
    ),
    Channel(
        "omega_rr", "rad/s", "rear-right wheel speed, + rolling forward", "longitudinal",
        -50.0, 600.0, "looks like rpm",
    ),
    # --- optional ---------------------------------------------------------------
    Channel(
        "delta_dot", "rad/s", "front road-wheel steer rate, + left", "optional",
        -10.0, 10.0, "looks like deg/s, or a steering-wheel rate",
    ),
    Channel(
        "grade", "rad", "road grade, + uphill", "optional",
        -0.5, 0.5, "looks like degrees or percent",
    ),
    Channel(
        "vy_ref", "m/s", "reference (GPS/INS) lateral velocity at the CG, + left", "optional",
        -30.0, 30.0, "looks like km/h",
    ),
    Channel(
        "tau_a_ref", "N m",
        "reference total front-axle aligning moment about the kingpin axes, + steers left "
        "(negative in a steady left turn)",
        "optional",
        -10000.0, 10000.0,
        "looks like the wrong unit (expected N m about the kingpin axes, not a rack force)",
    ),
    Channel(
        "mu_ref", "-", "reference tire-road friction coefficient", "optional",
        0.0, 2.0, "looks like percent",
    ),
    Channel(
        "r_dot", "rad/s^2", "yaw acceleration, + left (used by Eq. 38 when present)", "optional",
        -30.0, 30.0, "looks like deg/s^2",
    ),
)
# fmt: on
"""Every canonical channel, in canonical column order."""

CANONICAL_COLUMNS: tuple[str, ...] = tuple(c.name for c in CHANNELS)
"""Canonical column names, in the order logs are written."""

_BY_NAME: Mapping[str, Channel] = MappingProxyType({c.name: c for c in CHANNELS})


def channel(name: str) -> Channel:
    """Return the :class:`Channel` called `name`.

    Parameters
    ----------
    name : str
        Canonical column name.

    Returns
    -------
    Channel

    Raises
    ------
    KeyError
        If `name` is not a canonical column.
    """
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(
            f"{name!r} is not a canonical log column (known: {', '.join(CANONICAL_COLUMNS)})"
        ) from None


def _group(group: str) -> tuple[str, ...]:
    return tuple(c.name for c in CHANNELS if c.group == group)


REQUIREMENTS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "lateral": _group("lateral"),
        "longitudinal": ("t", "vx", "ax", *_group("longitudinal")),
        "tire_identification": ("t", "vx", "ay", "r", "delta", "vy_ref"),
        "steering_identification": ("t", "delta", "tau_s", "tau_m"),
        "any": ("t",),
    }
)
"""Read-only mapping: use -> columns that use needs (``t`` is needed by every use)."""

USES: tuple[str, ...] = tuple(REQUIREMENTS)
"""Known uses, in the order :meth:`frictionlab.logs.Log.available_uses` reports them."""


@dataclass(frozen=True)
class SensorNeeds:
    """What one estimation method needs from a log.

    Attributes
    ----------
    required : columns without which the method cannot run at all
    optional : columns it uses when present, each with what it adds (or what is lost
        without it)
    """

    required: tuple[str, ...]
    optional: Mapping[str, str]


_BODY_MOTION = ("t", "vx", "ax", "ay", "r", "delta")
_WHEELS = ("omega_fl", "omega_fr", "omega_rl", "omega_rr")
_TORQUES_ADD = ("the aligning-moment estimators (Eq. 5 sensor, Eq. 21 observer and the "
                "aligning-moment peak, Table 3 rows 1-2); without them the lateral channel "
                "is the force-only estimator (Eq. 38)")
_WHEELS_ADD = "the longitudinal estimators (Eqs. 30 and 33, Table 3 rows 3-4) and slip ratios"

METHOD_SENSORS: Mapping[str, SensorNeeds] = MappingProxyType({
    "integrated": SensorNeeds(_BODY_MOTION, MappingProxyType({
        "tau_s": _TORQUES_ADD, "tau_m": _TORQUES_ADD,
        **{w: _WHEELS_ADD for w in _WHEELS},
        "delta_dot": "a measured steer rate (else differentiated from delta)",
        "grade": "road grade in the longitudinal force balance"})),
    "lateral": SensorNeeds((*_BODY_MOTION, "tau_s", "tau_m"), MappingProxyType({
        **{w: "measured slip ratios in the combined-slip lateral model" for w in _WHEELS},
        "delta_dot": "a measured steer rate (else differentiated from delta)"})),
    "force": SensorNeeds(_BODY_MOTION, MappingProxyType({
        **{w: "measured slip ratios in the combined-slip lateral model" for w in _WHEELS},
        "delta_dot": "a measured steer rate (else differentiated from delta)"})),
    "longitudinal": SensorNeeds(("t", "vx", "ax", *_WHEELS), MappingProxyType({
        "grade": "road grade in the longitudinal force balance"})),
    "ekf": SensorNeeds(_BODY_MOTION, MappingProxyType({
        "tau_s": "the aligning-moment measurement (Eq. 5); without it the EKF measures "
                 "Iz r_dot instead (force-only, Eq. 38)",
        "tau_m": "the aligning-moment measurement (Eq. 5); without it the EKF measures "
                 "Iz r_dot instead (force-only, Eq. 38)",
        **{w: "measured slip ratios in the combined-slip lateral model" for w in _WHEELS},
        "delta_dot": "a measured steer rate (else differentiated from delta)"})),
})
"""The sensor table: per estimation method (``frictionlab estimate --method``), the
columns it requires and the ones it uses when present.  ``inspect``, ``estimate`` and
``docs/log-format.md`` all read this one table."""


def missing_for(method: str, columns: Iterable[str]) -> tuple[str, ...]:
    """Required columns of `method` (:data:`METHOD_SENSORS`) that `columns` lacks, in
    canonical order."""
    have = set(columns)
    return tuple(c for c in METHOD_SENSORS[method].required if c not in have)


def required_columns(uses: str | Iterable[str]) -> tuple[str, ...]:
    """Columns needed by one or several uses, in canonical order.

    Parameters
    ----------
    uses : str or iterable of str
        A use (``"lateral"``) or several (``("lateral", "longitudinal")``); see
        :data:`REQUIREMENTS`.

    Returns
    -------
    tuple of str
        The union of the required columns, in canonical column order.

    Raises
    ------
    ValueError
        If a use is unknown.
    """
    if isinstance(uses, str):
        uses = (uses,)
    needed: set[str] = set()
    for use in uses:
        if use not in REQUIREMENTS:
            raise ValueError(f"unknown log use {use!r} (known: {', '.join(USES)})")
        needed.update(REQUIREMENTS[use])
    return tuple(c for c in CANONICAL_COLUMNS if c in needed)
