"""The operating range of a vehicle as its logs show it, and the design grid spanning it.

The robust stability region (Eq. 14) is measured on a grid of speeds and frictions
(Fig. 7 axes).  The packaged grids are the paper's (10-30 m/s, mu <= 1); a track car
that runs 16-61 m/s on a surface of mu ~1.15 is then designed for states it never
visits and not for those it does.  :func:`operating_range` reads the range from logs,
:func:`with_operating_range` puts it into the design settings
(:class:`~frictionlab.design.settings.OperatingRangeSettings` holds the rules;
``docs/design.md``, "Grid from the logs").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from frictionlab.design.settings import DesignSettings, OperatingRangeSettings
from frictionlab.errors import UserInputError
from frictionlab.io.record import Log, LogError
from frictionlab.models.parameters import GRAVITY

MU_MAX_LIMIT = 2.0
"""Largest ``mu_max`` a design config accepts (``DesignSettings.mu_max``) [-]."""

MIN_RUN_S = 1.0
"""Shortest run of finite samples the utilisation is computed on [s] (the low-pass
needs a few filter lengths of data)."""


@dataclass(frozen=True)
class OperatingRange:
    """Speeds and friction of a vehicle's logs, as the design grid uses them.

    Attributes
    ----------
    vx_min, vx_max : float
        Ends of the speed range [m/s]: the ``speed_quantiles`` of ``vx`` over the
        samples at or above ``min_speed``.
    utilisation : float
        The ``utilisation_quantile`` of ``sqrt(ax^2 + ay^2) / g`` after the low-pass [-],
        of the log where it is largest: a lower bound of the road's mu (``ay`` alone
        when a log has no ``ax``).
    mu_max : float
        Upper end of the design's mu range [-]: ``utilisation (1 + mu_margin)`` rounded
        up to ``mu_step``, at least the configured ``mu_max``.
    n_samples : int
        Samples at or above ``min_speed`` the range was read from.
    sources : tuple of str
        The logs (file names).
    without_ax : tuple of str
        Logs without an ``ax`` column (utilisation from ``ay`` only).
    """

    vx_min: float
    vx_max: float
    utilisation: float
    mu_max: float
    n_samples: int
    sources: tuple[str, ...]
    without_ax: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """Plain data for the gains file's ``design.operating_range``."""
        return {"vx_min_m_s": round(self.vx_min, 3), "vx_max_m_s": round(self.vx_max, 3),
                "utilisation": round(self.utilisation, 4), "mu_max": self.mu_max,
                "n_samples": self.n_samples, "logs": list(self.sources),
                "logs_without_ax": list(self.without_ax)}

    def line(self) -> str:
        """One line for the user: what the grid now spans and why."""
        return (f"design grid from {len(self.sources)} log(s): vx {self.vx_min:.1f}-"
                f"{self.vx_max:.1f} m/s, mu up to {self.mu_max:g} (combined acceleration "
                f"reaches {self.utilisation:.3f} g)")


def _name(log: Log, i: int) -> str:
    return log.source.name if log.source is not None else f"log {i}"


