"""An extended Kalman filter on the augmented slip-angle/friction model (the baseline).

``ekf_step(mem, meas, flags, dt) -> (mem_next, out)`` is ONE CasADi Function with the
input and output layout of the integrated step (:data:`MEAS_NAMES`, :data:`FLAG_NAMES`,
:data:`OUT_NAMES` of :mod:`frictionlab.runtime.estimator`), so that it is a drop-in
peer of the paper's observer.  It is *not* in the paper: the paper compares its
integrated estimator only with single-excitation estimators.

Model
-----
State ``z = (alpha_f, mu)``; ``alpha_f`` follows Eq. 36 (the combined-slip lateral
model of :func:`frictionlab.runtime.lateral_model.lateral_model`, per-wheel loads and
measured slip ratios), ``mu`` is a random walk::

    alpha_f' = f(alpha_f, mu, u) + w_alpha,   mu' = w_mu,
    E[w w^T] = diag(q_alpha, q_mu) delta(t)                  (white, per second)
    y_k = (m ay, tau_a,tot)_k = h(alpha_f, mu, u)_k + v_k,   E[v v^T] = R_k

``u = (vx, r, delta, delta_dot)`` and the two measurements pass the same
state-variable filters as in the integrated step (:mod:`frictionlab.runtime.preprocess`,
so model and measurements share one delay); ``tau_a,tot`` is the Eq. 5 aligning-moment
sensor.  The force-only variant (``measurement="yaw_moment"``, method ``force``)
measures ``y = (m ay, Iz r_dot)`` against ``(Fyf + Fyr, M_z)``
(:func:`frictionlab.models.lateral_plant.force_measurement_model`), with ``r_dot`` the
filter's derivative of ``r``: no steering torques needed.

Discretisation and Jacobians
----------------------------
The prediction integrates ``f`` over ``dt`` with ``n_sub`` RK4 sub-steps (together with
the filters; ``mu`` is constant over the interval).  The transition matrix
``Phi = d z_k / d z_{k-1}`` is ``casadi.jacobian`` of that discretised map, ``H``
the Jacobian of ``h`` at the prediction: both come from the same CasADi expressions
as the prediction itself.  ``P_k|k-1 = Phi P Phi^T + diag(q_alpha, q_mu) dt``.

Update
------
Joseph form ``P = (I - K H) P (I - K H)^T + K R K^T`` with ``K = P H^T S^-1``; then
``mu`` is clamped to ``[mu_min, mu_max]``, ``P`` symmetrised, its diagonal floored at
``p_min`` and capped at ``(p_alpha_max, p_mu_max)``, and the correlation limited to
``|rho| <= 0.999`` so that ``P`` stays symmetric positive definite.  With
``excitation_ay > 0`` the aligning-moment variance is inflated at low lateral
acceleration, ``R_22 (1 + (excitation_ay / |ay|)^2)`` (see ``docs/ekf.md``).

Flags and guards
----------------
``enable_lateral`` allows the measurement update (the other ``enable_*`` flags are
ignored); ``has_wheel_speeds`` / ``has_delta_dot`` select the slip ratios and the
steer-rate source as in the integrated step.  Below ``min_speed`` or under ``hold``
the estimates are held (``P_mu`` still grows by ``q_mu dt``: the road may change while
no information arrives) and ``mode = open_loop``; otherwise ``mode = lateral`` when
the update ran.  ``reset`` (or an interval longer than the RK4 stability limit
``dt_max``, a gap in the log) restarts the filters from the present sample with ``alpha_f = 0``,
``P_alpha = p0_alpha`` and keeps ``mu`` and ``P_mu``.  ``mu_lower`` is always 0: the
EKF uses no aligning-moment bound (it would no longer be a plain EKF).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.models.brush import brush_theta
from frictionlab.models.casadi_ops import clip
from frictionlab.models.filters import FILTER_NAMES, FilterBank, filtered_aligning_moment
from frictionlab.models.integration import rk4
from frictionlab.models.lateral_plant import (
    WheelInputs,
    aligning_moment_model,
    force_measurement_model,
    force_only_model,
    front_peak_slip_angle,
    lateral_model,
    wheel_loads,
)
from frictionlab.models.parameters import GRAVITY, VehicleParameters
from frictionlab.models.vehicle import body_sideslip
from frictionlab.runtime.estimator import FLAG_NAMES, MEAS_NAMES
from frictionlab.runtime.gate import gate_memory_names, with_glitch_gate
from frictionlab.runtime.modes import LATERAL, OPEN_LOOP
from frictionlab.runtime.preprocess import clipped_inputs, filter_bank, wheel_inputs
from frictionlab.runtime.settings import (  # EKFSettings: its earlier home, re-exported
    EKFSettings,
    EstimatorSettings,
    default_ekf_settings,
)
from frictionlab.runtime.stability import operating_grid, substep_count

RK4_GAP_LIMIT = 2.5
"""``|lambda| dt_sub`` beyond which an interval counts as a gap (restart) instead of being
integrated: RK4's stability boundary is 2.78 on the real axis and about 2.6 in the
direction of the filter's complex poles (damping 0.7)."""

