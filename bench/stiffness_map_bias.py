"""Why the identified K(mu) map is high on the Magic-Formula truth (prints JSON).

Identification fits the slip stiffness K of the similarity curve
(:func:`frictionlab.models.longitudinal.similarity_longitudinal_force`, K proportional to
the wheel load) to the straight-acceleration logs' driven wheels (slips 0.3-2 %, rear
loads a few % above static under acceleration).  At cruise the small-slip RLS measures
the secant ``Fx/kappa`` at about 0.2 % slip and the static load, and inverts the map there
(``docs/estimator.md``, "What is left").  This bench takes the truth's own per-wheel slip,
force and load of ``straight_accel_concrete`` (no sensor noise, no resistances: the tire
alone) and fits K twice by least squares:

* ``K_with_load``: each sample at its own load, as identification does;
* ``K_static_load``: the Magic-Formula force recomputed at the static load, so only the
  curve's shape (curvature) differs.

Against the Magic-Formula secant at cruise slips, the first is the whole bias, the second
its curvature part; the rest is the tire's load sensitivity (``K/Fz`` rising with ``Fz``,
which the similarity curve does not have).

Usage: ``python bench/stiffness_map_bias.py [--scenario NAME]``
"""

from __future__ import annotations

import argparse
import json

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

from frictionlab.config import load_vehicle
from frictionlab.models.longitudinal import similarity_longitudinal_force
from frictionlab.models.magic_formula import mf_pure_longitudinal
from frictionlab.simulator.api import load_simulator_settings, simulate
from frictionlab.simulator.tires import load_tire_parameters

CRUISE_SLIPS = (0.001, 0.002, 0.004)
"""Slips [-] at which the secants are compared (cruise at 20-25 m/s: about 0.2 %)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="straight_accel_concrete")
    ap.add_argument("--slip-range", type=float, nargs=2, default=(0.003, 0.02),
                    help="slips [-] of the fit (the identification logs' range)")
    args = ap.parse_args()
    veh = load_vehicle("jaguar_s_type")
    settings = load_simulator_settings()
    tire = load_tire_parameters(settings.truth.tire_parameters)
    res = simulate(veh, args.scenario, settings)
    driven = ("rl", "rr") if veh.drive == "rear" else ("fl", "fr")
    kappa = np.concatenate([np.asarray(res.truth[f"kappa_{w}"]) for w in driven])
    fx = np.concatenate([np.asarray(res.truth[f"Fx_{w}"]) for w in driven])
    fz = np.concatenate([np.asarray(res.truth[f"Fz_{w}"]) for w in driven])
    mu = float(np.median(np.asarray(res.log["mu_ref"])))
    fz0 = veh.Fz_rear if veh.drive == "rear" else veh.Fz_front
    sel = (kappa > args.slip_range[0]) & (kappa < args.slip_range[1])
    if not sel.any():
        raise SystemExit(f"{args.scenario}: no driven-wheel slip in {args.slip_range}")
    k_s, fz_s, fx_s = kappa[sel], fz[sel], fx[sel]

    k_sym, fz_sym, K_sym = ca.SX.sym("k"), ca.SX.sym("fz"), ca.SX.sym("K")  # noqa: N806
    mf = ca.Function("mf", [k_sym, fz_sym], [mf_pure_longitudinal(k_sym, mu, fz_sym, tire)])
    sim = ca.Function("sim", [K_sym, k_sym, fz_sym],
                      [similarity_longitudinal_force(k_sym, mu, fz_sym, K_sym, fz0)])

    def fit(loads: np.ndarray, forces: np.ndarray) -> float:
        def residual(x):
            return np.asarray(sim(x[0], k_s, loads)).ravel() - forces
        return float(least_squares(residual, [1e5], x_scale=[1e5]).x[0])

    K_load = fit(fz_s, fx_s)  # noqa: N806
    K_static = fit(np.full_like(k_s, fz0), np.asarray(mf(k_s, fz0)).ravel())  # noqa: N806
    model_error = float(np.max(np.abs(np.asarray(mf(k_s, fz_s)).ravel() - fx_s))
                        / np.max(np.abs(fx_s)))
    secants = {}
    for kc in CRUISE_SLIPS:
        truth = float(mf(kc, fz0)) / kc
        secants[f"{kc:g}"] = {
            "magic_formula_N": truth,
            "fit_with_load_rel": float(sim(K_load, kc, fz0)) / kc / truth - 1.0,
            "fit_static_load_rel": float(sim(K_static, kc, fz0)) / kc / truth - 1.0}
    k_over_fz = {f"{s:g}": float(mf(1e-7, s * fz0)) / 1e-7 / (s * fz0)
                 for s in (0.9, 1.0, 1.1, 1.2)}
    print(json.dumps({
        "scenario": args.scenario, "mu": mu, "samples": int(sel.sum()),
        "slips": [float(k_s.min()), float(k_s.max())],
        "load_over_static": [float(fz_s.min() / fz0), float(fz_s.max() / fz0)],
        "truth_force_vs_pure_slip_formula_max_rel": model_error,
        "K_magic_formula_static_N": float(mf(1e-7, fz0)) / 1e-7,
        "K_with_load_N": K_load, "K_static_load_N": K_static,
        "secants_at_static_load": secants,
        "magic_formula_K_over_Fz_by_load_ratio": k_over_fz}, indent=2))


if __name__ == "__main__":
    main()
