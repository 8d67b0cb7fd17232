"""Faults in otherwise good logs: dropout, stuck sensor, bias steps in ay and tau_s.

Each fault is injected into a simulated log (``daily_driving``, ``lateral_excitation``),
the log goes through the file -> :func:`frictionlab.ingest.load_measurements` path and
the C estimator (gains ``eq22_x10``). Required: mu_hat finite and within
[mu_min, mu_max] everywhere, never stuck at a bound (no divergence), ``open_loop``
during a dropout, and a mean error |mu_hat - mu_ref| after the fault within a stated
margin of the clean run's error over the same samples (numbers in docs/real-logs.md).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from runtime_support import inputs

from frictionlab.ingest import DataQualityWarning, load_measurements
from frictionlab.logs import Log, write_log
from frictionlab.runtime.api import Estimator

T_FAULT = 25.0
"""Fault onset [s]: mid-run, on the second surface patch of both scenarios."""

# fault -> allowed increase of the mean error after the fault over the clean run's
MARGIN = {"dropout": 0.01, "stuck_ay": 0.01, "bias_ay": 0.04, "bias_tau_s": 0.03}


@pytest.fixture(scope="module")
def lib(estimator_lib):
    """The default build the whole test run shares (conftest.py); read-only."""
    return estimator_lib


def _estimate(lib, log, quality=None):
    i = inputs()
    with Estimator(i.vehicle, i.gains, i.settings, "c", build_dir=lib) as est:
        return est.run(log, quality)


def _inject(log: dict, fault: str) -> dict:
    d = {k: np.array(v, dtype=float) for k, v in log.items()}
    t = d["t"]
    if fault == "dropout":  # the CAN frame with the chassis sensors stops for 2 s
        m = (t >= T_FAULT) & (t < T_FAULT + 2.0)
        for c in ("ay", "r", "delta", "tau_s", "tau_m"):
            d[c][m] = np.nan
    elif fault == "stuck_ay":  # ay repeats its last value for 5 s
        m = (t >= T_FAULT) & (t < T_FAULT + 5.0)
        d["ay"][m] = d["ay"][np.flatnonzero(m)[0]]
    elif fault == "bias_ay":  # +0.5 m/s^2 offset step (a knocked accelerometer)
        d["ay"][t >= T_FAULT] += 0.5
    elif fault == "bias_tau_s":  # +3 N m offset step (torque sensor zero drift)
        d["tau_s"][t >= T_FAULT] += 3.0
    return d


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["daily_driving", "lateral_excitation"])
@pytest.mark.parametrize("fault", list(MARGIN))
def test_fault_degrades_gracefully(lib, simulated, tmp_path, scenario, fault, capsys):
    # Brush truth: this tests the fault handling against the clean run; on the
    # Magic-Formula truth the clean lateral_excitation estimate itself sits at a bound
    # a third of the time (issue of the lateral channel, bench/estimation.py).
    _, res = simulated(scenario, tire="brush")
    clean = _estimate(lib, res.log)
    path = write_log(Log.from_columns(_inject(res.log, fault)), tmp_path / "fault.csv")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ing = load_measurements(path)
    out = _estimate(lib, ing.log, ing.quality)
    s = inputs().settings
    t, mu = res.log["t"], res.log["mu_ref"]
    assert np.all(np.isfinite(out.mu_hat)) and np.all(np.isfinite(out.alpha_f_hat))
    assert np.all((out.mu_hat >= s.mu_min) & (out.mu_hat <= s.mu_max))
    at_bound = np.isclose(out.mu_hat, s.mu_min) | np.isclose(out.mu_hat, s.mu_max)
    assert at_bound.mean() < 0.02  # no divergence to a bound
    before, after = t < T_FAULT, t >= T_FAULT
    np.testing.assert_array_equal(out.mu_hat[before], clean.mu_hat[before])
    err_clean = float(np.mean(np.abs(clean.mu_hat[after] - mu[after])))
    err_fault = float(np.mean(np.abs(out.mu_hat[after] - mu[after])))
    with capsys.disabled():
        print(f"\n{scenario} {fault}: error after the fault {err_fault:.3f} "
              f"(clean {err_clean:.3f}); {ing.quality.summary()}")
    assert err_fault <= err_clean + MARGIN[fault]
    if fault == "dropout":
        m = (t >= T_FAULT) & (t < T_FAULT + 2.0)
        assert ing.quality.hold[m].all() and not ing.quality.hold[~m].any()
        assert set(np.asarray(out.mode_names)[m]) == {"open_loop"}
        held = out.mu_hat[m]
        assert np.all(held == held[0])  # mu_hat frozen during the dropout
        assert ing.quality.reset[np.flatnonzero(m)[-1] + 1]
        assert any(issubclass(w.category, DataQualityWarning) for w in caught)
    if fault == "stuck_ay":
        assert any("stuck" in str(w.message) and "'ay'" in str(w.message) for w in caught)
