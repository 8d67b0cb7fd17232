"""Tests of the canonical log schema and of log reading / writing."""

from __future__ import annotations

import dataclasses
import os
import pickle
import time
import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from log_properties import assert_valid_log

from frictionlab import logs
from frictionlab.io import writer
from frictionlab.logs import ExtraColumnsWarning, Log, LogError, read_log, write_log
from frictionlab.models import signals
from frictionlab.models.signals import CANONICAL_COLUMNS, CHANNELS, REQUIREMENTS, required_columns

LATERAL = ("t", "vx", "ax", "ay", "r", "delta", "tau_s", "tau_m")


def _shared_dir() -> Path | None:
    for candidate in (Path(__file__).resolve().parents[2] / "shared", Path("/work/shared")):
        if candidate.is_dir():
            return candidate
    return None


SHARED = _shared_dir()
REAL_LOG = SHARED / "data" / "stanford-20140222" / "log.csv" if SHARED else None


def lateral_columns(n: int = 50, seed: int = 0) -> dict[str, np.ndarray]:
    """A plausible lateral log with awkward float64 values."""
    rng = np.random.default_rng(seed)
    cols = {
        "t": 10.0 + np.cumsum(rng.uniform(1e-3, 2e-2, n)),
        "vx": rng.uniform(0.0, 60.0, n),
        "ax": rng.normal(0.0, 3.0, n),
        "ay": rng.normal(0.0, 5.0, n),
        "r": rng.normal(0.0, 0.3, n),
        "delta": rng.normal(0.0, 0.05, n),
        "tau_s": rng.normal(0.0, 50.0, n),
        "tau_m": rng.normal(0.0, 200.0, n),
    }
    cols["delta"][:6] = [0.1, 1.0 / 3.0, -0.0, 5e-324, 2.2250738585072014e-308, -1.0]
    cols["ay"][:3] = [1e-300, -39.999999999999993, np.nextafter(0.0, 1.0)]
    return cols


def write_text(tmp_path: Path, text: str | bytes, name: str = "d.csv") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def csv_text(cols: dict[str, list[object]]) -> str:
    names = list(cols)
    rows = zip(*(cols[n] for n in names), strict=True)
    return ",".join(names) + "\n" + "".join(",".join(map(str, row)) + "\n" for row in rows)


def good_rows(n: int = 200) -> dict[str, list[object]]:
    cols = lateral_columns(n)
    return {k: [repr(x) for x in v.tolist()] for k, v in cols.items()}


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


# --------------------------------------------------------------------------- schema


def test_canonical_columns_order_pinned():
    assert CANONICAL_COLUMNS == (
        *LATERAL,
        "omega_fl",
        "omega_fr",
        "omega_rl",
        "omega_rr",
        "delta_dot",
        "grade",
        "vy_ref",
        "tau_a_ref",
        "mu_ref",
        "r_dot",
    )
    assert tuple(c.name for c in CHANNELS) == CANONICAL_COLUMNS
    groups = {c.name: c.group for c in CHANNELS}
    assert {n for n, g in groups.items() if g == "lateral"} == set(LATERAL)
    assert {n for n, g in groups.items() if g == "longitudinal"} == {
        "omega_fl",
        "omega_fr",
        "omega_rl",
        "omega_rr",
    }


def test_channels_frozen_and_units():
    ch = signals.channel("delta")
    assert (ch.unit, ch.plausible_min, ch.plausible_max) == ("rad", -1.0, 1.0)
    assert "degrees" in ch.hint
    assert "rpm" in signals.channel("omega_rr").hint
    assert "km/h" in signals.channel("vx").hint
    with pytest.raises(dataclasses.FrozenInstanceError):
        ch.unit = "deg"  # type: ignore[misc]
    with pytest.raises(KeyError, match="not a canonical"):
        signals.channel("steer")


