"""Red team, glitches: one implausible sample in any channel must not move mu_hat.

The glitch gate (:mod:`frictionlab.runtime.gate`) is inside the generated step.  Every
measured channel gets single-sample glitches inside its accepted range (at the range
bounds and at a few times the gate's tolerance), at several places of a log; the
estimate with the glitch is compared with the clean one.  Without the gate the same
glitches move mu_hat by up to 0.97 (tau_s at 4999 N m on ice: the aligning-moment bound
jumps to mu_max), which the tests check too, so they cannot pass by a gate that does
nothing.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from frictionlab.cli import main
from frictionlab.commands.codegen import load_estimator_settings
from frictionlab.config import load_gains, load_vehicle
from frictionlab.estimates import read_estimate
from frictionlab.logs import read_log, write_log
from frictionlab.runtime.api import Estimator, create_estimator
from frictionlab.runtime.gate import gate_memory_names, rejected_channels
from frictionlab.runtime.layout import MEAS_BOUNDS, MEAS_NAMES, MEAS_RATE_LIMITS, OUT_NAMES

GAINS = "designed_jaguar_s_type"
CHANNELS = ("vx", "ax", "ay", "r", "delta", "tau_s", "tau_m", "omega_fl", "omega_fr",
            "omega_rl", "omega_rr")
"""Every measured channel of a simulated log (delta_dot and grade are not logged)."""
GLITCH_TOL = 0.01
"""Largest allowed change of mu_hat from one rejected glitch sample [-]: the clean and
the glitched run must agree to the width of the noise band the gate leaves (measured
max 0.006 over 5 scenarios x 10 channels x 3 sizes x 9 places)."""


@pytest.fixture(scope="module")
def setup():
    veh, gains = load_vehicle("jaguar_s_type"), load_gains(GAINS)
    cfg = load_estimator_settings(None)
    gated = Estimator(veh, gains, cfg, backend="casadi")
    plain = Estimator(veh, gains, replace(cfg, glitch_gate=False), backend="casadi")
    return veh, gated, plain


def _log(simulated, scenario):
    _, res = simulated(scenario)
    return {k: np.asarray(v) for k, v in res.log.items()}


def _run(est, log):
    est.reset()
    return est.run(log)


def _glitched(log, name, i, value):
    out = dict(log)
    x = out[name].copy()
    x[i] = value
    out[name] = x
    return out


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["daily_driving", "lateral_excitation", "wheel_spin",
                                      "combined", "steering_transient", "steady_state"])
def test_the_gate_rejects_nothing_on_clean_logs(setup, simulated, scenario):
    _, gated, plain = setup
    log = _log(simulated, scenario)
    a, b = _run(gated, log), _run(plain, log)
    assert a.rejection_counts() == {}
    # and so it changes nothing (bit-identical: every if_else takes the accept branch)
    np.testing.assert_array_equal(a.mu_hat, b.mu_hat)
    np.testing.assert_array_equal(a.alpha_f_hat, b.alpha_f_hat)


@pytest.mark.slow  # 1-3 s per rung; the fast subset keeps the single-glitch tests below
@pytest.mark.parametrize("scenario", ["daily_driving", "lateral_excitation"])
@pytest.mark.parametrize("channel", CHANNELS)
def test_a_single_in_range_glitch_does_not_move_mu(setup, simulated, scenario, channel):
    _, gated, plain = setup
    log = _log(simulated, scenario)
    clean, clean_plain = _run(gated, log), _run(plain, log)
    n = len(log["t"])
    lo, hi = MEAS_BOUNDS[channel]
    tol = MEAS_RATE_LIMITS[channel] * 0.01
    worst_gated = worst_plain = 0.0
    check_plain = scenario == "daily_driving"
    for i in np.linspace(0.15 * n, 0.85 * n, 4).astype(int):
        x = log[channel][i]
        for value in (0.999 * hi, 0.999 * lo, x + 5.0 * tol + 0.02 * (hi - lo)):
            g = _glitched(log, channel, i, value)
            est = _run(gated, g)
            assert est.rejected[i] > 0 and channel in rejected_channels(est.rejected[i])
            assert est.rejection_counts() == {channel: 1}
            worst_gated = max(worst_gated, np.max(np.abs(est.mu_hat - clean.mu_hat)))
            if check_plain:
                worst_plain = max(worst_plain,
                                  np.max(np.abs(_run(plain, g).mu_hat - clean_plain.mu_hat)))
    assert worst_gated <= GLITCH_TOL, (channel, worst_gated, worst_plain)
    # the same glitches do matter without the gate (channels the estimator leans on here)
    if check_plain and channel in ("tau_s", "tau_m", "delta", "ax", "omega_rl"):
        assert worst_plain > 10 * GLITCH_TOL


def test_tau_s_4999_on_ice_is_rejected(setup, simulated):
    """One tau_s sample of 4999 N m on the ice patch drove mu_hat to 1.14 for 2.4 s."""
    _, gated, plain = setup
    log = _log(simulated, "daily_driving")
    mu = log["mu_ref"]
    ice = np.nonzero(mu < 0.2)[0]
    i = ice[len(ice) // 2]
    g = _glitched(log, "tau_s", i, 4999.0)
    after = slice(i, i + 300)
    assert np.max(_run(plain, g).mu_hat[after]) > 1.0          # the failure, reproduced
    est = _run(gated, g)
    assert np.max(np.abs(est.mu_hat[after] - _run(gated, log).mu_hat[after])) <= GLITCH_TOL
    assert est.rejection_counts() == {"tau_s": 1}


def test_a_real_step_is_accepted_after_gate_persist_samples(setup):
    veh, gated, _ = setup
    cfg = gated.settings
    n = 400
    log = {c: np.zeros(n) for c in ("ax", "ay", "r", "delta", "tau_s", "tau_m")}
    log["t"] = np.arange(n) * 0.01
    log["vx"] = np.full(n, 20.0)
    for w in ("omega_fl", "omega_fr", "omega_rl", "omega_rr"):
        log[w] = np.full(n, 20.0 / veh.wheel_radius)
    log["vx"][200:] = 25.0  # a speed reference that switches source: a real, lasting step
    est = _run(gated, log)
    vx_bit = 1 << MEAS_NAMES.index("vx")
    rejected_vx = np.nonzero(est.rejected.astype(np.int64) & vx_bit)[0]
    np.testing.assert_array_equal(rejected_vx, np.arange(200, 200 + cfg.gate_persist - 1))
    # the memory then follows the new level
    held = gated.memory[gated.memory_names.index("gate_held_vx")]
    assert held == 25.0


def test_a_reset_accepts_the_first_sample_after_a_gap(setup):
    veh, gated, _ = setup
    meas = np.zeros(len(MEAS_NAMES))
    meas[MEAS_NAMES.index("vx")] = 20.0
    gated.reset()
    flags = np.array([1, 1, 1, 1, 0, 0, 0, 0], dtype=float)
    for _ in range(50):
        gated.step(meas, 0.01, flags)
    jumped = meas.copy()
    jumped[MEAS_NAMES.index("vx")] = 30.0
    out = gated.step(jumped, 0.01, flags)
    assert rejected_channels(out[OUT_NAMES.index("rejected")]) == ("vx",)
    gated.reset()
    for _ in range(50):
        gated.step(meas, 0.01, flags)
    reset = flags.copy()
    reset[6] = 1.0
    out = gated.step(jumped, 0.01, reset)
    assert out[OUT_NAMES.index("rejected")] == 0.0


def test_the_ekf_is_gated_too(simulated):
    veh, gains = load_vehicle("jaguar_s_type"), load_gains(GAINS)
    cfg = load_estimator_settings(None)
    log = _log(simulated, "lateral_excitation")
    with create_estimator(veh, gains, cfg, backend="casadi", method="ekf") as ekf:
        assert ekf.memory_names[-len(gate_memory_names()):] == gate_memory_names()
        clean = ekf.run(log)
        ekf.reset()
        i = len(log["t"]) // 2
        est = ekf.run(_glitched(log, "ay", i, 39.0))
    assert est.rejection_counts() == {"ay": 1}
    assert np.max(np.abs(est.mu_hat - clean.mu_hat)) <= GLITCH_TOL


def test_c_equals_casadi_with_glitches_and_the_cli_reports_them(setup, simulated, tmp_path,
                                                                 estimator_lib):
    veh, gated, _ = setup
    log = _log(simulated, "daily_driving")
    n = len(log["t"])
    g = _glitched(_glitched(log, "tau_s", n // 3, 4999.0), "ay", 2 * n // 3, -39.0)
    ref = _run(gated, g)
    lib = estimator_lib  # built from the same vehicle, gains and settings as `gated`
    with Estimator(veh, load_gains(GAINS), gated.settings, backend="c", build_dir=lib) as c:
        out = c.run(g)
    np.testing.assert_allclose(out.mu_hat, ref.mu_hat, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(out.rejected, ref.rejected)
    path = tmp_path / "g.csv"
    write_log(g, path)
    est_path = tmp_path / "est.csv"
    assert main(["estimate", str(path), "--gains", GAINS, "--lib", str(lib),
                 "--out", str(est_path)]) == 0
    est = read_estimate(est_path)
    assert est.rejection_counts() == {"ay": 1, "tau_s": 1}


def test_the_cli_warns_once_with_the_counts(simulated, tmp_path, capsys):
    log = _log(simulated, "daily_driving")
    path = tmp_path / "g.csv"
    write_log(_glitched(log, "delta", 3000, 0.9), path)
    assert main(["estimate", str(path), "--backend", "casadi", "--gains", GAINS,
                 "--out", str(tmp_path / "e.csv")]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "glitch gate" in ln]
    assert len(lines) == 1 and lines[0].startswith("warning: ") and "delta 1" in lines[0]


@pytest.mark.slow
@pytest.mark.parametrize("channel", ["delta_dot", "grade"])
def test_glitches_in_the_optional_channels(setup, simulated, channel):
    """delta_dot and grade are optional log columns: a log that has them is gated too."""
    _, gated, _ = setup
    log = _log(simulated, "daily_driving")
    log["delta_dot"] = np.gradient(log["delta"], log["t"])
    log["grade"] = np.zeros(len(log["t"]))
    clean = _run(gated, log)
    assert clean.rejection_counts() == {}
    lo, hi = MEAS_BOUNDS[channel]
    n = len(log["t"])
    worst = 0.0
    for i in np.linspace(0.15 * n, 0.85 * n, 4).astype(int):
        for value in (0.999 * hi, 0.999 * lo):
            est = _run(gated, _glitched(log, channel, i, value))
            assert est.rejection_counts() == {channel: 1}
            worst = max(worst, np.max(np.abs(est.mu_hat - clean.mu_hat)))
    assert worst <= GLITCH_TOL


REAL_LOG = Path(__file__).resolve().parents[2] / "shared" / "data" / "stanford-20140222" / "log.csv"


@pytest.mark.slow  # 55 001 samples through the CasADi backend
@pytest.mark.skipif(not REAL_LOG.is_file(), reason="the shared real log is not beside the repo")
def test_the_real_track_log_keeps_its_data_and_loses_its_glitch():
    """The real log has one corrupted steer sample (0.478 rad among -0.048 at 671.67 s);
    its noisy accelerometers (up to 6 m/s^2 between samples) must not be gated."""
    lg = read_log(REAL_LOG, require="any")
    log = {k: np.asarray(lg[k]) for k in lg}
    n = len(log["t"])
    log["tau_s"] = np.zeros(n)  # no torque channels: the gate itself is what is tested
    log["tau_m"] = np.zeros(n)
    est = Estimator(load_vehicle("stanford_track_car"), load_gains("paper_eq22"),
                    load_estimator_settings(None), backend="casadi")
    with pytest.warns(UserWarning):  # no wheel speeds
        res = est.run(log)
    i = int(np.argmin(np.abs(log["t"] - 671.67)))
    assert "delta" in rejected_channels(res.rejected[i])
    assert sum(res.rejection_counts().values()) <= 5e-4 * n  # measured 6 of 55 001


def test_a_log_in_milliseconds_is_refused_by_the_library_too(setup, simulated):
    """The CLI checks the time base on reading; ``Estimator.run`` on columns handed over
    in code does the same instead of estimating mu_max, open loop, everywhere."""
    from frictionlab.errors import UserInputError

    _, gated, _ = setup
    log = _log(simulated, "daily_driving")
    log["t"] = log["t"] * 1000.0
    with pytest.raises(UserInputError, match="milliseconds"):
        gated.run(log)
