"""MDF4 through asammdf: vendor names, degrees and km/h, two sample rates -> same estimate.

The MDF file is written by the test: a 200 Hz simulation, chassis channels in one
channel group at 100 Hz and steering angle/rate plus wheel speeds in a second group at
200 Hz, in vendor names and units. The equivalent canonical CSV holds the 100 Hz
samples. Tolerances: the ingested columns agree to 1e-9 (relative, unit conversions);
the estimates agree to 1e-6 on at least 99 % of the samples and in mean error against
mu_ref to 1e-3 (a rare threshold decision in the mode logic can flip on a 1e-13
input difference and differ for a few samples; measured: 11 of 7201 samples).
"""

from __future__ import annotations

import builtins
import dataclasses
import gc
import tempfile
import warnings

import numpy as np
import pytest
import yaml
from runtime_support import GAINS

from frictionlab.cli import main
from frictionlab.config import load_vehicle
from frictionlab.errors import UserInputError
from frictionlab.estimates import read_estimate
from frictionlab.ingest import load_measurements
from frictionlab.io.mdf import channel_names
from frictionlab.logs import Log, LogError, write_log
from frictionlab.simulator.api import load_simulator_settings, simulate

asammdf = pytest.importorskip("asammdf")

RATIO = 16.0
G = 9.80665
RPM = 60.0 / (2.0 * np.pi)
WHEELS = ("fl", "fr", "rl", "rr")
MAP = {
    "channels": {
        "vx": {"source": "VehSpd", "unit": "km/h"},
        "ax": {"source": "AccLong", "unit": "g"},
        "ay": {"source": "AccLat", "unit": "g"},
        "r": {"source": "YawRate", "unit": "deg/s"},
        "delta": {"source": "SteerWhlAng", "unit": "deg", "scale": 1.0 / RATIO},
        "delta_dot": {"source": "SteerWhlRate", "unit": "deg/s", "steering_ratio": RATIO},
        "tau_s": {"source": "TqDrv", "unit": "N*m"},
        "tau_m": {"source": "TqEps", "unit": "Nm"},
        "grade": {"source": "RoadGrade", "unit": "rad"},
        **{f"omega_{w}": {"source": f"WhlSpd{w.upper()}", "unit": "rpm"} for w in WHEELS},
    },
    "rate": 100,
}


def _write_mdf(path, slow, fast):
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    ts = slow["t"]
    mdf.append([Signal(slow["vx"] * 3.6, ts, name="VehSpd", unit="km/h"),
                Signal(slow["ax"] / G, ts, name="AccLong", unit="g"),
                Signal(slow["ay"] / G, ts, name="AccLat", unit="g"),
                Signal(np.rad2deg(slow["r"]), ts, name="YawRate", unit="deg/s"),
                Signal(slow["tau_s"], ts, name="TqDrv", unit="Nm"),
                Signal(slow["tau_m"], ts, name="TqEps", unit="Nm"),
                Signal(slow["grade"], ts, name="RoadGrade", unit="rad")])
    tf = fast["t"]
    mdf.append([Signal(np.rad2deg(fast["delta"]) * RATIO, tf, name="SteerWhlAng", unit="deg"),
                Signal(np.rad2deg(fast["delta_dot"]) * RATIO, tf, name="SteerWhlRate",
                       unit="deg/s")]
               + [Signal(fast[f"omega_{w}"] * RPM, tf, name=f"WhlSpd{w.upper()}", unit="rpm")
                  for w in WHEELS])
    mdf.save(str(path), overwrite=True)
    mdf.close()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("mdf")
    s = load_simulator_settings()
    # Brush truth: an I/O test; on the Magic-Formula truth the estimate is more sensitive
    # to the MDF's interpolation of the 200 Hz channels (96.9 % of samples within 1e-6).
    s = dataclasses.replace(s, sensors=dataclasses.replace(s.sensors, rate=200.0),
                            truth=dataclasses.replace(s.truth, tire="brush"))
    res = simulate(load_vehicle("jaguar_s_type"), "daily_driving", s)
    fast = {k: np.asarray(v) for k, v in res.log.items()}
    slow = {k: v[::2] for k, v in fast.items()}
    canon = {k: slow[k] for k in ("t", *MAP["channels"], "mu_ref")}
    write_log(Log.from_columns(canon), root / "canon.csv")
    _write_mdf(root / "vendor.mf4", slow, fast)
    (root / "map.yaml").write_text(yaml.safe_dump(MAP))
    return root, slow