def operating_range(logs: Sequence[Log], settings: OperatingRangeSettings,
                    mu_floor: float) -> OperatingRange:
    """Speed range and friction level of ``logs`` (see :class:`OperatingRange`).

    Parameters
    ----------
    logs : sequence of Log
        Canonical logs with ``t``, ``vx``, ``ay`` (``ax`` optional) in SI units.
    settings : OperatingRangeSettings
    mu_floor : float
        The configured ``mu_max`` [-]: the logs may raise it, never lower it (a log
        that never corners hard shows a low utilisation, not a slippery road).

    Returns
    -------
    OperatingRange

    Raises
    ------
    UserInputError
        No log, a log without ``vx`` or ``ay`` (a :class:`LogError` naming it), no
        sample at or above ``min_speed``, or a utilisation that needs ``mu_max`` above
        :data:`MU_MAX_LIMIT` (acceleration in the wrong unit?).
    """
    # scipy.signal is slow to import: only a design from logs pays for it
    from frictionlab.identification.preprocess import lowpass, runs, sample_time

    if not logs:
        raise UserInputError("no log given for the design's operating range")
    speeds, utils, no_ax = [], [], []
    for i, log in enumerate(logs):
        for col in ("vx", "ay"):
            if col not in log:
                raise LogError(f"the design's operating range needs {col!r}", log.source,
                               column=col, located=False)
        vx = np.asarray(log["vx"], float)
        ay = np.asarray(log["ay"], float)
        ax = np.asarray(log["ax"], float) if "ax" in log else np.zeros_like(ay)
        if "ax" not in log:
            no_ax.append(_name(log, i))
        moving = np.isfinite(vx) & (vx >= settings.min_speed)
        speeds.append(vx[moving])
        dt = sample_time(np.asarray(log.t, float), log.source)
        ok = moving & np.isfinite(ax) & np.isfinite(ay)
        # each finite run apart: a held gap is NaN, and filtfilt would spread it
        mine = [np.hypot(lowpass(ax[a:b], dt, settings.lowpass_hz),
                         lowpass(ay[a:b], dt, settings.lowpass_hz)) / GRAVITY
                for a, b in runs(ok) if (b - a) * dt >= MIN_RUN_S]
        if mine:  # per log: a short hard log is not diluted by long gentle ones
            utils.append(float(np.quantile(np.concatenate(mine),
                                           settings.utilisation_quantile)))
    names = tuple(_name(lg, i) for i, lg in enumerate(logs))
    vx_all = np.concatenate(speeds)
    if vx_all.size == 0 or not utils:
        raise UserInputError(f"{', '.join(names)}: no run of {MIN_RUN_S:g} s at or above "
                             f"min_speed = {settings.min_speed:g} m/s: no operating range")
    lo_q, hi_q = settings.speed_quantiles
    vx_min, vx_max = (float(v) for v in np.quantile(vx_all, [lo_q, hi_q]))
    util = max(utils)
    step = settings.mu_step
    # the rounding up must not add a step for a product that is a multiple already
    raised = math.ceil(round(util * (1.0 + settings.mu_margin) / step, 9)) * step
    mu_max = max(float(mu_floor), round(raised, 9))
    if mu_max > MU_MAX_LIMIT:
        raise UserInputError(
            f"{', '.join(names)}: the combined acceleration reaches {util:.2f} g (quantile "
            f"{settings.utilisation_quantile:g}), which would need mu_max = {mu_max:g} > "
            f"{MU_MAX_LIMIT:g}; are ax, ay in m/s^2?")
    return OperatingRange(vx_min=vx_min, vx_max=vx_max, utilisation=util, mu_max=mu_max,
                          n_samples=int(vx_all.size), sources=names, without_ax=tuple(no_ax))


def grid_speeds(vx_min: float, vx_max: float, n: int) -> tuple[float, ...]:
    """``n`` speeds evenly spaced over ``[vx_min, vx_max]`` [m/s], rounded to 0.1 m/s,
    duplicates merged (a log at constant speed gives one value)."""
    values = np.round(np.linspace(vx_min, vx_max, n), 1) if n > 1 else \
        np.round([0.5 * (vx_min + vx_max)], 1)
    return tuple(float(v) for v in np.unique(values))


def with_operating_range(settings: DesignSettings, rng: OperatingRange) -> DesignSettings:
    """``settings`` with both grids' speeds spanning ``rng`` and its ``mu_max``.

    Each grid keeps its number of speeds (:func:`grid_speeds`); every other setting,
    the mu axis ``mu_max (1..n)/n`` and the error box ``|e2| <= mu_max`` included,
    follows ``mu_max`` as for a config that names it.
    """
    grid = replace(settings.grid, vx=grid_speeds(rng.vx_min, rng.vx_max,
                                                 len(settings.grid.vx)))
    val = replace(settings.validation_grid, vx=grid_speeds(
        rng.vx_min, rng.vx_max, len(settings.validation_grid.vx)))
    return replace(settings, mu_max=rng.mu_max, grid=grid, validation_grid=val)
