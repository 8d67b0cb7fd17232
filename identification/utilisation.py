"""The friction a log has used: its peak utilisation, a lower bound on mu.

At any instant the tires of a car on a level road, without aero downforce, carry
``|sum F_i| <= sum mu Fz_i = mu m g`` (Coulomb friction proportional to load, as the
Brush model's ``|F| <= mu Fz``, Eq. 4 and Eq. 34), so the measured acceleration gives

``mu >= sqrt(ax^2 + ay^2) / g``                                   (combined view)

and, per axle, the lateral axle forces of Eq. 38 divided by the axle load give

``mu >= |F_axle| / Fz_axle``                                      (axle view)

(``Fz_axle`` static plus the longitudinal load transfer ``m ax h / L``; the lateral
transfer moves load between the wheels of an axle, not between axles).  The peak
utilisation of a log is a robust high percentile of these ratios after a zero-phase
low-pass: the maximum of a sampled signal is its noise, and a percentile of a
low-passed signal is what the tires held for a while.

The combined view needs only the two accelerometers and ``g``; the axle view needs
``m, Iz, a, b`` and the assumed ``cg_height`` too, and carries the noise of ``r_dot``.
Both overstate the bound when the normal load exceeds ``m g`` (aero downforce, a banked
or crested road) or when an accelerometer that rolls with the body reads ``g sin(roll)``
as lateral acceleration; both understate it when the car never reached its limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frictionlab.identification.preprocess import lowpass, sample_time, wheel_loads
from frictionlab.io.record import Log
from frictionlab.models.parameters import GRAVITY, VehicleParameters
from frictionlab.models.vehicle import axle_forces_from_measurements

VIEWS = ("combined", "axle")
"""Which utilisation bounds mu (``tire.mu_lower_bound``; ``none`` switches it off)."""


@dataclass(frozen=True)
class PeakUtilisation:
    """Peak utilisation of one or more logs (see the module docstring).

    Attributes
    ----------
    combined : percentile of ``sqrt(ax^2 + ay^2) / g`` [-]
    front, rear : percentile of ``|F_axle| / Fz_axle`` of that axle (Eq. 38) [-]
    percentile : which percentile [%]
    lowpass_hz : cut-off of the zero-phase Butterworth low-pass applied first [Hz]
    n_samples : samples above the speed floor the percentiles were taken over
    per_log : per log, ``(combined, front, rear)`` [-]; the fields above are their maxima
    """

    combined: float
    front: float
    rear: float
    percentile: float
    lowpass_hz: float
    n_samples: int
    per_log: tuple[tuple[float, float, float], ...] = ()

    @property
    def axle(self) -> float:
        """The larger axle view [-]: one mu for all tires must reach both axles."""
        return max(self.front, self.rear)

    def bound(self, view: str) -> float:
        """The lower bound on mu of ``view`` (``combined`` or ``axle``) [-]."""
        return self.combined if view == "combined" else self.axle

    def definition(self, view: str) -> str:
        """One line saying how the bound of ``view`` was computed."""
        what = ("sqrt(ax^2 + ay^2)/g" if view == "combined" else
                "|F_axle|/Fz_axle of the more utilised axle (Eq. 38)")
        return (f"{self.percentile:g}th percentile of {what}, {self.lowpass_hz:g} Hz "
                f"zero-phase low-pass, {self.n_samples} samples")

    def to_json(self) -> dict:
        """Plain JSON data."""
        return {"combined": self.combined, "front_axle": self.front, "rear_axle": self.rear,
                "percentile": self.percentile, "lowpass_hz": self.lowpass_hz,
                "n_samples": self.n_samples,
                "per_log": [list(v) for v in self.per_log]}


def log_utilisation(lg: Log, veh: VehicleParameters, percentile: float, lowpass_hz: float,
                    min_speed: float) -> tuple[float, float, float, int]:
    """``(combined, front, rear, n)`` peak utilisation of one log [-] (module docstring).

    Parameters
    ----------
    lg : log with ``ax``, ``ay`` (``r_dot`` or ``r``, ``delta`` for the axle view; without
        them the axle views are NaN); a missing ``ax`` is taken as 0
    veh : vehicle (m, Iz, a, b, cg_height for Eq. 38 and the axle loads)
    percentile : [%], e.g. 99
    lowpass_hz : zero-phase low-pass cut-off [Hz]
    min_speed : samples below this speed (``vx``) are left out [m/s]
    """
    dt = sample_time(lg.t, lg.source)

    def lp(name: str) -> np.ndarray:
        return lowpass(np.asarray(lg[name], float), dt, lowpass_hz)

    ay = lp("ay")
    ax = lp("ax") if "ax" in lg else np.zeros_like(ay)
    keep = np.asarray(lg["vx"], float) >= min_speed if "vx" in lg else np.ones(ay.size, bool)
    keep &= np.isfinite(ax) & np.isfinite(ay)
    n = int(np.count_nonzero(keep))
    if n == 0:
        return float("nan"), float("nan"), float("nan"), 0
    combined = float(np.percentile(np.hypot(ax, ay)[keep], percentile) / GRAVITY)
    front = rear = float("nan")
    if lg.has("delta") and ("r_dot" in lg or "r" in lg):
        r_dot = lp("r_dot") if "r_dot" in lg else np.gradient(lp("r"), dt)
        ff, fr = axle_forces_from_measurements(ay, r_dot, lp("delta"), veh.mass,
                                               veh.yaw_inertia, veh.a, veh.b)
        loads = wheel_loads(veh, ax, ay, load_transfer=True)
        uf = np.abs(np.asarray(ff, float).ravel()) / (loads["fl"] + loads["fr"])
        ur = np.abs(np.asarray(fr, float).ravel()) / (loads["rl"] + loads["rr"])
        front = float(np.percentile(uf[keep], percentile))
        rear = float(np.percentile(ur[keep], percentile))
    return combined, front, rear, n


def peak_utilisation(logs: list[Log], veh: VehicleParameters, percentile: float,
                     lowpass_hz: float, min_speed: float) -> PeakUtilisation:
    """Peak utilisation over ``logs`` (the largest of the logs', each by
    :func:`log_utilisation`): all logs of one tire fit share one mu."""
    rows = [log_utilisation(lg, veh, percentile, lowpass_hz, min_speed) for lg in logs]

    def top(k: int) -> float:
        vals = [r[k] for r in rows if np.isfinite(r[k])]
        return float(max(vals)) if vals else float("nan")

    return PeakUtilisation(combined=top(0), front=top(1), rear=top(2), percentile=percentile,
                           lowpass_hz=lowpass_hz, n_samples=int(sum(r[3] for r in rows)),
                           per_log=tuple((r[0], r[1], r[2]) for r in rows))


def fit_data_utilisation(Ff: np.ndarray, Fr: np.ndarray, Fz_front: np.ndarray,  # noqa: N803
                         Fz_rear: np.ndarray, percentile: float) -> float:
    """Percentile [-] of the larger axle utilisation ``|F_axle| / Fz_axle`` of the tire
    fit's own samples (Eq. 38 forces, the fit's axle loads): how far toward the fitted
    limit ``mu Fz`` the data reach."""
    u = np.maximum(np.abs(Ff) / np.maximum(Fz_front, 1.0), np.abs(Fr) / np.maximum(Fz_rear, 1.0))
    return float(np.percentile(u, percentile)) if u.size else float("nan")
