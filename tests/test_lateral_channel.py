"""``lateral_channel: ekf``: the EKF as the lateral estimator inside the integrated
switching (runtime/fusion.py) -- the hand-over identities, a positive-definite
covariance, C against CasADi, and the config key."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from runtime_support import inputs

from frictionlab.config import ConfigError
from frictionlab.runtime.api import Estimator, measurement_matrix, method_flags
from frictionlab.runtime.codegen import BuildInputs, ensure_build
from frictionlab.runtime.fusion import EKF_PREFIX
from frictionlab.runtime.layout import OUT_NAMES
from frictionlab.runtime.modes import (
    ALIGNING_PEAK,
    LATERAL,
    LONG_LARGE_SLIP,
    LONG_SMALL_SLIP,
    OPEN_LOOP,
)
from frictionlab.runtime.step import StepInputs
from frictionlab.settings_files import load_estimator_settings


def _ekf_channel() -> BuildInputs:
    base = inputs()
    return BuildInputs(base.vehicle, base.gains,
                       dataclasses.replace(base.settings, lateral_channel="ekf"))


def _run(simulated, method: str):
    """Memory after and output of every sample of ``daily_driving`` with the EKF channel
    (CasADi), for the flags of ``method``."""
    step = _ekf_channel().build_step()
    _, res = simulated("daily_driving")
    meas, has_w, has_dd = measurement_matrix(res.log)
    flags = np.tile(method_flags(method, has_w, has_dd), (len(meas), 1))
    n = len(meas)
    mem, out = step.function.mapaccum(n)(step.initial_memory, meas.T, flags.T,
                                         np.full(n, 0.01))
    idx = {name: i for i, name in enumerate(step.memory)}
    return step, np.asarray(mem), np.asarray(out), idx


@pytest.fixture(scope="module")
def trace(simulated):
    """``daily_driving`` (lateral, aligning-peak, small-slip and open-loop modes) through
    the integrated method with the EKF channel."""
    return _run(simulated, "integrated")


def test_the_key_is_optional_and_checked(tmp_path):
    base = load_estimator_settings(None)
    assert base.lateral_channel is None  # the paper's observer
    from frictionlab.config import resolve_config

    src = resolve_config("default", "estimator").read_text()
    good = tmp_path / "ekf.yaml"
    good.write_text(src + "lateral_channel: ekf\n")
    assert load_estimator_settings(str(good)).lateral_channel == "ekf"
    bad = tmp_path / "bad.yaml"
    bad.write_text(src + "lateral_channel: kalman\n")
    with pytest.raises(ConfigError, match="lateral_channel.*must be one of: observer, ekf"):
        load_estimator_settings(str(bad))


def test_without_the_key_the_step_and_its_hashes_are_unchanged():
    base = inputs()
    plain = StepInputs(base.vehicle, base.gains, base.settings)
    assert plain.ekf is None and "ekf" not in plain.hashes()
    fused = _ekf_channel()
    assert fused.ekf is not None and "ekf" in fused.hashes()
    assert fused.hashes()["vehicle"] == plain.hashes()["vehicle"]


@pytest.mark.slow  # one simulation (cached) and ~2000 CasADi steps
def test_the_lateral_modes_report_the_ekf_and_the_longitudinal_ones_lead_it(trace):
    _, mem, out, idx = trace
    mode = out[OUT_NAMES.index("mode")]
    mu_hat = out[OUT_NAMES.index("mu_hat")]
    reports = np.isin(np.round(mode), (LATERAL, ALIGNING_PEAK))
    leads = np.isin(np.round(mode), (LONG_SMALL_SLIP, LONG_LARGE_SLIP))
    held = np.round(mode) == OPEN_LOOP
    # every kind of sample is there
    assert reports.sum() > 100 and leads.sum() > 100 and held.sum() > 100
    # one estimate: the integrated memory and the EKF's hold what is reported (exact:
    # assignments) -- where the EKF reports, where a longitudinal estimator leads, and
    # where the switching holds (the EKF does not run on unexcited samples by itself)
    np.testing.assert_array_equal(mem[idx["mu"]], mu_hat)
    np.testing.assert_array_equal(mem[idx[EKF_PREFIX + "mu"]], mu_hat)
    held_next = np.flatnonzero(held[1:] & held[:-1]) + 1
    np.testing.assert_array_equal(mu_hat[held_next], mu_hat[held_next - 1])
    # the slip angle is the EKF's in every mode, and the integrated observer starts from it
    alpha = out[OUT_NAMES.index("alpha_f_hat")]
    np.testing.assert_array_equal(mem[idx[EKF_PREFIX + "alpha_f"]], alpha)
    np.testing.assert_array_equal(mem[idx["alpha_f"]], alpha)
    # the reported spread: the EKF's plus the channel's model error where the EKF reports,
    # the integrated tracker's elsewhere
    std = out[OUT_NAMES.index("mu_std")]
    assert np.all(std[reports] ** 2 >= mem[idx[EKF_PREFIX + "P_mm"]][reports])
    np.testing.assert_allclose(std[~reports] ** 2, mem[idx["mu_var"]][~reports], rtol=1e-12)


@pytest.mark.slow  # ~2000 CasADi steps
def test_with_the_lateral_channel_alone_the_ekf_runs_on_where_the_switching_holds(
        simulated):
    # method lateral: no longitudinal estimator holds mu, so the EKF is not pinned
    _, mem, out, idx = _run(simulated, "lateral")
    mode = np.round(out[OUT_NAMES.index("mode")])
    mu_hat = out[OUT_NAMES.index("mu_hat")]
    held = mode == OPEN_LOOP
    assert held.sum() > 100 and (mode == LATERAL).sum() > 100
    ekf_mu = mem[idx[EKF_PREFIX + "mu"]]
    # where the EKF reports, one estimate; where the switching holds, the EKF moves on
    np.testing.assert_array_equal(ekf_mu[mode == LATERAL], mu_hat[mode == LATERAL])
    assert np.mean(np.abs(ekf_mu[held] - mu_hat[held]) > 1e-3) > 0.5


@pytest.mark.slow
def test_the_handed_over_covariance_stays_positive_definite(trace):
    _, mem, _, idx = trace
    p_aa, p_am, p_mm = (mem[idx[EKF_PREFIX + n]] for n in ("P_aa", "P_am", "P_mm"))
    assert np.all(p_aa > 0) and np.all(p_mm > 0)
    # the correlation limit of the EKF's own guard, 0.999, is kept by the hand-over
    assert np.all(np.abs(p_am) <= 0.999 * np.sqrt(p_aa * p_mm) * (1 + 1e-12))
    np.testing.assert_array_equal(p_am, mem[idx[EKF_PREFIX + "P_ma"]])


@pytest.mark.slow
def test_estimates_are_finite_and_in_range(trace):
    step, _, out, _ = trace
    s = step.inputs.settings
    mu_hat = out[OUT_NAMES.index("mu_hat")]
    assert np.all(np.isfinite(out))
    assert np.all((mu_hat >= s.mu_min) & (mu_hat <= s.mu_max))


@pytest.mark.slow  # a C build of its own (~10 s)
def test_c_and_casadi_agree(tmp_path, simulated):
    fused = _ekf_channel()
    folder = ensure_build(fused, tmp_path / "build").folder
    v, g, s = fused.vehicle, fused.gains, fused.settings
    _, res = simulated("lateral_excitation")
    with Estimator(v, g, s, "c", build_dir=folder) as c:
        a = c.run(res.log)
    b = Estimator(v, g, s, "casadi").run(res.log)
    for field in ("mu_hat", "alpha_f_hat", "mode", "mu_lower", "mu_std"):
        # the same generated expression graph, evaluated by C and by the CasADi VM
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=1e-9,
                                   atol=1e-12, err_msg=field)


def test_the_ekf_settings_reach_the_integrated_step():
    from frictionlab.runtime.api import create_estimator
    from frictionlab.settings_files import load_ekf_settings

    fused = _ekf_channel()
    mine = dataclasses.replace(load_ekf_settings(), q_mu=0.02)
    est = create_estimator(fused.vehicle, fused.gains, fused.settings, backend="casadi",
                           ekf_settings=mine)
    assert est.ekf_settings == mine
    # and they key a C build: other EKF settings, another build
    other = BuildInputs(fused.vehicle, fused.gains, fused.settings, ekf=mine)
    assert other.key() != fused.key()


def test_a_moment_bound_above_the_ekf_in_a_lateral_mode_restarts_its_window():
    """The EKF, trusted in the lateral modes, below the Eq. 26 bound: the bound's window
    holds moments of an earlier surface, so it restarts (runtime/fusion.py); above the
    bound, or outside the lateral modes, the window is the integrated step's."""
    step = _ekf_channel().build_step()
    fuse = step.parts["fuse"]
    integrated = [n for n in step.memory if not n.startswith(EKF_PREFIX)]
    window = [i for i, n in enumerate(integrated)
              if n == "peak_current" or n.startswith("peak_block_")]
    assert len(window) == step.inputs.settings.peak_blocks + 1
    rng = np.random.default_rng(3)
    i_next = rng.uniform(0.1, 50.0, len(integrated))
    e_next = rng.uniform(0.1, 1.0, len(step.memory) - len(integrated))
    flags = method_flags("integrated", True, False)

    def window_after(mode: int, ekf_mu: float) -> np.ndarray:
        i_out, e_out = np.zeros(len(OUT_NAMES)), np.zeros(len(OUT_NAMES))
        i_out[OUT_NAMES.index("mode")] = mode
        i_out[OUT_NAMES.index("mu_lower")] = 0.52
        i_out[OUT_NAMES.index("mu_hat")] = 0.52
        e_out[OUT_NAMES.index("mu_hat")] = ekf_mu
        mem_next, out = fuse(i_next, i_out, e_next, e_out, flags)
        return np.asarray(mem_next).ravel()[window]

    for mode in (LATERAL, ALIGNING_PEAK):
        np.testing.assert_array_equal(window_after(mode, 0.39), 0.0)
        np.testing.assert_array_equal(window_after(mode, 0.60), i_next[window])
    for mode in (LONG_SMALL_SLIP, LONG_LARGE_SLIP, OPEN_LOOP):
        np.testing.assert_array_equal(window_after(mode, 0.39), i_next[window])


