"""The observer design of Sec. 2.2.1, steps 1-5, end to end: ``run_design``.

Build the augmented observer (step 1), its Jacobians and gain family with CasADi
(step 2), d / eps1 / eps2 from the settings (step 3), the uncertainty set (step 4),
the SQP multi-start on the RS surrogate (step 5); then the exact RS fractions of the
designed, the paper's (Eq. 22) and the unit gains on the finer validation grid.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictionlab.design.observer import GAIN_NAMES, build_observer, check_l1_form
from frictionlab.design.operating_range import OperatingRange, with_operating_range
from frictionlab.design.region import RegionEvaluator, q_positive_fraction
from frictionlab.design.search import ProgressCallback, StartResult, random_starts, search_gains
from frictionlab.design.settings import DesignSettings
from frictionlab.design.simulate import settling_amplitudes, settling_times
from frictionlab.errors import FrictionlabFailure, UserInputError
from frictionlab.io.yaml_files import dump_dataclass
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
    outcome : str
        ``"designed"``: the gains beat Eq. 22 on the validation RS and on settling;
        ``"fallback"``: the search found none that does, and ``gains`` are the Eq. 22
        gains; ``"compromise"``: the searched gains settle within ``max_settling`` and
        Eq. 22 does not, but they do not beat it on RS: they are kept.
    fallback_reason : str
        Why the outcome is not ``"designed"`` (``""`` if it is); it begins with the
        ``notes`` when there are any.
    notes : tuple of str
        One sentence per start whose SQP did not beat its start
        (:meth:`~frictionlab.design.search.StartResult.stall_note`): the gains are then
        the start's (or its k4 repair), not the optimiser's.
    notices : tuple of str
        Information on the search that is no problem of the gains: a start that beat
        its start but stopped at ``max_iter`` (not converged), a search whose final
        iterate lost most of its best's RS (a failed line-search step taken).
    settings : DesignSettings or None
        The settings the design ran with (the grid of ``operating_range`` applied).
    operating_range : OperatingRange or None
        The logs' range the grids were set from (None: the config's grids).
    """

    gains: ObserverGains
    rs_fraction: float
    rs_fraction_paper_gains: float
    rs_fraction_unit_gains: float
    q_positive_unit_gains: dict[str, float]
    starts: tuple[StartResult, ...]
    wall_time: float
    outcome: str = "designed"
    fallback_reason: str = ""
    notes: tuple[str, ...] = ()
    notices: tuple[str, ...] = ()
    settings: DesignSettings | None = None
    operating_range: OperatingRange | None = None

    def header(self) -> str:
        """The comment of the gains file: what its gains are, and every note."""
        first = ("Eq. 22 gains: `frictionlab design` FELL BACK (see design.fallback_reason)"
                 if self.outcome == "fallback" else
                 "Observer gains designed by `frictionlab design` (Eqs. 14-16)")
        lines = [first + "; metrics on the validation grid."]
        if self.outcome == "compromise":
            lines.append("COMPROMISE: they do not beat Eq. 22 on both RS and settling "
                         "(see design.fallback_reason).")
        lines += [f"WARNING: {n}." for n in self.notes]
        if self.operating_range is not None:
            lines.append(self.operating_range.line()
                         + " (design.operating_range).")
        return "\n".join(lines)


def check_settings(settings: DesignSettings) -> None:
    """Raise :class:`UserInputError` for settings the dataclass bounds cannot catch."""
    check_l1_form(settings.l1_form)
    for name in ("eps1_factor", "eps2_factor", "d_factor"):
        if getattr(settings, name) < 0:
            raise UserInputError(f"{name} must be >= 0, got {getattr(settings, name)}")
    if not settings.eps1_factor < settings.eps2_factor:
        raise UserInputError("eps1_factor must be < eps2_factor")


def gains_vector(gains: ObserverGains) -> np.ndarray:
    """``(p1, k1..k4)`` of a gain set (the order of :data:`GAIN_NAMES`)."""
    return np.array([getattr(gains, n) for n in GAIN_NAMES], dtype=float)