def test_required_columns():
    assert required_columns("lateral") == LATERAL
    assert required_columns(["steering_identification"]) == ("t", "delta", "tau_s", "tau_m")
    assert required_columns(("tire_identification",)) == ("t", "vx", "ay", "r", "delta", "vy_ref")
    both = required_columns(("longitudinal", "lateral"))
    assert both == LATERAL + ("omega_fl", "omega_fr", "omega_rl", "omega_rr")
    assert required_columns("any") == ("t",)
    with pytest.raises(ValueError, match="unknown log use 'lat'"):
        required_columns("lat")
    with pytest.raises(TypeError):
        REQUIREMENTS["any"] = ()  # type: ignore[index]


# --------------------------------------------------------------------------- round trip


@pytest.mark.parametrize("ext", [".csv", ".parquet"])
def test_round_trip_bit_exact(tmp_path, ext):
    n = 300
    cols = lateral_columns(n)
    rng = np.random.default_rng(1)
    cols.update(
        {
            "omega_fl": rng.uniform(-50.0, 600.0, n),
            "omega_fr": rng.uniform(0.0, 100.0, n),
            "omega_rl": rng.uniform(0.0, 100.0, n),
            "omega_rr": rng.uniform(0.0, 100.0, n),
            "delta_dot": rng.normal(0.0, 1.0, n),
            "grade": rng.uniform(-0.5, 0.5, n),
            "vy_ref": rng.normal(0.0, 1.0, n),
            "tau_a_ref": rng.normal(0.0, 500.0, n),
            "mu_ref": rng.uniform(0.0, 2.0, n),
            "r_dot": rng.normal(0.0, 2.0, n),
        }
    )
    shuffled = {k: cols[k] for k in reversed(list(cols))}  # order must not matter
    path = write_log(shuffled, tmp_path / f"log{ext}")
    assert path == tmp_path / f"log{ext}"
    back = read_log(path, require=("lateral", "longitudinal"))
    assert tuple(back) == CANONICAL_COLUMNS
    for name in CANONICAL_COLUMNS:
        assert back[name].dtype == np.float64
        np.testing.assert_array_equal(bits(back[name]), bits(cols[name]), err_msg=name)
    assert back.source == path
    assert back.extra_columns == ()
    assert back == Log.from_columns(cols)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left


def test_csv_layout(tmp_path):
    log = Log.from_columns({"vx": [1.5, 2.0], "t": [0.0, 0.01], "mu_ref": [0.1, 1.0 / 3.0]})
    path = write_log(log, tmp_path / "x.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == "t,vx,mu_ref"
    assert len(lines) == 3
    assert [float(v) for v in lines[2].split(",")] == [0.01, 2.0, 1.0 / 3.0]


def test_parquet_layout(tmp_path):
    log = Log.from_columns({"t": [0.0, 0.01], "delta": [0.1, 0.2]})
    path = write_log(log, tmp_path / "x.parquet")
    schema = pq.read_schema(path)
    assert schema.names == ["t", "delta"]
    assert all(f.type == pa.float64() for f in schema)


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    values=st.lists(
        st.floats(min_value=-1.0, max_value=1.0, allow_nan=False, width=64), min_size=1, max_size=40
    )
)
def test_csv_round_trip_property(tmp_path, values):
    cols = {"t": np.arange(len(values), dtype=float) * 0.1, "delta": np.array(values)}
    path = write_log(cols, tmp_path / "p.csv")
    back = read_log(path, require="any")
    np.testing.assert_array_equal(bits(back["delta"]), bits(cols["delta"]))


# --------------------------------------------------------------------------- CSV dialect


def test_csv_tolerates_bom_crlf_blank_lines_and_spaces(tmp_path):
    text = "\ufefft , delta\r\n0.0, 0.5\r\n\r\n 0.1 ,-0.25 \r\n\r\n"
    log = read_log(write_text(tmp_path, text), require="any")
    np.testing.assert_array_equal(log.t, [0.0, 0.1])
    np.testing.assert_array_equal(log["delta"], [0.5, -0.25])


def test_blank_lines_do_not_count_as_rows(tmp_path):
    text = "t,delta\n0,0\n\n1,0\n\n2,30\n"
    with pytest.raises(LogError, match=r"column 'delta' row 2: ") as info:
        read_log(write_text(tmp_path, text), require="any")
    assert info.value.rows == (2, 2)


