"""Settings of the observer design (Eqs. 14-16, 22): frozen dataclasses loaded from YAML.

Loaded from ``configs/design/*.yaml`` with
``frictionlab.config.load_dataclass(path, DesignSettings)``, which validates every
value against the field metadata declared here (``unit``, bounds, ``choices``), in the
style of :mod:`frictionlab.models.parameters`.  See ``docs/design.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from frictionlab.errors import UserInputError
from frictionlab.models.parameters import L1_FORMS
from frictionlab.models.parameters import quantity as _num

MEMBER_MODES = ("bounds", "corners")
"""How the uncertainty set is enumerated (see :class:`UncertaintySettings`)."""

SOLVERS = ("sqpmethod", "ipopt")
"""NLP solvers of the gain search (Eq. 15)."""

COORDINATES = ("normalised", "physical")
"""Coordinates of the error in V = e'Pe (see :class:`DesignSettings`)."""

DECAY_MODES = ("absolute", "relative", "inner")
"""Reading of the rate d of Eq. 14: V_dot <= -d, <= -d V or <= -d eps1^2."""

PLACEMENTS = ("box", "boundary")
"""Error samples of D(eps1, eps2): a grid of the error box, or its two ellipses."""

MEMBER_EVALUATIONS = ("worst_case", "per_member")
"""RS over the uncertainty set: for all members at once, or per member (averaged)."""

ESTIMATE_RANGES = ("positive", "model")
"""Admissible estimates z_hat = z - e of the RS test (see :class:`DesignSettings`)."""

NAMED_STARTS = ("paper", "unit")
"""Named start points of the gain search: Eq. 22 gains and ``p1 = k1..k4 = 1``."""




def _opt(default: Any, unit: str, doc: str, **bounds: float) -> Any:
    return field(default=default, metadata={"unit": unit, "doc": doc, **bounds})


@dataclass(frozen=True)
class GridSettings:
    """Grid of operating points ``(z, u)`` on which RS (Eq. 14) is measured.

    The paper's parametrisation (Fig. 7, Eq. 23): normalised slip angles
    ``alpha_f / alpha_f,sl(mu)`` and ``alpha_r / alpha_r,sl(mu)`` in [-1, 1], the
    friction coefficient in ``(0, mu_max]``, the speed and the steer angle; the yaw
    rate follows from ``alpha_r = alpha_f - (a+b) r / vx + delta``.
    """

    n_alpha_f: int = _num("-", "points of alpha_f/alpha_f,sl on [-1, 1]", ge=2, le=401)
    n_alpha_r: int = _num("-", "points of alpha_r/alpha_r,sl on [-1, 1]", ge=2, le=401)
    n_mu: int = _num("-", "points of mu on (0, mu_max]: mu_max (1..n)/n", ge=1, le=200)
    vx: tuple[float, ...] = field(metadata={"unit": "m/s", "doc": "speeds", "gt": 1.0,
                                            "lt": 100.0, "min_items": 1})
    delta: tuple[float, ...] = field(metadata={"unit": "rad", "doc": "road-wheel steer angles",
                                               "ge": -0.6, "le": 0.6, "min_items": 1})
    delta_dot: tuple[float, ...] = field(
        default=(0.0,), metadata={"unit": "rad/s", "doc": "steer rates (cancel in the error "
                                  "dynamics of Eq. 21; kept for completeness)",
                                  "ge": -5.0, "le": 5.0, "min_items": 1})
    exclude_zero_slip: bool = field(default=False, metadata={
        "doc": "leave the line alpha_f = 0 out of the RS measure (mu is unobservable "
               "there by construction: no force, no aligning moment)"})

    @property
    def size(self) -> int:
        """Number of operating points."""
        return (self.n_alpha_f * self.n_alpha_r * self.n_mu * len(self.vx) * len(self.delta)
                * len(self.delta_dot))