__all__ = ["MEASUREMENTS", "EKFSettings", "EKFStep", "build_ekf_step", "default_ekf_settings",
           "ekf_substeps", "memory_names"]




def memory_names(accel_floor: bool = False) -> tuple[str, ...]:
    """Names of the EKF memory vector, in order (``P`` row-major, 2 x 2); with
    ``accel_floor`` (:attr:`EKFSettings.accel_floor` > 0) the low-passed ``ax`` last."""
    return ("initialized", "alpha_f", "mu", "P_aa", "P_am", "P_ma", "P_mm", *FILTER_NAMES,
            "mode", *(("ax_lp",) if accel_floor else ()))


@dataclass(frozen=True)
class EKFStep:
    """The built EKF step and its layout.

    Attributes
    ----------
    function : ``ekf_step(mem, meas, flags, dt) -> (mem_next, out)``
    memory : names of the memory entries
    initial_memory : memory before the first sample
    n_sub : RK4 sub-steps per sample
    dt_max : longest interval integrated, ``n_sub RK4_GAP_LIMIT / lambda_max``; a longer
        one is a gap and restarts the filters [s]
    model : ``ekf_model(alpha_f, mu, filt, meas, flags, dt) -> (alpha_next, filt_next,
        Phi, h, H, y)``, the pieces the step is made of (for derivative tests)
    lambda_max : the fastest continuous pole the sub-steps are chosen for [1/s]
        (:func:`ekf_substeps`; recorded in a C build's manifest)
    """

    function: ca.Function
    memory: tuple[str, ...]
    initial_memory: np.ndarray
    n_sub: int
    dt_max: float
    model: ca.Function
    lambda_max: float = float("nan")


