"""Benchmark: IPOPT (CasADi exact derivatives) vs scipy least_squares (finite differences).

Same steady-state tire problem (cp, l at fixed mu, residuals of Eq. 38 forces and the
aligning moment) and same steering output-error problem (J_eff, b_eff, k, tau_f) on
simulated test_truth logs.  scipy minimises the same weighted residuals, evaluated by
the same compiled CasADi Functions, with a 2-point finite-difference Jacobian; the
output-error problem is single shooting for scipy (it has no equality constraints) and
multiple shooting for IPOPT.  Prints JSON.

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

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_identification_support import BASE, truth_log  # noqa: E402

from frictionlab.config import load_dataclass, load_vehicle, resolve_config  # noqa: E402
from frictionlab.identification.segments import detect_segments  # noqa: E402
from frictionlab.identification.settings import IdentificationSettings  # noqa: E402
from frictionlab.identification.steering import (  # noqa: E402
    _rk4_step,
    fit_equation_error,
    fit_output_error,
    steering_segments,
)
from frictionlab.identification.tire import fit_tire, tire_data, tire_model  # noqa: E402


def main() -> None:
    s = load_dataclass(resolve_config("default", "identification"), IdentificationSettings)
    veh = load_vehicle(BASE)
    out = {}
    # ---- steady-state tire problem
    lg = truth_log("steady_state_test")
    segs = detect_segments(lg, veh, s).of("steady_state")
    d = tire_data([lg], segs, veh, s)
    t0 = time.perf_counter()
    fr = fit_tire(d, veh, s)
    t_ip = time.perf_counter() - t0
    x = ca.SX.sym("x", 2)
    ff, frr, tau = tire_model(d, veh, veh.tire.cp * ca.exp(x[0]), veh.tire.l * ca.exp(x[1]),
                              ca.DM(d.mu_ref))
    sc = fr.residual_rms
    res = ca.vertcat((ca.DM(d.Ff) - ff) / sc["Ff"], (ca.DM(d.Fr) - frr) / sc["Fr"],
                     (ca.DM(d.tau) - tau) / sc["tau_a"])
    rf = ca.Function("r", [x], [res])
    n_ev = [0]

    def fun(z):
        n_ev[0] += 1
        return np.asarray(rf(z)).ravel()

    t0 = time.perf_counter()
    ls = least_squares(fun, np.zeros(2), jac="2-point", method="trf", xtol=1e-12,
                       ftol=1e-12, gtol=1e-12)
    t_sp = time.perf_counter() - t0
    cp_sp, l_sp = veh.tire.cp * np.exp(ls.x[0]), veh.tire.l * np.exp(ls.x[1])
    cp_ip, l_ip = fr.estimate("tire.cp").value, fr.estimate("tire.l").value
    out["steady_state_tire"] = {
        "n_residuals": int(res.numel()),
        "ipopt": {"cp": cp_ip, "l": l_ip, "wall_s": t_ip, "iterations": fr.iterations,
                  "note": "wall time includes two re-weighting stages"},
        "scipy_fd": {"cp": cp_sp, "l": l_sp, "wall_s": t_sp, "nfev": n_ev[0],
                     "status": int(ls.status)},
        "rel_diff": {"cp": abs(cp_sp / cp_ip - 1), "l": abs(l_sp / l_ip - 1)}}
    # ---- steering output error
    lg = truth_log("steering_transient")
    seg = detect_segments(lg, veh, s).of("transient")[:1]
    ss = steering_segments([lg], seg, veh, s)
    ee = fit_equation_error(ss, veh, s)
    t0 = time.perf_counter()
    oe = fit_output_error(ss, veh, s, ee)
    t_ip = time.perf_counter() - t0
    st = ss[0]
    step = _rk4_step(s.steering.coulomb_width)
    n = len(st.t)
    sim = step.mapaccum("sim", n - 1)
    p0 = np.array([veh.steering.J_eff, veh.steering.b_eff, veh.steering.k, 1.0])
    z = ca.MX.sym("z", 6)  # ln J/J0, ln b/b0, ln k/k0, tau_f, delta0, delta_dot0
    prm = ca.vertcat(p0[0] * ca.exp(z[0]), p0[1] * ca.exp(z[1]), p0[2] * ca.exp(z[2]), z[3])
    X = sim(z[4:6], ca.DM(st.tau_in[:-1]).T, ca.DM(st.tau_in[1:]).T, prm, st.dt)  # noqa: N806
    pred = ca.vertcat(z[4], X[0, :].T)
    rf2 = ca.Function("r2", [z], [(pred - ca.DM(st.delta)) / 1e-3])
    n_ev = [0]

    def fun2(zz):
        n_ev[0] += 1
        return np.asarray(rf2(zz)).ravel()

    vals = [e.value for e in ee.estimates]
    z0 = np.r_[np.log(np.asarray(vals[:3]) / p0[:3]), vals[3], st.delta[0], st.delta_dot[0]]
    t0 = time.perf_counter()
    ls2 = least_squares(fun2, z0, jac="2-point", method="trf", xtol=1e-12, ftol=1e-12,
                        gtol=1e-12)
    t_sp = time.perf_counter() - t0
    sp_vals = [p0[0] * np.exp(ls2.x[0]), p0[1] * np.exp(ls2.x[1]), p0[2] * np.exp(ls2.x[2]),
               ls2.x[3]]
    ip_vals = [e.value for e in oe.estimates]
    names = ["J_eff", "b_eff", "k", "coulomb_friction"]
    out["steering_output_error"] = {
        "n_samples": n,
        "ipopt_multiple_shooting": {**dict(zip(names, ip_vals, strict=True)), "wall_s": t_ip,
                                    "iterations": oe.iterations},
        "scipy_fd_single_shooting": {**dict(zip(names, sp_vals, strict=True)), "wall_s": t_sp,
                                     "nfev": n_ev[0], "status": int(ls2.status)},
        "rel_diff": {k: abs(a / b - 1) for k, a, b in zip(names, sp_vals, ip_vals,
                                                        strict=True)},
        "speedup_ipopt": t_sp / t_ip}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
