"""The shared real track log through the force-only estimator: sideslip and mu (JSON).

``python bench/stanford.py [--log PATH] [--vehicle V] [--lib-root DIR]``

The log (``shared/data/stanford-20140222``, 100 Hz, GPS/INS sideslip reference, no
steering torques, no wheel speeds) goes the documented route: ``frictionlab identify
--only tire --config track`` on the log itself (cp*l^2 and mu), then ``--method force``
(the packaged EKF noise) with the identified vehicle; when identify writes a ``lateral_tire``
block (per-axle similarity tire, ``identification.lateral_tire`` below gives both residuals)
the force-only EKF runs on it.  For comparison the same estimator
also runs with the packaged ``stanford_track_car`` (its tire values are guesses).
Printed per run:

* ``beta_rmse_deg``: RMS of ``beta_hat - atan(vy_ref / vx)`` over the whole log [deg];
* ``beta_zero_rmse_deg``: the same for ``beta_hat = 0`` (the trivial estimate);
* ``mu_median_high_g``: median ``mu_hat`` on samples with sqrt(ax^2 + ay^2) >= 0.8 g
  (ax, ay low-passed at 5 Hz, zero phase);
* the rms by utilisation band, to show where the error comes from;
* ``tire_check``: the axle forces of Eq. 38 (the log's ``r_dot``) against the slip
  angles from ``vy_ref`` (2 Hz zero-phase low-pass, vx > 15 m/s): the small-slip axle
  stiffness (|alpha| < 1.5 deg) and a least-squares Brush fit per axle (per-wheel loads,
  one mu), beside the identified vehicle's one stiffness ``4 cp l^2`` for both axles;
* ``mu_held``: the identified vehicle with mu held at the identification's value
  (``mu_init`` = that mu, ``q_mu`` and ``p0_mu`` at their floor): how much of the sideslip
  error the mu estimate costs.

Targets (issue "real logs"): sideslip RMSE <= 0.6 deg, the dataset's own linear Kalman
filter reaches 0.89 deg (as reported with the issue); median mu_hat 1.0-1.3 at >= 0.8 g.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import butter, filtfilt

from frictionlab.cli import main as cli_main
from frictionlab.config import load_vehicle
from frictionlab.io.ingest import load_measurements
from frictionlab.models.lateral_plant import wheel_loads
from frictionlab.models.vehicle import axle_forces_from_measurements, slip_angles
from frictionlab.runtime.api import create_estimator
from frictionlab.settings_files import load_ekf_settings, load_estimator_settings

G = 9.80665
DEFAULT_LOG = Path(__file__).resolve().parents[2] / "shared" / "data" / "stanford-20140222" \
    / "log.csv"


def utilisation(ax: np.ndarray, ay: np.ndarray, rate: float = 100.0) -> np.ndarray:
    """sqrt(ax^2 + ay^2) / g after a 5 Hz zero-phase 2nd-order low-pass [-]."""
    b, a = butter(2, 5.0 / (rate / 2.0))
    return np.hypot(filtfilt(b, a, ax), filtfilt(b, a, ay)) / G


def rms_deg(x: np.ndarray) -> float:
    return float(np.degrees(np.sqrt(np.mean(x**2))))


def identify(log_path: Path, vehicle: str, folder: Path) -> tuple[Path, float, dict]:
    """``frictionlab identify --only tire`` on the log: the identified vehicle file, the
    identification's mu and its lateral-tire family choice (residuals, the written block)."""
    out = folder / "identified.yaml"
    code = cli_main(["identify", str(log_path), "--channel-map", "stanford_20140222",
                 "--vehicle", vehicle, "--config", "track", "--only", "tire",
                 "--out", str(out)])
    if code != 0:
        raise SystemExit(f"bench/stanford.py: identify failed (exit {code})")
    report = json.loads(out.with_suffix(".report.json").read_text())
    mu = next(p["value"] for p in report["parameters"] if p["name"] == "mu_test_surface")
    family = next((f.get("diagnostics", {}).get("family") for f in report["fits"]
                   if f["name"] == "lateral_tire"), None)
    lt = load_vehicle(str(out)).lateral_tire
    family = {"choice": family, "vehicle_block": None if lt is None else {
        "C_alpha_front": lt.C_alpha_front, "C_alpha_rear": lt.C_alpha_rear,
        "shape_C": lt.shape_C, "curvature_E": lt.curvature_E}}
    return out, float(mu), family


