"""The shared real track log through ``frictionlab estimate`` (force-only: the log has no
steering torques and no wheel speeds).  Skipped when ``../shared`` is absent.

Measured 2026-12-17 (``python bench/stanford.py``), packaged vehicle ``stanford_track_car``,
``--ekf-config ekf_track``: median mu_hat 1.06 at >= 0.8 g (target 1.0-1.3: met); sideslip
RMSE 1.70 deg (target 0.6 deg, the dataset's own linear KF 0.89 deg, beta = 0 1.69 deg:
MISSED).  The sideslip bound below is a regression guard at the measured value, not the
target; the error is at high utilisation (2.6 deg RMS at >= 0.8 g, 0.15 deg below 0.3 g),
where the Brush tire's curve shape differs from this car's tires (docs/ekf.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from frictionlab.cli import main
from frictionlab.estimates import read_estimate
from frictionlab.io.ingest import load_measurements

LOG = Path(__file__).resolve().parents[2] / "shared" / "data" / "stanford-20140222" / "log.csv"

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not LOG.is_file(), reason=f"the shared real log {LOG} is absent")]


def test_estimate_on_the_track_log_gives_mu_above_one_at_high_g(tmp_path, capsys):
    from scipy.signal import butter, filtfilt

    out = tmp_path / "est.csv"
    code = main(["estimate", str(LOG), "--channel-map", "stanford_20140222", "--vehicle",
                 "stanford_track_car", "--ekf-config", "ekf_track", "--lib",
                 str(tmp_path / "lib"), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "force-only" in err  # said why: no tau_s, tau_m
    est = read_estimate(out)
    log = load_measurements(LOG, "stanford_20140222", require=("any",)).log
    assert np.all(np.isfinite(est.mu_hat)) and np.all(np.isfinite(est.beta_hat))
    b, a = butter(2, 5.0 / 50.0)
    util = np.hypot(filtfilt(b, a, log["ax"]), filtfilt(b, a, log["ay"])) / 9.80665
    assert 1.0 <= np.median(est.mu_hat[util >= 0.8]) <= 1.3
    beta_ref = np.arctan2(log["vy_ref"], log["vx"])
    rmse = np.degrees(np.sqrt(np.mean((est.beta_hat - beta_ref) ** 2)))
    assert rmse <= 1.8  # regression guard at the measured 1.70 deg; the 0.6 deg target is missed