def test_quoted_numbers_accepted(tmp_path):
    log = read_log(write_text(tmp_path, 't,"vx"\n"0.5","3"\n'), require="any")
    assert log["vx"][0] == 3.0


# --------------------------------------------------------------------------- errors: files


def test_missing_file(tmp_path):
    with pytest.raises(LogError, match=r"nope\.csv: no such file") as info:
        read_log(tmp_path / "nope.csv")
    assert info.value.path == tmp_path / "nope.csv"
    assert info.value.column is None and info.value.rows is None


def test_directory(tmp_path):
    (tmp_path / "dir.csv").mkdir()
    with pytest.raises(LogError, match="is a directory"):
        read_log(tmp_path / "dir.csv")


@pytest.mark.parametrize("name", ["d.txt", "d", "d.csv.gz", "d.xlsx"])
def test_unknown_extension(tmp_path, name):
    path = write_text(tmp_path, csv_text(good_rows()), name)
    with pytest.raises(LogError, match=r"unsupported file extension .*expected \.csv or \.parquet"):
        read_log(path)
    with pytest.raises(LogError, match="unsupported file extension"):
        write_log({"t": [0.0]}, tmp_path / name)


def test_uppercase_extension_accepted(tmp_path):
    path = write_text(tmp_path, csv_text(good_rows()), "D.CSV")
    assert read_log(path).n_samples == 200


def test_empty_file(tmp_path):
    with pytest.raises(LogError, match=r"d\.csv: the file is empty"):
        read_log(write_text(tmp_path, ""))


def test_blank_first_line(tmp_path):
    with pytest.raises(LogError, match="line 1 is blank"):
        read_log(write_text(tmp_path, "\n" + csv_text(good_rows())))


@pytest.mark.parametrize("tail", ["", "\n", "\n\n\n"])
def test_header_only(tmp_path, tail):
    with pytest.raises(LogError, match=r"no data rows \(the file has a header only\)"):
        read_log(write_text(tmp_path, ",".join(LATERAL) + tail))


def test_header_not_utf8(tmp_path):
    with pytest.raises(LogError, match="header line .* not valid UTF-8"):
        read_log(write_text(tmp_path, b"t,\xff\xfe\n0,1\n"), require="any")


def test_unrequested_use_rejected():
    with pytest.raises(ValueError, match="unknown log use"):
        read_log("whatever.csv", require="sideways")


# --------------------------------------------------------------------------- errors: columns


def test_missing_required_columns(tmp_path):
    cols = good_rows()
    del cols["tau_s"], cols["tau_m"]
    path = write_text(tmp_path, csv_text(cols))
    with pytest.raises(
        LogError, match=r"missing required column\(s\) 'tau_s', 'tau_m' \(needed for lateral\)"
    ) as info:
        read_log(path)
    assert info.value.column == "tau_s"
    assert info.value.rows is None
    assert "the file has: t, vx, ax, ay, r, delta" in str(info.value)
    # the same file is fine for a use that does not need torques
    assert read_log(path, require="any").n_samples == 200


def test_missing_columns_name_every_use(tmp_path):
    path = write_text(tmp_path, csv_text({"t": ["0"], "delta": ["0"]}))
    with pytest.raises(LogError) as info:
        read_log(path, require=("steering_identification", "longitudinal"))
    msg = str(info.value)
    assert "'tau_s', 'tau_m' (needed for steering_identification)" in msg
    assert (
        "'vx', 'ax', 'omega_fl', 'omega_fr', 'omega_rl', 'omega_rr' (needed for longitudinal)"
        in msg
    )


def test_missing_time_column(tmp_path):
    path = write_text(tmp_path, "time,delta\n0,0\n")
    with pytest.raises(LogError, match=r"'t' \(needed for every use\)") as info:
        read_log(path, require=())
    assert info.value.column == "t"


def test_case_sensitive_hint(tmp_path):
    path = write_text(tmp_path, "t,Delta\n0,0\n")
    with pytest.raises(LogError, match=r"case-sensitive \(the file has 'Delta'\)"):
        read_log(path, require="steering_identification")


