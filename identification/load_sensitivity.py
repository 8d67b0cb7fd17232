"""The lateral tire's load sensitivity from cornering under drive and brake.

The similarity lateral tire (:mod:`frictionlab.models.lateral_tire`) is fitted on
steady-state cornering, where the lateral load transfer moves the left and right wheel
loads *against* each other: the axle force and moment then change only to second order
with how a tire's cornering stiffness and trail depend on its load.  Accelerating or
braking in a turn moves both front loads *together* (and both rear loads the other way),
and there a tire whose stiffness and trail grow with the load, as real tires' do, differs
from the fixed-stiffness model to first order: on the Magic-Formula truth the fixed model's
front aligning moment is 5-7 % high while driving (a_x = +1 m/s^2) and 3-5 % low while
braking, and every estimator's mu follows.

With ``turn_accel`` segments (:mod:`frictionlab.identification.segments`) this fit
refits the similarity tire on the steady-state and the turn samples together with two
more parameters (:func:`~frictionlab.models.lateral_tire.load_scaled`, reference the
axle's static wheel load):

1. forces: ``x = (ln C_alpha,f / C_f0, ln C_alpha,r / C_r0, p)``, the Eq. 38 axle forces
   (``Ff``, ``Fr``, in kN) with ``C_alpha (Fz / Fz_axle)^p`` per wheel;
2. moment (when the steady-state fit wrote a trail): ``x = (ln t0 / t0_0, Ct, q)``,
   ``tau_a,tot`` in N m with ``t0 (Fz / Fz_front)^q`` and the forces of step 1.

The exponents are written only when both fits converge and each is determined by the
data (95 % interval narrower than :data:`EXPONENT_MAX_CI`).
"""

from __future__ import annotations

import logging

import casadi as ca
import numpy as np

from frictionlab.identification.common import make_estimate, rms
from frictionlab.identification.lsq import LeastSquaresProblem, covariance
from frictionlab.identification.results import FitResult
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.identification.tire import (
    LATERAL_TIRE_SHAPE,
    TRAIL_SHAPE_RANGE,
    TireData,
    lateral_tire_model,
    lateral_trail_model,
)
from frictionlab.models.parameters import VehicleParameters

log = logging.getLogger(__name__)

STIFFNESS_EXPONENT_RANGE = (-1.0, 2.0)
"""IPOPT bounds of the cornering-stiffness load exponent ``p`` [-]."""

TRAIL_EXPONENT_RANGE = (-1.0, 3.0)
"""IPOPT bounds of the trail load exponent ``q`` [-]."""

EXPONENT_MAX_CI = 1.0
"""Widest 95 % interval of an exponent [-] for it to count as determined by the data."""


def _segment_ranges(seg_id: np.ndarray, blocks: int) -> tuple[np.ndarray, list]:
    order = np.argsort(seg_id, kind="stable")
    seg_sorted = seg_id[order]
    n = len(seg_id)
    ranges = []
    for k in range(blocks):
        for s in np.unique(seg_sorted):
            idx = np.flatnonzero(seg_sorted == s)
            ranges.append((k * n + int(idx[0]), k * n + int(idx[-1]) + 1))
    return order, ranges


def _cov(prob, sol, ranges, seg_sorted, blocks, settings):
    cov, _ = covariance(prob.jacobian(sol.x), sol.residuals, ranges,
                        max_lag=int(round(settings.uncertainty.max_lag / 0.05)),
                        clusters=np.tile(seg_sorted, blocks))
    return cov


