"""Tire identification: Brush cp, l (and mu) from steady-state cornering (Sec. 5.2, Eq. 38).

Measured axle forces (Eq. 38, ``r_dot`` from the log or a zero-phase derivative) are
compared in the alpha-F plane with the Brush model (Eq. 4; Eq. 34 with slip ratios
from wheel speeds) evaluated per wheel with exact kinematics (slip angles from
``vy_ref``) and per-wheel loads (static + load transfer from measured ax, ay).

Identifiability: the lateral force depends on cp and l only through ``cp l^2`` (and on
mu near saturation).  ``l`` is separable only with the aligning moment
(``tau_a_ref``, or the steering balance Eq. 5 with known steering parameters).
Without it, the fit identifies ``cp l^2`` (and mu when the curves saturate) and
says so instead of returning an arbitrary ``l``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.identification.common import delta_method, make_estimate, rms
from frictionlab.identification.lsq import LeastSquaresProblem, LSSolution, covariance
from frictionlab.identification.preprocess import (
    SLIP_CHANNELS,
    lowpass,
    lowpass_noise_gain,
    sample_time,
    savgol_derivative,
    slip_covariance,
    slip_ratios,
    wheel_geometry,
    wheel_kinematics,
    wheel_loads,
    white_noise_std,
)
from frictionlab.identification.results import FitResult
from frictionlab.identification.segments import Segment
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.identification.utilisation import PeakUtilisation, fit_data_utilisation
from frictionlab.io.record import Log
from frictionlab.models.brush import brush_combined_slip
from frictionlab.models.lateral_tire import (
    load_scaled,
    similarity_combined_moment,
    similarity_combined_slip,
)
from frictionlab.models.longitudinal import (
    SIMILARITY_CURVATURE,
    SIMILARITY_SHAPE,
    drag_force,
    stiffness_from_mu,
)
from frictionlab.models.longitudinal import rolling_resistance as rolling_resistance_force
from frictionlab.models.parameters import (
    GRAVITY,
    SteeringParameters,
    StiffnessPoint,
    VehicleParameters,
)
from frictionlab.models.steering import aligning_moment_sensor
from frictionlab.models.vehicle import axle_forces_from_measurements

log = logging.getLogger(__name__)

WHEELS = ("fl", "fr", "rl", "rr")

MU_MIN, MU_MAX = 0.05, 2.0
"""Range of a fitted mu [-] (IPOPT bounds)."""


@dataclass(frozen=True)
class TireData:
    """Per-sample data of the tire fit (decimated steady-state samples)."""

    alpha: dict
    Fz: dict
    kappa: dict
    delta: np.ndarray
    Ff: np.ndarray
    Fr: np.ndarray
    tau: np.ndarray | None
    tau_source: str
    mu_ref: np.ndarray | None
    seg_id: np.ndarray
    n_segments: int
    combined: bool
    slip_cov: dict
    """Per wheel, ``(3, n)`` noise covariance of the measured slips (var alpha [rad^2],
    cov [rad], var kappa [-]); zeros without the errors-in-variables correction."""
    slip_noise: dict
    """Raw white-noise standard deviation estimated per channel (largest over the logs)."""
    vx: np.ndarray | None = None
    """Filtered speed [m/s] per sample (the longitudinal force balance's drag)."""
    ax: np.ndarray | None = None
    """Filtered longitudinal acceleration [m/s^2] per sample, not lagged (the longitudinal
    force balance); None when a log has no ``ax``."""
    grade: np.ndarray | None = None
    """Road grade [rad] per sample (zeros when the log has no ``grade``)."""


def _moment_source(lg: Log, steering: SteeringParameters | None) -> str:
    if lg.has("tau_a_ref"):
        return "tau_a_ref"
    if lg.has("tau_s", "tau_m") and steering is not None:
        return "eq5"
    return "none"


def tire_data(logs: list[Log], segments: list[Segment], veh: VehicleParameters,
              settings: IdentificationSettings,
              steering: SteeringParameters | None = None) -> TireData:
    """Assemble the tire-fit samples from the steady-state segments of all logs."""
    fs = settings.filters
    chunks: list[dict] = []
    sources = set()
    noise_max: dict[str, float] = {}
    for seg_no, seg in enumerate(segments):
        lg = logs[seg.log_index]
        if not lg.has("vy_ref"):
            raise UserInputError(f"{lg.source or 'log'}: tire identification needs the "
                                 "reference lateral velocity 'vy_ref' (GPS/INS)")
        dt = sample_time(lg.t, lg.source)

        def lp(name, lg=lg, dt=dt):
            return lowpass(np.asarray(lg[name]), dt, fs.lowpass_hz, fs.lowpass_order)

        vx, vy, r, delta, ay = lp("vx"), lp("vy_ref"), lp("r"), lp("delta"), lp("ay")
        ax = lp("ax") if "ax" in lg else np.zeros_like(vx)
        r_dot = lp("r_dot") if "r_dot" in lg else np.gradient(r, dt)
        Ff, Fr = axle_forces_from_measurements(ay, r_dot, delta, veh.mass,  # noqa: N806
                                               veh.yaw_inertia, veh.a, veh.b)
        Ff, Fr = np.asarray(Ff).ravel(), np.asarray(Fr).ravel()  # noqa: N806
        ax_l = np.asarray(ax)
        ay_l = np.asarray(ay)
        if settings.tire.load_lag > 0.0:
            from frictionlab.identification.preprocess import first_order_lag
            ax_l = first_order_lag(ax_l, dt, settings.tire.load_lag)
            ay_l = first_order_lag(ay_l, dt, settings.tire.load_lag)
        loads = wheel_loads(veh, ax_l, ay_l, settings.tire.load_transfer)
        kin = wheel_kinematics(veh, vx, vy, r, delta)
        has_w = lg.has("omega_fl", "omega_fr", "omega_rl", "omega_rr")
        combined = settings.tire.combined_slip and has_w
        if combined:
            kap = slip_ratios(veh, {w: lp(f"omega_{w}") for w in WHEELS},
                              {w: kin[w][1] for w in WHEELS})
        else:
            kap = {w: np.zeros_like(vx) for w in WHEELS}
        raw_sl = slice(seg.start, seg.stop)
        sl = slice(seg.start, seg.stop, max(int(round(0.05 / dt)), 1))
        noise_sd = {c: 0.0 for c in SLIP_CHANNELS}
        if settings.tire.eiv_correction:
            # Sensor noise from the raw segment itself: no noise model needs to be given.
            gain = lowpass_noise_gain(dt, fs.lowpass_hz, fs.lowpass_order)
            noise_sd.update(vx=white_noise_std(lg["vx"][raw_sl]),
                            vy=white_noise_std(lg["vy_ref"][raw_sl]),
                            r=white_noise_std(lg["r"][raw_sl]),
                            delta=white_noise_std(lg["delta"][raw_sl]))
        for c, v in noise_sd.items():
            noise_max[c] = max(noise_max.get(c, 0.0), v)
        src = _moment_source(lg, steering)
        sources.add(src)
        tau = None
        if src == "tau_a_ref":
            tau = lp("tau_a_ref")
        elif src == "eq5":
            raw = np.asarray(lg["delta"])
            dd = savgol_derivative(raw, dt, fs.savgol_window, fs.savgol_order, 1)
            ddd = savgol_derivative(raw, dt, fs.savgol_window, fs.savgol_order, 2)
            tau = np.asarray(aligning_moment_sensor(
                delta, lowpass(dd, dt, fs.lowpass_hz), lowpass(ddd, dt, fs.lowpass_hz),
                lp("tau_s"), lp("tau_m"), steering.J_eff, steering.b_eff, steering.k,
                tau_f=steering.coulomb_friction,
                coulomb_width=settings.steering.coulomb_width)).ravel()
        grade = np.asarray(lg["grade"]) if "grade" in lg else np.zeros_like(vx)
        chunk = {"delta": delta[sl], "Ff": Ff[sl], "Fr": Fr[sl],
                 "vx": vx[sl], "ax": ax[sl] if "ax" in lg else None, "grade": grade[sl],
                 "tau": None if tau is None else tau[sl],
                 "mu": np.asarray(lg["mu_ref"])[sl] if "mu_ref" in lg else None,
                 "seg": np.full(len(delta[sl]), seg_no), "combined": combined}
        for w in WHEELS:
            chunk[f"alpha_{w}"] = kin[w][0][sl]
            chunk[f"Fz_{w}"] = loads[w][sl]
            chunk[f"kappa_{w}"] = kap[w][sl]
            n_sl = len(delta[sl])
            if settings.tire.eiv_correction:
                sd = dict(noise_sd)
                if combined:
                    sd["omega"] = white_noise_std(lg[f"omega_{w}"][raw_sl])
                    noise_max[f"omega_{w}"] = max(noise_max.get(f"omega_{w}", 0.0), sd["omega"])
                var = {c: gain * v * v for c, v in sd.items()}
                sig = {"vx": vx[sl], "vy": vy[sl], "r": r[sl], "delta": delta[sl],
                       "omega": (lp(f"omega_{w}")[sl] if combined
                                 else (1.0 + kap[w][sl]) * kin[w][1][sl] / veh.wheel_radius)}
                cov = slip_covariance(veh, w, sig, var)
                if not combined:
                    cov[1:] = 0.0  # kappa is not measured: taken as 0, noise-free
                chunk[f"S_{w}"] = cov
            else:
                chunk[f"S_{w}"] = np.zeros((3, n_sl))
        chunks.append(chunk)
    if not chunks:
        raise UserInputError("no steady-state segment for the tire fit")
    if len(sources) > 1:
        log.warning("logs differ in their aligning-moment source %s; using the moment only "
                    "where present", sorted(sources))
    with_tau = all(c["tau"] is not None for c in chunks)
    with_mu = all(c["mu"] is not None for c in chunks)
    with_ax = all(c["ax"] is not None for c in chunks)

    def cat(k):
        return np.concatenate([c[k] for c in chunks])

    return TireData(
        alpha={w: cat(f"alpha_{w}") for w in WHEELS}, Fz={w: cat(f"Fz_{w}") for w in WHEELS},
        kappa={w: cat(f"kappa_{w}") for w in WHEELS}, delta=cat("delta"), Ff=cat("Ff"),
        Fr=cat("Fr"), tau=cat("tau") if with_tau else None,
        tau_source=(sorted(sources)[0] if with_tau else "none"),
        mu_ref=cat("mu") if with_mu else None, seg_id=cat("seg"), n_segments=len(chunks),
        combined=all(c["combined"] for c in chunks),
        slip_cov={w: np.hstack([c[f"S_{w}"] for c in chunks]) for w in WHEELS},
        slip_noise=noise_max, vx=cat("vx"), ax=cat("ax") if with_ax else None,
        grade=cat("grade"))


def slip_noise_term_function(veh: VehicleParameters) -> ca.Function:
    """Second-order effect of slip noise on one tire, ``1/2 tr(H_f S)`` [N, N, N m].

    Inputs ``(kappa, alpha, mu, Fz, cp, l, S)`` with ``S = (var alpha, cov, var kappa)``
    the covariance of the noise on the *measured* slips; ``H_f`` is the exact Hessian of
    the combined Brush ``(Fx, Fy, tau_a)`` (Eq. 34) in ``(alpha, kappa)``.  For noisy
    slips ``E[f(x + n)] = f(x) + 1/2 tr(H_f S) + O(|S|^2)``, so ``f - term`` evaluated at
    the measured slips is unbiased to second order: the corrected-score form of an
    errors-in-variables fit.  Without it, the slip-ratio noise (from measured ``vx``,
    amplified by the anisotropic stiffness ``C_kappa``) biases the cp/l split by about
    1.5 standard errors.
    """
    smap = veh.longitudinal.stiffness_map
    kappa, alpha, mu, Fz, cp, l = (ca.SX.sym(n) for n in  # noqa: E741, N806
                                   ("kappa", "alpha", "mu", "Fz", "cp", "l"))
    S = ca.SX.sym("S", 3)  # noqa: N806
    ck = stiffness_from_mu(mu, [q.mu for q in smap], [q.K for q in smap])
    slips = ca.vertcat(alpha, kappa)
    terms = []
    for f in brush_combined_slip(kappa, alpha, mu, Fz, cp, l, ck):
        H = ca.hessian(f, slips)[0]  # noqa: N806
        terms.append(0.5 * (H[0, 0] * S[0] + 2.0 * H[0, 1] * S[1] + H[1, 1] * S[2]))
    return ca.Function("slip_noise_term", [kappa, alpha, mu, Fz, cp, l, S], terms,
                       ["kappa", "alpha", "mu", "Fz", "cp", "l", "S"], ["Fx", "Fy", "tau_a"])


def _axle_outputs(d: TireData, veh: VehicleParameters, wheel_forces: dict) -> tuple:
    """Eq. 38 outputs ``(Ff, Fr, tau_a_tot)`` from per-wheel ``(Fx, Fy, tau_a)`` columns.

    ``b m ay + Iz r_dot = L sum_front Fy_body - sum_i y_i Fx_body,i``, hence
    ``Ff = (sum_front Fy_body - sum_i y_i Fx_body,i / L) / cos(delta)`` and
    ``Fr = sum_rear Fy_body + sum_i y_i Fx_body,i / L`` (linear in the wheel forces).
    """
    L = veh.wheelbase  # noqa: N806
    geo = wheel_geometry(veh)
    front_y = 0.0
    rear_y = 0.0
    yfx = 0.0
    tau = 0.0
    cosd, sind = ca.DM(np.cos(d.delta)), ca.DM(np.sin(d.delta))
    for w in WHEELS:
        fx, fy, ta = wheel_forces[w]
        if w in ("fl", "fr"):
            fxb, fyb = cosd * fx - sind * fy, sind * fx + cosd * fy
            front_y = front_y + fyb
            tau = tau + ta
        else:
            fxb, fyb = fx, fy
            rear_y = rear_y + fyb
        yfx = yfx + geo[w][1] * fxb
    return (front_y - yfx / L) / ca.fmax(cosd, 0.1), rear_y + yfx / L, tau


def _body_x_force(d: TireData, wheel_forces: dict):
    """Sum of the tires' longitudinal forces in the body frame [N] from per-wheel
    ``(Fx, Fy, tau_a)`` columns: ``cos(delta) Fx - sin(delta) Fy`` on the steered front
    wheels, ``Fx`` on the rear ones (the model side of :func:`longitudinal_balance`)."""
    cosd, sind = ca.DM(np.cos(d.delta)), ca.DM(np.sin(d.delta))
    total = 0.0
    for w in WHEELS:
        fx, fy, _ta = wheel_forces[w]
        total = total + (cosd * fx - sind * fy if w in ("fl", "fr") else fx)
    return total


def _wheel_forces(d: TireData, veh: VehicleParameters, cp, l, mu, stiffness=None) -> dict:  # noqa: E741
    """Per-wheel combined Brush ``(Fx, Fy, tau_a)`` at the measured slips and loads, with
    ``C_kappa`` from the K(mu) map (``stiffness``: the map's K values [N], numbers or
    CasADi expressions, one per point; None: the vehicle's)."""
    smap = veh.longitudinal.stiffness_map
    mus = [p.mu for p in smap]
    if stiffness is None:
        ck = stiffness_from_mu(mu, mus, [p.K for p in smap])
    else:
        # the map is linear in its K values: sum_j K_j w_j(mu), w_j the map of a unit
        # vector (stiffness_from_mu takes numbers only)
        ck = 0.0
        for j, k in enumerate(stiffness):
            ck = ck + k * stiffness_from_mu(mu, mus, [float(i == j) for i in range(len(mus))])
    return {w: brush_combined_slip(ca.DM(d.kappa[w]), ca.DM(d.alpha[w]), mu,
                                   ca.DM(d.Fz[w]), cp, l, ck) for w in WHEELS}


def tire_model(d: TireData, veh: VehicleParameters, cp, l, mu, stiffness=None):  # noqa: E741
    """Model ``(Ff, Fr, tau_a_tot)`` [N, N, N m] matching Eq. 38 of the measurements.

    Per-wheel combined Brush (Eq. 34) at the measured slips and loads; see
    :func:`_axle_outputs` for the axle sums.  ``mu``: scalar or one value per sample;
    ``stiffness``: the K(mu) map's K values [N] (one per point, may be symbolic; None:
    the vehicle's map).
    """
    return _axle_outputs(d, veh, _wheel_forces(d, veh, cp, l, mu, stiffness))


def longitudinal_balance(d: TireData, veh: VehicleParameters, rolling_resistance,
                         drag_area):
    """Measured sum of the tires' body-frame longitudinal forces [N] per sample (Eq. 27):
    ``m ax + f_r m g + rho CdA vx |vx| / 2 + m g sin(grade)``, as the K fit's driven force
    (:func:`frictionlab.identification.longitudinal.fit_stiffness`); ``rolling_resistance``
    and ``drag_area`` may be CasADi symbols.  None when the data have no ``ax``."""
    if d.ax is None or d.vx is None:
        return None
    m = veh.mass
    grade = np.zeros_like(d.vx) if d.grade is None else d.grade
    return (ca.DM(m * d.ax + m * GRAVITY * np.sin(grade))
            + rolling_resistance_force(rolling_resistance, m * GRAVITY)
            + drag_force(ca.DM(d.vx), veh.longitudinal.air_density, drag_area))


def slip_noise_correction(d: TireData, veh: VehicleParameters, cp: float, l: float,  # noqa: E741
                          mu, with_x: bool = False) -> tuple[np.ndarray, ...]:
    """Second-order slip-noise terms of ``(Ff, Fr, tau_a_tot)`` [N, N, N m] at given values
    (``with_x``: and of the body-frame longitudinal force sum [N], :func:`_body_x_force`).

    The expected measured-slip model is ``tire_model - correction``
    (:func:`slip_noise_term_function`, ``d.slip_cov``).  The terms are evaluated at the
    current estimate and held fixed in the next solve: they are ~1e-4 of the forces, so
    their own dependence on ``cp, l, mu`` would change the estimate only at fourth order.
    """
    n = len(d.delta)
    term = slip_noise_term_function(veh).map(n)
    mu_row = np.reshape(np.broadcast_to(np.asarray(mu, float), (n,)), (1, -1))
    terms = {}
    for w in WHEELS:
        out = term(d.kappa[w].reshape(1, -1), d.alpha[w].reshape(1, -1), mu_row,
                   d.Fz[w].reshape(1, -1), cp, l, d.slip_cov[w])
        terms[w] = tuple(ca.DM(np.asarray(o).reshape(-1, 1)) for o in out)
    outs = _axle_outputs(d, veh, terms) + ((_body_x_force(d, terms),) if with_x else ())
    return tuple(np.asarray(v).ravel() for v in outs)


def _unsort(v: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Undo ``v = w[order]``: the values in the original sample order."""
    out = np.empty_like(v)
    out[order] = v
    return out


def tire_problem(x, res, weights, max_iter: int, verbose: bool = False,
                 hessian: str = "gauss-newton") -> LeastSquaresProblem:
    """The IPOPT problem of :func:`fit_tire` (residual weights ``weights`` as parameters)."""
    return LeastSquaresProblem(x, res, p=weights, hessian=hessian, max_iter=max_iter,
                               verbose=verbose, name="tire_fit")


RESISTANCE_PRIOR_REL_SD = 0.25
"""Relative standard deviation [-] (1 sigma) of the base file's rolling resistance and drag
area where the longitudinal force balance of the tire fit uses them and no coast-down was
identified in the same run (propagated into cp l^2 by the two-step correction).  A stated
prior, not fitted: published values of passenger cars on dry pavement span
``f_r`` 0.008-0.015 and ``Cd`` 0.27-0.35 (about -33/+25 % and +-13 % around the base file's
0.012 and 0.31, both marked "assumption" there).  Measured: 25 % errors of both move cp l^2
by about 0.5 of its standard error (docs/identification.md, "cp l^2 under a K(mu) map
error")."""

WEIGHT_CHANGE_TOL = 0.05
"""Largest relative change of a residual-group weight (its RMS) between the last two
stages of the tire fit at which the re-weighting counts as converged [-]."""

MAX_STAGES = 8
"""Most IPOPT solves of the tire fit's re-weighting stages."""

_GROUP_SCALE = {"Ff": 1000.0, "Fr": 1000.0, "tau_a": 10.0, "Fx": 100.0}
"""Initial residual weights of the tire fit's groups [N, N, N m, N]."""


@dataclass(frozen=True)
class _TireSolve:
    """One staged solve of the tire fit (:func:`_solve_tire`)."""

    names: list
    sol: LSSolution
    cov: np.ndarray
    info: dict
    plug_in: dict
    """Variance of ``x[0]`` (ln cp or ln cp l^2) added by the two-step correction, by
    source (``stiffness``, ``resistances``)."""
    group_rms: dict
    groups: list
    corr: np.ndarray
    term_change: float
    mu0: float
    lbx: np.ndarray
    mu_free: float | None
    weights: np.ndarray
    p: np.ndarray
    values: ca.Function
    outputs: ca.Function
    order: np.ndarray


def _scaled_map(veh: VehicleParameters, scale: float) -> VehicleParameters:
    """``veh`` with every K of its K(mu) map multiplied by ``scale``."""
    smap = tuple(StiffnessPoint(mu=p.mu, K=p.K * scale) for p in veh.longitudinal.stiffness_map)
    return replace(veh, longitudinal=replace(veh.longitudinal, stiffness_map=smap))


def _solve_tire(d: TireData, veh: VehicleParameters, settings: IdentificationSettings,
                mu_min: float | None, k_free: bool, x_balance: bool,
                stiffness_var: np.ndarray, resistance_cov: np.ndarray | None,
                verbose: bool) -> _TireSolve:
    """Build and solve the tire fit in its stages (see :func:`fit_tire`).

    ``k_free``: the K(mu) map's scale is a decision variable (``x = (.., ln s_K, ..)``);
    ``x_balance``: the longitudinal force balance is a residual group (``Fx``);
    ``stiffness_var``: variance of ``ln K`` of each map point treated as known (zero for
    points taken as exact) and ``resistance_cov`` that of ``(f_r, CdA)`` in the balance,
    both propagated into the covariance by the two-step (Murphy-Topel) correction.
    """
    cp0, l0 = veh.tire.cp, veh.tire.l
    with_tau = d.tau is not None
    est_mu = d.mu_ref is None
    smap = veh.longitudinal.stiffness_map
    names = ["cp", "l"] if with_tau else ["cpl2"]
    if k_free:
        names.append("k_scale")
    if est_mu:
        names.append("mu")
    x = ca.SX.sym("x", len(names))
    if with_tau:
        cp, l = cp0 * ca.exp(x[0]), l0 * ca.exp(x[1])  # noqa: E741
    else:
        cp, l = cp0 * ca.exp(x[0]), l0  # noqa: E741  (only cp l^2 matters)
    k_scale = ca.exp(x[names.index("k_scale")]) if k_free else ca.SX(1.0)
    # plug-in values as NLP parameters, for the two-step correction's d r / d theta:
    # ln K offsets of the map points (0) and the balance's (f_r, CdA)
    th_k = ca.SX.sym("th_k", len(smap))
    th_r = ca.SX.sym("th_r", 2)
    stiffness = [p.K * k_scale * ca.exp(th_k[j]) for j, p in enumerate(smap)]
    mu0 = settings.tire.mu_default
    if est_mu:
        # Start mu from the largest utilisation seen (it is at least that).
        util = max(np.max(np.abs(d.Ff)) / (2 * veh.Fz_front),
                   np.max(np.abs(d.Fr)) / (2 * veh.Fz_rear))
        mu0 = float(np.clip(max(mu0, 1.05 * util), 0.05, 2.0))
        if mu_min is not None:
            mu0 = min(max(mu0, 1.02 * mu_min), 0.5 * (mu_min + MU_MAX))
        mu = mu0 * ca.exp(x[-1])
    else:
        mu = ca.DM(d.mu_ref)
    forces = _wheel_forces(d, veh, cp, l, mu, stiffness)
    Ff_m, Fr_m, tau_m = _axle_outputs(d, veh, forces)  # noqa: N806
    groups_meas = [("Ff", ca.DM(d.Ff), Ff_m, "N"), ("Fr", ca.DM(d.Fr), Fr_m, "N")]
    if with_tau:
        groups_meas.append(("tau_a", ca.DM(d.tau), tau_m, "N m"))
    if x_balance:
        groups_meas.append(("Fx", longitudinal_balance(d, veh, th_r[0], th_r[1]),
                            _body_x_force(d, forces), "N"))
    term_index = {"Ff": 0, "Fr": 1, "tau_a": 2, "Fx": 3}
    scale = {g: _GROUP_SCALE[g] for g, *_r in groups_meas}
    floor = dict(scale)
    lbx = np.full(len(names), -3.0)
    ubx = np.full(len(names), 3.0)
    if est_mu:
        lbx[-1] = np.log(max(mu_min or 0.0, MU_MIN) / mu0)
        ubx[-1] = np.log(MU_MAX / mu0)
    x0 = np.zeros(len(names))
    # Group weights, slip-noise terms and plug-in values are parameters: one solver.
    n = len(d.Ff)
    n_groups = len(groups_meas)
    order = np.argsort(d.seg_id, kind="stable")
    idx = order.tolist()
    wsym = ca.SX.sym("w", n_groups)
    csym = ca.SX.sym("c", n_groups * n)
    res = ca.vertcat(*[(meas[idx] - mod[idx] + csym[k * n:(k + 1) * n]) / wsym[k]
                       for k, (_g, meas, mod, _u) in enumerate(groups_meas)])
    psym = ca.vertcat(wsym, csym, th_k, th_r)
    prob = tire_problem(x, res, psym, settings.tire.max_iter, verbose)
    values = ca.Function("tire_values", [x], [cp, l, mu, k_scale])
    lon = veh.longitudinal
    th_val = np.concatenate([np.zeros(len(smap)), [lon.rolling_resistance, lon.drag_area]])
    eiv = any(np.any(d.slip_cov[w] != 0.0) for w in WHEELS)
    corr = np.zeros(n_groups * n)
    sol = None
    # 1: initial weights; 2: weights = group RMS of 1, noise terms at 1; 3: both updated
    # again (the terms' change from stage 2 to 3 is reported as eiv_term_change); more
    # stages while a group weight still changes by more than WEIGHT_CHANGE_TOL (the
    # longitudinal balance's residual, the slip-ratio noise, is unrelated to the forces'
    # initial scale, so its first weighting can be far off).
    term_change = 0.0
    n_stages = 3 if eiv else 2
    stage = 0
    while True:
        stage += 1
        wv = np.array([scale[g] for g, *_r in groups_meas])
        pv = np.concatenate([wv, corr, th_val])
        sol = prob.solve(x0, lbx, ubx, p=pv)
        x0 = sol.x
        for k, (g, *_rest) in enumerate(groups_meas):
            scale[g] = max(rms(sol.residuals[k * n:(k + 1) * n]) * scale[g], 1e-4 * floor[g])
        # a weight at its floor (a residual that vanishes: noise-free data) is settled
        change = max((abs(scale[g] / w - 1.0) for (g, *_r), w in zip(groups_meas, wv,
                                                                      strict=True)
                      if scale[g] > 1e-4 * floor[g]), default=0.0)
        if eiv:
            cp_v, l_v, mu_v, ks_v = (np.asarray(v, float).ravel() for v in values(sol.x))
            terms = slip_noise_correction(d, _scaled_map(veh, float(ks_v[0])), float(cp_v[0]),
                                          float(l_v[0]), mu_v, with_x=x_balance)
            new_corr = np.concatenate([terms[term_index[g]][order] for g, *_r in groups_meas])
            term_change = float(np.max(np.abs(new_corr - corr)))
            corr = new_corr
        if stage >= n_stages and (change <= WEIGHT_CHANGE_TOL or stage >= MAX_STAGES):
            break
    mu_free = None
    if mu_min is not None:
        # The same last-stage problem without the bound says whether the bound decided mu.
        lb_free = lbx.copy()
        lb_free[-1] = np.log(MU_MIN / mu0)
        free = prob.solve(sol.x, lb_free, ubx, p=pv, raise_on_failure=False)
        if free.success:
            mu_free = float(mu0 * np.exp(free.x[-1]))
    J = prob.jacobian(sol.x, pv)  # noqa: N806
    # correlation groups: each residual group x each segment (contiguous after sorting)
    ranges = []
    seg_sorted = d.seg_id[order]
    for k in range(n_groups):
        for s in np.unique(seg_sorted):
            ix = np.flatnonzero(seg_sorted == s)
            ranges.append((k * n + int(ix[0]), k * n + int(ix[-1]) + 1))
    lag = int(round(settings.uncertainty.max_lag / 0.05))
    cov, info = covariance(J, sol.residuals, ranges, max_lag=lag,
                           clusters=np.tile(seg_sorted, n_groups))
    # two-step (Murphy-Topel) correction for the plug-in values:
    # dx/dtheta = -(J^T J)^-1 J^T J_theta, cov_x += (dx/dtheta) cov_theta (dx/dtheta)^T
    cov_th = np.zeros((len(smap) + 2, len(smap) + 2))
    cov_th[:len(smap), :len(smap)] = np.diag(np.asarray(stiffness_var, float))
    if x_balance and resistance_cov is not None:
        cov_th[len(smap):, len(smap):] = np.asarray(resistance_cov, float)
    plug_in = {"stiffness": 0.0, "resistances": 0.0}
    if np.any(cov_th != 0.0):
        jth = ca.Function("tire_dr_dtheta", [x, psym], [ca.jacobian(res, ca.vertcat(th_k, th_r))])
        dx_dth = -np.linalg.pinv(J.T @ J) @ (J.T @ np.asarray(ca.DM(jth(sol.x, pv)).full()))
        for key, sl in (("stiffness", slice(0, len(smap))), ("resistances", slice(len(smap),
                                                                                   None))):
            extra = dx_dth[:, sl] @ cov_th[sl, sl] @ dx_dth[:, sl].T
            plug_in[key] = float(max(extra[0, 0], 0.0))
            cov = cov + extra
    outputs = ca.Function("tire_outputs", [x, psym], [Ff_m, Fr_m, tau_m])
    return _TireSolve(names, sol, cov, info, plug_in,
                      {g: scale[g] for g, *_r in groups_meas},
                      [(g, u) for g, _m, _mod, u in groups_meas], corr, term_change, mu0, lbx,
                      mu_free, wv, pv, values, outputs, order)


def fit_tire(d: TireData, veh: VehicleParameters, settings: IdentificationSettings,
             verbose: bool = False, utilisation: PeakUtilisation | None = None,
             stiffness_sd=None, resistance_cov: np.ndarray | None = None) -> FitResult:
    """Fit the Brush tire to the steady-state samples (IPOPT, exact derivatives).

    With an aligning moment: ``x = (ln cp/cp0, ln l/l0[, ln s_K][, ln mu])``; without:
    ``x = (ln cpl2/cpl2_0[, ln s_K][, ln mu])`` and ``l`` is reported as not identifiable.
    ``mu`` is the log's ``mu_ref`` when present, else a decision variable.  ``s_K`` scales
    the K(mu) map (the driven axle's combined slip) when its K at the test surface is a
    base-file value (Notes).

    Parameters
    ----------
    utilisation : the logs' peak utilisation (:func:`~frictionlab.identification.
        utilisation.peak_utilisation`).  With ``tire.mu_lower_bound`` not ``none`` its
        bound is an IPOPT bound of a fitted mu (a Brush tire cannot carry more than
        ``mu Fz``, Eq. 4) and the lower end of mu's interval; the fit is re-solved
        without it to report whether it was active (``diagnostics['mu_bound']``).
    stiffness_sd : one entry per point of ``veh.longitudinal.stiffness_map``: the relative
        standard error [-] of a K identified in this run, None for a base-file value.
        None (default): every point is a base-file value.
    resistance_cov : (2, 2) covariance of ``(rolling_resistance, drag_area)`` when they were
        identified in this run (coast-down); None: base-file values
        (:data:`RESISTANCE_PRIOR_REL_SD`).

    Notes
    -----
    mu's interval is ``[lower, upper]``: ``lower`` the bound (without one, ``mu - z sd``),
    ``upper = mu + z sd`` with ``sd`` the HAC / segment-cluster sandwich of
    :func:`~frictionlab.identification.lsq.covariance`, or infinite when the fit's samples
    reach less than ``tire.mu_saturation_min`` of the fitted limit (mu above the data is
    then the Brush shape extrapolated, and another tire family extrapolates otherwise:
    docs/identification.md, "mu under model error").

    With measured slip ratios (``d.combined``) the driven axle's forces depend on the K(mu)
    map.  If a point identified in this run lies within ``longitudinal.mu_match_tol`` of
    the test surface's mu (``mu_ref``, else the fitted mu), the map is used as known and
    the identified K's uncertainty is propagated (two-step correction).  Otherwise the
    map is the base file's, whose error would bias cp l^2 (11 % too stiff: -0.3 to -0.4 %,
    intervals covering 6 in 16): its scale ``s_K`` is fitted with the tire, informed by
    the driven axle's forces and by the longitudinal force balance (residual group
    ``Fx``: :func:`longitudinal_balance` against :func:`_body_x_force`, when the data
    have ``ax``), whose rolling resistance and drag area are propagated the same way.
    ``diagnostics['stiffness']`` and a note say which.

    Raises
    ------
    UserInputError
        If the peak utilisation is not below the fit's largest mu (2): accelerations
        not in m/s^2.
    """
    z = settings.uncertainty.confidence_z
    cp0, l0 = veh.tire.cp, veh.tire.l
    with_tau = d.tau is not None
    est_mu = d.mu_ref is None
    view = settings.tire.mu_lower_bound
    mu_min = None
    if est_mu and view != "none" and utilisation is not None and np.isfinite(
            utilisation.bound(view)):
        mu_min = utilisation.bound(view)
        if mu_min >= MU_MAX:
            raise UserInputError(
                f"the log's peak utilisation is {mu_min:.3g} ({utilisation.definition(view)})"
                f", not below the tire fit's largest mu {MU_MAX:g}: are ax and ay in m/s^2?")
    smap = veh.longitudinal.stiffness_map
    sd_map = (None,) * len(smap) if stiffness_sd is None else tuple(stiffness_sd)
    if len(sd_map) != len(smap):
        raise UserInputError(f"stiffness_sd has {len(sd_map)} entries for a K(mu) map of "
                             f"{len(smap)} points")
    known_var = np.array([0.0 if s is None else float(s) ** 2 for s in sd_map])
    x_balance = d.combined and d.ax is not None
    res_cov = resistance_cov
    if res_cov is None:
        lon = veh.longitudinal
        res_cov = np.diag([(RESISTANCE_PRIOR_REL_SD * lon.rolling_resistance) ** 2,
                           (RESISTANCE_PRIOR_REL_SD * lon.drag_area) ** 2])

    def solve(k_free):
        return _solve_tire(d, veh, settings, mu_min, k_free, k_free and x_balance,
                           np.zeros(len(smap)) if k_free else known_var, res_cov, verbose)

    solved = None
    k_free = False
    near: list[int] = []
    if d.combined:
        if any(s is not None for s in sd_map):
            if est_mu:
                solved = solve(False)
                mu_test = float(np.asarray(solved.values(solved.sol.x)[2]).ravel()[0])
            else:
                mu_test = float(np.mean(d.mu_ref))
            near = [j for j, (p, s) in enumerate(zip(smap, sd_map, strict=True))
                    if s is not None and abs(p.mu - mu_test) <= settings.longitudinal.mu_match_tol]
        k_free = not near
        if k_free:
            solved = None
    if solved is None:
        solved = solve(k_free)
    names, sol, cov, info = solved.names, solved.sol, solved.cov, solved.info
    groups_meas = solved.groups
    n = len(d.Ff)
    scale = solved.group_rms
    corr, order = solved.corr, solved.order
    mu0, lbx = solved.mu0, solved.lbx
    xs = sol.x
    ests = []
    notes = []
    resid_rms = dict(scale)
    rms_f = float(np.sqrt(0.5 * (scale["Ff"] ** 2 + scale["Fr"] ** 2)))
    common = {"z": z, "n_samples": n, "n_segments": d.n_segments, "sol": sol}
    if with_tau:
        cp_v, l_v = cp0 * np.exp(xs[0]), l0 * np.exp(xs[1])
        ests.append(make_estimate("tire.cp", cp_v, cp_v * np.sqrt(cov[0, 0]), "N/m^2",
                                  residual_rms=rms_f, **common))
        ests.append(make_estimate("tire.l", l_v, l_v * np.sqrt(cov[1, 1]), "m",
                                  residual_rms=resid_rms["tau_a"], **common,
                                  note=f"separated from cp by the aligning moment "
                                       f"({d.tau_source})"))
        cpl2 = cp_v * l_v**2
        g = np.zeros(len(names))
        g[0], g[1] = cpl2, 2 * cpl2
        ests.append(make_estimate("tire.cp_l2", cpl2, delta_method(g, cov), "N",
                                  residual_rms=rms_f, **common))
    else:
        cpl2 = cp0 * np.exp(xs[0]) * l0**2
        g = np.zeros(len(names))
        g[0] = cpl2
        ests.append(make_estimate("tire.cp_l2", cpl2, delta_method(g, cov), "N",
                                  residual_rms=rms_f, **common,
                                  note="lateral force depends on cp and l only through cp l^2"))
        txt = ("l is not identifiable from this log: it has no aligning-moment "
               "measurement (tau_a_ref) nor steering torques (tau_s, tau_m) for Eq. 5; the "
               "lateral force depends on cp and l only through cp*l^2")
        ests.append(make_estimate("tire.l", None, None, "m", residual_rms=None,
                                  identifiable=False, note=txt, **common))
        ests.append(make_estimate("tire.cp", None, None, "N/m^2", residual_rms=None,
                                  identifiable=False, note="only cp*l^2 is identifiable "
                                  "(see tire.l)", **common))
        notes.append(txt + f". The vehicle file keeps l = {l0:g} m from the base file and "
                     f"sets cp = cp_l2 / l^2 so that the cornering stiffness is the "
                     f"identified one.")
    stiff_diag, stiff_note = _stiffness_report(d, veh, solved, k_free, near, sd_map,
                                               resistance_cov, cov)
    if stiff_note:
        notes.append(stiff_note)
    if any(np.any(d.slip_cov[w] != 0.0) for w in WHEELS):
        sd = ", ".join(f"{c} {v:.3g}" for c, v in sorted(d.slip_noise.items()) if v > 0.0)
        size = ", ".join(f"{g} {np.max(np.abs(corr[k * n:(k + 1) * n])):.3g} {u}"
                         for k, (g, u) in enumerate(groups_meas))
        notes.append(f"errors-in-variables: second-order slip-noise terms subtracted "
                     f"(largest: {size}; last update {solved.term_change:.2g}); raw noise sd "
                     f"estimated from the segments: {sd} (SI units)")
    diagnostics: dict = {}
    if est_mu:
        mu_v = float(mu0 * np.exp(xs[-1]))
        mu_std = mu_v * np.sqrt(cov[-1, -1])
        est, mu_diag = _mu_estimate(d, settings, mu_v, mu_std, mu_min, solved.mu_free,
                                    xs[-1] - lbx[-1], utilisation, rms_f, common)
        # (report.py reads a non-empty diagnostics as the fitted mu's: with mu_ref the K
        # map's treatment is in the note only)
        diagnostics.update(mu_diag, stiffness=stiff_diag)
        ests.append(est)
        notes.append(est.note)
    else:
        notes.append(f"mu fixed to the log's mu_ref (mean {np.mean(d.mu_ref):.3f})")
    # plot data
    pf, pr, pt = (np.asarray(v).ravel() for v in solved.outputs(xs, solved.p))
    plot = {"alpha_f": 0.5 * (d.alpha["fl"] + d.alpha["fr"]),
            "alpha_r": 0.5 * (d.alpha["rl"] + d.alpha["rr"]),
            "Ff_meas": d.Ff, "Fr_meas": d.Fr, "Ff_model": pf, "Fr_model": pr,
            "tau_meas": d.tau, "tau_model": pt, "Fz_f": d.Fz["fl"] + d.Fz["fr"],
            "Fz_r": d.Fz["rl"] + d.Fz["rr"],
            "lsq_weights": dict(zip([g for g, _u in groups_meas], solved.weights.tolist(),
                                    strict=True)),
            "slip_noise_terms": {g: _unsort(corr[k * n:(k + 1) * n], order)
                                 for k, (g, _u) in enumerate(groups_meas)},
            "mu": float(np.mean(np.asarray(solved.values(xs)[2]))), "mu_bound": mu_min,
            "k_scale": float(np.asarray(solved.values(xs)[3]).ravel()[0])}
    if not d.combined:
        notes.append("pure-slip Brush (no wheel speeds: the drive force of the driven "
                     "axle is not modelled; Fy of that axle may be up to ~6 % low near "
                     "the limit)")
    log.info("tire fit: %s, bandwidth %d", {e.name: e.value for e in ests}, info["bandwidth"])
    return FitResult("tire", tuple(ests), sol.success, sol.status, sol.iterations,
                     sol.wall_time, resid_rms, n, d.n_segments, tuple(notes), plot,
                     diagnostics=diagnostics)


def _stiffness_report(d: TireData, veh: VehicleParameters, solved: _TireSolve, k_free: bool,
                      near: list[int], sd_map: tuple, resistance_cov, cov: np.ndarray):
    """``diagnostics['stiffness']`` of the tire fit and its note (None without slip ratios)."""
    smap = veh.longitudinal.stiffness_map
    var0 = float(cov[0, 0])
    share = {k: float(np.sqrt(v)) for k, v in solved.plug_in.items()}
    first = "cp" if solved.names[0] == "cp" else "cp l^2"
    if not d.combined:
        return {"k_map": "not used (no wheel speeds: pure slip)", "scale_fitted": False}, None
    if not k_free:
        pts = ", ".join(f"mu {smap[j].mu:g} (K {smap[j].K:.4g} +- {100 * sd_map[j]:.2f} %)"
                        for j in near)
        note = (f"K(mu) map identified in this run at the test surface ({pts}): used as "
                f"known, its uncertainty propagated into {first} (two-step correction, "
                f"{100 * share['stiffness']:.3f} % of it, 1 sigma)")
        return {"k_map": "identified", "scale_fitted": False, "points": near,
                "plug_in_rel_sd": share["stiffness"]}, note
    i = solved.names.index("k_scale")
    s = float(np.exp(solved.sol.x[i]))
    s_sd = s * float(np.sqrt(cov[i, i]))
    xb = any(g == "Fx" for g, _u in solved.groups)
    src = "coast-down of this run" if resistance_cov is not None else (
        f"base file, {RESISTANCE_PRIOR_REL_SD:.0%} prior (1 sigma)")
    diag = {"k_map": "base file", "scale_fitted": True, "scale": s, "scale_sd": s_sd,
            "x_balance": xb, "x_balance_rms_N": solved.group_rms.get("Fx"),
            "resistances": src if xb else None,
            "plug_in_rel_sd": share["resistances"] if xb else 0.0,
            "rel_sd_total": float(np.sqrt(var0))}
    how = ("the driven axle's forces and the longitudinal force balance m ax + resistances "
           f"= sum of the tires' Fx ({solved.group_rms['Fx']:.0f} N RMS; rolling "
           f"resistance and drag area: {src}, propagated, {100 * share['resistances']:.3f} % "
           f"of {first}, 1 sigma)" if xb else
           "the driven axle's forces (no ax in the logs for the longitudinal force balance)")
    note = (f"K(mu) map at the test surface is the base file's (not identified in this run): "
            f"its scale is fitted with the tire, K x {s:.3f} +- {s_sd:.3f} (1 sigma), from "
            f"{how}; the intervals include it. The vehicle file's map is not changed: "
            "identify K from a straight acceleration log")
    return diag, note


BOUND_ACTIVE_TOL = 1e-6
"""Distance of ``ln mu`` from its lower bound below which the bound counts as active."""


def _mu_estimate(d: TireData, settings: IdentificationSettings, mu_v: float, mu_std: float,
                 mu_min: float | None, mu_free: float | None, gap: float,
                 utilisation: PeakUtilisation | None, rms_f: float, common: dict):
    """The ``mu_test_surface`` estimate with its bound-and-saturation interval, and the
    diagnostics (see :func:`fit_tire`, Notes)."""
    z = settings.uncertainty.confidence_z
    ts = settings.tire
    peak_fit = fit_data_utilisation(d.Ff, d.Fr, d.Fz["fl"] + d.Fz["fr"], d.Fz["rl"] + d.Fz["rr"],
                                    ts.utilisation_percentile)
    ratio = peak_fit / mu_v
    saturated = bool(ratio >= ts.mu_saturation_min)
    precise = bool(mu_std / mu_v < ts.mu_identifiable_rel_std)
    active = mu_min is not None and gap < BOUND_ACTIVE_TOL
    if active:
        mu_v = mu_min  # IPOPT may stop 1e-8 inside its relaxed bound: report the bound
    lo = mu_min if mu_min is not None else mu_v - z * mu_std
    hi = mu_v + z * mu_std if saturated else float("inf")
    parts = []
    if mu_min is not None:
        free = "" if mu_free is None else f"; the fit without it gives {mu_free:.3f}"
        parts.append(f"mu {'held at' if active else 'above'} its lower bound {mu_min:.3f}, "
                     f"the logs' peak utilisation ({utilisation.definition(ts.mu_lower_bound)})"
                     f"{free}; the interval's lower end is that bound")
    if saturated:
        parts.append(f"the fit's samples reach {ratio:.0%} of the fitted limit mu Fz: upper "
                     f"end mu + {z:g} sd (HAC / segment-cluster sandwich)")
    else:
        parts.append(f"the fit's samples reach only {ratio:.0%} of the fitted limit mu Fz "
                     f"(under {ts.mu_saturation_min:.0%}): mu above {lo:.3f} is the Brush "
                     "curve extrapolated, so mu is a lower bound only (no upper end)")
    if not precise:
        parts.append("mu poorly determined: its relative standard error is above "
                     f"{ts.mu_identifiable_rel_std:g}")
    est = make_estimate("mu_test_surface", mu_v, mu_std, "-", residual_rms=rms_f,
                        identifiable=saturated and precise, note="; ".join(parts), **common)
    est = replace(est, ci95=(float(lo), float(hi)))
    diag = {"mu_bound": {"view": ts.mu_lower_bound, "value": mu_min, "active": bool(active),
                         "mu_unconstrained": mu_free,
                         "definition": (None if mu_min is None else
                                        utilisation.definition(ts.mu_lower_bound))},
            "utilisation": None if utilisation is None else utilisation.to_json(),
            "saturation": {"fit_peak_utilisation": peak_fit, "ratio": ratio,
                           "min_ratio": ts.mu_saturation_min, "saturated": saturated}}
    return est, diag


# ---- the lateral tire family beside the Brush (vehicle.lateral_tire) ----------------------
LATERAL_TIRE_SHAPE = (SIMILARITY_SHAPE, SIMILARITY_CURVATURE)
"""Shape and curvature factors ``(C, E)`` of the similarity lateral tire [-], fixed, not
fitted: steady-state cornering data reach the peak but not beyond it, where they act.  On
the Stanford track log the residual changes by 0.3 N RMS between C = 1.01 and 1.6 (E
following C), and with C fixed, E came out 0.95 +- 3.4 at its bound with mu 1.23 +- 0.59
(β RMSE of the force EKF 1.07 deg).  They are the K(mu) map's similarity curve's
(:mod:`frictionlab.models.longitudinal`): the combined-slip reduction uses one curve in both
directions."""

LATERAL_TIRE_MARGIN = 0.05
"""Relative reduction of the RMS axle-force residual the similarity tire must reach over
the Brush fit to be written into the vehicle file [-]: it has two more parameters (a second
stiffness, ``E``), so on a Brush tire it fits the noise a little better without being
a better model."""


def lateral_tire_model(d: TireData, veh: VehicleParameters, c_front, c_rear, C, E, mu,  # noqa: N803
                       load_exponent=None):
    """Model ``(Ff, Fr)`` [N] of Eq. 38 with the similarity tire per wheel at the measured
    slips and loads (:func:`~frictionlab.models.lateral_tire.similarity_combined_slip`,
    slip stiffness from the K(mu) map as in :func:`tire_model`); ``c_front``, ``c_rear``:
    cornering stiffness of one tire at its axle's static load [N/rad], scaled per wheel
    with ``load_exponent`` (:func:`~frictionlab.models.lateral_tire.load_scaled`; None:
    not scaled)."""
    smap = veh.longitudinal.stiffness_map
    ck = stiffness_from_mu(mu, [p.mu for p in smap], [p.K for p in smap])
    forces = {}
    for w in WHEELS:
        front = w in ("fl", "fr")
        c = load_scaled(c_front if front else c_rear, ca.DM(d.Fz[w]),
                        veh.Fz_front if front else veh.Fz_rear, load_exponent)
        fx, fy = similarity_combined_slip(ca.DM(d.kappa[w]), ca.DM(d.alpha[w]), mu,
                                          ca.DM(d.Fz[w]), c, C, E, ck)
        forces[w] = (fx, fy, ca.DM.zeros(len(d.delta)))
    ff, fr, _ = _axle_outputs(d, veh, forces)
    return ff, fr


def fit_lateral_tire(d: TireData, veh: VehicleParameters, settings: IdentificationSettings,
                     brush: FitResult, utilisation: PeakUtilisation | None = None,
                     verbose: bool = False) -> FitResult:
    """Fit the similarity lateral tire to the Brush fit's samples (IPOPT, exact derivatives).

    ``x = (ln C_alpha,f / C0, ln C_alpha,r / C0[, ln mu])`` with ``C0 = 2 cp l^2`` of the
    Brush fit and the shape :data:`LATERAL_TIRE_SHAPE`; residuals the axle forces of Eq. 38 (``Ff``,
    ``Fr``, both in units of 1 kN, unweighted), ``mu`` the log's ``mu_ref`` or fitted with
    the same lower bound as the Brush fit.  ``diagnostics['family']`` compares the pooled
    RMS ``sqrt((rms_Ff^2 + rms_Fr^2)/2)`` [N] with the Brush fit's and says whether the
    similarity tire wins by :data:`LATERAL_TIRE_MARGIN`.
    """
    z = settings.uncertainty.confidence_z
    c0 = 2.0 * brush.estimate("tire.cp_l2").value
    est_mu = d.mu_ref is None
    names = ["C_alpha_front", "C_alpha_rear"] + (["mu"] if est_mu else [])
    x = ca.SX.sym("x", len(names))
    c_f, c_r = c0 * ca.exp(x[0]), c0 * ca.exp(x[1])
    shape_c, curv_e = LATERAL_TIRE_SHAPE
    lbx = np.array([-3.0, -3.0] + ([0.0] if est_mu else []))
    ubx = np.array([3.0, 3.0] + ([0.0] if est_mu else []))
    x0 = np.zeros(len(names))
    if est_mu:
        mu0 = float(brush.plot_data["mu"])
        mu_min = brush.plot_data.get("mu_bound")
        lbx[-1] = np.log(max(mu_min or 0.0, MU_MIN) / mu0)
        ubx[-1] = np.log(MU_MAX / mu0)
        mu = mu0 * ca.exp(x[-1])
    else:
        mu = ca.DM(d.mu_ref)
    ff_m, fr_m = lateral_tire_model(d, veh, c_f, c_r, shape_c, curv_e, mu)
    order = np.argsort(d.seg_id, kind="stable")
    res = ca.vertcat((ca.DM(d.Ff[order]) - ff_m[order]) / 1000.0,
                     (ca.DM(d.Fr[order]) - fr_m[order]) / 1000.0)
    prob = LeastSquaresProblem(x, res, max_iter=settings.tire.max_iter, verbose=verbose,
                               name="lateral_tire_fit")
    # an optional fit beside the Brush's: when IPOPT does not converge the Brush is kept
    # (``wins`` needs ``sol.success``), the identification does not fail
    sol = prob.solve(x0, lbx, ubx, raise_on_failure=False)
    n = len(d.Ff)
    r_f, r_r = 1000.0 * sol.residuals[:n], 1000.0 * sol.residuals[n:]
    resid = {"Ff": rms(r_f), "Fr": rms(r_r)}
    pooled = float(np.sqrt(0.5 * (resid["Ff"] ** 2 + resid["Fr"] ** 2)))
    brush_rms = float(np.sqrt(0.5 * (brush.residual_rms["Ff"] ** 2
                                     + brush.residual_rms["Fr"] ** 2)))
    # an unconverged fit (iteration limit) is no evidence for the family, however small
    # its residual
    wins = bool(sol.success and brush.success
                and pooled < (1.0 - LATERAL_TIRE_MARGIN) * brush_rms)
    seg_sorted = d.seg_id[order]
    ranges = []
    for k in range(2):
        for s in np.unique(seg_sorted):
            idx = np.flatnonzero(seg_sorted == s)
            ranges.append((k * n + int(idx[0]), k * n + int(idx[-1]) + 1))
    cov, _info = covariance(prob.jacobian(sol.x), sol.residuals, ranges,
                            max_lag=int(round(settings.uncertainty.max_lag / 0.05)),
                            clusters=np.tile(seg_sorted, 2))
    xs = sol.x
    common = {"z": z, "n_samples": n, "n_segments": d.n_segments, "sol": sol}
    cf_v, cr_v = c0 * np.exp(xs[0]), c0 * np.exp(xs[1])
    ests = [make_estimate("lateral_tire.C_alpha_front", cf_v, cf_v * np.sqrt(cov[0, 0]),
                          "N/rad", residual_rms=resid["Ff"], **common),
            make_estimate("lateral_tire.C_alpha_rear", cr_v, cr_v * np.sqrt(cov[1, 1]),
                          "N/rad", residual_rms=resid["Fr"], **common,
                          note=f"shape_C {shape_c:g} and curvature_E {curv_e:g} fixed")]
    if est_mu:
        mu_v = float(mu0 * np.exp(xs[-1]))
        ests.append(make_estimate("lateral_tire.mu", mu_v, mu_v * np.sqrt(cov[-1, -1]), "-",
                                  residual_rms=pooled, **common,
                                  note="the similarity fit's own mu (mu_test_surface is the "
                                       "Brush fit's)"))
    verdict = ("written to the vehicle file" if wins else
               "not written (the Brush is kept" + ("" if sol.success else
               f"; IPOPT did not converge, status {sol.status}") + ")")
    note = (f"lateral tire family by fit quality: Brush {brush_rms:.1f} N RMS, similarity "
            f"(per-axle C_alpha {cf_v:.0f} / {cr_v:.0f} N/rad per tire, C {shape_c:g}, "
            f"E {curv_e:g}) {pooled:.1f} N RMS; the similarity tire must be "
            f"{LATERAL_TIRE_MARGIN:.0%} better: {verdict}")
    diag = {"family": {"brush_rms_N": brush_rms, "similarity_rms_N": pooled,
                       "margin": LATERAL_TIRE_MARGIN, "chosen": "similarity" if wins
                       else "brush"}}
    log.info("lateral tire fit: %s", note)
    return FitResult("lateral_tire", tuple(ests), sol.success, sol.status, sol.iterations,
                     sol.wall_time, resid, n, d.n_segments, (note,), diagnostics=diag)


TRAIL_SHAPE_RANGE = (1.05, 1.95)
"""IPOPT bounds of the trail shape factor ``Ct`` [-] inside its domain (1, 2)."""

TRAIL_SHAPE_MAX_CI = 0.5
"""Widest 95 % interval of a fitted ``Ct`` [-] (half its domain) for the trail to count as
determined by the data; a wider one, or ``Ct`` at a bound, writes no trail."""


def lateral_trail_model(d: TireData, veh: VehicleParameters, c_front, mu, t0, Ct,  # noqa: N803
                        load_exponents=(None, None)):
    """Model ``tau_a,tot`` [N m] of the front axle: the similarity tire's ``Mz = -t Fy`` of the
    two front wheels at the measured slips and loads
    (:func:`~frictionlab.models.lateral_tire.similarity_combined_moment`, slip stiffness from
    the K(mu) map), compared with the Eq. 5 sensor or ``tau_a_ref`` as in :func:`tire_model`.

    Parameters
    ----------
    c_front : cornering stiffness of one front tire [N/rad]
    mu : friction coefficient, scalar or one per sample [-]
    t0 : trail at zero slip [m]
    Ct : trail shape factor [-]
    load_exponents : ``(p, q)`` of the cornering stiffness and of ``t0`` per wheel
        (:func:`~frictionlab.models.lateral_tire.load_scaled`, reference the static front
        wheel load; None: not scaled)
    """
    smap = veh.longitudinal.stiffness_map
    ck = stiffness_from_mu(mu, [p.mu for p in smap], [p.K for p in smap])
    shape_c, curv_e = LATERAL_TIRE_SHAPE
    p_exp, q_exp = load_exponents
    tau = 0.0
    for w in ("fl", "fr"):
        fz = ca.DM(d.Fz[w])
        _, _, mz = similarity_combined_moment(
            ca.DM(d.kappa[w]), ca.DM(d.alpha[w]), mu, fz,
            load_scaled(c_front, fz, veh.Fz_front, p_exp), shape_c, curv_e, ck,
            load_scaled(t0, fz, veh.Fz_front, q_exp), Ct)
        tau = tau + mz
    return tau


def fit_lateral_trail(d: TireData, veh: VehicleParameters, settings: IdentificationSettings,
                      brush: FitResult, lateral: FitResult,
                      verbose: bool = False) -> FitResult | None:
    """Fit the similarity tire's pneumatic trail ``(t0, Ct)`` to the measured aligning moment.

    ``x = (ln t0 / (l/3), Ct)`` with ``l`` the Brush fit's half contact length (``l/3`` is
    the Brush trail at zero slip, Eq. 34), ``Ct`` in :data:`TRAIL_SHAPE_RANGE` started at
    the middle of its domain; the force curve is the lateral fit's (front ``C_alpha``, its
    mu or the log's ``mu_ref``, shape :data:`LATERAL_TIRE_SHAPE`), residual ``tau_a,tot``
    (Eq. 5 sensor or ``tau_a_ref``, the Brush fit's source) in N m, unweighted.
    ``diagnostics['trail']`` says whether the trail is written: the lateral tire is chosen,
    ``Ct`` is determined (95 % interval narrower than :data:`TRAIL_SHAPE_MAX_CI`, not at a
    bound), and the moment residual is :data:`LATERAL_TIRE_MARGIN` below the Brush fit's.

    Returns
    -------
    The fit, or None when the log has no aligning moment (no ``tau_a_ref``, no torques).
    """
    if d.tau is None:
        return None
    z = settings.uncertainty.confidence_z
    l_brush = brush.estimate("tire.l").value
    t_ref = (l_brush if l_brush is not None else veh.tire.l) / 3.0
    c_front = lateral.estimate("lateral_tire.C_alpha_front").value
    if d.mu_ref is not None:
        mu = ca.DM(d.mu_ref)
    else:
        mu = lateral.estimate("lateral_tire.mu").value
    x = ca.SX.sym("x", 2)
    tau_m = lateral_trail_model(d, veh, c_front, mu, t_ref * ca.exp(x[0]), x[1])
    order = np.argsort(d.seg_id, kind="stable")
    res = ca.DM(d.tau[order]) - tau_m[order]
    lo, hi = TRAIL_SHAPE_RANGE
    prob = LeastSquaresProblem(x, res, max_iter=settings.tire.max_iter, verbose=verbose,
                               name="lateral_trail_fit")
    sol = prob.solve(np.array([0.0, 1.5]), np.array([-3.0, lo]), np.array([3.0, hi]),
                     raise_on_failure=False)  # optional: not written unless converged
    n = len(d.tau)
    seg_sorted = d.seg_id[order]
    ranges = []
    for s in np.unique(seg_sorted):
        idx = np.flatnonzero(seg_sorted == s)
        ranges.append((int(idx[0]), int(idx[-1]) + 1))
    cov, _info = covariance(prob.jacobian(sol.x), sol.residuals, ranges,
                            max_lag=int(round(settings.uncertainty.max_lag / 0.05)),
                            clusters=seg_sorted)
    t0_v, ct_v = float(t_ref * np.exp(sol.x[0])), float(sol.x[1])
    ct_sd = float(np.sqrt(cov[1, 1]))
    resid = {"tau_a": rms(sol.residuals)}
    brush_rms = float(brush.residual_rms["tau_a"])
    at_bound = min(ct_v - lo, hi - ct_v) < 1e-4
    determined = bool(not at_bound and 2.0 * z * ct_sd < TRAIL_SHAPE_MAX_CI)
    better = bool(resid["tau_a"] < (1.0 - LATERAL_TIRE_MARGIN) * brush_rms)
    chosen = lateral.diagnostics["family"]["chosen"] == "similarity"
    written = bool(sol.success and chosen and determined and better)
    common = {"z": z, "n_samples": n, "n_segments": d.n_segments, "sol": sol}
    ests = (make_estimate("lateral_tire.trail_front", t0_v, t0_v * np.sqrt(cov[0, 0]), "m",
                          residual_rms=resid["tau_a"], **common),
            make_estimate("lateral_tire.trail_shape_C", ct_v, ct_sd, "-",
                          residual_rms=resid["tau_a"], identifiable=determined, **common,
                          note=f"zero of the trail at the force peak; fitted in [{lo:g}, "
                               f"{hi:g}]"))
    if written:
        verdict = "written to the vehicle file"
    else:
        why = [w for w, bad in (("IPOPT did not converge (status " + sol.status + ")",
                                 not sol.success),
                                ("the Brush is the lateral tire", not chosen),
                                ("Ct is not determined by the data", not determined),
                                ("it does not fit the moment better", not better)) if bad]
        verdict = "not written (" + "; ".join(why) + ")"
    note = (f"similarity trail from the aligning moment ({d.tau_source}): t0 {1000 * t0_v:.1f}"
            f" mm, Ct {ct_v:.3f} +- {ct_sd:.3f}, {resid['tau_a']:.2f} N m RMS against the "
            f"Brush's {brush_rms:.2f} N m (must be {LATERAL_TIRE_MARGIN:.0%} better): "
            f"{verdict}")
    note += "; the sd is conditional on the lateral fit's C_alpha and mu (not propagated)"
    diag = {"trail": {"brush_rms_Nm": brush_rms, "similarity_rms_Nm": resid["tau_a"],
                      "determined": determined, "written": written}}
    log.info("lateral trail fit: %s", note)
    return FitResult("lateral_trail", ests, sol.success, sol.status, sol.iterations,
                     sol.wall_time, resid, n, d.n_segments, (note,), diagnostics=diag)
