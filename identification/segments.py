"""Segment detection: which parts of a log excite which parameters (Sec. 5.2).

Kinds: ``steady_state`` (quasi-constant r, delta, vx with |ay| above a threshold; tire
fit), ``transient`` (rich delta_dot and delta_ddot; steering fit), ``small_slip``
(straight acceleration with small driven slip; K, Eq. 29), ``wheel_spin`` (Eq. 31),
``coast_down`` (straight, no drive, decelerating; rolling resistance and drag) and
``turn_accel`` (cornering while accelerating or braking: the longitudinal load transfer
moves both front loads together, which shows the lateral tire's load sensitivity).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from frictionlab.identification.preprocess import (
    lowpass,
    moving_rms,
    moving_std,
    runs,
    sample_time,
    savgol_derivative,
    slip_ratios,
    wheel_kinematics,
)
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.io.record import Log
from frictionlab.models.parameters import VehicleParameters

log = logging.getLogger(__name__)

KINDS = ("steady_state", "transient", "small_slip", "wheel_spin", "coast_down", "turn_accel")


@dataclass(frozen=True)
class Segment:
    """A time range of one log: samples ``start <= i < stop``."""

    kind: str
    log_index: int
    start: int
    stop: int
    t0: float
    t1: float

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return self.stop - self.start


@dataclass(frozen=True)
class SegmentReport:
    """Detected segments of one log and, per kind, why none was found."""

    segments: tuple[Segment, ...]
    missing: dict

    def of(self, kind: str) -> list[Segment]:
        """Segments of one kind."""
        return [s for s in self.segments if s.kind == kind]


def _segments(mask: np.ndarray, t: np.ndarray, dt: float, min_dur: float, trim: float,
              kind: str, idx: int) -> list[Segment]:
    out = []
    k = int(round(trim / dt))
    for a, b in runs(mask):
        a2, b2 = a + k, b - k
        if b2 - a2 >= 3 and (b2 - a2) * dt >= min_dur:
            out.append(Segment(kind, idx, a2, b2, float(t[a2]), float(t[b2 - 1])))
    return out


def driven_wheels(veh: VehicleParameters) -> tuple[str, ...]:
    """Driven wheels of the vehicle's ``drive``."""
    return {"rear": ("rl", "rr"), "front": ("fl", "fr"),
            "all": ("fl", "fr", "rl", "rr")}[veh.drive]


def driven_slip(lg: Log, veh: VehicleParameters, dt: float, cutoff: float,
                order: int) -> np.ndarray | None:
    """Mean driven-wheel slip [-] (low-passed), ``None`` without wheel speeds.

    The speed reference is the undriven axle's wheels (less noisy than ``vx``) for a
    two-wheel-drive car, ``vx`` for all-wheel drive.
    """
    names = ("omega_fl", "omega_fr", "omega_rl", "omega_rr")
    if not lg.has(*names):
        return None
    f = {n[-2:]: lowpass(np.asarray(lg[n]), dt, cutoff, order) for n in names}
    vx = lowpass(np.asarray(lg["vx"]), dt, cutoff, order)
    r = lowpass(np.asarray(lg["r"]), dt, cutoff, order) if "r" in lg else np.zeros_like(vx)
    delta = np.asarray(lg["delta"]) if "delta" in lg else np.zeros_like(vx)
    kin = wheel_kinematics(veh, vx, np.zeros_like(vx), r, delta)
    drv = driven_wheels(veh)
    if veh.drive != "all":
        undriven = [w for w in ("fl", "fr", "rl", "rr") if w not in drv]
        ref = np.mean([f[w] for w in undriven], axis=0) * veh.wheel_radius
        v_long = {w: ref + (kin[w][1] - vx) for w in drv}
    else:
        v_long = {w: kin[w][1] for w in drv}
    kap = slip_ratios(veh, {w: f[w] for w in drv}, v_long)
    return np.mean([kap[w] for w in drv], axis=0)


def _straight_mask(lg: Log, dt: float, s, fs) -> np.ndarray:
    """Straight driving at any speed: small ``|ay|`` and ``|delta|`` (all true without them)."""
    n = len(lg.t)
    if not lg.has("ay", "delta"):
        return np.ones(n, dtype=bool)
    ay = lowpass(np.asarray(lg["ay"]), dt, fs.lowpass_hz, fs.lowpass_order)
    delta_f = lowpass(np.asarray(lg["delta"]), dt, fs.lowpass_hz, fs.lowpass_order)
    return (np.abs(ay) < s.straight_max_ay) & (np.abs(delta_f) < s.straight_max_delta)