def test_duplicate_canonical_column(tmp_path):
    path = write_text(tmp_path, "t,delta,delta\n0,0,0\n")
    with pytest.raises(LogError, match=r"column 'delta': appears 2 times in the header") as info:
        read_log(path, require="any")
    assert info.value.column == "delta"


# --------------------------------------------------------------------------- errors: cells


def test_non_numeric_cell(tmp_path):
    cols = good_rows()
    cols["ay"][137] = "1,5".replace(",", ";")
    with pytest.raises(
        LogError, match=r"d\.csv: column 'ay' row 137: non-numeric value '1;5'"
    ) as info:
        read_log(write_text(tmp_path, csv_text(cols)))
    assert (info.value.column, info.value.rows) == ("ay", (137, 137))


def test_non_numeric_cell_first_of_several(tmp_path):
    cols = good_rows()
    cols["r"][20] = "n/a"
    cols["r"][180] = "abc"
    with pytest.raises(LogError, match=r"column 'r' row 20: non-numeric value 'n/a'"):
        read_log(write_text(tmp_path, csv_text(cols)))


def test_empty_cells(tmp_path):
    cols = good_rows()
    for i in range(40, 45):
        cols["tau_m"][i] = " "
    cols["tau_m"][100] = ""
    with pytest.raises(
        LogError, match=r"column 'tau_m' rows 40-44: empty cells \(6 empty rows in total\)"
    ) as info:
        read_log(write_text(tmp_path, csv_text(cols)))
    assert info.value.rows == (40, 44)


def test_ragged_row(tmp_path):
    text = csv_text(good_rows()).splitlines(keepends=True)
    text[51] = text[51].rstrip("\n") + ",7\n"  # data row 50
    with pytest.raises(
        LogError, match=r"d\.csv: row 50: has 9 field\(s\), the header has 8"
    ) as info:
        read_log(write_text(tmp_path, "".join(text)))
    assert info.value.rows == (50, 50)
    assert info.value.column is None


def test_invalid_utf8_in_cell(tmp_path):
    text = csv_text(good_rows()).encode().splitlines(keepends=True)
    text[4] = b"0.5,1,2,3,\xff,0,0,0\n"  # data row 3, column 'r'
    with pytest.raises(LogError, match=r"column 'r' row 3: non-numeric value .*not valid UTF-8"):
        read_log(write_text(tmp_path, b"".join(text)))


def test_invalid_utf8_in_extra_column_is_fine(tmp_path):
    text = b"t,note\n0,caf\xe9\n1,ok\n"
    with pytest.warns(ExtraColumnsWarning):
        log = read_log(write_text(tmp_path, text), require="any")
    assert log.extra_columns == ("note",)


# --------------------------------------------------------------------------- errors: values


@pytest.mark.parametrize(
    ("rows", "expected"),
    [
        ((7, 7), r"row 7: non-finite value \(NaN\)"),
        ((120, 180), r"rows 120-180: non-finite values"),
    ],
)
def test_nan_run(tmp_path, rows, expected):
    cols = good_rows(300)
    for i in range(rows[0], rows[1] + 1):
        cols["vx"][i] = "nan"
    cols["vx"][250] = "inf"
    with pytest.raises(LogError, match=r"column 'vx' " + expected + r".*rows in total") as info:
        read_log(write_text(tmp_path, csv_text(cols)))
    assert info.value.rows == rows


def test_inf(tmp_path):
    cols = good_rows()
    cols["ax"][3] = "-inf"
    cols["ax"][4] = "Infinity"
    with pytest.raises(LogError, match=r"column 'ax' rows 3-4: non-finite values \(inf, -inf\)$"):
        read_log(write_text(tmp_path, csv_text(cols)))


def test_non_monotonic_time(tmp_path):
    cols = good_rows()
    cols["t"][61] = cols["t"][59]
    with pytest.raises(
        LogError, match=r"column 't' rows 60-61: time is not strictly increasing"
    ) as info:
        read_log(write_text(tmp_path, csv_text(cols)))
    assert info.value.rows == (60, 61)
    assert "goes back by" in str(info.value)


