"""The observer design of Sec. 2.2.1, steps 1-5, end to end: ``run_design``.

Build the augmented observer (step 1), its Jacobians and gain family with CasADi
(step 2), d / eps1 / eps2 from the settings (step 3), the uncertainty set (step 4),
the SQP multi-start on the RS surrogate (step 5); then the exact RS fractions of the
designed, the paper's (Eq. 22) and the unit gains on the finer validation grid.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictionlab.config import dump_dataclass, load_gains
from frictionlab.design.observer import GAIN_NAMES, build_observer, check_l1_form
from frictionlab.design.region import RegionEvaluator, q_positive_fraction
from frictionlab.design.search import ProgressCallback, StartResult, random_starts, search_gains
from frictionlab.design.settings import DesignSettings
from frictionlab.errors import UserInputError
from frictionlab.models.functions import parameter_vector
from frictionlab.models.parameters import L1_FORMS, ObserverGains, VehicleParameters

LOG = logging.getLogger(__name__)

UNIT_GAINS = np.ones(5)
"""``p1 = k1..k4 = 1`` (the paper's claim below Eq. 16)."""


@dataclass(frozen=True)
class DesignResult:
    """Outcome of :func:`run_design`.

    Attributes
    ----------
    gains : ObserverGains
        Designed gains with ``metrics`` and ``design`` provenance filled in (the
        content of GAINS.yaml).
    rs_fraction, rs_fraction_paper_gains, rs_fraction_unit_gains : float
        Exact RS size / grid size (Eq. 14-15) on the validation grid [-].
    q_positive_unit_gains : dict of str to float
        Fraction of the validation grid with ``Q > 0`` for unit gains, per l1 reading.
    starts : tuple of StartResult
    wall_time : float
        [s].
    """

    gains: ObserverGains
    rs_fraction: float
    rs_fraction_paper_gains: float
    rs_fraction_unit_gains: float
    q_positive_unit_gains: dict[str, float]
    starts: tuple[StartResult, ...]
    wall_time: float


def check_settings(settings: DesignSettings) -> None:
    """Raise :class:`UserInputError` for settings the dataclass bounds cannot catch."""
    check_l1_form(settings.l1_form)
    for name in ("eps1_factor", "eps2_factor", "d_factor"):
        if getattr(settings, name) < 0:
            raise UserInputError(f"{name} must be >= 0, got {getattr(settings, name)}")
    if not settings.eps1_factor < settings.eps2_factor:
        raise UserInputError("eps1_factor must be < eps2_factor")


def paper_gains_vector(settings: DesignSettings) -> np.ndarray:
    """``(p1, k1..k4)`` of the gains file ``settings.search.paper_gains`` (Eq. 22)."""
    g = load_gains(settings.search.paper_gains)
    return np.array([getattr(g, n) for n in GAIN_NAMES])


def run_design(vehicle: VehicleParameters, settings: DesignSettings,
               progress: ProgressCallback | None = None) -> DesignResult:
    """Design the observer gains of Eq. 16 for ``vehicle`` (Eq. 15).

    Parameters
    ----------
    vehicle : VehicleParameters
    settings : DesignSettings
    progress : callable, optional
        Receives a :class:`~frictionlab.design.search.SearchProgress` per iteration.

    Returns
    -------
    DesignResult

    Raises
    ------
    UserInputError
        Invalid settings.
    FrictionlabFailure
        Solver failure.
    """
    t0 = time.perf_counter()
    check_settings(settings)
    p = parameter_vector(vehicle)
    obs = build_observer(settings.l1_form)
    opt = RegionEvaluator.build(obs, vehicle, settings, settings.grid, settings.annulus, p)
    paper = paper_gains_vector(settings)
    starts: dict[str, np.ndarray] = {}
    for name in settings.search.starts:
        starts[name] = paper if name == "paper" else UNIT_GAINS
    starts.update(random_starts(settings.search))
    if not starts:
        raise UserInputError("search.starts is empty and n_random_starts = 0: nothing to do")
    LOG.info("optimisation grid: %d points x %d samples x %d members", opt.points.size,
             opt.samples.shape[1], opt.members.shape[1])
    results = search_gains(opt, settings.search, starts, progress, observer=obs)
    best = max(results, key=lambda r: (r.best_rs_fraction, r.surrogate))
    if best.best_rs_fraction < -1.5:
        LOG.warning("no iterate satisfies max_pole; keeping the best start anyway")
    designed = np.array(best.best_gains)

    val = RegionEvaluator.build(obs, vehicle, settings, settings.validation_grid,
                                settings.validation_annulus, p)
    frac = val.fraction(designed)
    frac_paper = val.fraction(paper)
    frac_unit = val.fraction(UNIT_GAINS)
    q_pos = {form: q_positive_fraction(build_observer(form), val.points, p, UNIT_GAINS)
             for form in L1_FORMS}
    wall = time.perf_counter() - t0
    LOG.info("validation RS fraction: designed %.4f, paper %.4f, unit %.4f", frac,
             frac_paper, frac_unit)
    provenance: dict[str, Any] = dump_dataclass(settings)
    provenance["d"] = "d_factor * ||P||_2 = d_factor * max(p1, 1)"
    provenance["best_start"] = best.start
    provenance["q_positive_fraction_unit_gains"] = q_pos
    provenance["rs_fraction_optimisation_grid"] = best.best_rs_fraction
    provenance["wall_time_s"] = round(wall, 2)
    gains = ObserverGains(
        **{n: float(v) for n, v in zip(GAIN_NAMES, designed, strict=True)},
        l1_form=settings.l1_form,
        metrics={"rs_fraction": frac, "rs_fraction_paper_gains": frac_paper,
                 "rs_fraction_unit_gains": frac_unit},
        design=provenance)
    return DesignResult(gains=gains, rs_fraction=frac, rs_fraction_paper_gains=frac_paper,
                        rs_fraction_unit_gains=frac_unit, q_positive_unit_gains=q_pos,
                        starts=tuple(results), wall_time=wall)