@dataclass(frozen=True)
class AnnulusSettings:
    """Error samples of ``D(eps1, eps2) = {eps1^2 < e'Pe < eps2^2}`` (Eq. 14).

    ``placement: box`` -- a uniform ``n_e1 x n_e2`` grid of the paper's error box
    ``|e1| <= alpha_f,sl(mu_max)``, ``|e2| <= mu_max`` (Sec. 2.2.2); a sample belongs to
    D for the gains at hand iff its ``e'Pe`` lies in the annulus (the grid does not
    move with ``p1``).  ``placement: boundary`` -- ``n_e1 n_e2 / 2`` polar angles on
    each of the two ellipses ``e'Pe = eps1^2`` and ``eps2^2`` (inset by 1e-3), the
    samples outside the error box dropped.
    """

    n_e1: int = _num("-", "samples of e1 on [-alpha_f,sl, alpha_f,sl]", ge=2, le=201)
    n_e2: int = _num("-", "samples of e2 on [-mu_max, mu_max]", ge=2, le=201)
    band: float = _opt(0.02, "-", "width of the smooth annulus edges of the surrogate, "
                       "in units of e'Pe / eps_max^2", gt=0.0, lt=1.0)
    placement: str = field(default="box", metadata={
        "doc": "where the error samples lie", "choices": PLACEMENTS})


@dataclass(frozen=True)
class UncertaintySettings:
    """Plant uncertainty sets Psi, Theta (Eq. 13-14; paper Fig. 6 and Sec. 2.2.2).

    The true tire is the Brush tire with tread stiffness ``cp_scale * cp`` and friction
    curve ``mu_scale * mu`` (peak force and sliding angle of the curve scaled), on a
    vehicle of mass ``mass_scale * m`` (which enters f and the measurement m a_y,
    computed with the nominal mass).  ``bounds``: nominal plus the lower and the
    upper bound tire curve (both scales at their low / high end), each with both
    ends of the mass band; ``corners``: nominal plus every corner of the box.
    """

    cp_scale: tuple[float, ...] = field(metadata={
        "unit": "-", "doc": "(low, high) scale of cp", "gt": 0.0, "lt": 10.0,
        "min_items": 2, "max_items": 2})
    mu_scale: tuple[float, ...] = field(metadata={
        "unit": "-", "doc": "(low, high) scale of the friction curve", "gt": 0.0, "lt": 10.0,
        "min_items": 2, "max_items": 2})
    mass_scale: tuple[float, ...] = field(metadata={
        "unit": "-", "doc": "(low, high) scale of the mass", "gt": 0.0, "lt": 10.0,
        "min_items": 2, "max_items": 2})
    members: str = field(default="bounds", metadata={
        "doc": "enumeration of the set", "choices": MEMBER_MODES})
    evaluation: str = field(default="worst_case", metadata={
        "doc": "worst_case: a point is in RS iff Eq. 14 holds for every member at once; "
               "per_member: RS of each member, the indicator is the share of members",
        "choices": MEMBER_EVALUATIONS})

    def cross_field_problems(self) -> list[tuple[str, str]]:
        """``(key, message)`` for every band whose low end exceeds its high end."""
        out = []
        for name in ("cp_scale", "mu_scale", "mass_scale"):
            lo, hi = getattr(self, name)
            if lo > hi:
                out.append((name, f"low end {lo} must be <= high end {hi}"))
        return out


