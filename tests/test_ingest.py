"""Bad-input policy of :func:`frictionlab.ingest.load_measurements` (docs/log-format.md).

One test per case: empty / header-only file, missing column (error naming it and the
use; an estimator that does not need it still runs), non-monotonic and duplicate time,
NaN bursts (short: bridged; long: hold -> open_loop), time gaps (reset, hold),
implausible magnitudes, non-numeric cells, huge values, low or negative speed, channel
maps on CSV/Parquet with vendor names, multi-rate CSV exports, atomic outputs.
"""

from __future__ import annotations

import warnings

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from runtime_support import GAINS, inputs

from frictionlab.cli import main
from frictionlab.ingest import DataQualityWarning, gap_free_log, load_measurements
from frictionlab.logs import Log, LogError, write_log
from frictionlab.runtime.api import Estimator
from frictionlab.runtime.estimator import MEAS_NAMES

N = 600
LATERAL = ("t", "vx", "ax", "ay", "r", "delta", "tau_s", "tau_m")
WHEELS = ("omega_fl", "omega_fr", "omega_rl", "omega_rr")


@pytest.fixture(scope="module")
def lib(estimator_lib):
    """The default build the whole test run shares (conftest.py); read-only."""
    return estimator_lib


def _estimate(lib, ing):
    i = inputs()
    with Estimator(i.vehicle, i.gains, i.settings, "c", build_dir=lib) as est:
        return est.run(ing.log, ing.quality)


def _columns(n: int = N, wheels: bool = True) -> dict[str, np.ndarray]:
    """A plausible 100 Hz slalom at 20 m/s."""
    t = np.arange(n) * 0.01
    s = np.sin(2 * np.pi * 0.5 * t)
    cols = {"t": t, "vx": np.full(n, 20.0), "ax": np.zeros(n), "ay": 3.0 * s,
            "r": 0.15 * s, "delta": 0.03 * s, "tau_s": 5.0 * s, "tau_m": 10.0 * s}
    if wheels:
        for w in WHEELS:
            cols[w] = np.full(n, 20.0 / 0.33)
    return cols


def _csv(tmp_path, cols, name="log.csv"):
    return write_log(Log.from_columns(cols), tmp_path / name)