def ekf_substeps(veh: VehicleParameters, settings: EstimatorSettings,
                 speeds=(5.0, 10.0, 20.0, 40.0), n_alpha: int = 15,
                 n_mu: int = 8, lateral_tire: bool = False) -> tuple[int, float, float]:
    """RK4 sub-steps of the EKF prediction from its own Jacobian and the filter poles.

    The prediction integrates only the open-loop model (the correction is discrete), so
    the stiffest continuous poles are ``df/dalpha_f`` (Eq. 36) over a grid of slip
    angles, friction, speed (from ``min_speed``) and yaw rate, and the SVF natural
    frequency ``wn``.  ``lateral_tire``: the step integrates ``veh.lateral_tire`` (the
    force-only step, or the Eq. 5 step with a trail), whose poles then count too; a
    step on the Brush keeps the Brush's count whatever the vehicle file holds.

    Returns
    -------
    n_sub : int
        ``max(1, ceil(lambda_max dt / rk4_margin))`` at the nominal rate, at most
        :data:`~frictionlab.runtime.stability.MAX_SUBSTEPS` (else a ``UserInputError``
        naming the setting that gives the fastest pole).
    lambda_max : float
        Largest pole magnitude [1/s].
    dt_max : float
        ``n_sub rk4_margin / lambda_max`` [s], the longest stable interval.
    """
    x, th, vx, r = (ca.SX.sym(n) for n in ("x", "th", "vx", "r"))
    loads = wheel_loads(veh, 0.0, 0.0, False)
    f, _ = lateral_model(x, th, vx, r, 0.0, 0.0, WheelInputs((0.0,) * 4, loads), veh)
    fn = ca.Function("dfdx", [x, th, vx, r], [ca.jacobian(f, x)])
    P = operating_grid(veh, settings, (settings.min_speed, *speeds), n_alpha, n_mu)  # noqa: N806
    lam_model = float(np.max(np.abs(np.asarray(fn.map(P.shape[1])(*[P[i:i + 1]
                                                                     for i in range(4)])))))
    lam_brush = lam_model
    if lateral_tire and veh.lateral_tire is not None:
        # the step integrates the lateral tire's Eq. 36 (other axle stiffnesses): one
        # sub-step count safe for both models
        f_lt, _ = force_only_model(x, th, vx, r, 0.0, 0.0, WheelInputs((0.0,) * 4, loads), veh)
        fn_lt = ca.Function("dfdx_lt", [x, th, vx, r], [ca.jacobian(f_lt, x)])
        lam_model = max(lam_model, float(np.max(np.abs(np.asarray(
            fn_lt.map(P.shape[1])(*[P[i:i + 1] for i in range(4)]))))))
    wn = 2.0 * math.pi * settings.filter_bandwidth
    lam = max(lam_model, wn)
    if wn >= lam_model:
        source = f"filter_bandwidth = {settings.filter_bandwidth:g} Hz"
        remedy = "lower filter_bandwidth"
    else:
        which = ("lateral_tire.C_alpha_front, lateral_tire.C_alpha_rear"
                 if lam_model > lam_brush else "tire.cp, tire.l")
        source = (f"the EKF model's df/dalpha_f (Eq. 36: {which}, mass and "
                  f"min_speed = {settings.min_speed:g} m/s)")
        remedy = "raise min_speed"
    n_sub = substep_count(lam_model if not math.isfinite(lam_model) else lam, source, remedy,
                          settings)
    return n_sub, lam, n_sub * settings.rk4_margin / lam


def _sym2(p_aa, p_am, p_mm):
    return ca.vertcat(ca.horzcat(p_aa, p_am), ca.horzcat(p_am, p_mm))


MEASUREMENTS = ("aligning_moment", "yaw_moment")
"""The EKF's second measurement: the Eq. 5 aligning moment (needs the steering torques)
or, force-only, the yaw moment ``Iz r_dot`` (method ``force``)."""