def test_duplicate_timestamp(tmp_path):
    cols = good_rows()
    cols["t"][11] = cols["t"][10]
    with pytest.raises(LogError, match=r"column 't' rows 10-11: .*\(duplicate timestamp\)"):
        read_log(write_text(tmp_path, csv_text(cols)))


@pytest.mark.parametrize(
    ("column", "scale", "expected"),
    [
        ("delta", 180 / np.pi, r"\|delta\| up to [0-9.]+ > 1\.0 rad — looks like degrees"),
        ("r", 180 / np.pi, r"\|r\| up to [0-9.]+ > 3\.0 rad/s — looks like deg/s"),
        ("vx", 3.6, r"vx up to [0-9.]+ > 100\.0 m/s — looks like km/h"),
        ("ay", 3.28084 * 5, r"\|ay\| up to [0-9.]+ > 40\.0 m/s\^2 — looks like the wrong unit"),
        ("tau_s", 1000.0, r"\|tau_s\| up to [0-9.e+]+ > 5000\.0 N m"),
    ],
)
def test_plausible_range(tmp_path, column, scale, expected):
    cols = good_rows(300)
    values = lateral_columns(300)[column]
    boost = {"delta": 0.5, "r": 0.8, "vx": 100.0 / 3.6 + 5, "ay": 10.0, "tau_s": 50.0}[column]
    for i in range(120, 181):
        cols[column][i] = repr(float((values[i] + np.sign(values[i] + 1e-9) * boost) * scale))
    with pytest.raises(LogError, match=rf"d\.csv: column '{column}' rows 120-180: " + expected):
        read_log(write_text(tmp_path, csv_text(cols)))


def test_plausible_range_example_message(tmp_path):
    n = 200
    t = np.arange(n) * 0.01
    delta = np.zeros(n)
    delta[120:181] = np.linspace(10.0, 30.1, 61)
    path = tmp_path / "d.csv"
    write_log({"t": t, "delta": delta}, path)
    with pytest.raises(LogError) as info:
        read_log(path, require="any")
    assert str(info.value) == (
        f"{path}: column 'delta' rows 120-180: |delta| up to 30.1 > 1.0 rad — looks like degrees"
    )
    assert (info.value.path, info.value.column, info.value.rows) == (path, "delta", (120, 180))


def test_wheel_speed_in_rpm(tmp_path):
    n = 50
    omega = np.full(n, 300.0)  # rad/s -> ~2865 rpm
    cols = {k: np.asarray(v) for k, v in lateral_columns(n).items()}
    cols |= {f"omega_{w}": omega * 60 / (2 * np.pi) for w in ("fl", "fr", "rl", "rr")}
    path = write_log(cols, tmp_path / "w.parquet")
    with pytest.raises(
        LogError, match=r"column 'omega_fl' rows 0-49: .* > 600\.0 rad/s — looks like rpm"
    ):
        read_log(path, require="longitudinal")


def test_lower_bound_of_asymmetric_range(tmp_path):
    path = write_log({"t": [0.0, 1.0, 2.0], "mu_ref": [0.5, -0.2, 0.5]}, tmp_path / "m.csv")
    with pytest.raises(LogError, match=r"column 'mu_ref' row 1: mu_ref down to -0\.2 < 0\.0"):
        read_log(path, require="any")


def test_validate_columns_allow_nan():
    cols = {"t": np.array([0.0, 1.0, 2.0]), "vx": np.array([1.0, np.nan, 1.0])}
    with pytest.raises(LogError, match=r"column 'vx' row 1: non-finite value \(NaN\)"):
        logs.validate_columns(cols)
    logs.validate_columns(cols, allow_nan=True)
    cols["vx"][1] = np.inf
    with pytest.raises(LogError, match=r"non-finite value \(inf\)"):
        logs.validate_columns(cols, allow_nan=True)
    cols["vx"][1] = 1.0
    cols["t"][2] = np.nan
    with pytest.raises(LogError, match=r"column 't' row 2"):
        logs.validate_columns(cols, allow_nan=True)


# --------------------------------------------------------------------------- extras


