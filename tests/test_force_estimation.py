"""Force-only lateral estimation (method ``force``, no steering torques) and ``beta_hat``.

Physics: the yaw-moment measurement model against Eq. 38 and the four-wheel yaw moment,
the body-sideslip relation against its definition, the method resolution from the sensor
table, and the force-only EKF against the simulator's truth (a Brush truth, and a
Magic-Formula truth it was not built from).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from frictionlab.cli import main
from frictionlab.config import load_vehicle
from frictionlab.errors import UserInputError
from frictionlab.estimates import read_estimate
from frictionlab.logs import Log, write_log
from frictionlab.models.brush import brush_theta
from frictionlab.models.filters import FILTER_NAMES, FilterBank
from frictionlab.models.lateral_plant import (
    WheelInputs,
    force_measurement_model,
    lateral_model,
    wheel_loads,
)
from frictionlab.models.signals import METHOD_SENSORS, missing_for
from frictionlab.models.vehicle import axle_forces_from_measurements, body_sideslip, slip_angles
from frictionlab.runtime.api import create_estimator, resolve_method
from frictionlab.settings_files import load_ekf_settings, load_estimator_settings

VEH = load_vehicle("jaguar_s_type")
BODY = ("t", "vx", "ax", "ay", "r", "delta")
WHEELS = ("omega_fl", "omega_fr", "omega_rl", "omega_rr")


# ---- models ----------------------------------------------------------------------------
@pytest.mark.parametrize("vy, r, vx, delta", [(0.3, 0.2, 20.0, 0.03), (-0.8, -0.4, 12.0, -0.05),
                                              (0.0, 0.0, 30.0, 0.0), (1.5, 0.5, 8.0, 0.1)])
def test_body_sideslip_inverts_the_slip_angle_definition(vy, r, vx, delta):
    """beta from alpha_f (Eq. 2 solved for vy) equals atan(vy / vx) to 1e-12 rad."""
    alpha_f, _ = slip_angles(vy, r, vx, delta, VEH.a, VEH.b)
    beta = float(body_sideslip(alpha_f, r, vx, delta, VEH.a))
    assert beta == pytest.approx(math.atan(vy / vx), abs=1e-12)


def _wheels(kappa=(0.0,) * 4, ax=0.0, ay=0.0):
    return WheelInputs(kappa, wheel_loads(VEH, ax, ay, True))


@pytest.mark.parametrize("alpha_f, mu, r, delta", [(0.01, 0.9, 0.2, 0.03),
                                                   (-0.04, 0.4, -0.3, -0.02),
                                                   (0.08, 0.2, 0.1, 0.05)])
def test_force_measurement_model_is_eq38_read_backwards(alpha_f, mu, r, delta):
    """Without longitudinal slip, (m ay, Iz r_dot) = h of the force-only model give back the
    axle forces through Eq. 38 (front projected by cos delta), to 1e-9 relative; the lateral
    force row equals the aligning-moment model's."""
    vx = 20.0
    w = _wheels(ay=2.0)
    h = np.asarray(ca.evalf(force_measurement_model(alpha_f, mu, vx, r, delta, w, VEH))).ravel()
    _, h_tau = lateral_model(alpha_f, mu, vx, r, delta, 0.0, w, VEH)
    assert h[0] == pytest.approx(float(ca.evalf(h_tau[0])), rel=1e-12)
    ff, fr = axle_forces_from_measurements(h[0] / VEH.mass, h[1] / VEH.yaw_inertia, delta,
                                           VEH.mass, VEH.yaw_inertia, VEH.a, VEH.b)
    ff, fr = float(ca.evalf(ff)) * math.cos(delta), float(ca.evalf(fr))
    assert ff + fr == pytest.approx(h[0], rel=1e-9)
    assert VEH.a * ff - VEH.b * fr == pytest.approx(h[1], rel=1e-9, abs=1e-6)


