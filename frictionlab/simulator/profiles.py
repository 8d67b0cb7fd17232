"""Symbolic time profiles for scenarios (CasADi expressions of time ``t`` [s]).

All profiles are continuous, so the closed-loop ODE stays Lipschitz.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import casadi as ca
import numpy as np


def piecewise_linear(t, times: Sequence[float], values: Sequence[float]):
    """Continuous piecewise-linear profile through ``(times[i], values[i])``, held outside."""
    out = values[0] + 0.0 * t
    for i in range(len(times) - 1):
        dt = times[i + 1] - times[i]
        if dt <= 0:
            raise ValueError(f"profile times must increase, got {times}")
        slope = (values[i + 1] - values[i]) / dt
        out = out + slope * (ca.fmin(ca.fmax(t - times[i], 0.0), dt))
    return out


def smooth_step(t, t0: float, width: float):
    """``0.5 (1 + tanh((t - t0)/width))``: 0 before ``t0``, 1 after."""
    return 0.5 * (1.0 + ca.tanh((t - t0) / width))


def sine_window(t, t0: float, period: float, amplitude: float, cycles: float = 1.0):
    """``amplitude sin(2 pi (t - t0)/period)`` on ``[t0, t0 + cycles period]``, else 0.

    With a whole number of half cycles the ends are zero, so it is continuous.
    """
    phase = 2.0 * math.pi * (t - t0) / period
    inside = ca.logic_and(t >= t0, t <= t0 + cycles * period)
    return ca.if_else(inside, amplitude * ca.sin(phase), 0.0)


def lane_change(t, t0: float, duration: float, amplitude: float):
    """Single lane change: one full steer sine period of ``duration`` [s] (left then right)."""
    return sine_window(t, t0, duration, amplitude, 1.0)


def chirp(t, t0: float, t1: float, f0: float, f1: float, amplitude: float):
    """Linear chirp from ``f0`` to ``f1`` [Hz] on ``[t0, t1]`` with smooth 0.5 s fades."""
    T = t1 - t0  # noqa: N806
    tau = t - t0
    phase = 2.0 * math.pi * (f0 * tau + 0.5 * (f1 - f0) * tau**2 / T)
    fade = smooth_step(t, t0 + 0.5, 0.2) * (1.0 - smooth_step(t, t1 - 0.5, 0.2))
    return amplitude * fade * ca.sin(phase)


def multisine(t, t0: float, t1: float, freqs: Sequence[float], amplitude: float, seed: int):
    """Random-phase multisine with peak about ``amplitude``, faded in and out on ``[t0, t1]``."""
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0.0, 2.0 * math.pi, len(freqs))
    # Scale by the peak of a dense numeric sample so the amplitude means what it says.
    tt = np.linspace(0.0, max(1.0, t1 - t0), 4000)
    pairs = list(zip(freqs, phases, strict=True))
    peak = np.max(np.abs(sum(np.sin(2 * np.pi * f * tt + p) for f, p in pairs)))
    fade = smooth_step(t, t0 + 0.5, 0.2) * (1.0 - smooth_step(t, t1 - 0.5, 0.2))
    total = sum(ca.sin(2.0 * math.pi * f * (t - t0) + p) for f, p in pairs)
    return amplitude / peak * fade * total


def patches(s, starts: Sequence[float], mus: Sequence[float], width: float = 0.3):
    """Friction along the path: ``mus[i]`` from distance ``starts[i]`` [m] on.

    The transitions are smoothed over ``width`` [m] (a tire contact patch is about
    0.2 m long, so a sharper edge is not physical and only stiffens the ODE).
    """
    out = mus[0] + 0.0 * s
    for i in range(1, len(mus)):
        out = out + (mus[i] - mus[i - 1]) * smooth_step(s, starts[i], width)
    return out
