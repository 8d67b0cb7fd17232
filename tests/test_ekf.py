"""The EKF baseline: accuracy on the simulator, Jacobians, covariance, guards, CLI."""

from __future__ import annotations

import csv
import warnings

import numpy as np
import pytest
from runtime_support import ekf_setup

from frictionlab.cli import main
from frictionlab.config import load_gains
from frictionlab.errors import UserInputError
from frictionlab.estimates import ESTIMATE_COLUMNS, read_estimate
from frictionlab.evaluation import evaluate_patches
from frictionlab.logs import write_log
from frictionlab.runtime.api import (
    EKFEstimator,
    Estimator,
    create_estimator,
    measurement_matrix,
    method_flags,
    sample_intervals,
)
from frictionlab.runtime.ekf import build_ekf_step
from frictionlab.runtime.estimator import FLAG_NAMES, MEAS_BOUNDS, MEAS_NAMES, build_step
from frictionlab.runtime.modes import LATERAL, OPEN_LOOP
from frictionlab.runtime.preprocess import FILTER_NAMES
from frictionlab.runtime.stability import choose_substeps

SCENARIOS = ("daily_driving", "lateral_excitation")


_setup = ekf_setup

BRUSH = "brush"
"""The EKF's accuracy tests run on the Brush truth, the EKF's own tire family: on the
Magic-Formula truth the plain EKF does not meet them (measured: steady-state error 0.28
on concrete and 0.85 on ice in lateral_excitation; bench/estimation.py reports it)."""


@pytest.fixture(scope="module")
def ekf():
    veh, s, e = _setup()
    return EKFEstimator(veh, s, e)


@pytest.fixture(scope="module")
def runs(ekf, simulated):
    """``scenario -> (sim result, estimate, memory after each sample)``."""
    out = {}
    for name in SCENARIOS:
        _, res = simulated(name, tire=BRUSH)
        meas, has_w, has_dd = measurement_matrix(res.log)
        n = len(res.log["t"])
        flags = np.tile(method_flags("ekf", has_w, has_dd), (n, 1))
        dt = sample_intervals(res.log["t"], 0.01)
        ekf.reset()
        est, mem = ekf.run_arrays(meas, flags, dt, return_memory=True)
        out[name] = (res, est, mem, meas, flags)
    return out


def _patches(res, mu_hat):
    patches = evaluate_patches(res.log["t"], mu_hat, res.log["mu_ref"])
    for p in patches:
        print(f"  mu {p.mu:.3f} [{p.t_start:5.1f}, {p.t_end:5.1f}] s: steady-state error "
              f"{p.steady_state_error:.3f}, delay {p.delay}")
    return patches


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_mu_hat_is_finite_and_in_range(runs, scenario):
    _, est, _, _, _ = runs[scenario]
    s = _setup()[1]
    assert np.all(np.isfinite(est))
    assert np.all((est[:, 0] >= s.mu_min) & (est[:, 0] <= s.mu_max))
    assert set(np.unique(est[:, 2])) <= {LATERAL, OPEN_LOOP}
    assert np.all(est[:, 3] == 0.0)  # no aligning-moment bound in the EKF


def test_tracks_mu_on_lateral_excitation(runs):
    # Measured (docs/ekf.md): steady-state error 0.01 on every patch, delays 0.1-1.5 s.
    # Bound: 5x the measured error and the integrated estimator's 3 s delay target
    # (tests/test_runtime.py), so that a regression of the model, the Jacobians or the
    # noise settings fails while seed-level noise does not.
    res, est, _, _, _ = runs["lateral_excitation"]
    print("\nEKF on lateral_excitation")
    patches = _patches(res, est[:, 0])
    assert len(patches) == 4
    for p in patches:
        assert p.steady_state_error <= 0.05, p
        if p.delay is not None:
            assert p.delay <= 3.0, p


def test_daily_driving_steady_state(runs):
    # Lane changes start 4.5 s into each patch: a lateral-only estimator cannot see a
    # new surface before them, so delays of ~5 s are expected and not asserted; the
    # steady-state error is (measured 0.015-0.064, bound 0.15).
    res, est, _, _, _ = runs["daily_driving"]
    print("\nEKF on daily_driving")
    patches = _patches(res, est[:, 0])
    assert len(patches) == 4
    for p in patches:
        assert p.steady_state_error <= 0.15, p


