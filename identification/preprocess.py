"""Zero-phase pre-processing of log signals (scipy.signal filtfilt / savgol).

All filters are non-causal (zero phase), as the paper's post-processing (Sec. 5.2:
"the time derivative of yaw rate ... computed using an ideal filter").
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca
import numpy as np
from scipy.signal import butter, filtfilt, lfilter, savgol_filter

from frictionlab.errors import UserInputError
from frictionlab.io.record import LogError
from frictionlab.models.lateral_plant import wheel_loads as plant_wheel_loads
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
    """Per-wheel normal loads [N] by wheel name: static plus longitudinal and lateral
    transfer (:func:`frictionlab.models.lateral_plant.wheel_loads`, the estimators' rule,
    with its floor of 10 % of the static load)."""
    ax = np.asarray(ax, dtype=float)
    ay = np.asarray(ay, dtype=float)
    loads = plant_wheel_loads(veh, ax, ay, load_transfer)
    return {k: np.asarray(v, dtype=float) + np.zeros_like(ax)
            for k, v in zip(("fl", "fr", "rl", "rr"), loads, strict=True)}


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


def white_noise_std(x: np.ndarray) -> float:
    """Robust estimate of the white-noise standard deviation of a raw signal [unit of x].

    The second difference of white noise of variance ``s^2`` has variance ``6 s^2``,
    while that of a signal sampled well above its bandwidth is negligible; the MAD
    makes the estimate insensitive to the rare steps of the true signal.
    """
    x = np.asarray(x, dtype=float)
    if x.size < 5:
        return 0.0
    d2 = np.diff(x, 2)
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    return 1.4826 * mad / np.sqrt(6.0)


def lowpass_noise_gain(dt: float, cutoff_hz: float, order: int = 2) -> float:
    """Variance gain of :func:`lowpass` for white noise, ``sum h_k^2`` [-].

    Computed from the filter's own impulse response (interior samples), so it holds
    for the zero-phase (forward-backward) filter exactly.
    """
    n = 4001
    impulse = np.zeros(n)
    impulse[n // 2] = 1.0
    h = lowpass(impulse, dt, cutoff_hz, order)
    return float(np.sum(h * h))


SLIP_CHANNELS = ("vx", "vy", "r", "delta", "omega")
"""Raw channels entering one wheel's slip angle and slip ratio, in Jacobian order."""


def wheel_slip_function(veh: VehicleParameters, wheel: str) -> ca.Function:
    """CasADi ``(vx, vy, r, delta, omega) -> (alpha, kappa, J)`` of one wheel.

    ``alpha`` [rad] and ``kappa`` [-] follow the same kinematics as
    :func:`wheel_kinematics` and :func:`slip_ratios` (tested equal); ``J`` is their
    exact ``2 x 5`` Jacobian with respect to the channels (SI units).
    """
    xi, yi = wheel_geometry(veh)[wheel]
    vx, vy, r, delta, omega = (ca.SX.sym(n) for n in SLIP_CHANNELS)
    d = delta if wheel in ("fl", "fr") else 0.0
    vxw, vyw = vx - r * yi, vy + r * xi
    v_long = ca.cos(d) * vxw + ca.sin(d) * vyw
    v_lat = -ca.sin(d) * vxw + ca.cos(d) * vyw
    alpha = ca.atan2(v_lat, ca.fmax(v_long, 0.5))
    kappa = (omega * veh.wheel_radius - v_long) / ca.fmax(v_long, 1.0)
    u = [vx, vy, r, delta, omega]
    jac = ca.jacobian(ca.vertcat(alpha, kappa), ca.vertcat(*u))
    return ca.Function(f"slip_{wheel}", u, [alpha, kappa, jac], list(SLIP_CHANNELS),
                       ["alpha", "kappa", "J"])


def slip_covariance(veh: VehicleParameters, wheel: str, signals: Mapping[str, np.ndarray],
                    noise_var: Mapping[str, float]) -> np.ndarray:
    """Per-sample covariance of a wheel's filtered ``(alpha, kappa)`` from sensor noise.

    First-order propagation ``S = J diag(noise_var) J^T`` with ``J`` the exact Jacobian
    of :func:`wheel_slip_function`; the channels' noises are taken as independent.

    Parameters
    ----------
    signals : filtered ``vx, vy, r, delta, omega`` of the wheel [SI], equal-length arrays
    noise_var : variance of the *filtered* noise of each channel [SI^2]

    Returns
    -------
    ``(3, n)`` array of ``var(alpha)`` [rad^2], ``cov(alpha, kappa)`` [rad], ``var(kappa)``
    """
    n = len(signals["vx"])
    outs = wheel_slip_function(veh, wheel).map(n)(*[np.asarray(signals[c], float).reshape(1, -1)
                                                    for c in SLIP_CHANNELS])
    j = np.asarray(outs[2])
    j = j.reshape(2, n, len(SLIP_CHANNELS))  # blocks of (2 x channels) side by side
    var = np.array([noise_var[c] for c in SLIP_CHANNELS])
    ja, jk = j[0], j[1]
    return np.vstack([ja * ja @ var, ja * jk @ var, jk * jk @ var])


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