def _brush_axle(alpha, mu, loads, stiffness):
    """Pure-slip Brush force of an axle [N] (Eq. 4), ``stiffness`` of one tire [N/rad]."""
    total = 0.0
    for fz in loads:
        rho = np.clip(stiffness / (3.0 * mu * fz) * np.tan(alpha), -1.0, 1.0)
        total = total - 3.0 * mu * fz * rho * (1.0 - np.abs(rho) + rho**2 / 3.0)
    return total


def tire_check(log_path: Path, vehicle: str, mu: float) -> dict:
    """The log's own axle curves against the one Brush stiffness of the vehicle file.

    Axle forces from Eq. 38 with the logged ``r_dot``, slip angles from ``vy_ref``
    (Eq. 2), all low-passed at 2 Hz (zero phase), samples above 15 m/s with
    |alpha_f| < 12 deg.  Stiffnesses are per axle [N/rad]; residual RMS over both axles [N];
    ``mu`` [-] is the vehicle's (identified) friction, used for its own curve.
    """
    veh = load_vehicle(vehicle)
    log = load_measurements(log_path, "stanford_20140222", require=("any",)).log
    b, a = butter(2, 2.0 / 50.0)
    lp = {c: filtfilt(b, a, np.asarray(log[c])) for c in ("vx", "vy_ref", "r", "r_dot", "delta",
                                                          "ax", "ay")}
    ff, fr = (np.asarray(f).ravel() for f in axle_forces_from_measurements(
        lp["ay"], lp["r_dot"], lp["delta"], veh.mass, veh.yaw_inertia, veh.a, veh.b))
    # Eq. 38 gives the front force in the wheel's frame, the model's Fyf is projected on y
    ff = ff * np.cos(lp["delta"])
    af, ar = (np.asarray(x).ravel() for x in slip_angles(lp["vy_ref"], lp["r"], lp["vx"],
                                                          lp["delta"], veh.a, veh.b))
    loads = [np.asarray(x) for x in wheel_loads(veh, lp["ax"], lp["ay"], True)]
    sel = (lp["vx"] > 15.0) & (np.abs(af) < np.radians(12.0))
    small = np.radians(1.5)
    slope_f = np.polyfit(af[sel & (np.abs(af) < small)], ff[sel & (np.abs(af) < small)], 1)[0]
    slope_r = np.polyfit(ar[sel & (np.abs(ar) < small)], fr[sel & (np.abs(ar) < small)], 1)[0]

    def residual(cf, cr, mu):
        front = _brush_axle(af, mu, loads[:2], cf) * np.cos(lp["delta"])
        return np.concatenate([(front - ff)[sel], (_brush_axle(ar, mu, loads[2:], cr) - fr)[sel]])

    per_axle = least_squares(lambda p: residual(p[0] * 1e4, p[1] * 1e4, p[2]), [4.0, 6.0, 1.1])
    shared = least_squares(lambda p: residual(p[0] * 1e4, p[0] * 1e4, p[1]), [5.0, 1.1])
    c_model = veh.tire.cornering_stiffness
    return {"samples": int(sel.sum()),
            "model_axle_stiffness": 2.0 * c_model,
            "small_slip_axle_stiffness": {"front": float(-slope_f), "rear": float(-slope_r)},
            "brush_fit_per_axle": {"front": float(2e4 * per_axle.x[0]),
                                   "rear": float(2e4 * per_axle.x[1]), "mu": float(per_axle.x[2]),
                                   "residual_rms_N": float(np.sqrt(np.mean(per_axle.fun**2)))},
            "brush_fit_shared": {"both": float(2e4 * shared.x[0]), "mu": float(shared.x[1]),
                                 "residual_rms_N": float(np.sqrt(np.mean(shared.fun**2)))},
            "model_residual_rms_N": float(np.sqrt(np.mean(residual(
                c_model, c_model, mu)**2)))}


