"""Zero-phase pre-processing of log signals (scipy.signal filtfilt / savgol).

All filters are non-causal (zero phase), as the paper's post-processing (Sec. 5.2:
"the time derivative of yaw rate ... computed using an ideal filter").
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.signal import butter, filtfilt, lfilter, savgol_filter

from frictionlab.errors import UserInputError
from frictionlab.logs import LogError
from frictionlab.models.parameters import VehicleParameters

DIVISOR_FLOOR = 1e-9
"""Generic floor of divisors in this stage."""


def sample_time(t: np.ndarray, source: object = None) -> float:
    """Uniform sample time [s] of a log; a LogError if the grid is not uniform (±5 %)."""
    if t.size < 3:
        raise LogError("a log needs at least 3 samples for identification", source, column="t")
    dt = np.diff(t)
    med = float(np.median(dt))
    if med <= 0.0 or np.max(np.abs(dt - med)) > 0.05 * med + 1e-9:
        raise LogError(f"identification needs a uniform time grid; sample times range "
                       f"{dt.min():.4g}..{dt.max():.4g} s", source, column="t")
    return med


def lowpass(x: np.ndarray, dt: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Zero-phase Butterworth low-pass (``filtfilt``) [same unit as ``x``]."""
    nyq = 0.5 / dt
    if cutoff_hz >= 0.99 * nyq:
        return np.asarray(x, dtype=float).copy()
    b, a = butter(order, cutoff_hz / nyq)
    padlen = min(3 * max(len(a), len(b)), x.size - 1)
    return filtfilt(b, a, x, padlen=padlen)


def first_order_lag(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """Causal first-order lag ``tau dy/dt = x - y`` (exact discretisation), y(0) = x(0)."""
    if tau <= 0.0:
        return np.asarray(x, dtype=float).copy()
    c = float(np.exp(-dt / tau))
    y, _ = lfilter([1.0 - c], [1.0, -c], x, zi=[c * x[0]])
    return y


def savgol_derivative(x: np.ndarray, dt: float, window_s: float, order: int,
                      deriv: int) -> np.ndarray:
    """Zero-phase Savitzky-Golay derivative of order ``deriv`` [unit/s^deriv]."""
    n = max(int(round(window_s / dt)) | 1, order + 2 | 1)
    if n > x.size:
        n = x.size if x.size % 2 else x.size - 1
    if n <= order:
        raise UserInputError("segment too short for the Savitzky-Golay derivative")
    return savgol_filter(x, n, order, deriv=deriv, delta=dt)


def wheel_geometry(veh: VehicleParameters) -> dict[str, tuple[float, float]]:
    """Wheel positions ``(x_i, y_i)`` [m] from the CG (x forward, y left)."""
    a, b, w = veh.a, veh.b, veh.track
    return {"fl": (a, 0.5 * w), "fr": (a, -0.5 * w), "rl": (-b, 0.5 * w), "rr": (-b, -0.5 * w)}


def wheel_loads(veh: VehicleParameters, ax: np.ndarray, ay: np.ndarray,
                load_transfer: bool) -> dict[str, np.ndarray]:
    """Per-wheel normal loads [N]: static plus longitudinal and lateral transfer.

    ``dFz_long = m ax h / (2 L)`` per wheel; lateral ``m ay h / w`` split between the axles
    by the static load share (front ``b/L``); ``ay > 0`` loads the right wheels.
    """
    L = veh.wheelbase  # noqa: N806
    f0, r0 = veh.Fz_front, veh.Fz_rear
    if load_transfer:
        m, h, w = veh.mass, veh.cg_height, veh.track
        dlong = m * ax * h / (2.0 * L)
        dlat_f = m * ay * h / w * (veh.b / L)
        dlat_r = m * ay * h / w * (veh.a / L)
    else:
        dlong = dlat_f = dlat_r = np.zeros_like(ax)
    loads = {"fl": f0 - dlong - 0.5 * dlat_f, "fr": f0 - dlong + 0.5 * dlat_f,
             "rl": r0 + dlong - 0.5 * dlat_r, "rr": r0 + dlong + 0.5 * dlat_r}
    return {k: np.maximum(v, 50.0) for k, v in loads.items()}


def wheel_kinematics(veh: VehicleParameters, vx: np.ndarray, vy: np.ndarray, r: np.ndarray,
                     delta: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Exact per-wheel slip angle [rad] and wheel-frame longitudinal speed [m/s]."""
    out = {}
    for wh, (xi, yi) in wheel_geometry(veh).items():
        d = delta if wh in ("fl", "fr") else np.zeros_like(delta)
        vxw, vyw = vx - r * yi, vy + r * xi
        c, s = np.cos(d), np.sin(d)
        v_long = c * vxw + s * vyw
        v_lat = -s * vxw + c * vyw
        out[wh] = (np.arctan2(v_lat, np.maximum(v_long, 0.5)), v_long)
    return out


def slip_ratios(veh: VehicleParameters, omegas: Mapping[str, np.ndarray],
                v_long: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``kappa = (omega R - v) / max(v, 1 m/s)`` per wheel [-] (docs/conventions.md)."""
    return {wh: (omegas[wh] * veh.wheel_radius - v_long[wh]) / np.maximum(v_long[wh], 1.0)
            for wh in omegas}


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` index pairs (stop exclusive) of the True runs of a mask."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(int))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(),
                    strict=True))


def moving_std(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving standard deviation over ``n`` samples."""
    n = max(int(n), 2)
    k = np.ones(n) / n
    m1 = np.convolve(x, k, mode="same")
    m2 = np.convolve(x * x, k, mode="same")
    return np.sqrt(np.maximum(m2 - m1 * m1, 0.0))


def moving_rms(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving RMS over ``n`` samples."""
    n = max(int(n), 2)
    return np.sqrt(np.convolve(x * x, np.ones(n) / n, mode="same"))