@dataclass(frozen=True)
class SearchSettings:
    """SQP multi-start gain search on the logistic surrogate of RS (Eq. 15)."""

    solver: str = field(default="sqpmethod", metadata={"doc": "NLP solver",
                                                       "choices": SOLVERS})
    max_iter: int = _opt(30, "-", "iterations per start", ge=1, le=1000)
    tol_du: float = _opt(1e-6, "-", "dual (KKT stationarity) tolerance of sqpmethod / "
                         "IPOPT tol", gt=0.0, le=1.0)
    tol_step: float = _opt(1e-8, "-", "sqpmethod: stop when the infinity norm of the "
                           "step in log10 gains is below this (min_step_size)", gt=0.0,
                           le=1.0)
    log10_lower: float = _opt(-11.0, "-", "lower bound of log10 of every gain", ge=-15.0)
    log10_upper: float = _opt(3.0, "-", "upper bound of log10 of every gain", le=6.0)
    p1_log10_range: tuple[float, ...] = field(default=(0.0, 3.0), metadata={
        "unit": "-", "doc": "(low, high) log10 bounds of p1: a P too far from the error "
        "scales (p1 alpha_sl^2 ~ 1..100) degenerates V into one error component",
        "ge": -15.0, "le": 6.0, "min_items": 2, "max_items": 2})
    max_pole: float = _opt(1000.0, "1/s", "largest |eigenvalue| of A - LC on the grid an "
                           "iterate may have to be selected (stiffness: integration at "
                           "1 kHz with RK4 needs < 2800)", gt=0.0, le=1e7)
    settling_check: bool = field(default=True, metadata={
        "doc": "the selected gains must also settle within max_settling in the two "
               "closed-loop runs of design/simulate.py settling_times"})
    max_settling: float = _opt(5.0, "s", "settling bound (|mu_hat - mu| < 0.05) of the "
                               "selected gains: rise 0.5 -> 0.9 and step 0.9 -> 0.4",
                               gt=0.0, le=600.0)
    settling_utilisation: tuple[float, ...] = field(default=(0.48, 0.64), metadata={
        "unit": "-", "doc": "lateral utilisation max|a_y| / (mu g) the steer amplitude of the "
        "rise (mu 0.9) and step (mu 0.4) runs is scaled to, so that every vehicle is "
        "excited alike (design/simulate.py settling_amplitudes)",
        "gt": 0.0, "le": 0.95, "min_items": 2, "max_items": 2})
    settling_candidates: int = _opt(3, "-", "best pole-admissible iterates per start the "
                                    "settling check (and repair) is applied to",
                                    ge=1, le=100)
    settling_k4_decades: float = _opt(1.0, "-", "largest log10 increase of k4 of the "
                                      "settling repair", ge=0.0, le=5.0)
    settling_k4_tol: float = _opt(0.02, "-", "bisection tolerance of the repair in "
                                  "log10 k4", ge=1e-6, le=1.0)
    temperature: float = _opt(1.0, "1/s", "logistic width on the normalised margin",
                              ge=1e-6, le=1e6)
    max_iter_ls: int = _opt(3, "-", "sqpmethod: backtracking steps of the line search; "
                            "when none satisfies Armijo the last is taken anyway (CasADi's "
                            "default 3; 20 with merit_memory 1: docs/design.md)",
                            ge=1, le=100)
    merit_memory: int = _opt(4, "-", "sqpmethod: merit values the Armijo test compares "
                             "with (CasADi's default 4: non-monotone; 1: monotone)",
                             ge=1, le=100)
    starts: tuple[str, ...] = field(default=("paper", "unit"), metadata={
        "doc": "named starts", "choices": NAMED_STARTS, "min_items": 0})
    n_random_starts: int = _opt(0, "-", "extra starts uniform in the log box", ge=0, le=100)
    seed: int = _opt(0, "-", "seed of the random starts", ge=0)
    paper_gains: str = field(default="paper_eq22", metadata={
        "doc": "gains file (packaged name or path) of the 'paper' start and metric"})


@dataclass(frozen=True)
class OperatingRangeSettings:
    """How the grid's speeds and ``mu_max`` follow the vehicle's logs (``design --log``).

    Speeds: the ``speed_quantiles`` of ``vx`` over the samples at or above
    ``min_speed`` give the ends of both grids' ``vx`` axes (see
    :mod:`frictionlab.design.operating_range`).  Friction: a car cannot use more
    friction than the road has, so the ``utilisation_quantile`` of the combined
    acceleration ``sqrt(ax^2 + ay^2) / g`` (zero-phase low-pass ``lowpass_hz``) is a
    lower bound of mu; ``mu_max`` becomes that bound times ``1 + mu_margin``, rounded
    up to a multiple of ``mu_step``, and never less than the configured ``mu_max``.
    """

    min_speed: float = _opt(5.0, "m/s", "samples slower than this are not the operating "
                            "range (standing, pit lane)", gt=0.0, lt=100.0)
    speed_quantiles: tuple[float, ...] = field(default=(0.001, 0.999), metadata={
        "unit": "-", "doc": "(low, high) quantiles of vx that end the grids' speed axes "
        "(not 0 and 1: one spike must not set the range)", "ge": 0.0, "le": 1.0,
        "min_items": 2, "max_items": 2})
    lowpass_hz: float = _opt(5.0, "Hz", "zero-phase Butterworth low-pass of ax and ay "
                             "before the utilisation (sensor noise is not friction)",
                             gt=0.0, le=1000.0)
    utilisation_quantile: float = _opt(0.999, "-", "quantile of sqrt(ax^2 + ay^2) / g "
                                       "taken as the friction the logs show", gt=0.0, le=1.0)
    mu_margin: float = _opt(0.05, "-", "relative margin of mu_max above that utilisation "
                            "(a car seldom reaches its limit)", ge=0.0, le=1.0)
    mu_step: float = _opt(0.05, "-", "mu_max is rounded up to a multiple of this",
                          gt=0.0, le=1.0)

    def cross_field_problems(self) -> list[tuple[str, str]]:
        """``(key, message)`` if the speed quantiles are not increasing."""
        lo, hi = self.speed_quantiles
        if not lo < hi:
            return [("speed_quantiles", f"low {lo} must be < high {hi}")]
        return []


