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
* every surface log yields its K (ice included) and the coast-down log says it gave none.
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
             "straight_accel_snow", "straight_accel_ice", "coast_down")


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