def test_slip_angle_tracks_the_truth(runs):
    for name in SCENARIOS:
        res, est, _, _, _ = runs[name]
        err = est[:, 1] - res.truth["alpha_f"]
        # measured 0.02 / 0.11 deg; the slalom's is mostly the 28 ms filter delay
        assert np.sqrt(np.mean(err**2)) < np.deg2rad(0.2), name


def test_covariance_stays_symmetric_positive_definite(runs, ekf):
    names = ekf.memory_names
    i = names.index("P_aa")
    e = _setup()[2]
    for name in SCENARIOS:
        _, _, mem, _, _ = runs[name]
        P = mem[:, i:i + 4].reshape(-1, 2, 2)  # noqa: N806
        assert np.all(np.isfinite(P))
        np.testing.assert_array_equal(P[:, 0, 1], P[:, 1, 0])
        eig = np.linalg.eigvalsh(P)
        assert np.all(eig > 0.0), name
        assert np.all(P[:, 0, 0] >= e.p_min) and np.all(P[:, 1, 1] >= e.p_min)
        assert np.all(P[:, 1, 1] <= e.p_mu_max) and np.all(P[:, 0, 0] <= e.p_alpha_max)


def test_jacobians_equal_finite_differences(runs, ekf):
    model = ekf._step.model
    fi = [ekf.memory_names.index(n) for n in FILTER_NAMES]
    _, _, mem, meas, flags = runs["lateral_excitation"]
    dt, eps = 0.01, 1e-6
    for k in (700, 1500, 2900, 4100, 5500):
        a0, mu0 = mem[k - 1, 1], mem[k - 1, 2]
        xf = mem[k - 1, fi]

        def fd(a, mu, k=k, xf=xf):
            an, _, _, h, _, _ = model(a, mu, xf, meas[k], flags[k], dt)
            return np.r_[float(an), np.asarray(h).ravel()]

        _, _, phi, _, H, _ = model(a0, mu0, xf, meas[k], flags[k], dt)  # noqa: N806
        d_a = (fd(a0 + eps, mu0) - fd(a0 - eps, mu0)) / (2 * eps)
        d_mu = (fd(a0, mu0 + eps) - fd(a0, mu0 - eps)) / (2 * eps)
        num = np.column_stack([d_a, d_mu])
        phi, H = np.asarray(phi), np.asarray(H)  # noqa: N806
        np.testing.assert_allclose(phi[0], num[0], rtol=1e-5, atol=1e-9, err_msg=f"Phi k={k}")
        np.testing.assert_allclose(phi[1], [0.0, 1.0])  # mu: random walk
        np.testing.assert_allclose(H, num[1:], rtol=1e-5, atol=1e-4, err_msg=f"H k={k}")


@pytest.mark.slow
def test_preprocessing_equals_the_integrated_estimator(simulated):
    """The EKF's filters (runtime/preprocess.py) are those of the integrated step."""
    veh, s, e = _setup()
    gains = load_gains("eq22_x10")
    n_sub = choose_substeps(veh, gains, s).n_sub
    integ = build_step(veh, gains, s, n_sub)
    ekf_step = build_ekf_step(veh, s, e, n_sub=n_sub)
    _, res = simulated("lateral_excitation", tire=BRUSH)
    meas, has_w, has_dd = measurement_matrix(res.log)
    n = 1500
    flags = np.tile(method_flags("integrated", has_w, has_dd), (n, 1))
    dt = sample_intervals(res.log["t"], 0.01)[:n]
    mem_i, _ = integ.function.mapaccum(n)(integ.initial_memory, meas[:n].T, flags.T, dt)
    mem_e, _ = ekf_step.function.mapaccum(n)(ekf_step.initial_memory, meas[:n].T, flags.T, dt)
    ii = [integ.memory.index(c) for c in FILTER_NAMES]
    ie = [ekf_step.memory.index(c) for c in FILTER_NAMES]
    np.testing.assert_allclose(np.asarray(mem_e)[ie], np.asarray(mem_i)[ii], rtol=1e-10,
                               atol=1e-10)


def _flags(**on):
    vals = dict.fromkeys(FLAG_NAMES, 0.0)
    vals.update(enable_lateral=1.0, has_wheel_speeds=1.0, has_delta_dot=1.0)
    vals.update({k: float(v) for k, v in on.items()})
    return np.array([vals[n] for n in FLAG_NAMES])


