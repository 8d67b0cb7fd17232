"""Benchmark: IPOPT (CasADi exact derivatives) vs scipy least_squares (finite differences).

Two problems on simulated ``test_truth`` logs, each solved by both tools with the
*identical* objective (the same CasADi residual Function, the same weights, the same
starting point):

1. steady-state tire (cp, l at mu_ref): the residuals of the final stage of
   :func:`frictionlab.identification.tire.fit_tire` (weights and slip-noise terms fixed
   to that stage's);
2. steering output error (J_eff, b_eff, k, tau_f) on one transient segment:

   - IPOPT, multiple shooting (the production formulation: 4 parameters + the shooting
     states, continuity as equality constraints);
   - scipy, single shooting (4 parameters + the 2 initial states; the same optimum, since
     the multiple-shooting optimum is continuous);
   - scipy, the same multiple-shooting variables: ``least_squares`` has no equality
     constraints, so the continuity defects are appended as residuals with a large
     weight (a penalty formulation; its optimum differs from the constrained one by
     O(1/weight^2), reported).  Dense 2-point differences, and with ``jac_sparsity``
     (scipy's grouped differences, given CasADi's sparsity pattern) as the fairest FD.

Timing: IPOPT ``build_s`` = building the SX/MX Functions, the Gauss-Newton Hessian and
the nlpsol object (done once per fit); ``solve_s`` = the IPOPT call only (best of
``REPEAT``).  scipy ``wall_s`` = the whole ``least_squares`` call (best of ``REPEAT``);
its residual Function is built beforehand and not timed (it is IPOPT's own).
IPOPT is run with three Hessians: Gauss-Newton ``J^T J`` (production), CasADi's exact
Hessian, IPOPT's L-BFGS.  Prints JSON.

    python bench/identification.py
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import csc_matrix

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from identification_support import BASE, truth_log  # noqa: E402

from frictionlab.config import load_dataclass, load_vehicle, resolve_config  # noqa: E402
from frictionlab.identification.segments import detect_segments  # noqa: E402
from frictionlab.identification.settings import IdentificationSettings  # noqa: E402
from frictionlab.identification.steering import (  # noqa: E402
    _rk4_step,
    fit_equation_error,
    fit_output_error,
    input_midpoints,
    output_error_problem,
    steering_segments,
)
from frictionlab.identification.tire import (  # noqa: E402
    fit_tire,
    tire_data,
    tire_model,
    tire_problem,
)

REPEAT = 3
HESSIANS = ("gauss-newton", "exact", "limited-memory")
PENALTY = 1.0e4
"""Weight of the continuity defects (rad, rad/s, divided by 1e-3 like the residuals)."""


DENSE_MAX_NFEV = 25
"""Cap on scipy's iterations for the dense multiple-shooting case (it runs for many minutes
otherwise)."""
SPARSE_MAX_NFEV = 200
"""Cap for the sparse-difference multiple-shooting case (the penalty form is ill-conditioned
and creeps for many minutes at the tolerances used)."""


def _best(fn, repeat: int = REPEAT):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _scipy(fun, z0, repeat: int = REPEAT, **kw):
    n_ev = [0]

    def counted(z):
        n_ev[0] += 1
        return fun(z)

    def run():
        n_ev[0] = 0
        return least_squares(counted, z0, method="trf", xtol=1e-14, ftol=1e-14, gtol=1e-14,
                             **kw)

    wall, ls = _best(run, repeat)
    return wall, ls, n_ev[0]


def _rel(a: dict, b: dict) -> dict:
    return {k: float(abs(a[k] / b[k] - 1.0)) for k in a}


def tire_bench(s: IdentificationSettings, veh) -> dict:
    """Steady-state tire problem (x = ln cp/cp0, ln l/l0; mu = mu_ref)."""
    lg = truth_log("steady_state")
    d = tire_data([lg], detect_segments(lg, veh, s).of("steady_state"), veh, s)
    fr = fit_tire(d, veh, s)
    wts = fr.plot_data["lsq_weights"]
    w = np.array([wts["Ff"], wts["Fr"], wts["tau_a"]])
    x = ca.SX.sym("x", 2)
    cp0, l0 = veh.tire.cp, veh.tire.l
    ff, frr, tau = tire_model(d, veh, cp0 * ca.exp(x[0]), l0 * ca.exp(x[1]), ca.DM(d.mu_ref))
    wsym = ca.SX.sym("w", 3)
    c = fr.plot_data["slip_noise_terms"]  # production's errors-in-variables terms
    res = ca.vertcat((ca.DM(d.Ff) - ff + c["Ff"]) / wsym[0],
                     (ca.DM(d.Fr) - frr + c["Fr"]) / wsym[1],
                     (ca.DM(d.tau) - tau + c["tau_a"]) / wsym[2])
    out: dict = {"n_residuals": int(res.numel()), "n_variables": 2,
                 "weights_N_N_Nm": w.tolist(), "ipopt": {}}
    ref = None
    for h in HESSIANS:
        t0 = time.perf_counter()
        prob = tire_problem(x, res, wsym, 200, hessian=h)
        build = time.perf_counter() - t0
        solve, sol = _best(lambda prob=prob: prob.solve(np.zeros(2), [-3.0] * 2, [3.0] * 2,
                                                        p=w, raise_on_failure=False))
        vals = {"cp": cp0 * float(np.exp(sol.x[0])), "l": l0 * float(np.exp(sol.x[1]))}
        ref = ref or vals
        out["ipopt"][h] = {**vals, "build_s": build, "solve_s": solve,
                           "iterations": sol.iterations, "n_f": sol.n_eval,
                           "n_grad": sol.n_jac, "status": sol.status,
                           "rel_diff_to_gauss_newton": _rel(vals, ref)}
    rf = prob.residual_function()
    wall, ls, nfev = _scipy(lambda z: np.asarray(rf(z, w)).ravel(), np.zeros(2),
                            jac="2-point")
    vals = {"cp": cp0 * float(np.exp(ls.x[0])), "l": l0 * float(np.exp(ls.x[1]))}
    out["scipy_fd"] = {**vals, "wall_s": wall, "n_f": nfev, "status": int(ls.status)}
    out["rel_diff_scipy_vs_ipopt"] = _rel(vals, ref)
    gn = out["ipopt"]["gauss-newton"]
    out["speedup_ipopt_gn_solve_vs_scipy"] = wall / gn["solve_s"]
    out["speedup_ipopt_gn_build_plus_solve_vs_scipy"] = wall / (gn["solve_s"] + gn["build_s"])
    return out


def steering_bench(s: IdentificationSettings, veh) -> dict:
    """Steering output-error problem on the first transient segment."""
    lg = truth_log("steering_transient")
    seg = detect_segments(lg, veh, s).of("transient")[:1]
    ss = steering_segments([lg], seg, veh, s)
    ee = fit_equation_error(ss, veh, s)
    oe_fit = fit_output_error(ss, veh, s, ee)
    names = ["J_eff", "b_eff", "k", "coulomb_friction"]
    p0 = np.array([veh.steering.J_eff, veh.steering.b_eff, veh.steering.k, 1.0])

    def values(z):
        return dict(zip(names, [p0[0] * np.exp(z[0]), p0[1] * np.exp(z[1]),
                                p0[2] * np.exp(z[2]), z[3]], strict=True))

    out: dict = {"n_samples": len(ss[0].t), "ipopt_multiple_shooting": {}}
    ref = None
    for h in HESSIANS:
        t0 = time.perf_counter()
        oe = output_error_problem(ss, veh, s, ee, hessian=h)
        build = time.perf_counter() - t0
        solve, sol = _best(lambda oe=oe: oe.problem.solve(oe.w0, oe.lbw, oe.ubw,
                                                            raise_on_failure=False))
        vals = {k: float(v) for k, v in values(sol.x).items()}
        ref = ref or vals
        out["ipopt_multiple_shooting"][h] = {
            **vals, "build_s": build, "solve_s": solve, "iterations": sol.iterations,
            "n_f": sol.n_eval, "n_grad": sol.n_jac, "status": sol.status,
            "rel_diff_to_gauss_newton": _rel(vals, ref)}
        if h == "gauss-newton":
            gn = oe
    out["n_variables_multiple_shooting"] = gn.problem.n_x
    out["n_constraints_multiple_shooting"] = gn.problem.n_g
    out["production_fit_equals_bench_gn"] = _rel(
        {k: e.value for k, e in zip(names, oe_fit.estimates, strict=True)}, ref)
    # -- scipy, single shooting: z = (x_p, delta0, delta_dot0), the same residuals.
    st = ss[0]
    m = gn.samples_per_interval
    ns = ((len(st.t) - 1) // m) * m + 1
    sim = _rk4_step(s.steering.coulomb_width).mapaccum("sim", ns - 1)
    z = ca.MX.sym("z", 6)
    prm = ca.vertcat(p0[0] * ca.exp(z[0]), p0[1] * ca.exp(z[1]), p0[2] * ca.exp(z[2]), z[3])
    X = sim(z[4:6], ca.DM(st.tau_in[:ns - 1]).T,  # noqa: N806
            ca.DM(input_midpoints(st.tau_in[:ns])).T, ca.DM(st.tau_in[1:ns]).T, prm, st.dt)
    pred = ca.vertcat(z[4], X[0, :].T)
    rf_ss = ca.Function("r_ss", [z], [(pred - ca.DM(st.delta[:ns])) / 1e-3]).expand()
    z0 = np.r_[gn.w0[:4], st.delta[0], st.delta_dot[0]]
    wall, ls, nfev = _scipy(lambda zz: np.asarray(rf_ss(zz)).ravel(), z0, jac="2-point")
    vals = {k: float(v) for k, v in values(ls.x).items()}
    out["scipy_fd_single_shooting"] = {**vals, "n_variables": 6, "wall_s": wall, "n_f": nfev,
                                       "status": int(ls.status),
                                       "rel_diff_to_ipopt": _rel(vals, ref)}
    # -- scipy on the multiple-shooting variables: defects as penalty residuals.
    rf, gf = gn.problem.residual_function(), gn.problem.constraint_function()
    pen = ca.Function("r_pen", [rf.mx_in(0)], [ca.vertcat(
        rf(rf.mx_in(0), np.zeros(0)), PENALTY * gf(rf.mx_in(0), np.zeros(0)) / 1e-3)])
    jac_sp = ca.Function("Jpen", [pen.mx_in(0)], [ca.jacobian(
        pen(pen.mx_in(0)), pen.mx_in(0))]).sparsity_out(0)
    rows, cols = jac_sp.get_triplet()
    pattern = csc_matrix((np.ones(len(rows)), (rows, cols)), shape=jac_sp.shape)
    # The dense case costs n_variables + 1 residual evaluations per Jacobian: it is capped
    # at DENSE_MAX_NFEV evaluations and reported with its status (0 = stopped by the cap).
    for tag, kw in (("dense", {"repeat": 1, "max_nfev": DENSE_MAX_NFEV}),
                    ("jac_sparsity", {"repeat": 1, "max_nfev": SPARSE_MAX_NFEV,
                                      "jac_sparsity": pattern})):
        wall, ls, nfev = _scipy(lambda ww: np.asarray(pen(ww)).ravel(), gn.w0, jac="2-point",
                                **kw)
        vals = {k: float(v) for k, v in values(ls.x).items()}
        defect = float(np.max(np.abs(np.asarray(gf(ls.x, np.zeros(0))))))
        out[f"scipy_fd_multiple_shooting_penalty_{tag}"] = {
            **vals, "n_variables": gn.problem.n_x, "penalty_weight": PENALTY, "wall_s": wall,
            "n_f": nfev, "status": int(ls.status), "max_defect": defect,
            "rel_diff_to_ipopt": _rel(vals, ref)}
    ip = out["ipopt_multiple_shooting"]["gauss-newton"]
    out["speedup_ipopt_gn_solve"] = {
        k: out[k]["wall_s"] / ip["solve_s"] for k in out if k.startswith("scipy")}
    out["speedup_ipopt_gn_build_plus_solve"] = {
        k: out[k]["wall_s"] / (ip["solve_s"] + ip["build_s"]) for k in out
        if k.startswith("scipy")}
    return out


def main() -> None:
    s = load_dataclass(resolve_config("default", "identification"), IdentificationSettings)
    veh = load_vehicle(BASE)
    out = {"timing": "IPOPT build_s once per fit, solve_s = IPOPT call; scipy wall_s = whole "
                     f"least_squares call; best of {REPEAT} (dense multiple-shooting scipy: 1 run)",
           "steady_state_tire": tire_bench(s, veh),
           "steering_output_error": steering_bench(s, veh)}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