@pytest.mark.slow  # one simulation and ~6000 CasADi steps
def test_a_drop_in_a_lateral_manoeuvre_is_not_undone_by_the_old_surface_s_moments(simulated):
    # lateral_excitation on the Brush truth drops from 0.925 to 0.375 at 15.1 s, mid-
    # manoeuvre: the EKF follows at once; before the window restarted, the bound of the
    # concrete's moments lifted the held estimate back to 0.71 when the mode left lateral
    step = _ekf_channel().build_step()
    _, res = simulated("lateral_excitation", tire="brush")
    meas, has_w, has_dd = measurement_matrix(res.log)
    n = len(meas)
    flags = np.tile(method_flags("integrated", has_w, has_dd), (n, 1))
    mem, out = step.function.mapaccum(n)(step.initial_memory, meas.T, flags.T,
                                         np.full(n, 0.01))
    mem, out = np.asarray(mem), np.asarray(out)
    idx = {name: i for i, name in enumerate(step.memory)}
    t, ref = np.asarray(res.log["t"]), np.asarray(res.log["mu_ref"])
    change = t[np.flatnonzero(np.abs(np.diff(ref)) > 0.01)[0] + 1]
    assert 14.5 < change < 15.5 and abs(ref[t > change + 0.5][0] - 0.375) < 1e-6
    mu_hat = out[OUT_NAMES.index("mu_hat")]
    after = (t >= change + 1.5) & (t < 30.0)  # the 0.375 patch, past the EKF's settling
    assert np.max(np.abs(mu_hat[after] - 0.375)) <= 0.05  # measured 0.041 (0.339 before)
    # where the EKF reported below the bound, the window is empty in the memory after
    mode = np.round(out[OUT_NAMES.index("mode")])
    below = (np.isin(mode, (LATERAL, ALIGNING_PEAK))
             & (mu_hat < out[OUT_NAMES.index("mu_lower")]))
    assert below.any()
    window = [idx[k] for k in idx if k == "peak_current" or k.startswith("peak_block_")]
    np.testing.assert_array_equal(mem[window][:, below], 0.0)
