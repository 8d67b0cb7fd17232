"""Longitudinal identification: slip stiffness K (Eq. 29) and coast-down (Eqs. 27-28).

K is the *initial slope* of a tire curve: the driven-axle force
``F = m ax + f_r m g + rho CdA vx^2/2 + m g sin(grade) + (rotating masses)`` is fitted by
the curve of one family (``curve``, :data:`frictionlab.models.longitudinal.STIFFNESS_CURVES`)
with K as the unknown, per-wheel loads with longitudinal load transfer and mu from
``mu_ref``: the Brush curve (Eq. 34, alpha = 0, ``C_kappa = K``) or the Magic-Formula
similarity curve (slip stiffness proportional to the load).  The runtime inverts the map
on the secant of the same curve at the slip its RLS sees, so K means the same in both.
A plain secant ``F/kappa`` would be ~12 % low at 1 % slip on a Brush tire on concrete.

Coast-down: ``(m + 4 J_w/R^2) ax = -(f_r m g + rho CdA vx^2/2) - m g sin(grade)``, linear in
``(f_r, CdA)``, fitted on the straight, undriven, decelerating segments.
"""

from __future__ import annotations

import logging

import casadi as ca
import numpy as np

from frictionlab.identification.common import make_estimate, rms
from frictionlab.identification.lsq import covariance, solve_least_squares
from frictionlab.identification.preprocess import lowpass, sample_time, wheel_loads
from frictionlab.identification.results import FitResult
from frictionlab.identification.segments import Segment, driven_wheels
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.io.record import Log
from frictionlab.models.longitudinal import longitudinal_tire_force, mu_from_stiffness
from frictionlab.models.parameters import GRAVITY, VehicleParameters

log = logging.getLogger(__name__)


def _signals(lg: Log, veh: VehicleParameters, settings: IdentificationSettings):
    fs = settings.filters
    dt = sample_time(lg.t, lg.source)

    def lp(n):
        return lowpass(np.asarray(lg[n]), dt, fs.lowpass_hz, fs.lowpass_order)

    vx, ax = lp("vx"), lp("ax")
    grade = np.asarray(lg["grade"]) if "grade" in lg else np.zeros_like(vx)
    om = {w: lp(f"omega_{w}") for w in ("fl", "fr", "rl", "rr")}
    return dt, vx, ax, grade, om


def fit_coast_down(logs: list[Log], segments: list[Segment], veh: VehicleParameters,
                   settings: IdentificationSettings, verbose: bool = False) -> FitResult:
    """Rolling resistance ``f_r`` and drag area ``CdA`` from coast-down segments."""
    z = settings.uncertainty.confidence_z
    m, R = veh.mass, veh.wheel_radius  # noqa: N806
    m_eff = m + 4.0 * settings.longitudinal.wheel_inertia / R**2
    rho = veh.longitudinal.air_density
    x = ca.SX.sym("x", 2)
    fr0, cda0 = 0.01, 1.0
    f_r, cda = fr0 * x[0], cda0 * x[1]
    res, ranges, vxs, axs, n0 = [], [], [], [], 0
    dt = 0.01
    for seg in segments:
        lg = logs[seg.log_index]
        dt, vx, ax, grade, _ = _signals(lg, veh, settings)
        sl = slice(seg.start, seg.stop)
        v, a, gr = vx[sl], ax[sl], grade[sl]
        pred = -(f_r * m * GRAVITY + 0.5 * rho * cda * ca.DM(v * np.abs(v))) / m_eff \
            - GRAVITY * ca.DM(np.sin(gr))
        res.append((ca.DM(a) - pred) / 0.05)
        ranges.append((n0, n0 + len(v)))
        n0 += len(v)
        vxs.append(v)
        axs.append(a)
    r = ca.vertcat(*res)
    sol = solve_least_squares(x, r, [1.0, 0.7], [0.0, 0.0], [20.0, 20.0],
                              max_iter=settings.longitudinal.max_iter, verbose=verbose,
                              name="coast_down")
    Jm = np.asarray(ca.Function("J", [x], [ca.jacobian(r, x)])(sol.x))  # noqa: N806
    cov, _ = covariance(Jm, sol.residuals, ranges,
                        max_lag=int(round(settings.uncertainty.max_lag / dt)))
    rr = rms(sol.residuals) * 0.05
    ests = (make_estimate("longitudinal.rolling_resistance", sol.x[0] * fr0,
                          fr0 * np.sqrt(cov[0, 0]), "-", z, n0, len(segments), rr, sol),
            make_estimate("longitudinal.drag_area", sol.x[1] * cda0, cda0 * np.sqrt(cov[1, 1]),
                          "m^2", z, n0, len(segments), rr, sol))
    notes = [f"coast-down equation error on ax; effective mass m + 4 J_w/R^2 = {m_eff:.1f} kg "
             f"(wheel_inertia {settings.longitudinal.wheel_inertia:g} kg m^2)"]
    plot = {"vx": np.concatenate(vxs), "ax": np.concatenate(axs),
            "ax_model": np.asarray(ca.Function("p", [x], [r])(sol.x)).ravel() * -0.05
            + np.concatenate(axs)}
    scl = np.diag([fr0, cda0])
    return FitResult("coast_down", ests, sol.success, sol.status, sol.iterations,
                     sol.wall_time, {"ax": rr}, n0, len(segments), tuple(notes), plot,
                     covariance=scl @ cov @ scl)