def build_ekf_step(veh: VehicleParameters, settings: EstimatorSettings, ekf: EKFSettings,
                   n_sub: int | None = None,
                   measurement: str = "aligning_moment") -> EKFStep:
    """Build the EKF step (see the module notes).

    Parameters
    ----------
    veh : vehicle (values baked into the Function as constants)
    settings : the integrated estimator's settings (filters, ``min_speed``, ``mu_*``,
        ``rate``, ``rk4_margin``, ``load_transfer``, ``speed_reference``)
    ekf : noise covariances and covariance guards
    n_sub : RK4 sub-steps per sample (default: :func:`ekf_substeps`)
    measurement : :data:`MEASUREMENTS`: ``y = (m ay, tau_a,tot)`` with ``f, h`` from
        :func:`~frictionlab.models.lateral_plant.aligning_moment_model` (the Brush of
        ``lateral_model``, or the similarity tire with its trail when ``veh.lateral_tire``
        has one), or ``y = (m ay, Iz r_dot)`` with ``h`` from
        :func:`~frictionlab.models.lateral_plant.force_only_model` (``r_dot`` is the
        state-variable filter's derivative of ``r``)
    """
    if measurement not in MEASUREMENTS:
        raise UserInputError(f"unknown EKF measurement {measurement!r}; expected one of "
                             f"{list(MEASUREMENTS)}")
    cfg = settings
    # the vehicle's lateral tire (if any) serves the force-only step, and the Eq. 5 step
    # only when it has a trail: without one it has no aligning moment to compare with
    lt = veh.lateral_tire
    lat_tire = lt is not None and (measurement == "yaw_moment" or lt.has_trail)
    n_auto, lam, _ = ekf_substeps(veh, cfg, lateral_tire=lat_tire)
    n_sub = n_auto if n_sub is None else int(n_sub)
    if n_sub < 1:
        raise UserInputError(f"n_sub must be >= 1, got {n_sub}")
    dt_max = n_sub * RK4_GAP_LIMIT / lam
    names = memory_names(ekf.accel_floor > 0.0)
    idx = {n: i for i, n in enumerate(names)}
    nf = len(FILTER_NAMES)
    bank = filter_bank(cfg)

    # ---- the model pieces, as one Function of symbolic (alpha, mu, filters) --------
    a_s, mu_s, dt_s = ca.SX.sym("alpha_f"), ca.SX.sym("mu"), ca.SX.sym("dt")
    xf_s = ca.SX.sym("filt", nf)
    meas_s = ca.SX.sym("meas", len(MEAS_NAMES))
    flags_s = ca.SX.sym("flags", len(FLAG_NAMES))
    m_, f_ = clipped_inputs(meas_s, flags_s)
    wheels, _ = wheel_inputs(veh, cfg, m_, f_["has_wheel_speeds"])
    has_dd = f_["has_delta_dot"]
    if measurement == "aligning_moment":
        plant = aligning_moment_model  # lateral_model's expressions without a trail
    else:
        plant = force_only_model if lat_tire else lateral_model

    def rhs(s):
        xf = s[1:]
        sig = bank.signals(xf, m_, has_dd)
        f_val, _ = plant(s[0], mu_s, m_["vx"], sig["r"], sig["delta"], sig["delta_dot"],
                         wheels, veh)
        return ca.vertcat(f_val, bank.rhs(xf, m_))

    s = rk4(rhs, ca.vertcat(a_s, xf_s), dt_s, n_sub)
    z_s = ca.vertcat(a_s, mu_s)
    phi = ca.jacobian(ca.vertcat(s[0], mu_s), z_s)                 # discretised Eq. 36
    sig_s = bank.signals(xf_s, m_, has_dd)
    if measurement == "aligning_moment":
        _, h_s = aligning_moment_model(a_s, mu_s, m_["vx"], sig_s["r"], sig_s["delta"],
                                       sig_s["delta_dot"], wheels, veh)
        y2 = filtered_aligning_moment(veh.steering, sig_s)
    elif lat_tire:
        _, h_s = force_only_model(a_s, mu_s, m_["vx"], sig_s["r"], sig_s["delta"],
                                  sig_s["delta_dot"], wheels, veh)
        y2 = veh.yaw_inertia * sig_s["r_dot"]
    else:
        h_s = force_measurement_model(a_s, mu_s, m_["vx"], sig_s["r"], sig_s["delta"],
                                      wheels, veh)
        y2 = veh.yaw_inertia * sig_s["r_dot"]
    H_s = ca.jacobian(h_s, z_s)  # noqa: N806
    y_s = ca.vertcat(veh.mass * sig_s["ay"], y2)
    model = ca.Function("ekf_model", [a_s, mu_s, xf_s, meas_s, flags_s, dt_s],
                        [s[0], s[1:], phi, h_s, H_s, y_s],
                        ["alpha_f", "mu", "filt", "meas", "flags", "dt"],
                        ["alpha_next", "filt_next", "Phi", "h", "H", "y"])

    # ---- the step ---------------------------------------------------------------
    mem = ca.SX.sym("mem", len(names))
    meas = ca.SX.sym("meas", len(MEAS_NAMES))
    flags = ca.SX.sym("flags", len(FLAG_NAMES))
    dt = ca.SX.sym("dt")
    M = {n: mem[i] for n, i in idx.items()}  # noqa: N806
    m_, f_ = clipped_inputs(meas, flags)
    dt_c = clip(dt, 1e-5, 1.0)
    fresh = M["initialized"] < 0.5
    first = ca.logic_or(ca.logic_or(fresh, f_["reset"]), dt_c > dt_max)
    valid = ca.logic_and(m_["vx"] > cfg.min_speed, ca.logic_not(f_["hold"]))
    update_on = ca.logic_and(valid, f_["enable_lateral"])

    xf0 = ca.if_else(first, FilterBank.initial(m_), ca.vertcat(*[M[n] for n in FILTER_NAMES]))
    alpha0 = ca.if_else(first, 0.0, M["alpha_f"])
    mu0 = ca.if_else(fresh, cfg.mu_init, clip(M["mu"], cfg.mu_min, cfg.mu_max))
    pa0 = ca.if_else(first, ekf.p0_alpha, M["P_aa"])
    pam0 = ca.if_else(first, 0.0, 0.5 * (M["P_am"] + M["P_ma"]))
    pm0 = ca.if_else(fresh, ekf.p0_mu, M["P_mm"])
    P0 = _sym2(pa0, pam0, pm0)  # noqa: N806

    a_pred_v, xf1, phi_v, _, _, _ = model(alpha0, mu0, xf0, meas, flags, dt_c)
    a_pred = ca.if_else(valid, a_pred_v, alpha0)
    Phi = ca.if_else(valid, phi_v, ca.DM.eye(2))  # noqa: N806
    Q = ca.diag(ca.vertcat(ca.if_else(valid, ekf.q_alpha, 0.0), ekf.q_mu)) * dt_c  # noqa: N806
    P1 = ca.mtimes([Phi, P0, Phi.T]) + Q  # noqa: N806

    # measurement update at the end of the interval (filters at sample k)
    _, _, _, h_k, H, y_k = model(a_pred, mu0, xf1, meas, flags, dt_c)  # noqa: N806
    if measurement == "aligning_moment":
        infl = 1.0
        if ekf.excitation_ay > 0.0:
            infl = 1.0 + (ekf.excitation_ay / ca.fmax(ca.fabs(m_["ay"]), 1e-3)) ** 2
        r2 = ekf.r_aligning_moment**2 * infl
    else:
        r2 = ekf.r_yaw_moment**2
    R = ca.diag(ca.vertcat(ekf.r_lateral_force**2, r2))  # noqa: N806
    S = ca.mtimes([H, P1, H.T]) + R  # noqa: N806
    det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
    S_inv = ca.vertcat(ca.horzcat(S[1, 1], -S[0, 1]),  # noqa: N806
                       ca.horzcat(-S[1, 0], S[0, 0])) / ca.fmax(det, 1e-30)
    K = ca.mtimes([P1, H.T, S_inv])  # noqa: N806
    if ekf.mu_gate > 0.0:
        # at small slip the measurements' mu sensitivity is smaller than the tire-model
        # error (cornering stiffness, curve shape): updating mu there makes the filter
        # confident of a biased mu. Below the gate only alpha_f is updated; the Joseph form
        # keeps P consistent for this suboptimal gain.
        if lat_tire:  # the normalised slip of the lateral tire: 1 at its force peak
            excited = ca.fabs(ca.tan(a_pred)) >= ekf.mu_gate * ca.tan(
                front_peak_slip_angle(mu0, veh))
        else:
            theta = brush_theta(mu0, veh.Fz_front, veh.tire.cp, veh.tire.l)
            excited = ca.fabs(ca.tan(a_pred)) * theta >= ekf.mu_gate
        K = ca.vertcat(K[0, :], ca.if_else(excited, K[1, :], ca.DM.zeros(1, 2)))  # noqa: N806
    innov = y_k - h_k
    z_upd = ca.vertcat(a_pred, mu0) + ca.mtimes(K, innov)
    IKH = ca.DM.eye(2) - ca.mtimes(K, H)  # noqa: N806
    P_upd = ca.mtimes([IKH, P1, IKH.T]) + ca.mtimes([K, R, K.T])  # noqa: N806 - Joseph
    alpha1 = ca.if_else(update_on, z_upd[0], a_pred)
    mu1 = ca.if_else(update_on, z_upd[1], mu0)
    P2 = ca.if_else(update_on, P_upd, P1)  # noqa: N806

    alpha_lim = 1.0
    if ekf.slide_cap > 0.0:
        # beyond full sliding the Brush force is flat: the measurements say nothing about
        # alpha_f there, and Eq. 36 with the capped force lets it run away (observed on the
        # real track log when mu_hat is low early in a corner); capping it makes the force
        # deficit show as a mu innovation instead
        if lat_tire:  # past the lateral tire's peak the force falls: the same argument
            alpha_lim = ca.fmin(1.0, ekf.slide_cap * front_peak_slip_angle(
                clip(mu1, cfg.mu_min, cfg.mu_max), veh))
        else:
            theta1 = brush_theta(clip(mu1, cfg.mu_min, cfg.mu_max), veh.Fz_front,
                                 veh.tire.cp, veh.tire.l)
            alpha_lim = ca.fmin(1.0, ekf.slide_cap * ca.atan(1.0 / theta1))
    alpha_out = clip(alpha1, -alpha_lim, alpha_lim)
    mu_hat = clip(mu1, cfg.mu_min, cfg.mu_max)
    extra = {}
    if ekf.accel_floor > 0.0:
        # the tires cannot carry more than mu times the load: sqrt(ax^2 + ay^2) <= mu g
        # (flat road, no downforce), so braking into a corner at 0.6 g rules out mu = 0.1
        # whatever the tire model says (the force-only filter read its model error as such
        # a mu on the track log); both accelerations low-passed at the filter bandwidth
        # (ay by the bank, ax first order), so that noise and single spikes do not lift it
        a_lp = 1.0 - ca.exp(-2.0 * math.pi * cfg.filter_bandwidth * dt_c)
        ax_lp = ca.if_else(first, m_["ax"], M["ax_lp"] + a_lp * (m_["ax"] - M["ax_lp"]))
        ay_f = bank.signals(xf1, m_, f_["has_delta_dot"])["ay"]
        floor = ca.fmin(ekf.accel_floor * ca.sqrt(ax_lp**2 + ay_f**2) / GRAVITY, cfg.mu_max)
        mu_hat = ca.if_else(valid, ca.fmax(mu_hat, floor), mu_hat)
        extra["ax_lp"] = ax_lp
    p_aa = clip(P2[0, 0], ekf.p_min, ekf.p_alpha_max)
    p_mm = clip(P2[1, 1], ekf.p_min, ekf.p_mu_max)
    lim = 0.999 * ca.sqrt(p_aa * p_mm)
    p_am = clip(0.5 * (P2[0, 1] + P2[1, 0]), -lim, lim)
    mode = ca.if_else(update_on, float(LATERAL), float(OPEN_LOOP))

    new = {"initialized": 1.0, "alpha_f": alpha_out, "mu": mu_hat, "P_aa": p_aa,
           "P_am": p_am, "P_ma": p_am, "P_mm": p_mm, "mode": mode, **extra}
    new.update(dict(zip(FILTER_NAMES, ca.vertsplit(xf1), strict=True)))
    mem_next = ca.vertcat(*[new[n] for n in names])
    # mu_std: the filter's own standard deviation of mu (the clipped P_mu); beta_hat from
    # the estimate and the filtered signals it was estimated with (one delay)
    sig1 = bank.signals(xf1, m_, f_["has_delta_dot"])
    beta_hat = body_sideslip(alpha_out, sig1["r"], m_["vx"], sig1["delta"], veh.a)
    out = ca.vertcat(mu_hat, alpha_out, mode, 0.0, ca.sqrt(p_mm), beta_hat)
    core = ca.Function("ekf_step", [mem, meas, flags, dt], [mem_next, out],
                       ["mem", "meas", "flags", "dt"], ["mem_next", "out"], {"cse": True})
    fn = with_glitch_gate(core, idx["initialized"], cfg)
    init = np.zeros(len(names) + len(gate_memory_names()))
    init[idx["mu"]] = cfg.mu_init
    init[idx["P_aa"]] = ekf.p0_alpha
    init[idx["P_mm"]] = ekf.p0_mu
    init[idx["mode"]] = OPEN_LOOP
    return EKFStep(fn, names + gate_memory_names(), init, n_sub, dt_max, model, lam)