def test_extra_columns_warn_once(tmp_path):
    cols = good_rows()
    cols["speed_kmh"] = ["1"] * 200
    cols["notes"] = ["x"] * 200
    cols["steer_deg"] = ["30"] * 200
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = read_log(write_text(tmp_path, csv_text(cols)))
    extra = [w for w in caught if issubclass(w.category, ExtraColumnsWarning)]
    assert len(caught) == len(extra) == 1
    assert "'speed_kmh', 'notes', 'steer_deg'" in str(extra[0].message)
    assert extra[0].filename == __file__  # points at the caller
    assert log.extra_columns == ("speed_kmh", "notes", "steer_deg")
    assert tuple(log) == LATERAL


def test_no_warning_without_extras(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_log(write_text(tmp_path, csv_text(good_rows())))


# --------------------------------------------------------------------------- parquet errors


def test_parquet_errors(tmp_path):
    good = {k: pa.array(v) for k, v in lateral_columns(20).items()}
    path = tmp_path / "p.parquet"
    pq.write_table(pa.table({**good, "delta": pa.array(["a"] * 20)}), path)
    with pytest.raises(LogError, match=r"column 'delta': has type string; expected a numeric"):
        read_log(path)
    pq.write_table(pa.table({**good, "vx": pa.array([1.0] * 5 + [None] * 3 + [1.0] * 12)}), path)
    with pytest.raises(LogError, match=r"column 'vx' rows 5-7: missing \(null\) values"):
        read_log(path)
    pq.write_table(pa.table({"t": pa.array([], pa.float64())}), path)
    with pytest.raises(LogError, match="no data rows"):
        read_log(path, require="any")
    pq.write_table(pa.table({"t": pa.array([0, 1, 2], pa.int32()), "misc": ["a", "b", "c"]}), path)
    with pytest.warns(ExtraColumnsWarning, match="'misc'"):
        log = read_log(path, require="any")
    assert log.t.dtype == np.float64
    path.write_bytes(b"PAR1 not really")
    with pytest.raises(LogError, match="not a readable Parquet file"):
        read_log(path)


# --------------------------------------------------------------------------- writing


def test_write_failure_leaves_no_file(tmp_path):
    bad = {"t": np.arange(10.0), "vx": np.ones(9)}
    with pytest.raises(LogError, match=r"out\.csv: column 'vx': has 9 samples, 't' has 10"):
        write_log(bad, tmp_path / "out.csv")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("ext", [".csv", ".parquet"])
def test_write_failure_midway_keeps_old_file(tmp_path, monkeypatch, ext):
    path = write_log({"t": [0.0, 1.0]}, tmp_path / f"out{ext}")
    before = path.read_bytes()

    def broken(log, f):
        f.write(b"half a fi")
        raise OSError("disk full")

    monkeypatch.setattr(writer, "_write_csv" if ext == ".csv" else "_write_parquet", broken)
    with pytest.raises(OSError, match="disk full"):
        write_log({"t": [0.0, 1.0, 2.0]}, path)
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]


def test_write_replaces_and_keeps_mode(tmp_path):
    path = write_log({"t": [0.0]}, tmp_path / "m.csv")
    assert path.stat().st_mode & 0o777 == 0o644
    os.chmod(path, 0o600)
    write_log({"t": [0.0, 1.0]}, path)
    assert path.stat().st_mode & 0o777 == 0o600
    assert read_log(path, require="any").n_samples == 2


def test_write_rejects_unknown_columns(tmp_path):
    with pytest.raises(LogError, match=r"unknown column\(s\) 'speed'"):
        write_log({"t": [0.0], "speed": [1.0]}, tmp_path / "u.csv")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- Log


