"""Helpers shared by the fits: estimates from scaled variables, residual bookkeeping."""

from __future__ import annotations

import numpy as np

from frictionlab.identification.lsq import LSSolution
from frictionlab.identification.results import ParameterEstimate


def make_estimate(name: str, value: float | None, std: float | None, unit: str, z: float,
                  n_samples: int, n_segments: int, residual_rms: float | None,
                  sol: LSSolution | None, identifiable: bool = True,
                  note: str = "") -> ParameterEstimate:
    """A :class:`ParameterEstimate` with the symmetric interval ``value +- z std``."""
    ci = None
    if value is not None and std is not None and np.isfinite(std):
        ci = (float(value - z * std), float(value + z * std))
    return ParameterEstimate(
        name=name, value=None if value is None else float(value), unit=unit,
        std_error=None if std is None else float(std), ci95=ci, n_samples=int(n_samples),
        n_segments=int(n_segments),
        residual_rms=None if residual_rms is None else float(residual_rms),
        solver_status=sol.status if sol is not None else "not solved",
        iterations=sol.iterations if sol is not None else 0,
        identifiable=identifiable, note=note)


def delta_method(grad: np.ndarray, cov: np.ndarray) -> float:
    """Standard error of a function of the variables with gradient ``grad``."""
    g = np.asarray(grad, float)
    return float(np.sqrt(max(g @ cov @ g, 0.0)))


def rms(x: np.ndarray) -> float:
    """Root mean square (0 for an empty array)."""
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x * x))) if x.size else 0.0
