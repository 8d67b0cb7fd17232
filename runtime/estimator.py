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

The step is built as a switch so that a sample pays only for what its mode uses: the
glitch gate and the mode decision (``decide``) choose one of the SX branches of
:data:`BRANCHES`, each the whole algorithm with the values its samples are known to
have put in as constants (the mode, ``first = 0``, ``valid``).  CasADi then drops what
the branch cannot use: outside the lateral mode the Eq. 16 gain, its Jacobians and the
observer's measurement model (mu is held, so its RK4 stages are one value); outside the
small-slip mode the K(mu) secants; while held the plant itself.  The observer's slip
angle evolves in every valid mode (Eq. 37), so the plant's RK4 stays in every branch
but ``held``.  Each branch equals ``general`` on the samples it serves
(``tests/test_step_branches.py``, tolerance 0); the switched step's outputs equalled the
unswitched step's bit for bit on 13 logs x 4 configs when it was introduced (a one-off
comparison, docs/deploy.md, "Speed of the step"); ``tests/test_runtime.py`` keeps the
estimates' physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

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
from frictionlab.runtime.gate import gate_memory_names, gated_inputs, with_gate_output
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
    parts : the SX Functions ``function`` is made of, by name: ``decide`` and the branches
        of :data:`BRANCHES` (for profiling and tests)
    """

    function: ca.Function
    memory: tuple[str, ...]
    initial_memory: np.ndarray
    n_sub: int
    parts: dict = field(default_factory=dict, repr=False, compare=False)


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


BRANCHES = ("lateral", "long_small_slip", "other", "held", "general")
"""The specialised branches of the step, in the order of its switch index
(:func:`build_step`): ``lateral`` (mode lateral), ``long_small_slip`` (mode small-slip RLS),
``other`` (modes aligning_peak, long_large_slip, open_loop), ``held`` (below ``min_speed``
or ``hold``: only the filters run), ``general`` (the first sample and a ``reset``: the
whole algorithm, nothing specialised)."""

_DECISION = ("first", "valid", "mode", "switched", "dwell", "exc_small", "exc_large",
             "long_small")
"""What the mode decision hands to the branches, in order (booleans as 0/1)."""


def _const(x) -> float | None:
    """The value of a constant SX scalar (or a Python number), else None."""
    if isinstance(x, (int, float)):
        return float(x)
    if isinstance(x, ca.SX) and x.is_constant():
        return float(ca.DM(x))
    return None


def _and(a, b):
    """``logic_and`` that folds a constant operand (the branches' known conditions)."""
    for x, y in ((a, b), (b, a)):
        v = _const(x)
        if v is not None:
            return y if v else ca.SX(0.0)
    return ca.logic_and(a, b)


def _or(a, b):
    """``logic_or`` that folds a constant operand."""
    for x, y in ((a, b), (b, a)):
        v = _const(x)
        if v is not None:
            return ca.SX(1.0) if v else y
    return ca.logic_or(a, b)


@dataclass(frozen=True)
class _Parts:
    """What the mode decision and the branches share: the configs and the layout."""

    veh: VehicleParameters
    gains: ObserverGains
    cfg: EstimatorSettings
    n_sub: int
    idx: dict

    def inputs(self, mem, meas, flags, dt):
        """Memory, clipped measurements and flags by name, and the clipped ``dt`` [s]."""
        m_, f_ = clipped_inputs(meas, flags)
        return {n: mem[i] for n, i in self.idx.items()}, m_, f_, clip(dt, 1e-5, 1.0)

    def decide(self, M, m_, f_, dt_c) -> dict:  # noqa: N803
        """The mode decision (Fig. 13) from the previous estimate and the present
        excitation: :data:`_DECISION` as SX expressions."""
        cfg, veh = self.cfg, self.veh
        vx, ay, r, delta = m_["vx"], m_["ay"], m_["r"], m_["delta"]
        first = ca.logic_or(M["initialized"] < 0.5, f_["reset"])
        valid = ca.logic_and(vx > cfg.min_speed, ca.logic_not(f_["hold"]))
        mu_prev = clip(M["mu"], cfg.mu_min, cfg.mu_max)
        alpha_prev = M["alpha_f"]
        theta_f = brush_theta(mu_prev, veh.Fz_front, veh.tire.cp, veh.tire.l)
        theta_r = brush_theta(mu_prev, veh.Fz_rear, veh.tire.cp, veh.tire.l)
        alpha_r_prev = alpha_prev - veh.wheelbase * r / safe_speed(vx) + delta
        abar_f = ca.fabs(ca.tan(alpha_prev)) * theta_f  # = |rho_f| = |alpha_f|/alpha_f,sl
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
        # The lower gate uses the slip normalised at a fixed friction (lateral_gate_mu),
        # not at mu_hat: a gate at mu_hat closes itself when mu_hat is far off (a too-high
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
        return {"first": first, "valid": valid, "mode": mode, "switched": switched,
                "dwell": dwell, "exc_small": exc_small, "exc_large": exc_large,
                "long_small": long_small}

    @staticmethod
    def branch_index(dec: dict):
        """Switch index of the branch (:data:`BRANCHES`) that serves a decision."""
        mode = dec["mode"]
        return ca.if_else(dec["first"], BRANCHES.index("general"),
                          ca.if_else(ca.logic_not(dec["valid"]), BRANCHES.index("held"),
                                     ca.if_else(ca.fabs(mode - LATERAL) < 0.5,
                                                BRANCHES.index("lateral"),
                                                ca.if_else(ca.fabs(mode - LONG_SMALL_SLIP) < 0.5,
                                                           BRANCHES.index("long_small_slip"),
                                                           BRANCHES.index("other")))))

    @staticmethod
    def specialise(dec: dict, branch: str) -> tuple[dict, dict]:
        """The decision as a branch knows it, and the mode indicators ``is_mode``.

        Every branch but ``general`` runs after the first sample and without a reset
        (``first`` is 0); ``lateral``, ``long_small_slip`` and ``other`` on valid samples,
        ``held`` on the others (whose mode is ``open_loop``).  Known values are constants,
        so the expressions that only other modes need drop out of the branch.
        """
        dec = dict(dec)
        if branch != "general":
            dec["first"] = ca.SX(0.0)
            dec["valid"] = ca.SX(0.0 if branch == "held" else 1.0)
        fixed = {"lateral": LATERAL, "long_small_slip": LONG_SMALL_SLIP, "held": OPEN_LOOP}
        if branch in fixed:
            dec["mode"] = ca.SX(float(fixed[branch]))
        is_mode = {k: ca.fabs(dec["mode"] - k) < 0.5 for k in range(5)}
        if branch == "other":
            is_mode[LATERAL] = is_mode[LONG_SMALL_SLIP] = ca.SX(0.0)
        return dec, is_mode

    def advance(self, core, meas, flags, dt, dec: dict, is_mode: dict):
        """Everything after the mode decision: the continuous part (observer, filters;
        RK4), the aligning-moment window, both RLS, the selected estimate and its
        uncertainty.  ``core`` is the step's memory (SX symbols, without the gate's),
        ``meas`` the gated measurements.  Returns ``(mem_next, out)`` of the step
        without the gate."""
        M, m_, f_, dt_c = self.inputs(core, meas, flags, dt)  # noqa: N806
        veh, gains, cfg = self.veh, self.gains, self.cfg
        mp = ModelParameters.from_vehicle(veh)
        smap_K = [p.K for p in veh.longitudinal.stiffness_map]  # noqa: N806
        K_ref = max(smap_K)  # noqa: N806 - normalises the RLS parameter to order one
        vx, ax = m_["vx"], m_["ax"]
        first, valid, mode, switched = dec["first"], dec["valid"], dec["mode"], dec["switched"]
        long_small = dec["long_small"]
        mu_prev = clip(M["mu"], cfg.mu_min, cfg.mu_max)
        alpha_prev = M["alpha_f"]

        # ---- slip ratios and loads ----------------------------------------------
        wheels, kappa_driven = wheel_inputs(veh, cfg, m_, f_["has_wheel_speeds"])
        kappas = wheels.kappa

        # ---- gains (Eq. 16) and observer model at the estimate ------------------
        x_s, th_s = ca.SX.sym("x"), ca.SX.sym("th")
        d_s, r_s, dd_s = ca.SX.sym("d"), ca.SX.sym("r"), ca.SX.sym("dd")
        f_sym, h_sym = lateral_model(x_s, th_s, vx, r_s, d_s, dd_s, wheels, veh)
        hz = ca.jacobian(h_sym, ca.vertcat(x_s, th_s))
        fx = ca.jacobian(f_sym, x_s)
        L = observer_gain_matrix(gains.l1_form, gains.k1, gains.k2, gains.k3,  # noqa: N806
                                 gains.k4, hz, fx)
        # The gains are evaluated once per sample at the estimate of the previous sample
        # (held over the RK4 stages); the branches without the lateral observer drop them.
        model = ca.Function("model", [x_s, th_s, d_s, r_s, dd_s, meas, flags], [f_sym, h_sym])
        # with the model's lateral force and aligning moment and their mu derivatives
        # (the channel's sensitivity, for mu_std)
        gain = ca.Function("gain", [x_s, th_s, d_s, r_s, dd_s, meas, flags],
                           [L, h_sym, hz[:, 1]])

        # ---- continuous part: observer + filters, RK4 --------------------------
        bank = filter_bank(cfg)
        w_tau = 2.0 * math.pi * cfg.moment_filter
        w_kap = 2.0 * math.pi * cfg.slip_filter
        gate_lat = ca.if_else(_and(is_mode[LATERAL], valid), 1.0, 0.0)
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
            f_val, h_val = model(a_f, mu_c, sig["delta"], sig["r"], sig["delta_dot"], meas,
                                 flags)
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
        if _const(first) == 0.0:
            z = z0_regular
        else:
            bank0 = bank.initial(m_)
            z0_first = ca.vertcat(0.0, cfg.mu_init, bank0, 0.0, kappa_driven)
            z0_reset = ca.vertcat(0.0, mu_prev, bank0, 0.0, kappa_driven)
            z = ca.if_else(M["initialized"] < 0.5, z0_first,
                           ca.if_else(f_["reset"], z0_reset, z0_regular))
        dd_start = ca.if_else(has_dd, z[4], z[3])
        mu_start = clip(z[1], cfg.mu_min, cfg.mu_max)
        L_gain, h_model, dh_dmu = gain(z[0], mu_start, z[2], z[8], dd_start,  # noqa: N806
                                       meas, flags)
        z = rk4(rhs, z, dt_c, self.n_sub)
        zc = dict(zip(_CONT, ca.vertsplit(z), strict=True))
        alpha_new = clip(zc["alpha_f"], -1.0, 1.0)
        mu_obs = clip(zc["mu"], cfg.mu_min, cfg.mu_max)

        # ---- aligning-moment window maximum (Eq. 26) -----------------------------
        n_blocks = cfg.peak_blocks
        block_len = cfg.peak_window / n_blocks
        tau_tire = ca.fabs(zc["tau_lp"]) / 2.0
        record = _and(valid, long_small)
        peak_cur = ca.if_else(first, 0.0,
                              ca.fmax(M["peak_current"], ca.if_else(record, tau_tire, 0.0)))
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

        # ---- small-slip RLS on Eq. 30 (theta = K / K_ref) -----------------------
        y30, phi30 = small_slip_regression(ax, m_["grade"], vx, kappas[2], kappas[3], mp) \
            if veh.drive == "rear" else small_slip_regression(ax, m_["grade"], vx, kappas[0],
                                                              kappas[1], mp)
        phi = phi30 * K_ref
        stale = M["rls_age"] > cfg.peak_window
        enter_small = _and(is_mode[LONG_SMALL_SLIP], switched)
        restart = _or(first, _and(enter_small, stale))
        mus_n, secants0 = _stiffness_secants(veh, ca.fmax(M["rls_kbar"], 1e-3))
        K_sec_from_mu = _interp_increasing(mu_prev, mus_n, secants0)  # noqa: N806
        theta0 = ca.if_else(restart, K_sec_from_mu / K_ref, M["rls_theta"])
        P0 = ca.if_else(restart, cfg.rls_p0, M["rls_P"])  # noqa: N806
        S0 = ca.if_else(restart, 0.0, M["rls_S"])  # noqa: N806
        kbar0 = ca.if_else(restart, ca.fmax(kappa_driven, cfg.kappa_small_min), M["rls_kbar"])
        time0 = ca.if_else(restart, 0.0, M["rls_time"])
        lam = cfg.rls_forgetting
        upd = _and(dec["exc_small"], valid)
        k_rls = P0 * phi / (lam + phi * P0 * phi)
        theta1 = ca.if_else(upd, theta0 + k_rls * (y30 - phi * theta0), theta0)
        P1 = ca.if_else(upd, clip((P0 - k_rls * phi * P0) / lam, 1e-8, cfg.rls_p0),  # noqa: N806
                        P0)
        S1 = ca.if_else(upd, lam * S0 + phi**2, S0)  # noqa: N806
        kbar1 = ca.if_else(upd, kbar0 + phi**2 * (kappa_driven - kbar0) / ca.fmax(S1, 1e-12),
                           kbar0)
        time1 = ca.if_else(upd, time0 + dt_c, time0)
        age1 = ca.if_else(upd, 0.0, M["rls_age"] + dt_c)
        mus_n, secants = _stiffness_secants(veh, clip(kbar1, 1e-3, cfg.kappa_small_max))
        mu_rls = clip(_interp_increasing(theta1 * K_ref, secants, mus_n), cfg.mu_min,
                      cfg.mu_max)

        # ---- large-slip RLS on Eq. 33 (phi = 1) ----------------------------------
        y33 = large_slip_regression(ax, m_["grade"], vx, mp)
        enter_large = _and(is_mode[LONG_LARGE_SLIP], switched)
        ls_restart = _or(first, _and(enter_large, M["ls_age"] > cfg.peak_window))
        ls_mu0 = ca.if_else(ls_restart, mu_prev, M["ls_mu"])
        ls_P0 = ca.if_else(ls_restart, 1.0, M["ls_P"])  # noqa: N806
        lam2 = cfg.large_slip_forgetting
        upd2 = _and(dec["exc_large"], valid)
        g2 = ls_P0 / (lam2 + ls_P0)
        ls_mu1 = ca.if_else(upd2, ls_mu0 + g2 * (y33 - ls_mu0), ls_mu0)
        ls_P1 = ca.if_else(upd2, clip((ls_P0 - g2 * ls_P0) / lam2, 1e-6, 1.0),  # noqa: N806
                           ls_P0)
        ls_age1 = ca.if_else(upd2, 0.0, M["ls_age"] + dt_c)

        # ---- the selected estimate, hand-off, lower bound, clamp -----------------
        rls_ready = time1 >= cfg.rls_min_samples
        mu_sel = ca.if_else(is_mode[LATERAL], mu_obs,
                            ca.if_else(is_mode[ALIGNING_PEAK], mu_peak,
                                       ca.if_else(is_mode[LONG_SMALL_SLIP],
                                                  ca.if_else(rls_ready, mu_rls, mu_prev),
                                                  ca.if_else(is_mode[LONG_LARGE_SLIP],
                                                             clip(ls_mu1, cfg.mu_min,
                                                                  cfg.mu_max),
                                                             mu_prev))))
        mu_sel = ca.if_else(valid, mu_sel, mu_prev)
        bound_applies = _and(valid, long_small)
        mu_sel = ca.if_else(bound_applies, ca.fmax(mu_sel, mu_lower), mu_sel)
        mu_hat = clip(mu_sel, cfg.mu_min, cfg.mu_max)
        alpha_out = ca.if_else(valid, alpha_new, alpha_prev)

        # ---- uncertainty of mu_hat (docs/estimator.md, "Uncertainty") -----------
        # sensitivities d ln(measured) / d ln(mu): lateral force and aligning moment
        # together (Eq. 36 at the estimate; the moment with its own, larger, relative model
        # error), the map's secant (Eq. 30), mu itself (moment bound, Eq. 33)
        s_fy = mu_start * dh_dmu[0] / ca.fmax(ca.fabs(h_model[0]), 1.0)
        s_tau = mu_start * dh_dmu[1] / ca.fmax(ca.fabs(h_model[1]), 0.1)
        # information adds: the moment's sensitivity in units of the force's relative error
        ratio = cfg.uncertainty_model_rel / ca.fmax(cfg.uncertainty_moment_rel, 1e-6)
        sens_lat = ca.sqrt(s_fy**2 + (ratio * s_tau)**2)
        dksec_dmu = ca.jacobian(K_sec_from_mu, core)[self.idx["mu"]]
        sens_lon = mu_prev * dksec_dmu / ca.fmax(ca.fabs(K_sec_from_mu), 1.0)
        sens = ca.if_else(is_mode[LATERAL], sens_lat,
                          ca.if_else(is_mode[LONG_SMALL_SLIP], sens_lon, 1.0))
        mu_var, mu_rate = mu_uncertainty(
            M["mu_var"], M["mu_rate"], mu_hat, mu_prev, dt_c, first, cfg,
            sigma_model=channel_model_error(cfg, mu_hat, sens),
            active=_and(valid, _or(
                _or(is_mode[LATERAL], is_mode[ALIGNING_PEAK]),
                _or(_and(is_mode[LONG_SMALL_SLIP], rls_ready), is_mode[LONG_LARGE_SLIP]))))

        new = dict(zc)
        new.update(alpha_f=alpha_out, mu=mu_hat, initialized=1.0, mode=mode,
                   dwell=dec["dwell"], peak_current=peak_cur_next, peak_timer=timer_next,
                   rls_theta=theta1, rls_P=P1, rls_kbar=kbar1, rls_S=S1, rls_time=time1,
                   rls_age=age1, ls_mu=ls_mu1, ls_P=ls_P1, ls_age=ls_age1, mu_lower=mu_lower,
                   mu_var=mu_var, mu_rate=mu_rate)
        new.update({f"peak_block_{i}": b for i, b in enumerate(blocks)})
        mem_next = ca.vertcat(*[new[n] for n in memory_names(cfg)])
        # beta from the slip-angle estimate and the filtered delta, r it was estimated with
        beta_hat = body_sideslip(alpha_out, zc["r1"], vx, zc["d1"], veh.a)
        out = ca.vertcat(mu_hat, alpha_out, mode, mu_lower, ca.sqrt(mu_var), beta_hat)
        return mem_next, out


def build_step(veh: VehicleParameters, gains: ObserverGains, settings: EstimatorSettings,
               n_sub: int) -> StepFunction:
    """Build the integrated estimator step (see the module notes).

    Parameters
    ----------
    veh : vehicle (values are baked into the Function as constants)
    gains : observer gains (Eq. 16)
    settings : thresholds and filters
    n_sub : RK4 sub-steps per sample (>= 1)

    Returns
    -------
    StepFunction
        ``function`` is an MX Function of two SX Functions: ``decide`` (the glitch gate
        and the mode decision, which also picks the branch) and ``advance``, a switch
        over the SX branches of :data:`BRANCHES` (``parts`` holds them all).  Each
        branch is the one algorithm with what its samples are known to satisfy put in as
        constants (mode, first sample, valid), so that only what its mode needs is
        evaluated:
        the Eq. 16 gain and the observer's measurement model only in the lateral mode,
        the K(mu) secants only in the small-slip mode, the plant not at all while held.
        Every branch computes, for the samples it serves, what the whole algorithm
        computes (the ``general`` branch is the whole algorithm); C and CasADi evaluate
        the same branches, so both backends agree exactly.
    """
    cfg = settings
    mem_names = memory_names(cfg)
    parts = _Parts(veh, gains, cfg, n_sub, {n: i for i, n in enumerate(mem_names)})
    n_core, n_all = len(mem_names), len(mem_names) + len(gate_memory_names())
    n_meas, n_flags, n_gate = len(MEAS_NAMES), len(FLAG_NAMES), len(gate_memory_names())
    mem = ca.SX.sym("mem", n_all)
    meas = ca.SX.sym("meas", n_meas)
    flags = ca.SX.sym("flags", n_flags)
    dt = ca.SX.sym("dt")

    # decide: the gate, then the mode decision on the gated measurements; its context
    # (gated measurements, gate memory and mask, decision) is what the branches read
    core, clean, gate_next, mask = gated_inputs(mem, meas, flags, dt, n_core,
                                                parts.idx["initialized"], cfg)
    M, m_, f_, dt_c = parts.inputs(core, clean, flags, dt)  # noqa: N806
    dec = parts.decide(M, m_, f_, dt_c)
    context = ca.vertcat(clean, gate_next, mask, *[dec[n] for n in _DECISION])
    decide = ca.Function("decide", [mem, meas, flags, dt],
                         [parts.branch_index(dec), context], {"cse": True})

    ctx = ca.SX.sym("context", context.numel())
    clean_s = ctx[:n_meas]
    dec_s = {n: ctx[n_meas + n_gate + 1 + i] for i, n in enumerate(_DECISION)}
    branches = {}
    for name in BRANCHES:
        known, is_mode = parts.specialise(dec_s, name)
        core_next, out = parts.advance(mem[:n_core], clean_s, flags, dt, known, is_mode)
        branches[name] = ca.Function(
            f"advance_{name}", [mem, flags, dt, ctx],
            [ca.vertcat(core_next, ctx[n_meas:n_meas + n_gate]),
             with_gate_output(out, ctx[n_meas + n_gate])], {"cse": True})
    advance = ca.Function.conditional("advance", [branches[n] for n in BRANCHES[:-1]],
                                      branches["general"])

    mem_x, meas_x = ca.MX.sym("mem", n_all), ca.MX.sym("meas", n_meas)
    flags_x, dt_x = ca.MX.sym("flags", n_flags), ca.MX.sym("dt")
    index, context_x = decide(mem_x, meas_x, flags_x, dt_x)
    mem_next, out = advance(index, mem_x, flags_x, dt_x, context_x)
    fn = ca.Function("step", [mem_x, meas_x, flags_x, dt_x], [mem_next, out],
                     ["mem", "meas", "flags", "dt"], ["mem_next", "out"])
    idx = parts.idx
    init = np.zeros(n_all)
    init[idx["mu"]] = cfg.mu_init
    init[idx["mode"]] = OPEN_LOOP
    init[idx["rls_P"]] = cfg.rls_p0
    init[idx["ls_P"]] = 1.0
    init[idx["rls_kbar"]] = cfg.kappa_small_min
    init[idx["mu_var"]] = uncertainty_max(cfg)
    return StepFunction(fn, mem_names + gate_memory_names(), init, n_sub,
                        dict(branches, decide=decide))


__all__ = ["BRANCHES", "FLAG_NAMES", "MEAS_BOUNDS", "MEAS_NAMES", "OUT_NAMES", "StepFunction",
           "build_step", "memory_names"]
