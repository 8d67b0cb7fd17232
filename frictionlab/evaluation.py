"""Evaluation of friction estimates against a log's ``mu_ref`` (Fig. 23a metrics).

Per surface patch (a run of constant ``mu_ref``): the steady-state error, mean
``|mu_hat - mu|`` over the last half of the patch; the tracking delay after each
surface change, the time until ``|mu_hat - mu| < tolerance`` holds for ``hold``
seconds; the occupancy of each estimator mode; the fraction of valid estimates.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

DELAY_TOLERANCE = 0.1
"""|mu_hat - mu| below which an estimate counts as tracking [-]."""

DELAY_HOLD = 1.0
"""Time the estimate must stay within the tolerance [s]."""


@dataclass(frozen=True)
class PatchMetrics:
    """Metrics of one surface patch.

    Attributes
    ----------
    t_start, t_end : patch limits [s]
    mu : the patch friction [-]
    steady_state_error : mean |mu_hat - mu| over the last half of the patch [-]
    delay : time from the patch start until tracking (None for the first patch,
        ``inf`` if it never tracks within the patch) [s]
    """

    t_start: float
    t_end: float
    mu: float
    steady_state_error: float
    delay: float | None


def surface_patches(t: np.ndarray, mu_ref: np.ndarray, min_duration: float = 2.0,
                    atol: float = 1e-3) -> list[tuple[int, int, float]]:
    """Runs of constant ``mu_ref`` as ``(first_index, last_index + 1, mu)``.

    Samples inside a smooth transition (changing by more than ``atol``) join no patch;
    runs shorter than ``min_duration`` [s] are dropped.
    """
    mu_ref = np.asarray(mu_ref, dtype=float)
    patches: list[tuple[int, int, float]] = []
    start = 0
    for i in range(1, len(mu_ref) + 1):
        if i == len(mu_ref) or abs(mu_ref[i] - mu_ref[start]) > atol:
            if t[i - 1] - t[start] >= min_duration:
                patches.append((start, i, float(np.median(mu_ref[start:i]))))
            start = i
    return patches


def tracking_delay(t: np.ndarray, err: np.ndarray, tolerance: float = DELAY_TOLERANCE,
                   hold: float = DELAY_HOLD) -> float:
    """Time from ``t[0]`` until ``err < tolerance`` holds for ``hold`` s (``inf`` if never)."""
    ok = np.abs(err) < tolerance
    for i in np.flatnonzero(ok):
        j = np.searchsorted(t, t[i] + hold)
        if j > len(t):
            break
        if t[min(j, len(t) - 1)] - t[i] < hold - 1e-9:
            break
        if np.all(ok[i:j]):
            return float(t[i] - t[0])
    return float("inf")


def evaluate_patches(t: Sequence[float], mu_hat: Sequence[float],
                     mu_ref: Sequence[float]) -> list[PatchMetrics]:
    """Steady-state error and tracking delay of every surface patch."""
    t = np.asarray(t, dtype=float)
    mu_hat = np.asarray(mu_hat, dtype=float)
    mu_ref = np.asarray(mu_ref, dtype=float)
    out = []
    for n, (i0, i1, mu) in enumerate(surface_patches(t, mu_ref)):
        half = i0 + (i1 - i0) // 2
        sse = float(np.mean(np.abs(mu_hat[half:i1] - mu)))
        delay = None if n == 0 else tracking_delay(t[i0:i1], mu_hat[i0:i1] - mu)
        out.append(PatchMetrics(float(t[i0]), float(t[i1 - 1]), mu, sse, delay))
    return out


def mode_occupancy(modes: Sequence[str], names: Sequence[str]) -> dict[str, float]:
    """Fraction of samples spent in each mode."""
    modes = np.asarray(modes)
    return {n: float(np.mean(modes == n)) for n in names}


def as_dict(patches: Sequence[PatchMetrics]) -> list[Mapping[str, float | None]]:
    """Plain dicts (for JSON)."""
    return [dict(vars(p)) for p in patches]