def test_force_measurement_model_yaw_moment_has_the_traction_term():
    """Driving the right wheels harder turns the car left: the yaw moment grows by
    (w/2)(Fx_right - Fx_left) > 0 (Eq. 35)."""
    w0 = _wheels()
    w1 = _wheels(kappa=(0.0, 0.02, 0.0, 0.02))
    h0 = np.asarray(ca.evalf(force_measurement_model(0.0, 0.9, 20.0, 0.0, 0.0, w0, VEH))).ravel()
    h1 = np.asarray(ca.evalf(force_measurement_model(0.0, 0.9, 20.0, 0.0, 0.0, w1, VEH))).ravel()
    assert h1[1] - h0[1] > 100.0  # N m; 2 % slip gives kN of drive force per wheel


def test_filter_bank_r_dot_is_the_derivative_of_its_filtered_r():
    """The force-only measurement's r_dot is d(r_filtered)/dt of the bank (to 1e-12)."""
    bank = FilterBank(wn=2 * math.pi * 8.0, zeta=0.7)
    m_ = {"delta": 0.02, "delta_dot": 0.1, "tau_s": 3.0, "tau_m": 1.0, "r": 0.3, "ay": 2.0}
    x = ca.DM([0.01, 0.2, 0.05, 0.0, 2.0, 1.0, 0.25, 0.7, 1.5, 3.0])
    i_r = FILTER_NAMES.index("r1")
    sig = bank.signals(x, m_, 0.0)
    assert float(sig["r_dot"]) == pytest.approx(float(bank.rhs(x, m_)[i_r]), abs=1e-12)


# ---- the sensor table and the method resolution ------------------------------------------
def test_sensor_table_requires_torques_only_for_the_papers_lateral_estimator():
    for method, needs in METHOD_SENSORS.items():
        assert ("tau_s" in needs.required) == (method == "lateral"), method
    assert missing_for("longitudinal", BODY) == WHEELS
    assert missing_for("force", BODY) == ()


@pytest.mark.parametrize("asked", [None, "integrated", "ekf"])
def test_without_torques_integrated_and_ekf_run_force_and_say_so(asked):
    method, notes = resolve_method(asked, BODY + WHEELS)
    assert method == "force"
    assert len(notes) == 1 and "tau_s" in notes[0] and "force" in notes[0]


def test_with_torques_nothing_changes():
    assert resolve_method(None, BODY + ("tau_s", "tau_m")) == ("integrated", [])
    assert resolve_method("ekf", BODY + ("tau_s", "tau_m")) == ("ekf", [])


def test_lateral_without_torques_is_refused_naming_what_can_run():
    with pytest.raises(UserInputError, match=r"'tau_s', 'tau_m'.*force"):
        resolve_method("lateral", BODY)
    with pytest.raises(UserInputError, match=r"omega_fl.*methods this log supports"):
        resolve_method("longitudinal", BODY)


# ---- the force-only EKF on simulated truth ----------------------------------------------------
def _drop_torques(log):
    return Log.from_columns({c: log[c] for c in log if c not in ("tau_s", "tau_m")})