def _quiet(*args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = load_measurements(*args, **kwargs)
    return res, [str(w.message) for w in caught]


def test_quality_columns_are_the_estimator_inputs():
    from frictionlab.ingest import QUALITY_COLUMNS

    assert QUALITY_COLUMNS == MEAS_NAMES


def test_a_clean_canonical_log_is_unchanged(tmp_path):
    cols = _columns()
    res, notes = _quiet(_csv(tmp_path, cols))
    assert res.rate is None and notes == []
    assert not (res.quality.hold.any() or res.quality.bridged.any() or res.quality.reset.any())
    for k, v in cols.items():
        np.testing.assert_array_equal(res.log[k], v)


# ---- 1. empty or header-only


def test_empty_file(tmp_path):
    (tmp_path / "e.csv").write_text("")
    with pytest.raises(LogError, match="empty"):
        load_measurements(tmp_path / "e.csv")


def test_header_only_file(tmp_path):
    (tmp_path / "h.csv").write_text(",".join(LATERAL) + "\n")
    with pytest.raises(LogError, match="header only"):
        load_measurements(tmp_path / "h.csv")


def test_empty_parquet(tmp_path):
    pq.write_table(pa.table({c: pa.array([], pa.float64()) for c in LATERAL}),
                   tmp_path / "e.parquet")
    with pytest.raises(LogError, match="no data rows"):
        load_measurements(tmp_path / "e.parquet")


# ---- 2. missing columns


def test_missing_required_column_names_it_and_the_use(tmp_path):
    cols = _columns()
    del cols["tau_s"]
    with pytest.raises(LogError, match=r"'tau_s' \(needed for lateral\)") as info:
        load_measurements(_csv(tmp_path, cols), require="lateral")
    assert info.value.column == "tau_s"


def test_no_wheel_speeds_still_runs_lateral_estimation_with_a_warning(lib, tmp_path):
    res, _ = _quiet(_csv(tmp_path, _columns(wheels=False)), require="lateral")
    with pytest.warns(UserWarning, match="lateral estimation only"):
        out = _estimate(lib, res)
    assert set(out.mode_names) <= {"lateral", "aligning_peak", "open_loop"}
    assert np.all(np.isfinite(out.mu_hat))


def test_missing_mapped_source_channel_is_named(tmp_path):
    p = _csv(tmp_path, _columns())
    (tmp_path / "m.yaml").write_text("channels:\n  vx: {source: VehSpd, unit: km/h}\n")
    with pytest.raises(LogError, match="source channel 'VehSpd' for 'vx'"):
        load_measurements(p, tmp_path / "m.yaml", require="any")


# ---- 3. time stamps


@pytest.mark.parametrize(("t2", "what"), [(0.01, "duplicate timestamp"), (0.0, "goes back")])
def test_non_monotonic_time_names_the_rows(tmp_path, t2, what):
    cols = _columns()
    cols["t"] = cols["t"].copy()
    cols["t"][2] = t2
    with pytest.raises(LogError, match=what) as info:
        load_measurements(_csv(tmp_path, cols))
    assert info.value.rows == (1, 2)


# ---- 4. NaN bursts


def test_short_nan_burst_is_bridged_and_flagged(tmp_path):
    cols = _columns()
    cols["ay"][100:105] = np.nan  # 50 ms
    res, notes = _quiet(_csv(tmp_path, cols))
    assert res.quality.bridged[100:105].all() and res.quality.bridged.sum() == 5
    assert not res.quality.hold.any()
    expect = np.interp(cols["t"][100:105], cols["t"][[99, 105]], cols["ay"][[99, 105]])
    np.testing.assert_allclose(res.log["ay"][100:105], expect)
    assert any("bridged" in n for n in notes)


def test_long_nan_burst_holds_mu_and_reports_open_loop(lib, tmp_path):
    cols = _columns()
    cols["r"][200:350] = np.nan  # 1.5 s
    res, notes = _quiet(_csv(tmp_path, cols))
    q = res.quality
    assert q.hold[200:350].all() and q.hold.sum() == 150 and q.reset[350] and q.reset.sum() == 1
    assert np.isnan(res.log["r"][200:350]).all()  # nothing invented
    out = _estimate(lib, res)
    assert set(np.asarray(out.mode_names)[200:350]) == {"open_loop"}
    assert np.all(out.mu_hat[200:350] == out.mu_hat[199])
    assert any("holds mu_hat" in n for n in notes)


def test_a_long_nan_burst_in_a_reference_only_leaves_nan(tmp_path):
    cols = _columns()
    cols["mu_ref"] = np.full(N, 0.9)
    cols["mu_ref"][10:300] = np.nan
    res, _ = _quiet(_csv(tmp_path, cols))
    assert not res.quality.hold.any() and np.isnan(res.log["mu_ref"][10:300]).all()


def test_identification_refuses_a_log_with_a_long_gap(tmp_path):
    cols = _columns()
    cols["delta"][200:350] = np.nan
    with pytest.raises(LogError, match="gap-free") as info:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gap_free_log(_csv(tmp_path, cols))
    assert info.value.rows == (200, 349)


# ---- 5. time gaps


def test_time_gap_resets_the_filters(lib, tmp_path):
    cols = _columns()
    cols["t"] = np.where(np.arange(N) >= 300, cols["t"] + 2.0, cols["t"])  # 2 s gap
    res, _ = _quiet(_csv(tmp_path, cols))
    assert res.quality.reset[300] and res.quality.reset.sum() == 1 and not res.quality.hold.any()
    out = _estimate(lib, res)
    assert np.all(np.isfinite(out.mu_hat))


def test_time_gap_on_a_common_time_base_holds_then_resets(lib, tmp_path):
    cols = _columns()
    cols["t"] = np.where(np.arange(N) >= 300, cols["t"] + 2.0, cols["t"])
    res, _ = _quiet(_csv(tmp_path, cols), rate=100.0)
    assert res.rate == 100.0 and res.log.n_samples == N + 200
    q = res.quality
    assert q.hold[300:500].all() and q.hold.sum() == 200 and q.reset[500] and q.reset.sum() == 1
    out = _estimate(lib, res)
    assert set(np.asarray(out.mode_names)[300:500]) == {"open_loop"}


# ---- 6. implausible magnitudes, non-numeric cells, huge values


def test_steer_angle_in_degrees(tmp_path):
    cols = _columns()
    cols["delta"] = np.degrees(cols["delta"]) * 17.0  # a steering-wheel angle in degrees
    with pytest.raises(LogError, match="looks like degrees") as info:
        load_measurements(_csv(tmp_path, cols))
    assert info.value.column == "delta"


def test_wrong_unit_in_the_map_is_reported_with_the_source(tmp_path):
    cols = _columns()
    vendor = {"Time": cols["t"], "SWA": np.degrees(cols["delta"]) * 16}
    write_log_raw(tmp_path / "v.csv", vendor)
    (tmp_path / "m.yaml").write_text("channels:\n  t: {source: Time}\n"
                                     "  delta: {source: SWA, unit: rad}\n")
    with pytest.raises(LogError, match=r"looks like degrees .*\(source 'SWA' \[rad\]"):
        load_measurements(tmp_path / "v.csv", tmp_path / "m.yaml", require="any")


def test_non_numeric_cell_names_the_row(tmp_path):
    p = _csv(tmp_path, _columns(n=10))
    lines = p.read_text().splitlines()
    fields = lines[5].split(",")
    fields[3] = "1;5"
    lines[5] = ",".join(fields)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match="non-numeric value '1;5'") as info:
        load_measurements(p)
    assert info.value.rows == (4, 4) and info.value.column == "ay"  # line 6: data row 4