def test_log_is_read_only():
    source = {"t": np.array([0.0, 0.1, 0.2]), "vx": np.array([1.0, 2.0, 3.0])}
    log = Log.from_columns(source)
    source["vx"][0] = 99.0  # the log holds a copy
    assert log["vx"][0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        log["vx"][0] = 5.0
    assert not log.t.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        log.source = Path("x")  # type: ignore[misc]
    with pytest.raises(TypeError):
        log.columns["vx"] = np.zeros(3)  # type: ignore[index]
    with pytest.raises(TypeError):
        log["vx"] = np.zeros(3)  # type: ignore[index]
    with pytest.raises(TypeError):
        hash(log)


def test_log_mapping_protocol():
    log = Log.from_columns({"delta": [0.0, 0.1], "t": [0, 1]}, source="a.csv")
    assert list(log) == ["t", "delta"]
    assert len(log) == 2
    assert "delta" in log and "vx" not in log
    assert dict(log).keys() == {"t", "delta"}
    assert log.get("vx") is None
    assert log.source == Path("a.csv")
    assert log.t.dtype == np.float64
    with pytest.raises(KeyError, match="log has no column 'vx'"):
        log["vx"]
    assert log.n_samples == 2 and log.duration == 1.0
    assert log.has("t", "delta") and not log.has("t", "vx") and log.has()
    assert log.available_uses() == ("any",)
    assert "n_samples=2" in repr(log)


def test_log_construction_errors():
    with pytest.raises(LogError, match="needs a time column 't'"):
        Log.from_columns({"vx": [1.0]})
    with pytest.raises(LogError, match=r"column 'vx': has 1 samples, 't' has 2"):
        Log.from_columns({"t": [0.0, 1.0], "vx": [1.0]})
    with pytest.raises(LogError, match=r"column 'vx': must be one-dimensional"):
        Log.from_columns({"t": [0.0, 1.0], "vx": [[1.0, 2.0]]})
    with pytest.raises(LogError, match=r"column 'vx': cannot convert to float64"):
        Log.from_columns({"t": [0.0], "vx": ["fast"]})
    with pytest.raises(LogError, match=r"unknown column\(s\) 'Vx'"):
        Log.from_columns({"t": [0.0], "Vx": [1.0]})


def test_slice_and_with_columns():
    cols = lateral_columns(100)
    log = Log.from_columns(cols, source="s.csv")
    part = log.slice_time(cols["t"][10], cols["t"][19])
    assert part.n_samples == 10
    np.testing.assert_array_equal(part["delta"], cols["delta"][10:20])
    assert part.source == Path("s.csv")
    assert log.slice_time(None, cols["t"][4]).n_samples == 5
    assert log.slice_time(cols["t"][-1] + 1.0).n_samples == 0
    with pytest.raises(ValueError, match="t1 .* < t0"):
        log.slice_time(2.0, 1.0)
    assert log.available_uses() == ("lateral", "steering_identification", "any")
    more = log.with_columns(vy_ref=np.zeros(100), delta=np.ones(100))
    assert "vy_ref" not in log and more.has("vy_ref")
    assert more["delta"][0] == 1.0 and log["delta"][0] == cols["delta"][0]
    assert "tire_identification" in more.available_uses()
    with pytest.raises(LogError, match="has 3 samples"):
        log.with_columns(mu_ref=[1.0, 1.0, 1.0])
    assert log == Log.from_columns(cols)
    assert log != more


def test_log_error_pickles():
    err = LogError("bad", "d.csv", "vx", (1, 2))
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err) == "d.csv: column 'vx' rows 1-2: bad"
    assert (back.path, back.column, back.rows) == (Path("d.csv"), "vx", (1, 2))
    assert isinstance(back, ValueError)


# --------------------------------------------------------------------------- real log