ACTIVATION_LEVEL = 0.5
"""RS fraction (over the other grid axes) above which an |alpha_f| / alpha_f,sl is active."""


def activation_profile(region: RegionEvaluator, inside: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """RS fraction per ``|alpha_f| / alpha_f,sl`` value of the grid.

    ``inside`` is the indicator of :meth:`RegionEvaluator.indicator`; the fraction at
    ``a`` is the mean over every other grid axis (alpha_r / alpha_r,sl, mu, vx, delta,
    delta_dot) and over both signs ``+-a``.  Returns ``(abs_alpha_bar, fraction)``,
    ascending.
    """
    af = np.round(np.abs(region.points.alpha_f_bar), 12)
    levels = np.unique(af)
    frac = np.array([float(np.mean(inside[af == a])) for a in levels])
    return levels, frac


def activation_box(levels: np.ndarray, frac: np.ndarray,
                   level: float = ACTIVATION_LEVEL) -> tuple[float, float]:
    """``(min, max)`` of ``|alpha_f| / alpha_f,sl`` where the profile exceeds ``level``.

    The interval is the contiguous run of grid values above ``level`` around the
    profile's maximum, its ends refined by linear interpolation of the crossing
    between neighbouring grid values.  ``(nan, nan)`` if no value exceeds ``level``.
    """
    above = frac > level
    if not above.any():
        return float("nan"), float("nan")
    i = j = int(np.argmax(frac))
    while i > 0 and above[i - 1]:
        i -= 1
    while j < len(frac) - 1 and above[j + 1]:
        j += 1

    def cross(k_out: int, k_in: int) -> float:
        f0, f1 = frac[k_out], frac[k_in]
        t = (level - f0) / (f1 - f0)
        return float(levels[k_out] + t * (levels[k_in] - levels[k_out]))

    lo = cross(i - 1, i) if i > 0 else float(levels[0])
    hi = cross(j + 1, j) if j < len(frac) - 1 else float(levels[-1])
    return lo, hi


def run_design(vehicle: VehicleParameters, settings: DesignSettings,
               progress: ProgressCallback | None = None, *,
               paper_gains: ObserverGains,
               operating_range: OperatingRange | None = None) -> DesignResult:
    """Design the observer gains of Eq. 16 for ``vehicle`` (Eq. 15).

    Parameters
    ----------
    vehicle : VehicleParameters
    settings : DesignSettings
    progress : callable, optional
        Receives a :class:`~frictionlab.design.search.SearchProgress` per iteration.
    paper_gains : ObserverGains
        The gains compared with and started from (``"paper"`` start): the file
        ``settings.search.paper_gains`` (Eq. 22), loaded by the caller
        (:func:`frictionlab.settings_files.load_paper_gains`).
    operating_range : OperatingRange, optional
        The range of the vehicle's logs
        (:func:`~frictionlab.design.operating_range.operating_range`): both grids' speeds
        and ``mu_max`` are set from it (:func:`with_operating_range`) and it is
        recorded in ``design.operating_range``.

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
    if operating_range is not None:
        settings = with_operating_range(settings, operating_range)
    check_settings(settings)
    p = parameter_vector(vehicle)
    obs = build_observer(settings.l1_form)
    opt = RegionEvaluator.build(obs, vehicle, settings, settings.grid, settings.annulus, p)
    paper = gains_vector(paper_gains)
    starts: dict[str, np.ndarray] = {}
    for name in settings.search.starts:
        starts[name] = paper if name == "paper" else UNIT_GAINS
    starts.update(random_starts(settings.search))
    if not starts:
        raise UserInputError("search.starts is empty and n_random_starts = 0: nothing to do")
    LOG.info("optimisation grid: %d points x %d samples x %d members", opt.points.size,
             opt.samples.shape[1], opt.members.shape[1])
    try:
        amplitudes = settling_amplitudes(obs, p, tuple(settings.search.settling_utilisation))
        LOG.info("settling runs: steer amplitudes %.4f / %.4f rad (utilisation %s of mu g)",
                 *amplitudes, tuple(settings.search.settling_utilisation))
    except FrictionlabFailure:
        if settings.search.settling_check:
            raise
        amplitudes = None  # not required: settling is then reported as not measured

    def settling_of(g: np.ndarray) -> dict[str, float]:
        if amplitudes is None:
            return {"rise_05_09": math.inf, "step_09_04": math.inf}
        return settling_times(obs, p, g, amplitudes=amplitudes)

    settle = None
    if settings.search.settling_check:
        def settle(g: np.ndarray) -> float:
            return max(settling_of(g).values())
    results = search_gains(opt, settings.search, starts, progress, observer=obs,
                           settling=settle)
    best = max(results, key=lambda r: (r.best_rs_fraction, r.surrogate))
    designed = np.array(best.best_gains)

    val = RegionEvaluator.build(obs, vehicle, settings, settings.validation_grid,
                                settings.validation_annulus, p)
    frac_paper = val.fraction(paper)
    frac_unit = val.fraction(UNIT_GAINS)
    # settling [s] of the two runs of settling_times; None: not within the run
    settling_paper = settling_of(paper)
    notes = tuple(n for n in (r.stall_note(settings.search.max_iter) for r in results) if n)
    reason = _fallback_reason(results, best)
    outcome = "fallback" if reason else "designed"
    if not reason:
        settling_designed = settling_of(designed)
        frac_designed = val.fraction(designed)
        reason = _beats_paper(frac_designed, frac_paper, settling_designed, settling_paper,
                              settings.search.settling_check)
        paper_slow = max(settling_paper.values()) >= settings.search.max_settling
        if reason and settings.search.settling_check and paper_slow:
            # Eq. 22 fails the settling requirement the designed gains meet: falling
            # back would trade a settling observer for a marginally larger RS.
            outcome = "compromise"
            reason += (f"; kept anyway, because Eq. 22 does not settle within max_settling "
                       f"= {settings.search.max_settling:g} s and these gains do")
        elif reason:
            outcome = "fallback"
    if reason and notes:
        reason = "; ".join(notes) + "; " + reason
    # info, not warning: the caller reports the outcome (it is in the result)
    if outcome == "fallback":
        LOG.info("design fell back to the Eq. 22 gains (%s): %s",
                 settings.search.paper_gains, reason)
        designed, settling_designed = paper, settling_paper
    elif outcome == "compromise":
        LOG.info("designed gains do not beat Eq. 22 on both counts: %s", reason)
    inside = val.indicator(designed)
    frac = float(np.dot(val.weights, inside))
    levels, profile = activation_profile(val, inside)
    act_lo, act_hi = activation_box(levels, profile)
    settling = {k: round(v, 3) if np.isfinite(v) else None for k, v in settling_designed.items()}
    settling_paper = {k: round(v, 3) if np.isfinite(v) else None
                      for k, v in settling_paper.items()}
    q_pos = {form: q_positive_fraction(build_observer(form), val.points, p, UNIT_GAINS)
             for form in L1_FORMS}
    wall = time.perf_counter() - t0
    LOG.info("validation RS fraction: designed %.4f, paper %.4f, unit %.4f", frac,
             frac_paper, frac_unit)
    provenance: dict[str, Any] = dump_dataclass(settings)
    provenance["d"] = "d_factor * ||P||_2 = d_factor * max(p1, 1)"
    provenance["outcome"] = outcome
    provenance["fallback_reason"] = reason or None
    provenance["best_start"] = best.start
    provenance["search_notes"] = list(notes)
    provenance["operating_range"] = (None if operating_range is None
                                     else operating_range.as_dict())
    provenance["q_positive_fraction_unit_gains"] = q_pos
    provenance["rs_fraction_optimisation_grid"] = best.best_rs_fraction
    provenance["search"] = {r.start: {
        "status": r.status, "iterations": r.iterations, "kkt": float(r.kkt),
        "last_step": float(r.last_step), "surrogate": float(r.surrogate),
        "rs_fraction_optimisation_grid": float(r.best_rs_fraction),
        "settling_s": float(r.settling) if np.isfinite(r.settling) else None,
        "k4_factor": float(r.k4_factor), "rejection": r.rejection or None,
        "improved_on_start": r.improved, "collapsed": r.collapsed,
        "rs_fraction_start": float(r.rs_fraction_initial),
        "rs_fraction_best_iterate": float(r.rs_fraction_best_iterate),
        "wall_time_s": round(float(r.wall_time), 2)} for r in results}
    provenance["wall_time_s"] = round(wall, 2)
    gains = ObserverGains(
        **{n: float(v) for n, v in zip(GAIN_NAMES, designed, strict=True)},
        l1_form=settings.l1_form,
        metrics={"rs_fraction": frac, "rs_fraction_paper_gains": frac_paper,
                 "rs_fraction_unit_gains": frac_unit,
                 "outcome": outcome,
                 "search_stalled_starts": [r.start for r in results if not r.improved],
                 "settling_s": settling, "settling_s_paper_gains": settling_paper,
                 "settling_steer_amplitudes_rad": (None if amplitudes is None else
                                                   [round(float(a), 5) for a in amplitudes]),
                 "activation_alpha_bar_min": act_lo, "activation_alpha_bar_max": act_hi,
                 "activation_level": ACTIVATION_LEVEL,
                 "activation_profile": {"abs_alpha_f_bar": [round(float(a), 4)
                                                            for a in levels],
                                        "rs_fraction": [round(float(f), 4)
                                                        for f in profile]}},
        design=provenance)
    return DesignResult(gains=gains, rs_fraction=frac, rs_fraction_paper_gains=frac_paper,
                        rs_fraction_unit_gains=frac_unit, q_positive_unit_gains=q_pos,
                        starts=tuple(results), wall_time=wall,
                        outcome=outcome, fallback_reason=reason, notes=notes,
                        notices=_search_notices(results, settings.search.max_iter),
                        settings=settings, operating_range=operating_range)


def _search_notices(results: list[StartResult], max_iter: int) -> tuple[str, ...]:
    """The :attr:`DesignResult.notices` of the starts."""
    out = []
    for r in results:
        if r.collapsed:
            out.append(f"the SQP from start '{r.start}' ended at exact RS {r.rs_fraction:.4f}, "
                       f"far below its best iterate's {r.rs_fraction_best_iterate:.4f} (the "
                       "selection takes the best admissible iterate): a step that failed "
                       "the line search was taken; search.merit_memory: 1 with "
                       "search.max_iter_ls: 20 avoids that (docs/design.md)")
        if r.hit_iteration_limit and r.improved:
            out.append(f"the SQP from start '{r.start}' beat its start (exact RS "
                       f"{r.rs_fraction_initial:.4f} -> {r.rs_fraction_best_iterate:.4f} on "
                       f"the optimisation grid) but stopped at its iteration limit "
                       f"(max_iter = {max_iter}, KKT {r.kkt:.1e}): not converged")
    return tuple(out)


def _fallback_reason(results: list[StartResult], best: StartResult) -> str:
    """Why the search produced no admissible iterate (``""`` if it did)."""
    if best.best_rs_fraction > -1.5:
        return ""
    return "; ".join(f"start '{r.start}': {r.rejection}" for r in results)


def _beats_paper(frac: float, frac_paper: float, settle: dict[str, float],
                 settle_paper: dict[str, float], settling_check: bool) -> str:
    """``""`` if the designed gains beat Eq. 22 on the validation RS and on settling.

    Settling compares the slower of the two runs; a run that never settles counts as
    infinitely slow, so designed gains that settle beat Eq. 22 gains that do not.  RS
    must be strictly larger (by more than 1e-9, the rounding of a weighted mean).
    """
    if not frac > frac_paper + 1e-9:
        return (f"the best admissible iterate has a validation RS fraction of {frac:.4f}, "
                f"not above Eq. 22's {frac_paper:.4f}")
    if settling_check:
        slow, slow_paper = max(settle.values()), max(settle_paper.values())
        if slow > slow_paper:
            return (f"the best admissible iterate settles in {slow:.2f} s, slower than "
                    f"Eq. 22's {slow_paper:.2f} s")
    return ""