def fit_load_sensitivity(d: TireData, n_turn_segments: int, veh: VehicleParameters,
                         settings: IdentificationSettings, lateral: FitResult,
                         trail: FitResult | None, verbose: bool = False) -> FitResult:
    """Refit the similarity tire with load exponents (see the module notes).

    Parameters
    ----------
    d : tire-fit samples of the steady-state *and* the ``turn_accel`` segments
    n_turn_segments : how many of ``d``'s segments are ``turn_accel`` ones (for the note)
    veh : the vehicle so far (K(mu) map for the slip stiffness)
    settings : identification settings (interval level, IPOPT iterations)
    lateral : the steady-state similarity fit (start values, its mu if it fitted one)
    trail : the steady-state trail fit when it wrote a trail, else None

    Returns
    -------
    FitResult
        ``lateral_tire.C_alpha_front``, ``C_alpha_rear``, ``stiffness_load_exponent`` and,
        with a trail, ``trail_front``, ``trail_shape_C``, ``trail_load_exponent``;
        ``diagnostics['load_sensitivity']['written']`` says whether they replace the
        steady-state values.
    """
    z = settings.uncertainty.confidence_z
    c_f0 = lateral.estimate("lateral_tire.C_alpha_front").value
    c_r0 = lateral.estimate("lateral_tire.C_alpha_rear").value
    est_mu = d.mu_ref is None
    shape_c, curv_e = LATERAL_TIRE_SHAPE
    n = len(d.Ff)
    order, ranges2 = _segment_ranges(d.seg_id, 2)
    seg_sorted = d.seg_id[order]
    common = {"z": z, "n_samples": n, "n_segments": d.n_segments}

    # 1. forces: C_alpha front and rear with the stiffness load exponent p (and mu, refitted
    # too when the logs have no mu_ref: p and mu both shape how the axle saturates)
    x = ca.SX.sym("x", 4 if est_mu else 3)
    c_f, c_r = c_f0 * ca.exp(x[0]), c_r0 * ca.exp(x[1])
    if est_mu:
        mu0 = lateral.estimate("lateral_tire.mu").value
        mu = mu0 * ca.exp(x[3])
    else:
        mu = ca.DM(d.mu_ref)
    ff_m, fr_m = lateral_tire_model(d, veh, c_f, c_r, shape_c, curv_e, mu, load_exponent=x[2])
    res = ca.vertcat((ca.DM(d.Ff[order]) - ff_m[order]) / 1000.0,
                     (ca.DM(d.Fr[order]) - fr_m[order]) / 1000.0)
    prob = LeastSquaresProblem(x, res, max_iter=settings.tire.max_iter, verbose=verbose,
                               name="lateral_load_sensitivity_fit")
    lo, hi = STIFFNESS_EXPONENT_RANGE
    mu_box = [np.log(0.5), np.log(2.0)] if est_mu else [[], []]
    sol = prob.solve(np.zeros(x.numel()), np.hstack([-3.0, -3.0, lo, mu_box[0]]),
                     np.hstack([3.0, 3.0, hi, mu_box[1]]), raise_on_failure=False)
    cov = _cov(prob, sol, ranges2, seg_sorted, 2, settings)
    cf_v, cr_v, p_v = c_f0 * np.exp(sol.x[0]), c_r0 * np.exp(sol.x[1]), float(sol.x[2])
    mu = float(mu0 * np.exp(sol.x[3])) if est_mu else mu
    p_sd = float(np.sqrt(cov[2, 2]))
    resid = {"Ff": rms(1000.0 * sol.residuals[:n]), "Fr": rms(1000.0 * sol.residuals[n:])}
    p_ok = bool(sol.success and 2.0 * z * p_sd < EXPONENT_MAX_CI
                and min(p_v - lo, hi - p_v) > 1e-4)
    ests = [make_estimate("lateral_tire.C_alpha_front", cf_v, cf_v * np.sqrt(cov[0, 0]),
                          "N/rad", residual_rms=resid["Ff"], sol=sol, **common,
                          note="refitted with the load exponent"),
            make_estimate("lateral_tire.C_alpha_rear", cr_v, cr_v * np.sqrt(cov[1, 1]),
                          "N/rad", residual_rms=resid["Fr"], sol=sol, **common,
                          note="refitted with the load exponent"),
            make_estimate("lateral_tire.stiffness_load_exponent", p_v, p_sd, "-",
                          residual_rms=float(np.sqrt(0.5 * (resid["Ff"] ** 2
                                                            + resid["Fr"] ** 2))),
                          sol=sol, identifiable=p_ok, **common,
                          note="C_alpha (Fz / Fz_axle)^p per wheel")]
    ok = p_ok
    parts = [f"stiffness load exponent p {p_v:.3f} +- {p_sd:.3f} (C_alpha {cf_v:.0f} / "
             f"{cr_v:.0f} N/rad)"]

    # 2. the moment: t0, Ct and the trail load exponent q, with the forces of step 1
    if trail is not None:
        t0_0 = trail.estimate("lateral_tire.trail_front").value
        ct_0 = trail.estimate("lateral_tire.trail_shape_C").value
        y = ca.SX.sym("y", 3)
        tau_m = lateral_trail_model(d, veh, cf_v, mu, t0_0 * ca.exp(y[0]), y[1],
                                    load_exponents=(p_v, y[2]))
        order1, ranges1 = _segment_ranges(d.seg_id, 1)
        res_t = ca.DM(d.tau[order1]) - tau_m[order1]
        prob_t = LeastSquaresProblem(y, res_t, max_iter=settings.tire.max_iter,
                                     verbose=verbose, name="lateral_trail_load_fit")
        ct_lo, ct_hi = TRAIL_SHAPE_RANGE
        q_lo, q_hi = TRAIL_EXPONENT_RANGE
        sol_t = prob_t.solve(np.array([0.0, ct_0, 0.0]), np.array([-3.0, ct_lo, q_lo]),
                             np.array([3.0, ct_hi, q_hi]), raise_on_failure=False)
        cov_t = _cov(prob_t, sol_t, ranges1, seg_sorted, 1, settings)
        t0_v, ct_v, q_v = (float(t0_0 * np.exp(sol_t.x[0])), float(sol_t.x[1]),
                           float(sol_t.x[2]))
        q_sd = float(np.sqrt(cov_t[2, 2]))
        resid["tau_a"] = rms(sol_t.residuals)
        q_ok = bool(sol_t.success and 2.0 * z * q_sd < EXPONENT_MAX_CI
                    and min(q_v - q_lo, q_hi - q_v) > 1e-4
                    and min(ct_v - ct_lo, ct_hi - ct_v) > 1e-4)
        ests += [make_estimate("lateral_tire.trail_front", t0_v,
                               t0_v * np.sqrt(cov_t[0, 0]), "m", residual_rms=resid["tau_a"],
                               sol=sol_t, **common, note="refitted with the load exponent"),
                 make_estimate("lateral_tire.trail_shape_C", ct_v, float(np.sqrt(cov_t[1, 1])),
                               "-", residual_rms=resid["tau_a"], sol=sol_t, **common,
                               note="refitted with the load exponent"),
                 make_estimate("lateral_tire.trail_load_exponent", q_v, q_sd, "-",
                               residual_rms=resid["tau_a"], sol=sol_t, identifiable=q_ok,
                               **common, note="t0 (Fz / Fz_front)^q per front wheel")]
        ok = ok and q_ok
        parts.append(f"trail load exponent q {q_v:.3f} +- {q_sd:.3f} (t0 {1000 * t0_v:.1f} "
                     f"mm, Ct {ct_v:.3f}), {resid['tau_a']:.2f} N m RMS")
    verdict = ("written to the vehicle file" if ok else
               "not written (an exponent is not determined by the data or a fit did not "
               "converge; the steady-state values are kept)")
    note = (f"lateral tire load sensitivity from {n_turn_segments} turn segment(s) under "
            f"drive or brake with the steady-state ones: " + "; ".join(parts)
            + f": {verdict}")
    log.info("%s", note)
    return FitResult("lateral_load_sensitivity", tuple(ests), sol.success, sol.status,
                     sol.iterations, sol.wall_time, resid, n, d.n_segments, (note,),
                     diagnostics={"load_sensitivity": {"written": ok, "p": p_v,
                                                       "p_sd": p_sd}})


__all__ = ["EXPONENT_MAX_CI", "fit_load_sensitivity"]
