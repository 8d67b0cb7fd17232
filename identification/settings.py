"""Settings of the identification stage (``configs/identification/*.yaml``).

Frozen dataclasses with the field metadata understood by
:func:`frictionlab.config.load_dataclass` (unit, bounds, choices, doc), so a YAML file
is validated key by key.  Every threshold of the segment detection and every choice of
the fits is here; nothing is hidden in the algorithms.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from frictionlab.models.parameters import quantity as _num


@dataclass(frozen=True)
class FilterSettings:
    """Zero-phase pre-processing (scipy.signal ``filtfilt`` / ``savgol_filter``)."""

    lowpass_hz: float = _num("Hz", "Butterworth low-pass (filtfilt) of the steady-state, "
                                    "tire and longitudinal signals", gt=0.0, le=1000.0)
    lowpass_order: int = _num("-", "order of that Butterworth filter", ge=1, le=8)
    savgol_window: float = _num("s", "Savitzky-Golay window of the steering derivatives "
                                     "(delta_dot, delta_ddot) and of r_dot", gt=0.0, le=60.0)
    savgol_order: int = _num("-", "polynomial order of the Savitzky-Golay filter", ge=2, le=6)


@dataclass(frozen=True)
class SegmentSettings:
    """Thresholds of the segment detection (Sec. 5.2: steady-state, transient, ...)."""

    min_speed: float = _num("m/s", "smallest speed of any usable sample", gt=0.0, le=100.0)
    window: float = _num("s", "sliding window of the quasi-constant / richness tests", gt=0.0,
                         le=3600.0)
    steady_min_ay: float = _num("m/s^2", "steady-state cornering: smallest |ay|", ge=0.0, le=40.0)
    steady_max_r_std: float = _num("rad/s", "steady-state: largest std of r in the window",
                                   gt=0.0, le=10.0)
    steady_max_delta_std: float = _num("rad", "steady-state: largest std of delta in the window",
                                       gt=0.0, le=1.0)
    steady_max_vx_std: float = _num("m/s", "steady-state: largest std of vx in the window",
                                    gt=0.0, le=100.0)
    steady_min_duration: float = _num("s", "steady-state: shortest segment", gt=0.0, le=3600.0)
    transient_min_delta_dot_rms: float = _num("rad/s", "transient: smallest RMS of delta_dot "
                                                       "in the window", gt=0.0, le=10.0)
    transient_min_delta_ddot_rms: float = _num("rad/s^2", "transient: smallest RMS of "
                                                          "delta_ddot in the window", gt=0.0,
                                                 le=1000.0)
    transient_min_duration: float = _num("s", "transient: shortest segment", gt=0.0, le=3600.0)
    straight_max_ay: float = _num("m/s^2", "straight driving: largest |ay|", gt=0.0, le=40.0)
    straight_max_delta: float = _num("rad", "straight driving: largest |delta|", gt=0.0, le=1.0)
    small_slip_max: float = _num("-", "small-slip acceleration: largest driven slip (Eq. 29)",
                                 gt=0.0, lt=0.3)
    small_slip_min_ax: float = _num("m/s^2", "small-slip acceleration: smallest ax", ge=0.0,
                                    le=40.0)
    small_slip_min_slip: float = _num("-", "small-slip segments: smallest driven slip (cruising "
                                      "on ice carries ~1 % slip from the resistances alone)",
                                      ge=0.0, le=1.0)
    small_slip_min_duration: float = _num("s", "small-slip acceleration: shortest segment",
                                          gt=0.0, le=3600.0)
    spin_min_slip: float = _num("-", "wheel spin: smallest driven slip (Eq. 31)", gt=0.0,
                                le=10.0)
    spin_min_duration: float = _num("s", "wheel spin: shortest segment", gt=0.0, le=3600.0)
    coast_max_slip: float = _num("-", "coast-down: largest |driven slip|", gt=0.0, le=10.0)
    coast_max_ax: float = _num("m/s^2", "coast-down: ax must stay below this (decelerating)",
                               le=0.0)
    coast_min_duration: float = _num("s", "coast-down: shortest segment", gt=0.0, le=3600.0)
    coast_min_speed_span: float = _num("m/s", "coast-down: smallest speed drop in a segment",
                                       gt=0.0, le=100.0)
    edge_trim: float = _num("s", "time cut from both ends of every segment", ge=0.0, le=3600.0)
    small_slip_min_speed: float = field(default=2.0, metadata={
        "unit": "m/s", "doc": "small-slip segments: smallest speed (below min_speed: gentle "
        "starts on ice stay under 5 m/s; the slip noise of 0.02 rad/s wheel-speed noise is "
        "0.3 % at 2 m/s before the 2 Hz low-pass)", "gt": 0.0, "le": 100.0})
    turn_min_ax: float = field(default=0.5, metadata={
        "unit": "m/s^2", "doc": "cornering under drive or brake (the lateral tire's load "
        "sensitivity): smallest |ax|; |ay| above steady_min_ay", "gt": 0.0, "le": 40.0})
    turn_min_duration: float = field(default=1.0, metadata={
        "unit": "s", "doc": "cornering under drive or brake: shortest segment", "gt": 0.0,
        "le": 3600.0})


@dataclass(frozen=True)
class TireFitSettings:
    """Fit of cp, l (and mu) in the alpha-F plane (Eq. 4, Eq. 38)."""

    load_transfer: bool = field(metadata={"doc": "per-wheel loads from measured ax, ay, "
                                                 "cg_height and track (lateral transfer split "
                                                 "by static axle load)"})
    load_lag: float = _num("s", "first-order lag of the accelerations driving load transfer "
                                "(0: none)", ge=0.0, le=3600.0)
    combined_slip: bool = field(metadata={"doc": "use the combined-slip Brush (Eq. 34) with "
                                                 "slip ratios from wheel speeds when the log "
                                                 "has them"})
    eiv_correction: bool = field(metadata={"doc": "errors-in-variables correction: subtract "
                                                  "the second-order effect of the slip-angle "
                                                  "and slip-ratio noise (estimated from the "
                                                  "raw signals) from the model"})
    mu_default: float = _num("-", "initial guess of mu when the log has no mu_ref", gt=0.0,
                             le=2.0)
    mu_identifiable_rel_std: float = _num("-", "mu is reported as identified only if its "
                                               "relative standard error is below this",
                                          gt=0.0, le=1000.0)
    max_iter: int = _num("-", "IPOPT iteration limit", ge=1, le=100000)
    mu_lower_bound: str = field(default="combined", metadata={
        "doc": "lower bound of the fitted mu (an IPOPT bound) and lower end of its interval: "
        "the log's peak utilisation, 'combined' sqrt(ax^2 + ay^2)/g or 'axle' |F_axle|/"
        "Fz_axle of Eq. 38 (needs Iz and cg_height); 'none': no bound "
        "(identification/utilisation.py)", "choices": ("combined", "axle", "none")})
    utilisation_percentile: float = field(default=99.0, metadata={
        "unit": "%", "doc": "percentile of the low-passed utilisation taken as the log's "
        "peak (the maximum would be its noise)", "ge": 50.0, "le": 100.0})
    utilisation_lowpass_hz: float = field(default=5.0, metadata={
        "unit": "Hz", "doc": "zero-phase Butterworth low-pass of the accelerations before "
        "the percentile", "gt": 0.0, "le": 1000.0})
    mu_saturation_min: float = field(default=0.9, metadata={
        "unit": "-", "doc": "mu has an upper interval end only if the fit's samples reach "
        "this fraction of the fitted limit mu Fz (their peak axle utilisation over mu); "
        "below it mu above the peak utilisation is an extrapolation of the Brush shape "
        "and is reported as a lower bound", "ge": 0.0, "le": 1.0})


@dataclass(frozen=True)
class SteeringFitSettings:
    """Equation-error and output-error fits of Eq. 5."""

    coulomb: bool = field(metadata={"doc": "identify the Coulomb friction torque tau_f too"})
    coulomb_width: float = _num("rad/s", "tanh width replacing sgn(delta_dot) (Eq. 5)",
                                ge=1e-4, le=10.0)
    shooting_interval: float = _num("s", "multiple-shooting interval of the output-error fit",
                                    ge=0.01, le=3600.0)
    simex_replicates: int = _num("-", "refits of the output-error fit with extra input noise "
                                      "for the SIMEX correction of the input-noise bias (0: "
                                      "off)", ge=0, le=100)
    validation_fraction: float = _num("-", "share of a single transient segment held back for "
                                           "validation when there is only one", ge=0.0, lt=0.9)
    max_iter: int = _num("-", "IPOPT iteration limit", ge=1, le=100000)


@dataclass(frozen=True)
class LongitudinalFitSettings:
    """Longitudinal stiffness K (Eq. 29) and coast-down (Eq. 27-28)."""

    map_mode: str = field(metadata={"doc": "'merge': replace/insert the identified K in the "
                                           "base map; 'per_log': map made only of the "
                                           "identified points", "choices": ("merge", "per_log")})
    mu_match_tol: float = _num("-", "an identified point replaces a base-map point whose mu "
                                    "is this close", ge=0.0, le=2.0)
    wheel_inertia: float = _num("kg m^2", "spin inertia of one wheel (not in the vehicle "
                                          "file; 0 ignores the rotating masses, which biases "
                                          "coast-down resistances low by 4 J/(m R^2))", ge=0.0,
                           le=100.0)
    max_iter: int = _num("-", "IPOPT iteration limit", ge=1, le=100000)


@dataclass(frozen=True)
class UncertaintySettings:
    """Standard errors: Gauss-Newton covariance with a correlation correction."""

    max_lag: float = _num("s", "largest lag of the Newey-West (Bartlett) correction for "
                               "correlated residuals", ge=0.0, le=60.0)
    confidence_z: float = _num("-", "normal quantile of the reported interval (1.96: 95 %)",
                               gt=0.0, le=10.0)


@dataclass(frozen=True)
class IdentificationSettings:
    """All settings of ``frictionlab identify`` (``configs/identification/default.yaml``)."""

    filters: FilterSettings = field(metadata={"doc": "zero-phase pre-processing"})
    segments: SegmentSettings = field(metadata={"doc": "segment detection thresholds"})
    tire: TireFitSettings = field(metadata={"doc": "tire fit (cp, l, mu)"})
    steering: SteeringFitSettings = field(metadata={"doc": "steering fits (J_eff, b_eff, k)"})
    longitudinal: LongitudinalFitSettings = field(metadata={"doc": "K and coast-down fits"})
    uncertainty: UncertaintySettings = field(metadata={"doc": "standard errors"})
