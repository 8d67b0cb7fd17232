"""The integrated friction estimator as one CasADi ``step`` Function (Section 4, Table 3).

``step(mem, meas, flags, dt) -> (mem_next, out)`` with ``out = (mu_hat,
alpha_f_hat, mode, mu_lower, mu_std, beta_hat)`` (the glitch gate inserts ``rejected``
before ``mu_std``, :data:`~frictionlab.runtime.layout.OUT_NAMES`).  Everything a deployed
estimator does happens inside the step, so that the generated C is the whole algorithm:

1. **Preprocessing**: causal state-variable filters (2nd order) give the filtered
   steer angle, ``delta_dot`` and ``delta_ddot`` (from ``delta``, or from the logged
   ``delta_dot``) and the filtered driver + assist torque; the aligning-moment
   sensor is Eq. 5 solved for ``tau_a,tot``; slip ratios from the wheel speeds;
   per-wheel loads from the measured accelerations.
2. **Five estimators** (Table 3): the combined-slip observer (Eq. 36) with the
   gains of Eq. 16 built from CasADi Jacobians of the model at the estimate;
   the aligning-moment bound over a sliding window (Eq. 26, kept as block maxima);
   RLS with forgetting on Eq. 30 with mu from the K(mu) map; RLS on Eq. 33; the
   open-loop observer (Eq. 37).
3. **Switching** (Fig. 13): the mode is chosen from the excitation (slip ratio,
   lateral acceleration, normalised slip angles inside the robust stability box),
   with a minimum dwell; the new estimator starts from the latest estimate; the
   moment bound floors the others while the longitudinal slip is small; below
   ``min_speed`` everything is held; ``mu_hat`` is clamped to ``[mu_min, mu_max]``.

The continuous parts (observer, filters) are integrated by RK4 with ``n_sub``
sub-steps per sample, chosen at code-generation time so that
``|lambda_max| dt / n_sub <= rk4_margin`` (:mod:`frictionlab.runtime.stability`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from frictionlab.models.brush import (
    brush_combined_slip,
    brush_theta,
    mu_from_peak_aligning_moment,
)
from frictionlab.models.casadi_ops import clip, safe_speed
from frictionlab.models.filters import FILTER_NAMES, filtered_aligning_moment
from frictionlab.models.integration import rk4
from frictionlab.models.lateral_plant import lateral_model
from frictionlab.models.longitudinal import (
    large_slip_regression,
    small_slip_regression,
    stiffness_secant,
)
from frictionlab.models.observer_gain import observer_gain_matrix
from frictionlab.models.parameters import ModelParameters, ObserverGains, VehicleParameters
from frictionlab.models.vehicle import body_sideslip
from frictionlab.runtime.gate import gate_memory_names, with_glitch_gate
from frictionlab.runtime.layout import FLAG_NAMES, MEAS_BOUNDS, MEAS_NAMES, OUT_NAMES
from frictionlab.runtime.modes import (
    ALIGNING_PEAK,
    LATERAL,
    LONG_LARGE_SLIP,
    LONG_SMALL_SLIP,
    OPEN_LOOP,
)
from frictionlab.runtime.preprocess import clipped_inputs, filter_bank, wheel_inputs
from frictionlab.runtime.settings import EstimatorSettings

_CONT = ("alpha_f", "mu", *FILTER_NAMES, "tau_lp", "kappa_lp")
"""Continuous memory (integrated by RK4)."""


def memory_names(settings: EstimatorSettings) -> tuple[str, ...]:
    """Names of the memory vector, in order."""
    discrete = ("initialized", "mode", "dwell", "peak_current", "peak_timer",
                "rls_theta", "rls_P", "rls_kbar", "rls_S", "rls_time", "rls_age",
                "ls_mu", "ls_P", "ls_age", "mu_lower", "mu_var", "mu_rate")
    blocks = tuple(f"peak_block_{i}" for i in range(settings.peak_blocks))
    return _CONT + discrete + blocks


@dataclass(frozen=True)
class StepFunction:
    """The built step and its layout.

    Attributes
    ----------
    function : ``step(mem, meas, flags, dt) -> (mem_next, out)``
    memory : names of the memory entries
    initial_memory : memory before the first sample
    n_sub : RK4 sub-steps per sample
    """

    function: ca.Function
    memory: tuple[str, ...]
    initial_memory: np.ndarray
    n_sub: int


def _stiffness_secants(veh: VehicleParameters, kappa_bar):
    """Secant ``Fx/kappa`` of each map node at the slip ``kappa_bar`` [N] (Eqs. 30, 34).

    The small-slip RLS measures a secant of the tire curve; inverting the map at the
    secant (instead of at the initial slope K) removes the bias of the curve's early bend
    (Brush: about 12 % at 1 % slip on concrete). The curve is the one the map was
    identified with (``longitudinal.stiffness_curve``), so K means the same thing here
    and in identification.
    """
    mus = [p.mu for p in veh.longitudinal.stiffness_map]
    secants = []
    fz = veh.Fz_rear if veh.drive == "rear" else veh.Fz_front
    k = ca.fmax(kappa_bar, 1e-4)
    curve = veh.longitudinal.stiffness_curve
    for p in veh.longitudinal.stiffness_map:
        if curve == "brush":  # the expression of every build before the curve choice
            secants.append(brush_combined_slip(k, 0.0, p.mu, fz, veh.tire.cp, veh.tire.l,
                                               p.K)[0] / k)
        else:
            secants.append(stiffness_secant(k, p.mu, fz, p.K, curve))
    return mus, secants


def uncertainty_max(cfg: EstimatorSettings) -> float:
    """Variance of mu [-] knowing only its range: uniform on ``[mu_min, mu_max]``."""
    return (cfg.mu_max - cfg.mu_min) ** 2 / 12.0


def channel_model_error(cfg: EstimatorSettings, mu_hat, sensitivity):
    """Standard deviation [-] of mu from the active channel's model error.

    ``uncertainty_model_rel`` is the relative error of the quantity the channel measures
    (a force or a stiffness); it maps to mu through the channel's sensitivity
    ``d ln(measured) / d ln(mu)`` at the estimate: ``sigma = rel mu / |sensitivity|``.
    The lateral force hardly depends on mu at small utilisation (sensitivity -> 0), so
    a 10 % force error there is a large mu error; the aligning-moment bound and the
    large-slip RLS measure mu itself (sensitivity 1).  Capped at the range's standard
    deviation.
    """
    sigma = cfg.uncertainty_model_rel * mu_hat / ca.fmax(ca.fabs(sensitivity), 1e-3)
    return ca.fmin(sigma, math.sqrt(uncertainty_max(cfg)))


def mu_uncertainty(var, rate, mu_hat, mu_prev, dt, first, cfg: EstimatorSettings, active,
                   sigma_model=None):
    """Next ``(variance of mu_hat, low-passed |d mu_hat / dt|)``.

    A scalar variance tracker, not a filter covariance (the observer and the RLS
    estimators of Table 3 carry none that means the same thing across them):

    * without an active channel the road may change: the variance grows as a random
      walk, ``+ uncertainty_walk^2 dt``, up to the variance of the friction range;
    * an active channel brings it, with the time constant ``uncertainty_settle``, to its
      model error ``(sigma_model + uncertainty_floor)^2`` (:func:`channel_model_error`;
      default ``uncertainty_model_rel mu_hat``) plus the square of the rate term
      ``uncertainty_settle |d mu_hat/dt|`` (an estimate that is still moving has not
      converged; the rate is low-passed with the same constant).

    Units: mu [-], dt [s].  The first sample, and a ``reset`` (after a time gap: the road
    may have changed while nothing was logged), start from the range's variance.
    """
    if sigma_model is None:
        sigma_model = cfg.uncertainty_model_rel * mu_hat
    tau = cfg.uncertainty_settle
    a = 1.0 - ca.exp(-dt / tau)
    step_rate = ca.fabs(mu_hat - mu_prev) / dt
    rate_next = ca.if_else(first, 0.0, rate + a * (step_rate - rate))
    model = (sigma_model + cfg.uncertainty_floor) ** 2 + (tau * rate_next) ** 2
    v_max = uncertainty_max(cfg)
    grown = ca.fmin(var + cfg.uncertainty_walk ** 2 * dt, v_max)
    settled = ca.fmin(model + (grown - model) * (1.0 - a), v_max)
    var_next = ca.if_else(first, v_max, ca.if_else(active, settled, grown))
    return var_next, rate_next


def _interp_increasing(x, xs, ys):
    """Piecewise-linear interpolation on symbolic, increasing nodes ``xs``, held outside."""
    out = ys[0] + 0.0 * x
    for i in range(len(xs) - 1):
        span = ca.fmax(xs[i + 1] - xs[i], 1e-9)
        seg = clip(x, xs[i], xs[i + 1]) - xs[i]
        out = out + (ys[i + 1] - ys[i]) * seg / span
    return out


def build_step(veh: VehicleParameters, gains: ObserverGains, settings: EstimatorSettings,
               n_sub: int) -> StepFunction:
    """Build the integrated estimator step (see the module notes).

    Parameters
    ----------
    veh : vehicle (values are baked into the Function as constants)
    gains : observer gains (Eq. 16)
    settings : thresholds and filters
    n_sub : RK4 sub-steps per sample (>= 1)
    """
    cfg = settings
    mem_names = memory_names(cfg)
    idx = {n: i for i, n in enumerate(mem_names)}
    mem = ca.SX.sym("mem", len(mem_names))
    meas = ca.SX.sym("meas", len(MEAS_NAMES))
    flags = ca.SX.sym("flags", len(FLAG_NAMES))
    dt = ca.SX.sym("dt")
    m_, f_ = clipped_inputs(meas, flags)
    M = {n: mem[i] for n, i in idx.items()}  # noqa: N806
    mp = ModelParameters.from_vehicle(veh)
    smap_K = [p.K for p in veh.longitudinal.stiffness_map]  # noqa: N806
    K_ref = max(smap_K)  # noqa: N806 - normalises the RLS parameter to order one

    vx, ax, ay, r, delta = m_["vx"], m_["ax"], m_["ay"], m_["r"], m_["delta"]
    dt_c = clip(dt, 1e-5, 1.0)
    first = ca.logic_or(M["initialized"] < 0.5, f_["reset"])
    valid = ca.logic_and(vx > cfg.min_speed, ca.logic_not(f_["hold"]))

    # ---- slip ratios and loads --------------------------------------------------
    wheels, kappa_driven = wheel_inputs(veh, cfg, m_, f_["has_wheel_speeds"])
    kappas = wheels.kappa

    # ---- gains (Eq. 16) and observer model at the estimate ----------------------
    x_s, th_s = ca.SX.sym("x"), ca.SX.sym("th")
    d_s, r_s, dd_s = ca.SX.sym("d"), ca.SX.sym("r"), ca.SX.sym("dd")
    f_sym, h_sym = lateral_model(x_s, th_s, vx, r_s, d_s, dd_s, wheels, veh)
    hz = ca.jacobian(h_sym, ca.vertcat(x_s, th_s))
    fx = ca.jacobian(f_sym, x_s)
    L = observer_gain_matrix(gains.l1_form, gains.k1, gains.k2, gains.k3, gains.k4,  # noqa: N806
                             hz, fx)
    # The gains are evaluated once per sample at the estimate of the previous sample
    # (held over the RK4 stages): the Jacobians dominate the cost of the step.
    model = ca.Function("model", [x_s, th_s, d_s, r_s, dd_s, meas, flags], [f_sym, h_sym])
    # with the model's lateral force and aligning moment and their mu derivatives (the
    # channel's sensitivity, for mu_std)
    gain = ca.Function("gain", [x_s, th_s, d_s, r_s, dd_s, meas, flags],
                       [L, h_sym, hz[:, 1]])

    # ---- mode decision (from the previous estimate and the present excitation) --
    mu_prev = clip(M["mu"], cfg.mu_min, cfg.mu_max)
    alpha_prev = M["alpha_f"]
    theta_f = brush_theta(mu_prev, veh.Fz_front, veh.tire.cp, veh.tire.l)
    theta_r = brush_theta(mu_prev, veh.Fz_rear, veh.tire.cp, veh.tire.l)
    alpha_r_prev = alpha_prev - veh.wheelbase * r / safe_speed(vx) + delta
    abar_f = ca.fabs(ca.tan(alpha_prev)) * theta_f  # = |rho_f| = |alpha_f|/alpha_f,sl (small)
    abar_r = ca.fabs(ca.tan(alpha_r_prev)) * theta_r
    kap = M["kappa_lp"]
    has_w = f_["has_wheel_speeds"]
    exc_large = ca.logic_and(ca.logic_and(f_["enable_long_large_slip"], has_w),
                             kap >= cfg.kappa_large)
    exc_small = ca.logic_and(ca.logic_and(f_["enable_long_small_slip"], has_w),
                             ca.logic_and(ca.logic_and(kap >= cfg.kappa_small_min,
                                                       kap <= cfg.kappa_small_max),
                                          ca.fabs(ay) <= cfg.longitudinal_ay_max))
    long_small = ca.fabs(kap) < cfg.kappa_small_max
    exc_peak = ca.logic_and(ca.logic_and(f_["enable_aligning_peak"], long_small),
                            abar_f >= cfg.peak_rho)
    # The lower gate uses the slip normalised at a fixed friction (lateral_gate_mu), not
    # at mu_hat: a gate at mu_hat closes itself when mu_hat is far off (a too-high
    # mu_hat makes the slip look small on ice, and the observer never starts).
    theta_gate = brush_theta(cfg.lateral_gate_mu, veh.Fz_front, veh.tire.cp, veh.tire.l)
    excitation = ca.fabs(ca.tan(alpha_prev)) * theta_gate
    exc_lat = ca.logic_and(
        ca.logic_and(f_["enable_lateral"], excitation >= cfg.lateral_alpha_bar_min),
        ca.logic_and(ca.fmax(abar_f, abar_r) <= cfg.lateral_alpha_bar_max,
                     ca.fabs(ay) >= cfg.lateral_ay_min))
    candidate = ca.if_else(exc_large, LONG_LARGE_SLIP,
                           ca.if_else(exc_peak, ALIGNING_PEAK,
                                      ca.if_else(exc_lat, LATERAL,
                                                 ca.if_else(exc_small, LONG_SMALL_SLIP,
                                                            OPEN_LOOP))))
    prev_mode = M["mode"]
    may_switch = ca.logic_or(M["dwell"] >= cfg.min_dwell, first)
    mode = ca.if_else(valid, ca.if_else(may_switch, candidate, prev_mode), OPEN_LOOP)
    switched = ca.fabs(mode - prev_mode) > 0.5
    dwell = ca.if_else(switched, 0.0, M["dwell"] + dt_c)
    is_mode = {k: ca.fabs(mode - k) < 0.5 for k in range(5)}

    # ---- continuous part: observer + filters, RK4 ------------------------------
    bank = filter_bank(cfg)
    w_tau = 2.0 * math.pi * cfg.moment_filter
    w_kap = 2.0 * math.pi * cfg.slip_filter
    gate_lat = ca.if_else(ca.logic_and(is_mode[LATERAL], valid), 1.0, 0.0)
    gate_run = ca.if_else(valid, 1.0, 0.0)
    gate_slip = 1.0 if cfg.slip_correction_outside_lateral else 0.0
    has_dd = f_["has_delta_dot"]

    n_filt = len(FILTER_NAMES)

    def rhs(z):
        a_f, mu_z = z[0], z[1]
        xf = z[2:2 + n_filt]
        tau_lp, kappa_lp = z[2 + n_filt], z[3 + n_filt]
        # r and ay pass the same filter as delta, so that the model (driven by the
        # filtered delta, delta_dot, r) and both measurements share one delay.
        sig = bank.signals(xf, m_, has_dd)
        tau_sensor = filtered_aligning_moment(veh.steering, sig)
        mu_c = clip(mu_z, cfg.mu_min, cfg.mu_max)
        f_val, h_val = model(a_f, mu_c, sig["delta"], sig["r"], sig["delta_dot"], meas, flags)
        innov = ca.vertcat(veh.mass * sig["ay"], tau_sensor) - h_val
        corr = ca.mtimes(L_gain, innov) * gate_lat
        # outside the lateral mode mu is held; the slip angle is either open loop
        # (Eq. 37) or kept consistent with the measured lateral force (l1 e1 only)
        corr_a = ca.if_else(gate_lat > 0.5, corr[0], gate_slip * L_gain[0, 0] * innov[0])
        a_dot = (f_val + corr_a) * gate_run
        mu_dot = corr[1]
        tau_lp_dot = w_tau * (tau_sensor - tau_lp) * gate_run
        kap_dot = w_kap * (kappa_driven - kappa_lp) * gate_run
        return ca.vertcat(a_dot, mu_dot, bank.rhs(xf, m_), tau_lp_dot, kap_dot)

    z0_regular = ca.vertcat(*[M[n] for n in _CONT])
    bank0 = bank.initial(m_)
    z0_first = ca.vertcat(0.0, cfg.mu_init, bank0, 0.0, kappa_driven)
    z0_reset = ca.vertcat(0.0, mu_prev, bank0, 0.0, kappa_driven)
    z = ca.if_else(M["initialized"] < 0.5, z0_first,
                   ca.if_else(f_["reset"], z0_reset, z0_regular))
    dd_start = ca.if_else(has_dd, z[4], z[3])
    mu_start = clip(z[1], cfg.mu_min, cfg.mu_max)
    L_gain, h_model, dh_dmu = gain(z[0], mu_start, z[2], z[8], dd_start,  # noqa: N806
                                   meas, flags)
    z = rk4(rhs, z, dt_c, n_sub)
    zc = dict(zip(_CONT, ca.vertsplit(z), strict=True))
    alpha_new = clip(zc["alpha_f"], -1.0, 1.0)
    mu_obs = clip(zc["mu"], cfg.mu_min, cfg.mu_max)

    # ---- aligning-moment window maximum (Eq. 26) ---------------------------------
    n_blocks = cfg.peak_blocks
    block_len = cfg.peak_window / n_blocks
    tau_tire = ca.fabs(zc["tau_lp"]) / 2.0
    record = ca.logic_and(valid, long_small)
    peak_cur = ca.if_else(first, 0.0, ca.fmax(M["peak_current"], ca.if_else(record, tau_tire, 0.0)))
    timer = ca.if_else(first, 0.0, M["peak_timer"] + dt_c)
    roll = timer >= block_len
    blocks_old = [M[f"peak_block_{i}"] for i in range(n_blocks)]
    blocks = []
    for i in range(n_blocks):
        nxt = blocks_old[i + 1] if i + 1 < n_blocks else peak_cur
        blocks.append(ca.if_else(first, 0.0, ca.if_else(roll, nxt, blocks_old[i])))
    peak_cur_next = ca.if_else(roll, 0.0, peak_cur)
    timer_next = ca.if_else(roll, 0.0, timer)
    tau_max = peak_cur
    for b in blocks:
        tau_max = ca.fmax(tau_max, b)
    mu_peak = clip(mu_from_peak_aligning_moment(tau_max, veh.Fz_front, veh.tire.l),
                   0.0, cfg.mu_max)
    mu_lower = ca.if_else(f_["enable_aligning_peak"], cfg.peak_margin * mu_peak, 0.0)

    # ---- small-slip RLS on Eq. 30 (theta = K / K_ref) ---------------------------
    y30, phi30 = small_slip_regression(ax, m_["grade"], vx, kappas[2], kappas[3], mp) \
        if veh.drive == "rear" else small_slip_regression(ax, m_["grade"], vx, kappas[0],
                                                          kappas[1], mp)
    phi = phi30 * K_ref
    stale = M["rls_age"] > cfg.peak_window
    enter_small = ca.logic_and(is_mode[LONG_SMALL_SLIP], switched)
    restart = ca.logic_or(first, ca.logic_and(enter_small, stale))
    mus_n, secants0 = _stiffness_secants(veh, ca.fmax(M["rls_kbar"], 1e-3))
    K_sec_from_mu = _interp_increasing(mu_prev, mus_n, secants0)  # noqa: N806
    theta0 = ca.if_else(restart, K_sec_from_mu / K_ref, M["rls_theta"])
    P0 = ca.if_else(restart, cfg.rls_p0, M["rls_P"])  # noqa: N806
    S0 = ca.if_else(restart, 0.0, M["rls_S"])  # noqa: N806
    kbar0 = ca.if_else(restart, ca.fmax(kappa_driven, cfg.kappa_small_min), M["rls_kbar"])
    time0 = ca.if_else(restart, 0.0, M["rls_time"])
    lam = cfg.rls_forgetting
    upd = ca.logic_and(exc_small, valid)
    gain = P0 * phi / (lam + phi * P0 * phi)
    theta1 = ca.if_else(upd, theta0 + gain * (y30 - phi * theta0), theta0)
    P1 = ca.if_else(upd, clip((P0 - gain * phi * P0) / lam, 1e-8, cfg.rls_p0), P0)  # noqa: N806
    S1 = ca.if_else(upd, lam * S0 + phi**2, S0)  # noqa: N806
    kbar1 = ca.if_else(upd, kbar0 + phi**2 * (kappa_driven - kbar0) / ca.fmax(S1, 1e-12),
                       kbar0)
    time1 = ca.if_else(upd, time0 + dt_c, time0)
    age1 = ca.if_else(upd, 0.0, M["rls_age"] + dt_c)
    mus_n, secants = _stiffness_secants(veh, clip(kbar1, 1e-3, cfg.kappa_small_max))
    mu_rls = clip(_interp_increasing(theta1 * K_ref, secants, mus_n), cfg.mu_min, cfg.mu_max)

    # ---- large-slip RLS on Eq. 33 (phi = 1) --------------------------------------
    y33 = large_slip_regression(ax, m_["grade"], vx, mp)
    enter_large = ca.logic_and(is_mode[LONG_LARGE_SLIP], switched)
    ls_restart = ca.logic_or(first, ca.logic_and(enter_large, M["ls_age"] > cfg.peak_window))
    ls_mu0 = ca.if_else(ls_restart, mu_prev, M["ls_mu"])
    ls_P0 = ca.if_else(ls_restart, 1.0, M["ls_P"])  # noqa: N806
    lam2 = cfg.large_slip_forgetting
    upd2 = ca.logic_and(exc_large, valid)
    g2 = ls_P0 / (lam2 + ls_P0)
    ls_mu1 = ca.if_else(upd2, ls_mu0 + g2 * (y33 - ls_mu0), ls_mu0)
    ls_P1 = ca.if_else(upd2, clip((ls_P0 - g2 * ls_P0) / lam2, 1e-6, 1.0), ls_P0)  # noqa: N806
    ls_age1 = ca.if_else(upd2, 0.0, M["ls_age"] + dt_c)

    # ---- the selected estimate, hand-off, lower bound, clamp ---------------------
    rls_ready = time1 >= cfg.rls_min_samples
    mu_sel = ca.if_else(is_mode[LATERAL], mu_obs,
                        ca.if_else(is_mode[ALIGNING_PEAK], mu_peak,
                                   ca.if_else(is_mode[LONG_SMALL_SLIP],
                                              ca.if_else(rls_ready, mu_rls, mu_prev),
                                              ca.if_else(is_mode[LONG_LARGE_SLIP],
                                                         clip(ls_mu1, cfg.mu_min, cfg.mu_max),
                                                         mu_prev))))
    mu_sel = ca.if_else(valid, mu_sel, mu_prev)
    bound_applies = ca.logic_and(valid, long_small)
    mu_sel = ca.if_else(bound_applies, ca.fmax(mu_sel, mu_lower), mu_sel)
    mu_hat = clip(mu_sel, cfg.mu_min, cfg.mu_max)
    alpha_out = ca.if_else(valid, alpha_new, alpha_prev)

    # ---- uncertainty of mu_hat (docs/estimator.md, "Uncertainty") ---------------
    # sensitivities d ln(measured) / d ln(mu): lateral force and aligning moment together
    # (Eq. 36 at the estimate; the moment with its own, larger, relative model error), the
    # map's secant (Eq. 30), mu itself (moment bound, Eq. 33)
    s_fy = mu_start * dh_dmu[0] / ca.fmax(ca.fabs(h_model[0]), 1.0)
    s_tau = mu_start * dh_dmu[1] / ca.fmax(ca.fabs(h_model[1]), 0.1)
    # information adds: the moment's sensitivity in units of the force's relative error
    ratio = cfg.uncertainty_model_rel / ca.fmax(cfg.uncertainty_moment_rel, 1e-6)
    sens_lat = ca.sqrt(s_fy**2 + (ratio * s_tau)**2)
    dksec_dmu = ca.jacobian(K_sec_from_mu, mem)[idx["mu"]]
    sens_lon = mu_prev * dksec_dmu / ca.fmax(ca.fabs(K_sec_from_mu), 1.0)
    sens = ca.if_else(is_mode[LATERAL], sens_lat,
                      ca.if_else(is_mode[LONG_SMALL_SLIP], sens_lon, 1.0))
    mu_var, mu_rate = mu_uncertainty(
        M["mu_var"], M["mu_rate"], mu_hat, mu_prev, dt_c, first, cfg,
        sigma_model=channel_model_error(cfg, mu_hat, sens),
        active=ca.logic_and(valid, ca.logic_or(
            ca.logic_or(is_mode[LATERAL], is_mode[ALIGNING_PEAK]),
            ca.logic_or(ca.logic_and(is_mode[LONG_SMALL_SLIP], rls_ready),
                        is_mode[LONG_LARGE_SLIP]))))

    new = dict(zc)
    new.update(alpha_f=alpha_out, mu=mu_hat, initialized=1.0, mode=mode, dwell=dwell,
               peak_current=peak_cur_next, peak_timer=timer_next,
               rls_theta=theta1, rls_P=P1, rls_kbar=kbar1, rls_S=S1, rls_time=time1,
               rls_age=age1, ls_mu=ls_mu1, ls_P=ls_P1, ls_age=ls_age1, mu_lower=mu_lower,
               mu_var=mu_var, mu_rate=mu_rate)
    new.update({f"peak_block_{i}": b for i, b in enumerate(blocks)})
    mem_next = ca.vertcat(*[new[n] for n in mem_names])
    # beta from the slip-angle estimate and the filtered delta, r it was estimated with
    beta_hat = body_sideslip(alpha_out, zc["r1"], vx, zc["d1"], veh.a)
    out = ca.vertcat(mu_hat, alpha_out, mode, mu_lower, ca.sqrt(mu_var), beta_hat)
    core = ca.Function("step", [mem, meas, flags, dt], [mem_next, out],
                       ["mem", "meas", "flags", "dt"], ["mem_next", "out"], {"cse": True})
    fn = with_glitch_gate(core, idx["initialized"], cfg)
    init = np.zeros(len(mem_names) + len(gate_memory_names()))
    init[idx["mu"]] = cfg.mu_init
    init[idx["mode"]] = OPEN_LOOP
    init[idx["rls_P"]] = cfg.rls_p0
    init[idx["ls_P"]] = 1.0
    init[idx["rls_kbar"]] = cfg.kappa_small_min
    init[idx["mu_var"]] = uncertainty_max(cfg)
    return StepFunction(fn, mem_names + gate_memory_names(), init, n_sub)




__all__ = ["FLAG_NAMES", "MEAS_BOUNDS", "MEAS_NAMES", "OUT_NAMES", "StepFunction", "build_step",
           "memory_names"]