@pytest.mark.parametrize(("value", "match"), [("1e300", "up to 1e\\+300"),
                                              ("1e400", "infinite")])
def test_huge_values(tmp_path, value, match):
    p = _csv(tmp_path, _columns(n=10))
    lines = p.read_text().splitlines()
    fields = lines[4].split(",")
    fields[3] = value
    lines[4] = ",".join(fields)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match=match) as info:
        load_measurements(p)
    assert info.value.column == "ay" and info.value.rows == (3, 3)


# ---- 7. low or negative speed


def test_low_and_negative_speed_hold_the_estimate(lib, tmp_path):
    cols = _columns()
    cols["vx"] = np.where((cols["t"] > 2.0) & (cols["t"] < 4.0), -1.0, 20.0)
    for w in WHEELS:
        cols[w] = cols["vx"] / 0.33
    # an all-zero ax while vx changes by 21 m/s would be a dead sensor (test_plausibility)
    cols["ax"] = 0.1 * np.sin(2 * np.pi * 1.3 * cols["t"])
    res, notes = _quiet(_csv(tmp_path, cols))
    assert any("low-speed guard" in n and "negative" in n for n in notes)
    out = _estimate(lib, res)
    slow = (cols["t"] > 2.0) & (cols["t"] < 4.0)
    assert set(np.asarray(out.mode_names)[slow]) == {"open_loop"}
    assert np.ptp(out.mu_hat[slow]) == 0.0 and np.all(np.isfinite(out.mu_hat))


def test_reversing_faster_than_plausible_is_an_error(tmp_path):
    cols = _columns()
    cols["vx"] = np.full(N, -10.0)
    with pytest.raises(LogError, match="below the plausible range"):
        load_measurements(_csv(tmp_path, cols))


# ---- 8. vendor channels, Parquet, multi-rate CSV


def write_log_raw(path, cols):
    names = list(cols)
    rows = zip(*(cols[n] for n in names), strict=True)
    path.write_text(",".join(names) + "\n"
                    + "".join(",".join("" if np.isnan(v) else repr(float(v)) for v in r) + "\n"
                              for r in rows))
    return path


VENDOR_MAP = """\
channels:
  t: {source: Zeit, unit: ms}
  vx: {source: VehSpd, unit: km/h}
  ax: {source: AccLong, unit: g}
  ay: {source: AccLat, unit: g}
  r: {source: YawRate, unit: deg/s}
  delta: {source: SteerWhlAng, unit: deg, steering_ratio: 16}
  tau_s: {source: TqDrv, unit: N*m}
  tau_m: {source: TqEps, unit: Nm}
"""