def _run_force(log, quality, tmp_path, ekf=None):
    settings = load_estimator_settings(None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with create_estimator(VEH, None, settings, backend="c", build_dir=tmp_path / "lib",
                              method="force", ekf_settings=ekf or load_ekf_settings(None)) as est:
            return est.run(log, quality)


def _truth(log):
    vx, vy, r, d = (np.asarray(log[c]) for c in ("vx", "vy_ref", "r", "delta"))
    alpha_f = np.asarray(slip_angles(vy, r, vx, d, VEH.a, VEH.b)[0]).ravel()
    return alpha_f, np.arctan2(vy, vx), np.abs(np.asarray(log["ay"])) > 1.0


@pytest.mark.slow
def test_force_ekf_tracks_slip_angle_sideslip_and_mu_on_brush_truth(simulated, tmp_path):
    """lateral_excitation, Brush truth, torques removed: measured 0.18 deg alpha_f RMS,
    0.14 deg beta RMS, mean |mu error| 0.10 (2026-12-17); bounds 0.3 deg / 0.3 deg / 0.15."""
    _, res = simulated("lateral_excitation", tire="brush")
    log = _drop_torques(res.log)
    out = _run_force(log, None, tmp_path)
    alpha_f, beta, excited = _truth(res.log)
    assert np.all(np.isfinite(out.beta_hat)) and np.all(np.isfinite(out.mu_hat))
    assert np.degrees(np.sqrt(np.mean((out.alpha_f_hat - alpha_f)[excited] ** 2))) <= 0.3
    assert np.degrees(np.sqrt(np.mean((out.beta_hat - beta)[excited] ** 2))) <= 0.3
    assert np.mean(np.abs(out.mu_hat - np.asarray(res.log["mu_ref"]))) <= 0.15


@pytest.mark.slow
def test_force_ekf_keeps_the_slip_angle_inside_the_sliding_angle(simulated, tmp_path):
    """slide_cap = 1: |alpha_f_hat| <= atan(1 / theta(mu_hat)) at every sample (1e-12)."""
    _, res = simulated("lateral_excitation", tire="magic_formula")
    ekf = replace(load_ekf_settings(None), slide_cap=1.0)
    out = _run_force(_drop_torques(res.log), None, tmp_path, ekf)
    theta = np.asarray(brush_theta(out.mu_hat, VEH.Fz_front, VEH.tire.cp, VEH.tire.l)).ravel()
    assert np.all(np.abs(out.alpha_f_hat) <= np.arctan(1.0 / theta) + 1e-12)


@pytest.mark.slow
def test_estimate_cli_runs_force_on_a_log_without_torques(simulated, tmp_path, capsys):
    _, res = simulated("daily_driving", tire="brush")
    path = tmp_path / "no_torques.csv"
    write_log(_drop_torques(res.log), path)
    out = tmp_path / "est.csv"
    code = main(["estimate", str(path), "--lib", str(tmp_path / "lib"), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "force-only" in err and "tau_s" in err
    est = read_estimate(out)
    assert est.beta_hat is not None and np.all(np.isfinite(est.beta_hat))
    assert np.all((est.mu_hat >= 0.0) & (est.mu_hat <= 2.0))


@pytest.mark.slow
def test_evaluate_scores_sideslip_without_mu_ref(simulated, tmp_path, capsys):
    """A log with vy_ref but no mu_ref (a real log) is scored on beta and alpha_f; without
    --vehicle the slip-angle score is skipped with a warning; with neither reference the
    command refuses (exit 2)."""
    veh, res = simulated("lateral_excitation", tire="brush")
    cols = {c: res.log[c] for c in res.log if c not in ("tau_s", "tau_m", "mu_ref")}
    path = tmp_path / "real_like.csv"
    write_log(Log.from_columns(cols), path)
    est = tmp_path / "est.csv"
    assert main(["estimate", str(path), "--lib", str(tmp_path / "lib"), "--out", str(est)]) == 0
    capsys.readouterr()
    assert main(["evaluate", str(est), "--log", str(path), "--vehicle", "jaguar_s_type"]) == 0
    out = capsys.readouterr().out
    beta = float(out.split("sideslip RMSE ")[1].split(" deg")[0])
    alpha = float(out.split("slip-angle RMSE ")[1].split(" deg")[0])
    assert 0.0 < beta <= 0.3 and 0.0 < alpha <= 0.3  # measured 0.14 / 0.18 deg (cornering)
    assert main(["evaluate", str(est), "--log", str(path)]) == 0
    cap = capsys.readouterr()
    assert "--vehicle" in cap.err and "slip-angle RMSE -" in cap.out
    bare = tmp_path / "bare.csv"
    write_log(Log.from_columns({c: v for c, v in cols.items() if c != "vy_ref"}), bare)
    assert main(["evaluate", str(est), "--log", str(bare)]) == 2
    assert "no mu_ref and no vy_ref" in capsys.readouterr().err
