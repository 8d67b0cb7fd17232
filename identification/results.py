"""Result records of the identification (frozen dataclasses, JSON-ready)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass(frozen=True)
class ParameterEstimate:
    """One identified parameter with its uncertainty.

    Attributes
    ----------
    name : parameter name (vehicle-file key, e.g. ``tire.cp``, or a derived quantity)
    value : estimate [SI unit], ``None`` when not identifiable from the data
    unit : SI unit
    std_error : standard error [unit] (Gauss-Newton covariance at the optimum,
        corrected for residual correlation, see docs/identification.md)
    ci95 : ``(low, high)`` interval, ``value +- confidence_z std_error`` unless the note
        says otherwise (the tire fit's mu: lower end its physical bound, ``high`` infinite
        when the data do not reach saturation; JSON ``null`` for an infinite end)
    n_samples, n_segments : data used
    residual_rms : RMS of the fit residuals (in the unit of the residual, see ``note``)
    solver_status, iterations : IPOPT return status and iteration count
    identifiable : False when the data cannot determine the parameter
    note : free text (source of a fixed value, identifiability caveat, ...)
    """

    name: str
    value: float | None
    unit: str
    std_error: float | None
    ci95: tuple[float, float] | None
    n_samples: int
    n_segments: int
    residual_rms: float | None
    solver_status: str
    iterations: int
    identifiable: bool = True
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data (non-finite numbers become ``None``)."""
        d = asdict(self)
        for k in ("value", "std_error", "residual_rms"):
            v = d[k]
            if v is not None and not math.isfinite(v):
                d[k] = None
        if d["ci95"] is not None:
            d["ci95"] = [float(x) if math.isfinite(x) else None for x in d["ci95"]]
        return d


@dataclass(frozen=True)
class FitResult:
    """One fit (one IPOPT problem): its estimates and diagnostics.

    Attributes
    ----------
    name : e.g. ``tire``, ``steering_equation_error``, ``steering_output_error``
    estimates : the parameters of this fit
    success : IPOPT converged
    solver_status, iterations, wall_time : solver diagnostics
    residual_rms : per residual group, ``{group: rms}`` in the group's unit
    n_samples, n_segments : data used
    notes : sentences for the report (identifiability, fixed values, ...)
    plot_data : arrays for the plots (not written to JSON)
    covariance : covariance of the estimates' values, in the order of ``estimates``
        (None when not computed); used to propagate plug-in uncertainty to later fits
    diagnostics : JSON-ready facts a user must be able to check, e.g. the tire fit's
        mu bound (which bound, its value, whether it was active, the unconstrained
        mu) and how far the data reach toward saturation
    """

    name: str
    estimates: tuple[ParameterEstimate, ...]
    success: bool
    solver_status: str
    iterations: int
    wall_time: float
    residual_rms: dict
    n_samples: int
    n_segments: int
    notes: tuple[str, ...] = ()
    plot_data: dict = field(default_factory=dict, compare=False, repr=False)
    covariance: Any = field(default=None, compare=False, repr=False)
    diagnostics: dict = field(default_factory=dict, compare=False)

    def estimate(self, name: str) -> ParameterEstimate:
        """The estimate called ``name`` (KeyError if absent)."""
        for e in self.estimates:
            if e.name == name:
                return e
        raise KeyError(f"fit {self.name!r} has no estimate {name!r}")

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data, without ``plot_data``."""
        return {"name": self.name, "success": self.success, "solver_status": self.solver_status,
                "iterations": self.iterations, "wall_time_s": round(self.wall_time, 4),
                "residual_rms": {k: float(v) for k, v in self.residual_rms.items()},
                "n_samples": self.n_samples, "n_segments": self.n_segments,
                "notes": list(self.notes),
                "parameters": [e.to_json() for e in self.estimates],
                "diagnostics": self.diagnostics}
