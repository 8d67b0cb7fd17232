"""Parameter recovery on the simulator (test_truth vehicle, default sensor noise)."""

from __future__ import annotations

from dataclasses import replace

import pytest
from identification_support import BASE, TRUTH, truth_log

from frictionlab.config import load_dataclass, load_vehicle, resolve_config
from frictionlab.identification.api import identify
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.logs import Log

pytestmark = pytest.mark.slow  # every test here runs an IPOPT fit (the shared one: ~9 s)

SCENARIOS = ("steady_state", "steering_transient", "straight_accel_concrete",
             "straight_accel_snow", "coast_down")


def settings_for_truth() -> IdentificationSettings:
    """Default settings plus two properties of the simulated car that the vehicle file
    does not hold: the load-transfer lag (simulator truth.load_lag) and the wheel spin
    inertia (simulator truth.wheel_inertia)."""
    s = load_dataclass(resolve_config("default", "identification"), IdentificationSettings)
    return replace(s, tire=replace(s.tire, load_lag=0.08),
                   longitudinal=replace(s.longitudinal, wheel_inertia=1.2))


@pytest.fixture(scope="module")
def result():
    logs = [truth_log(sc) for sc in SCENARIOS]
    return identify(logs, load_vehicle(BASE), settings_for_truth())


@pytest.fixture(scope="module")
def truth():
    return load_vehicle(TRUTH)


def _check(p, true_value, rel_tol):
    assert p.value == pytest.approx(true_value, rel=rel_tol), p
    lo, hi = p.ci95
    assert lo <= true_value <= hi, f"{p.name}: truth {true_value} outside {p.ci95}"
    assert p.solver_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def test_tire_cp_l(result, truth):
    assert result.parameter("tire.cp").value == pytest.approx(truth.tire.cp, rel=0.03)
    assert result.parameter("tire.l").value == pytest.approx(truth.tire.l, rel=0.03)


def test_tire_l_interval(result, truth):
    _check(result.parameter("tire.l"), truth.tire.l, 0.03)


def test_tire_cp_interval(result, truth):
    _check(result.parameter("tire.cp"), truth.tire.cp, 0.03)


def test_stiffness_interval_includes_coast_down_uncertainty(result):
    """K uses the coast-down f_r and CdA: their uncertainty is in K's interval."""
    assert "coast-down uncertainty" in result.parameter("longitudinal.K[mu=0.375]").note


def test_steering(result, truth):
    for name in ("J_eff", "b_eff", "k"):
        _check(result.parameter(f"steering.{name}"), getattr(truth.steering, name), 0.05)


def test_longitudinal(result, truth):
    _check(result.parameter("longitudinal.K[mu=0.925]"), 14.4e4, 0.05)
    assert result.parameter("longitudinal.K[mu=0.375]").value == pytest.approx(5.94e4, rel=0.05)
    _check(result.parameter("longitudinal.drag_area"), truth.longitudinal.drag_area, 0.10)


def test_output_vehicle_is_complete(result, truth, tmp_path):
    from frictionlab.identification.report import write_outputs

    paths = write_outputs(result, tmp_path / "ident.yaml", tmp_path / "rep")
    veh = load_vehicle(tmp_path / "ident.yaml")
    assert veh.tire.cp == pytest.approx(truth.tire.cp, rel=0.03)
    assert veh.steering.k == pytest.approx(truth.steering.k, rel=0.05)
    assert (tmp_path / "ident.report.json").is_file()
    assert any(p.name == "tire_alpha_F.png" for p in paths)
    assert result.validation["fit_percent"] > 80.0


def test_no_torque_gives_cpl2_and_mu(truth):
    lg = truth_log("steady_state")
    cols = {k: v for k, v in lg.items() if k not in ("tau_a_ref", "tau_s", "tau_m", "mu_ref")}
    res = identify([Log.from_columns(cols)], load_vehicle(BASE), settings_for_truth(),
                   only="tire")
    cpl2 = res.parameter("tire.cp_l2")
    assert cpl2.value == pytest.approx(truth.tire.cp * truth.tire.l**2, rel=0.03)
    ell = res.parameter("tire.l")
    assert ell.value is None and not ell.identifiable
    assert "not identifiable" in ell.note
    mu = res.parameter("mu_test_surface")
    assert mu.value == pytest.approx(0.925, rel=0.05)


def test_snow_stiffness_interval(result):
    _check(result.parameter("longitudinal.K[mu=0.375]"), 5.94e4, 0.05)


def test_ice_stiffness_from_cruising_slip():
    """On ice the resistances alone hold the driven wheels near 1 % slip with ax ~ 0:
    the slip-based segment criterion still finds small-slip data and K(ice) is recovered."""
    logs = [truth_log("straight_accel_ice"), truth_log("coast_down")]
    res = identify(logs, load_vehicle(BASE), settings_for_truth(), only="longitudinal")
    _check(res.parameter("longitudinal.K[mu=0.175]"), 1.62e4, 0.05)


def test_joint_validation_of_vehicle_tire_and_steering(result):
    """Fig. 17 analogue: the identified vehicle + tires + steering, driven only by the
    measured driver torque and speed, reproduce the held-back transient."""
    v = result.validation["vehicle"]
    assert v is not None
    # measured: delta 93 %, r 91 %, ay 80 % (ay's fit is limited by its 0.05 m/s^2 noise)
    assert v["fit_percent"]["delta"] > 85.0
    assert v["fit_percent"]["r"] > 85.0
    assert v["fit_percent"]["ay"] > 70.0