@dataclass(frozen=True)
class DesignSettings:
    """A whole design configuration (``configs/design/*.yaml``)."""

    l1_form: str = field(default="plain", metadata={
        "doc": "reading of l1 in Eq. 16 (EQUATIONS.md sec. 4)", "choices": L1_FORMS})
    mu_max: float = _opt(1.0, "-", "upper end of the mu range (paper: 1)", gt=0.0, le=2.0)
    coordinates: str = field(default="normalised", metadata={
        "doc": "error coordinates of V: normalised e~ = e / e_max, e_max = (alpha_f,sl, "
               "mu_max), V = e~'Pe~ (dimensionless); physical: V = e'Pe, e in (rad, -)",
        "choices": COORDINATES})
    decay: str = field(default="absolute", metadata={
        "doc": "reading of d in Eq. 14: absolute V_dot <= -d; relative V_dot <= -d V; "
               "inner V_dot <= -d eps1^2", "choices": DECAY_MODES})
    estimate_range: str = field(default="positive", metadata={
        "doc": "admissible estimates: positive mu_hat >= mu_hat_min; model: also "
               "mu_hat <= mu_max and |alpha_f_hat| <= alpha_f,sl(mu_hat)",
        "choices": ESTIMATE_RANGES})
    d_factor: float = _opt(0.01, "-", "d = d_factor * ||P||_2 (paper: 0.01)", ge=0.0,
                           le=100.0)
    eps1_factor: float = _opt(0.15, "-", "eps1 = eps1_factor * eps_max (paper: 0.15)",
                              ge=1e-6, le=100.0)
    eps2_factor: float = _opt(0.5, "-", "eps2 = eps2_factor * eps_max (paper: 0.5)",
                              ge=1e-6, le=100.0)
    mu_hat_min: float = _opt(0.02, "-", "errors putting mu_hat below this are not sampled",
                             ge=0.0, lt=1.0)
    grid: GridSettings = field(default=None, metadata={"doc": "optimisation grid"})
    validation_grid: GridSettings = field(default=None, metadata={
        "doc": "finer grid of the reported RS fractions"})
    annulus: AnnulusSettings = field(default=None, metadata={"doc": "optimisation errors"})
    validation_annulus: AnnulusSettings = field(default=None, metadata={
        "doc": "validation errors"})
    uncertainty: UncertaintySettings = field(default=None, metadata={
        "doc": "uncertainty set Psi, Theta"})
    search: SearchSettings = field(default_factory=SearchSettings, metadata={
        "doc": "gain search (Eq. 15)"})
    operating_range: OperatingRangeSettings = field(
        default_factory=OperatingRangeSettings, metadata={
            "doc": "how `design --log` sets the grids' speeds and mu_max from logs"})

    def __post_init__(self) -> None:
        for name in ("grid", "validation_grid", "annulus", "validation_annulus",
                     "uncertainty"):
            if getattr(self, name) is None:
                raise UserInputError(f"missing section '{name}'")

    def cross_field_problems(self) -> list[tuple[str, str]]:
        """Checks involving several fields, as ``(key, message)`` pairs."""
        out = []
        if not self.eps1_factor < self.eps2_factor:
            out.append(("eps1_factor", f"eps1_factor = {self.eps1_factor} must be < "
                                       f"eps2_factor = {self.eps2_factor}"))
        if not self.search.log10_lower < self.search.log10_upper:
            out.append(("search.log10_lower", "must be < search.log10_upper"))
        top = self.search.log10_upper + self.search.settling_k4_decades
        if top > 6.0:
            out.append(("search.settling_k4_decades",
                        f"search.log10_upper + settling_k4_decades = {top:g} must be <= 6 "
                        "(gains are limited to 1e+6)"))
        return out
