"""The shared real track log through the documented CLI route, ``identify --only tire``
on the log, then ``estimate`` with the identified vehicle (force-only: the log has no
steering torques and no wheel speeds).  Skipped when ``../shared`` is absent.

Measured 2026-12-17 (``python bench/stanford.py``; the same through this CLI route):
median mu_hat 1.131 at >= 0.8 g (target 1.0-1.3: met); sideslip RMSE 0.528 deg (target
0.6 deg: met; the dataset's own linear KF 0.89 deg, beta = 0 1.69 deg).  What made the
difference (``docs/ekf.md``): the log's front axle is about 0.6 times as stiff as its
rear (``test_the_front_axle_is_softer_than_the_one_shared_tire``), which one Brush tire
cannot express; ``identify`` now writes a per-axle similarity ``lateral_tire`` (residual
326 N against the Brush's 565 N) and the force-only EKF uses it (0.651 deg before).  Its
curve shape C = 1.65 is fixed, not identified (this log cannot tell C apart): with C = 1.3
through the same route the RMSE is 0.736 deg, so the margin rests on that choice.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from frictionlab.cli import main
from frictionlab.estimates import read_estimate
from frictionlab.io.ingest import load_measurements

LOG = Path(__file__).resolve().parents[2] / "shared" / "data" / "stanford-20140222" / "log.csv"
BENCH = Path(__file__).resolve().parents[1] / "bench" / "stanford.py"

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not LOG.is_file(), reason=f"the shared real log {LOG} is absent")]


def test_identify_then_estimate_on_the_track_log(tmp_path, capsys):
    from scipy.signal import butter, filtfilt

    veh = tmp_path / "identified.yaml"
    assert main(["identify", str(LOG), "--channel-map", "stanford_20140222", "--vehicle",
                 "stanford_track_car", "--config", "track", "--only", "tire",
                 "--out", str(veh)]) == 0
    out = tmp_path / "est.csv"
    code = main(["estimate", str(LOG), "--channel-map", "stanford_20140222", "--vehicle",
                 str(veh), "--lib", str(tmp_path / "lib"), "--out", str(out)])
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
    assert rmse <= 0.6  # the target (measured 0.528 deg)


def test_the_front_axle_is_softer_than_the_one_shared_tire():
    """The limit of the force-only estimate on this log, as ``bench/stanford.py`` measures it.

    Eq. 38 axle forces against the slip angles from ``vy_ref``: the front axle's small-slip
    stiffness is below 0.7 of the rear's (measured 64.8 / 106.5 kN/rad = 0.61), a Brush
    fit per axle leaves at most 0.75 of the residual RMS of one shared stiffness (measured
    293 N / 462 N = 0.63), and its front stiffness is below 0.7 of its rear (75.4 / 126.6
    kN/rad = 0.60).  The packaged vehicle file cannot express this.
    """
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_stanford", BENCH)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    check = bench.tire_check(LOG, "stanford_track_car", 1.087)
    small = check["small_slip_axle_stiffness"]
    assert small["front"] < 0.7 * small["rear"]
    per_axle, shared = check["brush_fit_per_axle"], check["brush_fit_shared"]
    assert per_axle["residual_rms_N"] < 0.75 * shared["residual_rms_N"]
    assert per_axle["front"] < 0.7 * per_axle["rear"]