def _vendor(cols):
    return {"Zeit": cols["t"] * 1000.0, "VehSpd": cols["vx"] * 3.6,
            "AccLong": cols["ax"] / 9.80665, "AccLat": cols["ay"] / 9.80665,
            "YawRate": np.degrees(cols["r"]), "SteerWhlAng": np.degrees(cols["delta"]) * 16,
            "TqDrv": cols["tau_s"], "TqEps": cols["tau_m"], "Comment": np.zeros(len(cols["t"]))}


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_vendor_names_and_units(tmp_path, fmt):
    cols = _columns(wheels=False)
    vendor = _vendor(cols)
    p = tmp_path / f"v.{fmt}"
    if fmt == "csv":
        write_log_raw(p, vendor)
    else:
        pq.write_table(pa.table(vendor), p)
    (tmp_path / "m.yaml").write_text(VENDOR_MAP)
    res, notes = _quiet(p, tmp_path / "m.yaml")
    assert notes == []
    for k in LATERAL:
        np.testing.assert_allclose(res.log[k], cols[k], rtol=1e-12, atol=1e-12, err_msg=k)


def test_multi_rate_csv_export(tmp_path):
    """A 10 Hz channel in a 100 Hz export fills every tenth row: interpolated, not flagged."""
    cols = _columns(wheels=False)
    vendor = _vendor(cols)
    slow = np.full(N, np.nan)
    slow[::10] = vendor["YawRate"][::10]
    vendor["YawRate"] = slow
    write_log_raw(tmp_path / "v.csv", vendor)
    (tmp_path / "m.yaml").write_text(VENDOR_MAP)
    res, _ = _quiet(tmp_path / "v.csv", tmp_path / "m.yaml")
    assert not (res.quality.bridged.any() or res.quality.hold.any())
    rate = {c.column: c.rate for c in res.channels}
    assert rate["r"] == pytest.approx(10.0) and rate["vx"] == pytest.approx(100.0)
    np.testing.assert_allclose(res.log["r"][::10], cols["r"][::10], rtol=1e-12)
    np.testing.assert_array_equal(res.log["r"][-9:], cols["r"][-10])  # last sample held


def test_unknown_extension_and_missing_file(tmp_path):
    with pytest.raises(LogError, match="unsupported file extension"):
        load_measurements(tmp_path / "x.txt")
    with pytest.raises(LogError, match="no such file"):
        load_measurements(tmp_path / "x.csv")


# ---- 9. atomic outputs


def test_a_failing_estimate_leaves_no_output(tmp_path, lib):
    cols = _columns()
    cols["delta"] = cols["delta"] * 100
    p = _csv(tmp_path, cols)
    out = tmp_path / "est.csv"
    out.write_text("previous\n")
    assert main(["estimate", str(p), "--gains", GAINS, "--lib", str(lib),
                 "--out", str(out)]) == 2
    assert out.read_text() == "previous\n"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["est.csv", "log.csv"]


def test_an_interrupted_write_keeps_the_previous_file(tmp_path, monkeypatch):
    import frictionlab.estimates as estimates
    from frictionlab.runtime.api import EstimateResult

    out = tmp_path / "est.csv"
    out.write_text("previous\n")
    z = np.zeros(3)
    res = EstimateResult(z, z + 0.5, z, z, z)

    class Boom(Exception):
        pass

    def broken_chunks(result):
        yield b"0.0,0.5,0.0,lateral,0.0,0,nan,nan\n"
        raise Boom  # the disk fails after the first rows

    monkeypatch.setattr(estimates, "_csv_chunks", broken_chunks)
    with pytest.raises(Boom):
        estimates.write_estimate(res, out)
    assert out.read_text() == "previous\n"
    assert [x.name for x in tmp_path.iterdir()] == ["est.csv"]


def test_quality_warning_category(tmp_path):
    cols = _columns()
    cols["ay"][100:102] = np.nan
    with pytest.warns(DataQualityWarning, match="bridged"):
        load_measurements(_csv(tmp_path, cols))