def test_hold_low_speed_reset_and_disabled_update(runs, ekf):
    _, _, mem, meas, _ = runs["lateral_excitation"]
    fn = ekf._step.function
    k = 3000
    m0 = mem[k - 1]
    names = ekf.memory_names
    i_mu, i_a, i_pm = names.index("mu"), names.index("alpha_f"), names.index("P_mm")
    for kind, x, fl in (("hold", meas[k], _flags(hold=1)),
                        ("slow", np.where(np.array(MEAS_NAMES) == "vx", 1.0, meas[k]), _flags()),
                        ("disabled", meas[k], _flags(enable_lateral=0))):
        start = m0.copy()
        if kind == "slow":  # the car has slowed down: a lasting low speed, not a glitch
            start[names.index("gate_held_vx")] = 1.0
        m1, out = fn(start, x, fl, 0.01)
        m1, out = np.asarray(m1).ravel(), np.asarray(out).ravel()
        assert out[2] == OPEN_LOOP, kind
        assert out[0] == pytest.approx(m0[i_mu], abs=1e-15), kind
        assert m1[i_pm] == pytest.approx(m0[i_pm] + ekf.ekf.q_mu * 0.01), kind  # mu: random walk
        if kind != "disabled":
            assert m1[i_a] == m0[i_a], kind
    m1, out = fn(m0, meas[k], _flags(reset=1), 0.01)
    m1 = np.asarray(m1).ravel()
    assert out[2] == LATERAL
    assert abs(m1[i_a]) < abs(m0[i_a]) + 0.02  # restarted from alpha_f = 0
    assert abs(m1[i_mu] - m0[i_mu]) < 0.05      # mu kept
    # an interval beyond the RK4 limit is a gap: the filters restart at the present sample
    assert ekf._step.dt_max < 0.5
    m2, out = fn(m0, meas[k], _flags(), 0.5)
    m2 = np.asarray(m2).ravel()
    assert np.all(np.isfinite(m2))
    assert m2[names.index("d1")] == pytest.approx(meas[k][MEAS_NAMES.index("delta")], abs=1e-15)


def test_any_finite_input_gives_an_in_range_estimate(ekf):
    rng = np.random.default_rng(4)
    s = _setup()[1]
    n = 20000
    lo = np.array([MEAS_BOUNDS[m][0] for m in MEAS_NAMES])
    hi = np.array([MEAS_BOUNDS[m][1] for m in MEAS_NAMES])
    meas = rng.uniform(lo * 10, hi * 10, (n, len(MEAS_NAMES)))
    flags = (rng.uniform(size=(n, len(FLAG_NAMES))) > 0.3).astype(float)
    dt = rng.uniform(0.0, 1.0, n)
    ekf.reset()
    out, mem = ekf.run_arrays(meas, flags, dt, return_memory=True)
    assert np.all(np.isfinite(out)) and np.all(np.isfinite(mem))
    assert np.all((out[:, 0] >= s.mu_min) & (out[:, 0] <= s.mu_max))
    i = ekf.memory_names.index("P_aa")
    assert np.all(np.linalg.eigvalsh(mem[:, i:i + 4].reshape(-1, 2, 2)) > 0.0)


def test_per_step_calls_equal_the_batch(runs, ekf):
    _, est, _, meas, flags = runs["lateral_excitation"]
    ekf.reset()
    steps = np.array([ekf.step(meas[i], 0.01, flags[i]) for i in range(300)])
    np.testing.assert_allclose(steps, est[:300], rtol=1e-12, atol=1e-14)


def test_dispatch_through_the_api():
    veh, s, e = _setup()
    gains = load_gains("eq22_x10")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no fallback any more: the EKF has a C build too
        est = create_estimator(veh, gains, s, backend="casadi", method="ekf", ekf_settings=e)
    assert isinstance(est, EKFEstimator) and est.backend == "casadi" and est.kind == "ekf"
    one = Estimator(veh, gains, s, backend="casadi", method="ekf")  # the same runner
    assert one.kind == "ekf" and one.memory_names == est.memory_names
    with pytest.raises(UserInputError, match="backend"):
        EKFEstimator(veh, s, backend="fortran")