def run(log_path: Path, vehicle: str, ekf_name: str, lib: Path, mu_held: float | None = None
        ) -> dict:
    ing = load_measurements(log_path, "stanford_20140222", require=("any",))
    log = ing.log
    vx, vy = np.asarray(log["vx"]), np.asarray(log["vy_ref"])
    beta_ref = np.arctan2(vy, vx)
    util = utilisation(np.asarray(log["ax"]), np.asarray(log["ay"]))
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        settings, ekf = load_estimator_settings(None), load_ekf_settings(ekf_name)
        if mu_held is not None:
            settings = replace(settings, mu_init=mu_held)
            ekf = replace(ekf, q_mu=1e-15, p0_mu=1e-15)
        with create_estimator(load_vehicle(vehicle), None, settings, backend="c",
                              build_dir=lib, method="force", ekf_settings=ekf) as est:
            out = est.run(log, ing.quality)
    seconds = time.perf_counter() - t0
    err = out.beta_hat - beta_ref
    bands = {}
    for lo, hi in ((0.0, 0.3), (0.3, 0.6), (0.6, 0.8), (0.8, 9.0)):
        m = (util >= lo) & (util < hi)
        bands[f"{lo:g}-{hi:g} g"] = {"samples": int(m.sum()), "beta_rmse_deg": rms_deg(err[m]),
                                     "mu_median": float(np.median(out.mu_hat[m]))}
    high = util >= 0.8
    return {"vehicle": vehicle, "ekf_config": ekf_name, "samples": int(len(out.t)),
            "seconds": round(seconds, 3),
            "finite": bool(np.all(np.isfinite(out.mu_hat)) and np.all(np.isfinite(out.beta_hat))),
            "beta_rmse_deg": rms_deg(err), "beta_zero_rmse_deg": rms_deg(beta_ref),
            "mu_median_high_g": float(np.median(out.mu_hat[high])),
            "high_g_samples": int(high.sum()),
            "utilisation_p99": float(np.percentile(util, 99)), "by_utilisation": bands}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, default=DEFAULT_LOG)
    ap.add_argument("--vehicle", default="stanford_track_car")
    ap.add_argument("--lib-root", type=Path, default=None,
                    help="folder for the two C builds (default: a temporary folder)")
    args = ap.parse_args()
    if not args.log.is_file():
        raise SystemExit(f"bench/stanford.py: no log at {args.log} (the shared data folder)")
    with tempfile.TemporaryDirectory() as tmp:
        root = args.lib_root or Path(tmp)
        t0 = time.perf_counter()
        identified, mu_identified, family = identify(args.log, args.vehicle, Path(tmp))
        t_identify = time.perf_counter() - t0
        runs = [run(args.log, str(identified), "ekf", root / "identified"),
                run(args.log, args.vehicle, "ekf", root / "packaged"),
                run(args.log, str(identified), "ekf", root / "mu_held", mu_held=mu_identified)]
        runs[0]["vehicle"] = f"identified from the log (base {args.vehicle})"
        runs[2]["vehicle"] = f"identified, mu held at {mu_identified:.3f} (not estimated)"
        tires = tire_check(args.log, str(identified), mu_identified)
    print(json.dumps({"log": str(args.log), "base_vehicle": args.vehicle, "method": "force",
                      "identification": {"mu": mu_identified,
                                         "seconds": round(t_identify, 1),
                                         "lateral_tire": family},
                      "targets": {"beta_rmse_deg": 0.6, "dataset_kf_beta_rmse_deg": 0.89,
                                  "mu_median_high_g": [1.0, 1.3]},
                      "runs": runs, "tire_check": tires}, indent=2))


if __name__ == "__main__":
    main()