@pytest.mark.skipif(
    REAL_LOG is None or not REAL_LOG.is_file(),
    reason="shared data directory not found (expected ../shared beside the clone or /work/shared)",
)
def test_real_stanford_log():
    start = time.perf_counter()
    with pytest.warns(ExtraColumnsWarning) as record:
        log = read_log(REAL_LOG, require=("tire_identification",))
    elapsed = time.perf_counter() - start
    assert len(record) == 1
    assert "'delta_fl', 'delta_fr'" in str(record[0].message)
    assert elapsed < 2.0
    assert log.n_samples == 55001
    assert tuple(log) == ("t", "vx", "ax", "ay", "r", "delta", "vy_ref", "r_dot")
    assert log.extra_columns == ("delta_fl", "delta_fr")
    assert log.t[0] == pytest.approx(149.99) and log.t[-1] == pytest.approx(699.99)
    assert log.available_uses() == ("tire_identification", "any")
    with pytest.raises(LogError, match=r"missing required column\(s\) 'tau_s', 'tau_m'"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            read_log(REAL_LOG)


# --------------------------------------------------------------------------- fuzzing

_TOKENS = st.sampled_from(
    ["0", "1.5", "-2e3", "nan", "inf", "", " ", "abc", '"', '"1"', ",", "\n", "\r\n", "\r", "\x00",
     "\xff", "1e400", "30", "-0", "0x1", "t", "delta", ";", "\t", "é"]
)  # fmt: skip


def _csv_like() -> st.SearchStrategy[bytes]:
    header = st.lists(st.sampled_from([*CANONICAL_COLUMNS, "x", "", "T"]), min_size=1, max_size=5)
    body = st.lists(_TOKENS, max_size=60).map("".join)
    return st.tuples(header, body).map(lambda hb: (",".join(hb[0]) + "\n" + hb[1]).encode())


def _mostly_valid() -> st.SearchStrategy[bytes]:
    row = st.tuples(st.floats(width=64), st.sampled_from(["", ",", "x", ",1", "\n"]))
    rows = st.lists(row, max_size=20).map(
        lambda rs: "".join(f"{i * 0.1!r},{v!r}{tail}\n" for i, (v, tail) in enumerate(rs))
    )
    return rows.map(lambda body: ("t,delta\n" + body).encode())


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    data=st.one_of(st.binary(max_size=300), _csv_like(), _mostly_valid()),
    require=st.sampled_from([(), "any", "lateral", "steering_identification"]),
)
def test_read_log_arbitrary_bytes_only_raises_log_error(tmp_path, data, require):
    path = tmp_path / "fuzz.csv"
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtraColumnsWarning)
        try:
            log = read_log(path, require=require)
        except LogError as exc:
            assert exc.path == path
            return
    assert_valid_log(log)  # canonical, aligned, finite, t increasing, values plausible
    uses = (require,) if isinstance(require, str) else require
    assert set(required_columns(("any", *uses))) <= set(log)


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.binary(max_size=300))
def test_read_parquet_arbitrary_bytes_only_raises_log_error(tmp_path, data):
    path = tmp_path / "fuzz.parquet"
    path.write_bytes(b"PAR1" + data + b"PAR1")
    with pytest.raises(LogError):
        read_log(path, require="any")


# --------------------------------------------------------------------------- docs

DOC = Path(__file__).resolve().parents[1] / "docs" / "log-format.md"


def _doc_range(ch: signals.Channel) -> str:
    if not ch.bounded:
        return "—"
    if ch.symmetric:
        return rf"\|{ch.name}\| ≤ {ch.plausible_max:g}"
    return f"[{ch.plausible_min:g}, {ch.plausible_max:g}]"


@pytest.mark.skipif(not DOC.is_file(), reason="docs/log-format.md not found")
def test_docs_table_matches_schema():
    text = DOC.read_text(encoding="utf-8")
    rows = [line for line in text.splitlines() if line.startswith("| `")]
    expected = [
        f"| `{c.name}` | {c.unit} | {c.description} | {c.group} | {_doc_range(c)} | "
        f"{c.hint or '—'} |"
        for c in CHANNELS
    ]
    assert rows[: len(CHANNELS)] == expected
    uses = [
        f"| `{use}` | {', '.join(f'`{c}`' for c in cols)} |" for use, cols in REQUIREMENTS.items()
    ]
    assert rows[len(CHANNELS) :] == uses


@pytest.mark.skipif(not DOC.is_file(), reason="docs/log-format.md not found")
def test_docs_csv_example_reads(tmp_path):
    text = DOC.read_text(encoding="utf-8")
    block = text.split("Example (first lines):\n\n```\n", 1)[1].split("```", 1)[0]
    log = read_log(write_text(tmp_path, block), require="lateral")
    assert log.n_samples == 3
