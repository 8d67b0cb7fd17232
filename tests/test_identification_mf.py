"""Identification on the Magic-Formula truth: a tire family the fits do not assume.

The truth here is the ``test_truth`` vehicle with the packaged MF tire
(configs/tires/passenger_car_mf.yaml), so there is no true ``cp``, ``l`` or K(mu) to
recover.  What must hold instead (tolerances measured on seed 1, then rounded up):

* the steering parameters do not depend on the tire: J_eff, b_eff, k within 5 %,
  the Coulomb friction within 15 % (measured -1.8 %, +1.1 %, -2.8 %, -7 %);
* the identified Brush tire reproduces the MF lateral force at the static front load
  within 10 % up to 6 deg (measured 0.92-1.01);
* the Brush curve through each identified K reproduces the MF longitudinal force at
  the static rear load within 15 % over the small-slip band 0.5-1.5 % that the runtime's
  RLS sees (measured 0.93-1.14), so identification and runtime mean the same K;
* every surface log yields its K (ice included) and the coast-down log says it gave none;
* the held turn with throttle and brake gives the lateral tire's load exponents, and with
  them the front aligning moment at the true state of another log (the ``combined``
  evaluation maneuver: another radius, speeds and surface sequence) no longer follows
  ``ax`` as much (the drive/brake ratio of model to truth, measured 1.059 without the
  exponents, 0.966 with them: p 0.353 +- 0.110, q 0.828 +- 0.103 on seed 1).
"""

from __future__ import annotations

import numpy as np
import pytest
from identification_support import truth_log
from test_identification_recovery import settings_for_truth

from frictionlab.config import load_vehicle
from frictionlab.identification.api import BASE_SOURCE, identify
from frictionlab.models.brush import brush_combined_slip, brush_lateral_force
from frictionlab.models.magic_formula import mf_pure_lateral, mf_pure_longitudinal
from frictionlab.simulator.scenarios import SURFACE_MU
from frictionlab.simulator.tires import load_tire_parameters

pytestmark = pytest.mark.slow

SCENARIOS = ("steady_state", "steering_transient", "straight_accel_concrete",
             "straight_accel_snow", "straight_accel_ice", "coast_down", "turn_throttle_brake")


@pytest.fixture(scope="module")
def result():
    logs = [truth_log(sc, tire="magic_formula") for sc in SCENARIOS]
    return identify(logs, load_vehicle("jaguar_s_type"), settings_for_truth())


def test_steering_does_not_depend_on_the_tire(result):
    truth = load_vehicle("test_truth").steering
    for name, rel in (("J_eff", 0.05), ("b_eff", 0.05), ("k", 0.05),
                      ("coulomb_friction", 0.15)):
        assert result.parameter(f"steering.{name}").value == pytest.approx(
            getattr(truth, name), rel=rel), name


def test_brush_fit_reproduces_the_mf_lateral_force(result):
    veh, mf = result.vehicle, load_tire_parameters("passenger_car_mf")
    fz = load_vehicle("test_truth").Fz_front
    mu = SURFACE_MU["concrete"]
    for deg in (1.0, 2.0, 4.0, 6.0):
        a = np.radians(deg)
        ratio = (float(brush_lateral_force(a, mu, fz, veh.tire.cp, veh.tire.l))
                 / float(mf_pure_lateral(a, mu, fz, mf)))
        assert 0.9 < ratio < 1.1, (deg, ratio)


def test_identified_k_reproduces_the_mf_force_in_the_runtime_band(result):
    veh, mf = result.vehicle, load_tire_parameters("passenger_car_mf")
    fz = load_vehicle("test_truth").Fz_rear
    smap = veh.longitudinal.stiffness_map
    for surface in ("concrete", "snow", "ice"):
        mu = SURFACE_MU[surface]
        i = int(np.argmin([abs(p.mu - mu) for p in smap]))
        assert abs(smap[i].mu - mu) < 1e-6 and result.stiffness_sources[i] != BASE_SOURCE
        for kappa in (0.005, 0.01, 0.015):
            fx = brush_combined_slip(kappa, 0.0, mu, fz, veh.tire.cp, veh.tire.l, smap[i].K)[0]
            ratio = float(fx) / float(mf_pure_longitudinal(kappa, mu, fz, mf))
            assert 0.85 < ratio < 1.15, (surface, kappa, ratio)


def test_only_the_coast_down_log_says_it_gave_no_k(result):
    """A coast-down log is not expected to give K: a note, not a warning."""
    assert not result.warnings
    assert any(n.startswith("log 5: no longitudinal stiffness K") for n in result.notes)