def detect_segments(lg: Log, veh: VehicleParameters, settings: IdentificationSettings,
                    log_index: int = 0) -> SegmentReport:
    """Find the segments of every kind in one log.

    Returns
    -------
    SegmentReport
        The segments, and for each kind without a segment a sentence saying which
        excitation (or channel) was missing.
    """
    s = settings.segments
    fs = settings.filters
    t = np.asarray(lg.t)
    dt = sample_time(t, lg.source)
    n_win = max(int(round(s.window / dt)), 3)
    vx = lowpass(np.asarray(lg["vx"]), dt, fs.lowpass_hz, fs.lowpass_order) if "vx" in lg \
        else None
    segs: list[Segment] = []
    missing: dict[str, str] = {}

    def add(kind: str, mask: np.ndarray, min_dur: float, trim: float, why: str) -> None:
        """The segments of one kind, or why there are none."""
        found = _segments(mask, t, dt, min_dur, trim, kind, log_index)
        segs.extend(found)
        if not found:
            missing[kind] = why
    if vx is None:
        return SegmentReport((), {k: "the log has no 'vx' column" for k in KINDS})
    moving = vx > s.min_speed

    has_lat = lg.has("ay", "r", "delta")
    if has_lat:
        ay = lowpass(np.asarray(lg["ay"]), dt, fs.lowpass_hz, fs.lowpass_order)
        r = lowpass(np.asarray(lg["r"]), dt, fs.lowpass_hz, fs.lowpass_order)
        delta_f = lowpass(np.asarray(lg["delta"]), dt, fs.lowpass_hz, fs.lowpass_order)
        steady = (moving & (np.abs(ay) > s.steady_min_ay)
                  & (moving_std(r, n_win) < s.steady_max_r_std)
                  & (moving_std(delta_f, n_win) < s.steady_max_delta_std)
                  & (moving_std(vx, n_win) < s.steady_max_vx_std))
        add("steady_state", steady, s.steady_min_duration, s.edge_trim,
            f"no steady-state cornering above {s.steady_min_ay:g} m/s^2 lasting "
            f"{s.steady_min_duration:g} s (quasi-constant r, delta, vx)")
        dd = savgol_derivative(np.asarray(lg["delta"]), dt, fs.savgol_window, fs.savgol_order, 1)
        ddd = savgol_derivative(np.asarray(lg["delta"]), dt, fs.savgol_window,
                                fs.savgol_order, 2)
        rich = (moving & (moving_rms(dd, 2 * n_win) > s.transient_min_delta_dot_rms)
                & (moving_rms(ddd, 2 * n_win) > s.transient_min_delta_ddot_rms))
        add("transient", rich, s.transient_min_duration, 0.0,
            f"no transient steering with RMS delta_dot > "
            f"{s.transient_min_delta_dot_rms:g} rad/s and delta_ddot > "
            f"{s.transient_min_delta_ddot_rms:g} rad/s^2 lasting "
            f"{s.transient_min_duration:g} s")
        straight = (moving & (np.abs(ay) < s.straight_max_ay)
                    & (np.abs(delta_f) < s.straight_max_delta))
        if "ax" in lg:
            ax_f = lowpass(np.asarray(lg["ax"]), dt, fs.lowpass_hz, fs.lowpass_order)
            # not the steady-state samples (their body-frame ax = -r vy can pass the
            # threshold): the two kinds stay disjoint, no sample is fitted twice
            turning = (moving & (np.abs(ay) > s.steady_min_ay) & (np.abs(ax_f) > s.turn_min_ax)
                       & ~steady)
            add("turn_accel", turning, s.turn_min_duration, s.edge_trim,
                f"no cornering above {s.steady_min_ay:g} m/s^2 with |ax| > "
                f"{s.turn_min_ax:g} m/s^2 lasting {s.turn_min_duration:g} s")
        else:
            missing["turn_accel"] = "the log has no 'ax'"
    else:
        for k in ("steady_state", "transient", "turn_accel"):
            missing[k] = "the log lacks 'ay', 'r' or 'delta'"
        straight = moving.copy()

    kap = driven_slip(lg, veh, dt, fs.lowpass_hz, fs.lowpass_order)
    if kap is None or "ax" not in lg:
        for k in ("small_slip", "wheel_spin", "coast_down"):
            missing[k] = "the log has no wheel speeds (omega_fl..omega_rr) or no 'ax'"
    else:
        ax = lowpass(np.asarray(lg["ax"]), dt, fs.lowpass_hz, fs.lowpass_order)
        # informative small slip: accelerating, or cruising with a clear slip (on ice the
        # resistances alone hold the driven wheels at about 1 % slip with ax ~ 0)
        # own speed floor: a gentle start on ice (ax ~0.13 m/s^2) never reaches min_speed
        straight_slow = _straight_mask(lg, dt, s, fs) & (vx > s.small_slip_min_speed)
        small = (straight_slow & (kap > 0.0) & (kap < s.small_slip_max) & (ax > -0.05)
                 & ((ax > s.small_slip_min_ax) | (kap > s.small_slip_min_slip)))
        add("small_slip", small, s.small_slip_min_duration, s.edge_trim,
            f"no straight acceleration above {s.small_slip_min_speed:g} m/s with ax > "
            f"{s.small_slip_min_ax:g} m/s^2 (or driven slip above "
            f"{s.small_slip_min_slip:g}) and driven slip below {s.small_slip_max:g} "
            f"lasting {s.small_slip_min_duration:g} s")
        spin = straight & (kap > s.spin_min_slip)
        add("wheel_spin", spin, s.spin_min_duration, s.edge_trim,
            f"no wheel spin above {s.spin_min_slip:g} slip lasting {s.spin_min_duration:g} s")
        coast = straight & (np.abs(kap) < s.coast_max_slip) & (ax < s.coast_max_ax)
        found = [g for g in _segments(coast, t, dt, s.coast_min_duration, s.edge_trim,
                                      "coast_down", log_index)
                 if np.ptp(vx[g.start:g.stop]) >= s.coast_min_speed_span]
        segs += found
        if not found:
            missing["coast_down"] = (
                f"no straight coast-down (|slip| < {s.coast_max_slip:g}, ax < "
                f"{s.coast_max_ax:g} m/s^2) lasting {s.coast_min_duration:g} s over "
                f"{s.coast_min_speed_span:g} m/s of speed")
    segs.sort(key=lambda g: g.start)
    log.debug("log %d: %s", log_index, {k: len([g for g in segs if g.kind == k]) for k in KINDS})
    return SegmentReport(tuple(segs), missing)