def test_mdf_columns_equal_the_canonical_csv(files):
    root, _ = files
    mdf = load_measurements(root / "vendor.mf4", root / "map.yaml")
    csv = load_measurements(root / "canon.csv", require="lateral")
    assert mdf.rate == 100.0 and mdf.log.n_samples == csv.log.n_samples
    assert not (mdf.quality.hold.any() or mdf.quality.bridged.any())
    rates = {c.column: round(c.rate) for c in mdf.channels}
    assert rates["vx"] == 100 and rates["delta"] == 200
    for name in MAP["channels"]:
        np.testing.assert_allclose(mdf.log[name], csv.log[name], rtol=1e-9, atol=1e-12,
                                   err_msg=name)


def test_mdf_estimate_matches_the_csv_estimate(files, estimator_lib):
    root, slow = files
    lib = estimator_lib
    for src, extra in (("vendor.mf4", ["--channel-map", str(root / "map.yaml")]),
                       ("canon.csv", [])):
        out = root / f"{src}.est.csv"
        assert main(["estimate", str(root / src), "--gains", GAINS, "--lib", str(lib),
                     "--out", str(out), *extra]) == 0
    a = read_estimate(root / "vendor.mf4.est.csv")
    b = read_estimate(root / "canon.csv.est.csv")
    diff = np.abs(a.mu_hat - b.mu_hat)
    assert np.mean(diff < 1e-6) >= 0.99, np.sort(diff)[-20:]
    mu = slow["mu_ref"]
    assert abs(np.mean(np.abs(a.mu_hat - mu)) - np.mean(np.abs(b.mu_hat - mu))) < 1e-3


def test_a_slower_channel_is_interpolated_not_flagged(files, tmp_path):
    """Steering at 50 Hz next to 100 Hz chassis channels: aligned, no bridged flags."""
    _, slow = files
    quarter = {k: v[::2] for k, v in slow.items()}
    _write_mdf(tmp_path / "v.mf4", slow, quarter)
    (tmp_path / "map.yaml").write_text(yaml.safe_dump(MAP))
    res = load_measurements(tmp_path / "v.mf4", tmp_path / "map.yaml")
    assert not res.quality.bridged.any() and not res.quality.hold.any()
    d, ref = res.log["delta"], slow["delta"]
    # the 50 Hz samples are kept, the 100 Hz points between them are the midpoints
    np.testing.assert_allclose(d[::2], ref[::2], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(d[1:-1:2], 0.5 * (ref[0:-2:2] + ref[2::2]), rtol=1e-9,
                               atol=1e-15)


def test_missing_mdf_channel_is_named(files, tmp_path):
    root, _ = files
    bad = {"channels": {**MAP["channels"], "r": {"source": "YawRateX", "unit": "deg/s"}}}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(LogError, match="YawRateX"):
        load_measurements(root / "vendor.mf4", tmp_path / "m.yaml")


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_garbage_mdf_is_a_log_error(tmp_path, monkeypatch):
    # asammdf copies an unfinalised file (these flags) into its temporary folder and
    # left the copy there when it could not parse it: nothing may be left behind
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    tempfile.tempdir = None  # re-read TMPDIR
    try:
        p = tmp_path / "x.mf4"
        p.write_bytes(b"MDF     4.10    " + bytes(range(256)) * 4)
        with pytest.raises(LogError, match="MDF"):
            load_measurements(p)
        gc.collect()  # asammdf's half-built object fails in __del__; collect it here
        assert list((tmp_path / "tmp").iterdir()) == []
    finally:
        tempfile.tempdir = None


def test_an_mdf_file_leaves_no_temporary_folder(files, tmp_path, monkeypatch):
    root, _ = files
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    tempfile.tempdir = None
    try:
        assert channel_names(root / "vendor.mf4")  # opened, read and closed
        gc.collect()
        assert list((tmp_path / "tmp").iterdir()) == []
    finally:
        tempfile.tempdir = None


def test_without_asammdf_the_message_names_the_extra(files, monkeypatch):
    root, _ = files
    real_import = builtins.__import__

    def no_asammdf(name, *args, **kwargs):
        if name == "asammdf":
            raise ImportError("No module named 'asammdf'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_asammdf)
    with pytest.raises(UserInputError, match=r"frictionlab\[mdf\]"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            load_measurements(root / "vendor.mf4", root / "map.yaml")