def fit_stiffness(lg: Log, segments: list[Segment], veh: VehicleParameters,
                  settings: IdentificationSettings, rolling_resistance: float,
                  drag_area: float, verbose: bool = False,
                  resistance_cov: np.ndarray | None = None,
                  curve: str = "brush") -> FitResult:
    """Longitudinal slip stiffness K [N] of one log (one surface) from small-slip segments.

    ``curve`` is the tire family through which K gives ``Fx(kappa)``
    (:func:`frictionlab.models.longitudinal.longitudinal_tire_force`; K at the static load
    of a driven tire).  The fit's ``residuals["Fx"]`` [N] and ``n_samples`` compare the
    families on the same data (:func:`frictionlab.identification.api.identify`).

    ``rolling_resistance`` and ``drag_area`` enter the driven force as known values.
    When they are estimates (coast-down) with covariance ``resistance_cov`` (2x2, of
    ``(f_r, CdA)``), their uncertainty is propagated into K (two-step / Murphy-Topel
    correction): ``dx/dtheta = -(J^T J)^-1 J^T J_theta`` and
    ``cov_x += (dx/dtheta) cov_theta (dx/dtheta)^T`` (independent logs, so no cross
    term).  Without it, K's interval would treat f_r and CdA as exact.
    """
    z = settings.uncertainty.confidence_z
    m, R = veh.mass, veh.wheel_radius  # noqa: N806
    rho = veh.longitudinal.air_density
    drv = driven_wheels(veh)
    fz_static = {"fl": veh.Fz_front, "fr": veh.Fz_front, "rl": veh.Fz_rear, "rr": veh.Fz_rear}
    undriven = [w for w in ("fl", "fr", "rl", "rr") if w not in drv]
    Jw = settings.longitudinal.wheel_inertia  # noqa: N806
    smap = veh.longitudinal.stiffness_map
    mus, Ks = [p.mu for p in smap], [p.K for p in smap]  # noqa: N806
    K0 = float(np.interp(float(np.mean(lg["mu_ref"])) if "mu_ref" in lg else 1.0, mus, Ks))  # noqa: N806
    x = ca.SX.sym("x")
    K = K0 * ca.exp(x)  # noqa: N806
    res, ranges, n0 = [], [], 0
    jth = []  # d residual / d (f_r, CdA), per sample
    dt, vx, ax, grade, om = _signals(lg, veh, settings)
    kap_all, f_all = [], []
    for seg in segments:
        sl = slice(seg.start, seg.stop)
        v, a, gr = vx[sl], ax[sl], grade[sl]
        if undriven:
            # The undriven wheels roll with the small slip of their own spin-up force
            # Fx = -J_w ax / R^2, i.e. kappa_u = Fx / K: correct their speed for it.
            kap_u = -Jw * a / R**2 / K
            vref = ca.DM(np.mean([om[w][sl] for w in undriven], axis=0) * R) / (1.0 + kap_u)
        else:
            vref = ca.DM(v)
        loads = wheel_loads(veh, a, np.zeros_like(a), True)
        # driven force: body balance (Eq. 27) plus the undriven wheels' spin-up torque
        F = (m * a + rolling_resistance * m * GRAVITY + 0.5 * rho * drag_area * v * np.abs(v)  # noqa: N806
             + m * GRAVITY * np.sin(gr) + len(undriven) * Jw * a / R**2)
        if "mu_ref" in lg:
            mu = ca.DM(np.asarray(lg["mu_ref"])[sl])
        else:
            mu = mu_from_stiffness(K, mus, Ks)
        model = 0.0
        for w in drv:
            kap = (ca.DM(om[w][sl] * R) - vref) / ca.fmax(vref, 1.0)
            fx = longitudinal_tire_force(kap, mu, ca.DM(loads[w]), K, fz_static[w], curve)
            model = model + fx
            kap_all.append(ca.Function("k", [x], [kap]))
        res.append((ca.DM(F) - model) / 100.0)
        jth.append(np.column_stack([np.full(len(v), m * GRAVITY), 0.5 * rho * v * np.abs(v)])
                   / 100.0)
        f_all.append(F)
        ranges.append((n0, n0 + len(v)))
        n0 += len(v)
    r = ca.vertcat(*res)
    sol = solve_least_squares(x, r, [0.0], [-3.0], [3.0],
                              max_iter=settings.longitudinal.max_iter, verbose=verbose,
                              name="longitudinal_stiffness")
    Jm = np.asarray(ca.Function("J", [x], [ca.jacobian(r, x)])(sol.x))  # noqa: N806
    cov, _ = covariance(Jm, sol.residuals, ranges,
                        max_lag=int(round(settings.uncertainty.max_lag / dt)))
    plug_in_std = 0.0
    if resistance_cov is not None:
        dx_dth = -np.linalg.pinv(Jm.T @ Jm) @ (Jm.T @ np.vstack(jth))
        extra = dx_dth @ np.asarray(resistance_cov, float) @ dx_dth.T
        plug_in_std = float(np.sqrt(max(extra[0, 0], 0.0)))
        cov = cov + extra
    Kv = K0 * float(np.exp(sol.x[0]))  # noqa: N806
    rr = rms(sol.residuals) * 100.0
    mu_txt = (f"mu_ref {float(np.mean(lg['mu_ref'])):.3f}" if "mu_ref" in lg
              else "mu tied to K by the base K(mu) map (no mu_ref)")
    if resistance_cov is not None:
        mu_txt += (f"; interval includes the coast-down uncertainty of f_r and CdA "
                   f"({100 * plug_in_std:.2f} % of K, 1 sigma)")
    mu_val = float(np.mean(lg["mu_ref"])) if "mu_ref" in lg else float(
        mu_from_stiffness(Kv, mus, Ks))
    est = make_estimate("longitudinal.K", Kv, Kv * float(np.sqrt(cov[0, 0])), "N", z, n0,
                        len(segments), rr, sol,
                        note=f"initial slope of the {curve} Fx(kappa) curve at the static "
                             f"load, {mu_txt}")
    kap_num = [np.asarray(f(sol.x)).ravel() for f in kap_all]
    kap_mean = np.concatenate([np.mean(kap_num[i * len(drv):(i + 1) * len(drv)], axis=0)
                               for i in range(len(segments))])
    F_all = np.concatenate(f_all)  # noqa: N806
    pred = F_all - np.asarray(ca.Function("p", [x], [r])(sol.x)).ravel() * 100.0
    plot = {"kappa": kap_mean, "F_meas": F_all, "F_model": pred, "K": Kv}
    return FitResult(f"longitudinal_stiffness[{lg.source.name if lg.source else 'log'}]",
                     (est,), sol.success, sol.status, sol.iterations, sol.wall_time,
                     {"Fx": rr}, n0, len(segments), (mu_txt,), {**plot, "mu": mu_val})