def _moment_ratio_drive_over_brake(veh, log, truth) -> float:
    """Model / truth front aligning moment at the true slips, loads and mu, mean while
    driving (ax > 0.5 m/s^2) over mean while braking (ax < -0.5), cornering samples."""
    import casadi as ca

    from frictionlab.identification.tire import TireData, lateral_trail_model

    ax, ay = np.asarray(log["ax"]), np.asarray(log["ay"])
    k = (np.abs(ay) > 1.0) & (np.asarray(log["vx"]) > 5.0)
    w = ("fl", "fr", "rl", "rr")
    z = np.zeros(int(k.sum()))
    d = TireData(alpha={x: np.asarray(truth[f"alpha_{x}"])[k] for x in w},
                 Fz={x: np.asarray(truth[f"Fz_{x}"])[k] for x in w},
                 kappa={x: np.asarray(truth[f"kappa_{x}"])[k] for x in w}, delta=z, Ff=z,
                 Fr=z, tau=None, tau_source="none", mu_ref=np.asarray(log["mu_ref"])[k],
                 seg_id=z.astype(int), n_segments=1, combined=True, slip_cov={},
                 slip_noise={})
    lt = veh.lateral_tire
    model = np.asarray(lateral_trail_model(
        d, veh, lt.C_alpha_front, ca.DM(d.mu_ref), lt.trail_front, lt.trail_shape_C,
        load_exponents=(lt.stiffness_load_exponent, lt.trail_load_exponent))).ravel()
    ratio = model / np.asarray(log["tau_a_ref"])[k]
    return float(np.mean(ratio[ax[k] > 0.5]) / np.mean(ratio[ax[k] < -0.5]))


def test_the_turn_under_drive_and_brake_gives_the_load_sensitivity(result):
    from dataclasses import replace

    from frictionlab.simulator.api import load_simulator_settings, simulate

    lt = result.vehicle.lateral_tire
    assert lt.stiffness_load_exponent is not None and lt.trail_load_exponent is not None
    for name in ("stiffness_load_exponent", "trail_load_exponent"):
        est = result.parameter(f"lateral_tire.{name}")
        assert est.ci95[0] > 0.0, est  # the data show a load sensitivity, not noise
    # one row per quantity, and it is the value written to the vehicle file
    names = [p.name for p in result.parameters if p.name.startswith("lateral_tire.")]
    assert len(names) == len(set(names)), names
    for name in ("C_alpha_front", "trail_front", "trail_shape_C"):
        assert result.parameter(f"lateral_tire.{name}").value == getattr(lt, name)
    sim = load_simulator_settings()
    sim = replace(sim, truth=replace(sim.truth, tire="magic_formula"),
                  sensors=replace(sim.sensors, seed=2))
    res = simulate(load_vehicle("test_truth"), "combined", sim)
    without = replace(result.vehicle, lateral_tire=replace(
        lt, stiffness_load_exponent=None, trail_load_exponent=None))
    r_with = _moment_ratio_drive_over_brake(result.vehicle, res.log, res.truth)
    r_without = _moment_ratio_drive_over_brake(without, res.log, res.truth)
    # closer to 1 than the same tire without the exponents (measured 0.966 against 1.059:
    # the drive/brake swing is 42 % smaller, the sign reversed)
    assert abs(r_with - 1.0) < abs(r_without - 1.0), (r_with, r_without)


def test_the_ekf_lateral_channel_holds_on_concrete_where_the_observer_settles_low(result):
    """Identified on the MF truth, run on its ``lateral_excitation`` log (concrete,
    snow, ice, concrete): with ``lateral_channel: ekf`` the integrated estimator settles
    within 0.05 on every patch and its slip angle is within 0.3 deg RMS (|ay| > 1 m/s^2),
    the issue 13 targets; the paper's observer (same vehicle, packaged designed gains)
    settles more than 0.05 low on concrete (measured 0.135 with run's own designed
    gains)."""
    from dataclasses import replace

    from frictionlab.config import load_gains
    from frictionlab.evaluation import evaluate_patches, sideslip_scores
    from frictionlab.runtime.api import Estimator
    from frictionlab.settings_files import load_estimator_settings

    veh = result.vehicle
    assert veh.lateral_tire is not None and veh.lateral_tire.has_trail
    log = truth_log("lateral_excitation", seed=3, tire="magic_formula")
    gains = load_gains("designed_jaguar_s_type")
    base = load_estimator_settings(None)
    errors = {}
    for channel in ("observer", "ekf"):
        est = Estimator(veh, gains, replace(base, lateral_channel=channel), "casadi")
        r = est.run(log)
        patches = evaluate_patches(log["t"], r.mu_hat, log["mu_ref"])
        errors[channel] = [p.steady_state_error for p in patches]
        if channel == "ekf":
            scores = sideslip_scores(log, alpha_f_hat=r.alpha_f_hat, a=veh.a)
    assert len(errors["ekf"]) == 4
    assert max(errors["ekf"]) <= 0.05, errors
    assert np.degrees(scores.alpha_f_rmse_cornering) <= 0.3, scores
    # the observer's miss on concrete is what the EKF channel is for
    assert max(errors["observer"][0], errors["observer"][3]) > 0.05, errors
