"""Settings of the estimators: the integrated estimator's (``configs/estimator/*.yaml``)
and the EKF's noise settings (``configs/estimator/ekf.yaml``).

Thresholds of the switching logic (Fig. 13, Table 3), filters, RLS forgetting
factors and the output range.  The paper gives no numbers for any of them; the
defaults and their reasons are in ``docs/estimator.md`` and ``docs/ekf.md``.

Plain records without CasADi: running a C build needs them, not the symbolic step
(:mod:`frictionlab.runtime.ekf` re-exports :class:`EKFSettings` and
:func:`default_ekf_settings`, their earlier home).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources

from frictionlab.io.yaml_files import load_dataclass
from frictionlab.models.parameters import quantity as _num


@dataclass(frozen=True)
class EstimatorSettings:
    """A whole estimator file."""

    rate: float = _num("Hz", "nominal sample rate (sets the RK4 sub-steps)", ge=10.0, le=5000.0)
    mu_min: float = _num("-", "lower clamp of mu_hat", ge=0.01, lt=1.0)
    mu_max: float = _num("-", "upper clamp of mu_hat", gt=0.1, le=2.0)
    mu_init: float = _num("-", "mu_hat before any excitation", ge=0.01, le=2.0)
    min_speed: float = _num("m/s", "low-speed guard: below it every estimate is held", ge=0.1,
                            le=50.0)
    # preprocessing
    filter_bandwidth: float = _num("Hz", "state-variable filter for delta_dot, delta_ddot and "
                                   "the steering torques (Eq. 5 sensor)", ge=0.01, le=100.0)
    filter_damping: float = _num("-", "damping ratio of the state-variable filter", ge=0.05,
                                 le=10.0)
    load_transfer: bool = field(metadata={"doc": "per-wheel loads from measured ax, ay "
                                          "(cg_height, track) in the observer"})
    speed_reference: str = field(metadata={
        "doc": "speed used for slip ratios: undriven wheel speeds or vx",
        "choices": ("undriven_wheels", "vx")})
    # lateral observer (Eq. 36) -- medium lateral excitation
    lateral_alpha_bar_min: float = _num("-", "min |alpha_f|/alpha_f,sl(lateral_gate_mu) for the "
                                        "observer", ge=0.0, le=1.0)
    lateral_gate_mu: float = _num("-", "friction at which the lower excitation gate normalises "
                                  "the slip angle", gt=0.0, le=2.0)
    lateral_alpha_bar_max: float = _num("-", "max |alpha|/alpha_sl (robust stability region)",
                                        gt=0.0, le=1.0)
    lateral_ay_min: float = _num("m/s^2", "min |ay| for the observer", ge=0.0, le=40.0)
    slip_correction_outside_lateral: bool = field(metadata={
        "doc": "outside the lateral mode correct alpha_f with the lateral-force channel "
               "(l1 e1); false gives the paper's open-loop observer (Eq. 37)"})
    # aligning-moment peak (Eqs. 25-26) -- large lateral excitation
    peak_window: float = _num("s", "sliding window t_h of the moment maximum (Eq. 26)",
                              ge=0.01, le=600.0)
    peak_blocks: int = field(metadata={"doc": "block maxima the window is kept in", "ge": 2,
                                       "le": 64})
    peak_rho: float = _num("-", "|rho_f| beyond which the moment peak has been passed", gt=0.0,
                           lt=1.0)
    peak_margin: float = _num("-", "factor applied to the moment lower bound (noise)", gt=0.0,
                              le=1.0)
    moment_filter: float = _num("Hz", "low-pass of |tau_a,tot| before the window maximum",
                                ge=0.01, le=100.0)
    # longitudinal
    kappa_small_min: float = _num("-", "min driven slip for the small-slip RLS", ge=0.0,
                                  le=1.0)
    kappa_small_max: float = _num("-", "max driven slip for the small-slip RLS (Eq. 29)",
                                  gt=0.0, le=1.0)
    kappa_large: float = _num("-", "min driven slip for the large-slip RLS (Eq. 33)", gt=0.0,
                              le=1.0)
    longitudinal_ay_max: float = _num("m/s^2", "max |ay| for the longitudinal estimators",
                                      gt=0.0, le=40.0)
    rls_forgetting: float = _num("-", "forgetting factor of the small-slip RLS", ge=0.5, le=1.0)
    rls_p0: float = _num("N^2 ...", "initial covariance of the normalised stiffness",
                         ge=1e-9, le=1e9)
    rls_min_samples: float = _num("s", "time of small-slip data before the RLS drives mu_hat",
                                  ge=0.0, le=3600.0)
    large_slip_forgetting: float = _num("-", "forgetting factor of the large-slip RLS", ge=0.5,
                                        le=1.0)
    slip_filter: float = _num("Hz", "low-pass of the slip ratio used for switching", ge=0.01,
                              le=100.0)
    # switching
    min_dwell: float = _num("s", "minimum time in a mode before switching again", ge=0.0,
                            le=600.0)
    rk4_margin: float = _num("-", "target |lambda_max| dt_sub (RK4 is stable below 2.78)",
                             ge=0.1, lt=2.78)
    # uncertainty of mu_hat (the mu_std output, docs/estimator.md "Uncertainty")
    uncertainty_model_rel: float = field(default=0.1, metadata={
        "unit": "-", "doc": "relative model error of an active channel's mu: the identified "
        "Brush tire reproduces a tire of another family within about 10 % of its force "
        "(tests/test_identification_mf.py)", "ge": 0.0, "le": 1.0})
    uncertainty_moment_rel: float = field(default=0.3, metadata={
        "unit": "-", "doc": "relative model error of the aligning moment of the lateral "
        "channel: the Brush trail's shape over the utilisation is not a real tire's (the "
        "identified Brush moment is 6-28 % off a Magic-Formula tire's between 25 and 45 % "
        "utilisation)", "ge": 1e-3, "le": 10.0})
    uncertainty_floor: float = field(default=0.02, metadata={
        "unit": "-", "doc": "absolute floor of mu_std while a channel is active", "ge": 0.0,
        "le": 1.0})
    uncertainty_walk: float = field(default=0.05, metadata={
        "unit": "1/sqrt(s)", "doc": "growth of mu_std without an active channel (the road "
        "may change): std increase per square root of a second", "ge": 0.0, "le": 10.0})
    uncertainty_settle: float = field(default=1.0, metadata={
        "unit": "s", "doc": "time constant with which an active channel brings mu_std to "
        "its model error; also the horizon of the rate term |d mu_hat/dt|", "gt": 0.01,
        "le": 600.0})
    # glitch gate (runtime/gate.py): one implausible sample must not move mu_hat
    glitch_gate: bool = field(default=True, metadata={
        "doc": "replace a sample that jumps further than the channel's physical slew rate "
               "plus its noise band by the last accepted value"})
    gate_sigma: float = field(default=8.0, metadata={
        "unit": "-", "doc": "width of the noise band in running means of |innovation|",
        "ge": 2.0, "le": 1000.0})
    gate_persist: int = field(default=3, metadata={
        "doc": "samples after which a value that stays away is accepted as a real change",
        "ge": 2, "le": 20})
    gate_scale_time: float = field(default=2.0, metadata={
        "unit": "s", "doc": "time constant of the running noise scale", "gt": 0.01,
        "le": 600.0})

    # the lateral channel (runtime/fusion.py)
    lateral_channel: str | None = field(default=None, metadata={
        "doc": "estimator of the lateral mode: 'observer' the paper's Eq. 36 observer with "
               "the designed gains, 'ekf' the EKF on the Eq. 5 aligning moment inside the "
               "same switching (runtime/fusion.py); left out: observer",
        "choices": ("observer", "ekf")})


@dataclass(frozen=True)
class EKFSettings:
    """Noise covariances and covariance guards of the EKF (``configs/estimator/ekf.yaml``).

    The reasoning behind the defaults is in ``docs/ekf.md``.
    """

    q_alpha: float = _num("rad^2/s", "process-noise density of alpha_f (model error of "
                          "Eq. 36)", ge=1e-15, le=1.0)
    q_mu: float = _num("1/s", "process-noise density of the mu random walk", ge=1e-15, le=100.0)
    r_lateral_force: float = _num("N", "1-sigma error of m ay vs Fyf + Fyr (sensor + model)",
                                  ge=1e-3, le=1e6)
    r_aligning_moment: float = _num("N m", "1-sigma error of the Eq. 5 aligning-moment sensor "
                                    "vs 2 tau_a (sensor + model)", ge=1e-3, le=1e5)
    excitation_ay: float = _num("m/s^2", "R_22 inflation (1 + (excitation_ay/|ay|)^2) at low "
                                "lateral acceleration; 0 disables", ge=0.0, le=40.0)
    p0_alpha: float = _num("rad^2", "initial variance of alpha_f", ge=1e-15, le=1.0)
    p0_mu: float = _num("-", "initial variance of mu", ge=1e-15, le=10.0)
    p_min: float = _num("-", "floor of both diagonal entries of P (in their units)", ge=1e-20,
                        le=1e-2)
    p_alpha_max: float = _num("rad^2", "cap of the alpha_f variance", ge=1e-12, le=1.0)
    p_mu_max: float = _num("-", "cap of the mu variance", ge=1e-12, le=10.0)
    r_yaw_moment: float = field(default=400.0, metadata={
        "unit": "N m", "doc": "1-sigma error of Iz r_dot vs the model's yaw moment (sensor "
        "+ model; force-only measurement, method 'force')", "ge": 1e-3, "le": 1e6})
    slide_cap: float = field(default=0.0, metadata={
        "unit": "-", "doc": "|alpha_f| is kept below slide_cap times the Brush full-sliding "
        "angle atan(3 mu_hat Fz / C) (static front load; with the vehicle's lateral_tire its "
        "force-peak angle); 0 disables", "ge": 0.0, "le": 100.0})
    mu_gate: float = field(default=0.0, metadata={
        "unit": "-", "doc": "normalised front slip |tan alpha_f| theta(mu_hat) (with the "
        "lateral_tire: tan alpha_f / tan of its peak angle) below which the update leaves "
        "mu alone (Schmidt-Kalman: the slip angle is still corrected); 0 "
        "disables", "ge": 0.0, "le": 1.0})
    accel_floor: float = field(default=0.0, metadata={
        "unit": "-", "doc": "mu_hat is kept at or above accel_floor sqrt(ax_lp^2 + ay_f^2) "
        "/ g, the accelerations low-passed at filter_bandwidth (the tires cannot carry "
        "more than mu times the load); 0 disables", "ge": 0.0, "le": 1.0})


def default_ekf_settings() -> EKFSettings:
    """The EKF's defaults, the packaged ``configs/estimator/ekf.yaml``.

    Another file, by path or packaged name: :func:`frictionlab.settings_files.load_ekf_settings`.
    """
    return load_dataclass(resources.files("frictionlab.configs") / "estimator" / "ekf.yaml",
                          EKFSettings)