@pytest.mark.slow
def test_cli_estimate_method_ekf_writes_the_pinned_file(tmp_path, simulated, capsys):
    _, res = simulated("lateral_excitation", tire=BRUSH)
    log = tmp_path / "lat.csv"
    write_log(res.log, log)
    out = tmp_path / "est.csv"
    assert main(["estimate", str(log), "--method", "ekf", "--backend", "casadi",
                 "--out", str(out)]) == 0
    with open(out, newline="") as fh:
        header = next(csv.reader(fh))
    assert ESTIMATE_COLUMNS == ("t", "mu_hat", "alpha_f_hat", "mode", "mu_lower")
    # pinned, then extras
    assert tuple(header) == ESTIMATE_COLUMNS + ("rejected", "mu_std", "beta_hat")
    est = read_estimate(out)
    assert len(est.t) == len(res.log["t"])
    assert set(est.mode_names) <= {"lateral", "open_loop"}
    assert "casadi backend, ekf" in capsys.readouterr().err
    # the default backend (c) builds the EKF's C library (tests/test_ekf_c.py)
    out_c = tmp_path / "est-c.csv"
    assert main(["estimate", str(log), "--method", "ekf", "--lib", str(tmp_path / "ekf-build"),
                 "--out", str(out_c)]) == 0
    err = capsys.readouterr().err
    assert "c backend, ekf" in err and "library built" in err and "warning" not in err
    est_c = read_estimate(out_c)
    np.testing.assert_allclose(est_c.mu_hat, est.mu_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(est_c.alpha_f_hat, est.alpha_f_hat, rtol=0, atol=1e-9)


def test_quality_flags_hold_and_reset(ekf, simulated):
    from types import SimpleNamespace

    _, res = simulated("lateral_excitation", tire=BRUSH)
    n = len(res.log["t"])
    hold = np.zeros(n, bool)
    hold[2000:2100] = True
    reset = np.zeros(n, bool)
    reset[3000] = True
    log = dict(res.log)
    log["ay"] = np.where(hold, np.nan, log["ay"])  # invalid samples may be NaN
    ekf.reset()
    est = ekf.run(log, SimpleNamespace(hold=hold, reset=reset))
    assert np.all(np.isfinite(est.mu_hat))
    assert set(np.asarray(est.mode_names)[hold]) == {"open_loop"}
    assert np.all(est.mu_hat[2000:2100] == est.mu_hat[1999])
    with pytest.raises(UserInputError, match="quality"):
        ekf.run(res.log, SimpleNamespace(hold=hold[:10], reset=reset[:10]))


@pytest.mark.slow  # one simulation (cached) and two EKF runs of ~1500 steps
def test_the_friction_floor_holds_and_does_nothing_above_it(simulated):
    """``accel_floor``: mu_hat >= f sqrt(ax_lp^2 + ay_f^2)/g on every valid sample (the
    tires cannot carry more than mu times the load), with the filtered accelerations the
    step keeps in its memory; where the estimate without it is above the floor, the floor
    changes nothing until it first binds."""
    from dataclasses import replace

    from frictionlab.models.parameters import GRAVITY

    veh, s, e = _setup()
    assert e.accel_floor == 0.9  # the packaged value (docs/ekf.md)
    # a filter sure of a far too low mu on a high-friction road (start at mu_min with its
    # variance and random walk at their floors): the floor must lift mu_hat
    s = replace(s, mu_init=s.mu_min)
    e = replace(e, p0_mu=1e-12, q_mu=1e-12)
    _, res = simulated("lateral_excitation", tire=BRUSH)
    meas, has_w, has_dd = measurement_matrix(res.log)
    n = len(res.log["t"]) // 2
    flags = np.tile(method_flags("ekf", has_w, has_dd), (n, 1))
    dt = sample_intervals(res.log["t"], 0.01)[:n]
    floored = EKFEstimator(veh, s, e)
    est, mem = floored.run_arrays(meas[:n], flags, dt, return_memory=True)
    free = EKFEstimator(veh, s, replace(e, accel_floor=0.0)).run_arrays(meas[:n], flags, dt)
    names = list(floored.memory_names)
    ax_lp, ay_f = mem[:, names.index("ax_lp")], mem[:, names.index("y1")]
    floor = np.minimum(0.9 * np.hypot(ax_lp, ay_f) / GRAVITY, s.mu_max)
    valid = meas[:n, MEAS_NAMES.index("vx")] > s.min_speed
    mu = est[:, 0]
    assert np.all(mu[valid] >= floor[valid] - 1e-12)
    # it bound: without it the estimate sat below the floor on many samples
    below = valid & (free[:, 0] < floor - 0.05)
    assert below.sum() > 50
    # before it first binds the two runs are the same filter
    first = int(np.argmax(valid & (free[:, 0] < floor)))
    np.testing.assert_array_equal(mu[:first], free[:first, 0])
    # the filtered ax is a low-pass of the measured one (no lag beyond ~0.1 s at 8 Hz)
    ax = meas[:n, MEAS_NAMES.index("ax")]
    assert np.abs(ax_lp - ax).mean() < np.abs(ax - ax.mean()).mean()
