"""Property tests (hypothesis, bounded examples): loaders fail only with documented errors
and whatever they return is a valid log (``log_properties``) holding what the file held;
channel maps that load say what their file said; the estimator step stays finite and in
range; native code refuses bad builds and arrays."""

from __future__ import annotations

import json
import shutil
import warnings

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from log_properties import assert_valid_ingest, assert_valid_log
from runtime_support import inputs

from frictionlab.channels import MAX_FACTOR, UNITS, dimension_of, load_channel_map
from frictionlab.config import ConfigError
from frictionlab.errors import UserInputError
from frictionlab.ingest import load_measurements
from frictionlab.logs import LogError, read_log
from frictionlab.models.signals import CANONICAL_COLUMNS, channel
from frictionlab.runtime import codegen
from frictionlab.runtime.api import Estimator
from frictionlab.runtime.estimator import FLAG_NAMES, MEAS_BOUNDS, MEAS_NAMES
from frictionlab.runtime.native import LibraryMismatchError, NativeEstimator

# asammdf's half-built objects from garbage files fail in __del__ when collected later
pytestmark = pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")

FUZZ = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@pytest.fixture(scope="module")
def lib(estimator_lib):
    """The default build the whole test run shares (conftest.py); read-only."""
    return estimator_lib


# ---- loaders

_TOKENS = st.sampled_from(["t", "vx", "ax", "ay", "r", "delta", "tau_s", "tau_m", "omega_fl",
                           "0", "1", "-1", "0.01", "1e308", "1e400", "-inf", "nan", "", " ",
                           "abc", "1,5", '"', "\r", "\n", ",", ";", "\x00", "\xff", "é"])
_SOUP = st.lists(_TOKENS, max_size=60).map("".join)
_CELL = st.sampled_from(["0", "1", "-1", "0.01", "2.5", "", " ", "nan", "1e400", "-inf", "abc",
                         '"1"', "1,5", "0x10", "\x00"])
_PLAIN = st.sampled_from(["0", "1", "-1", "0.01", "0.5", " -0.2 ", "1e-3"])


def _table(cell):
    rows = st.lists(st.lists(cell, min_size=7, max_size=7), max_size=6)
    return rows.map(lambda rs: "\n".join(f"{0.01 * i:.2f},{','.join(r)}"
                                          for i, r in enumerate(rs)))


_ROWS = st.one_of(_table(_PLAIN), _table(st.one_of(_PLAIN, st.sampled_from(["nan", ""]))),
                  _table(_CELL))
"""100 Hz tables of numbers, of numbers with missing cells, or of hostile cells."""
_CSV = st.one_of(_SOUP, _ROWS)
_HEADER = "t,vx,ax,ay,r,delta,tau_s,tau_m\n"


def _load(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_measurements(path, **kw)


@FUZZ
@given(text=_CSV, with_header=st.booleans())
def test_csv_loaders_raise_only_log_errors(tmp_path, text, with_header):
    p = tmp_path / "f.csv"
    p.write_bytes(((_HEADER if with_header else "") + text).encode("utf-8", "surrogatepass"))
    ingested = log = None
    try:
        ingested = _load(p, require="any")
        assert_valid_ingest(ingested)
    except LogError:
        pass
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            log = read_log(p, require="any")
        assert_valid_log(log)  # read_log admits no NaN at all
    except LogError:
        pass
    if ingested is not None and log is not None:  # the two readers agree on a clean table
        assert list(ingested.log) == list(log)
        for name in log:
            np.testing.assert_array_equal(ingested.log[name], log[name], err_msg=name)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
@FUZZ
@given(data=st.binary(max_size=400), suffix=st.sampled_from([".parquet", ".mf4", ".csv"]))
def test_binary_garbage_raises_only_log_errors(tmp_path, data, suffix):
    if suffix == ".mf4":
        pytest.importorskip("asammdf")
        data = b"MDF     4.10    " + data
    p = tmp_path / f"g{suffix}"
    p.write_bytes(data)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore")
        try:
            res = _load(p, require="any")
        except LogError:
            return
    assert_valid_ingest(res)


_VX = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                st.floats(-5.0, 100.0), st.just(float("nan")))
"""A vx sample: any float, a plausible speed, or missing."""
_STAMPS = st.one_of(
    st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=30),
    st.tuples(st.floats(-1e3, 1e3), st.lists(st.floats(3e-4, 0.09), max_size=29)).map(
        lambda a: [a[0], *(a[0] + np.cumsum(a[1]))]))
"""Time stamps: any floats (mostly refused), or a time base of about 11 Hz-3.3 kHz."""


def _plausible(t: np.ndarray, vx: np.ndarray) -> bool:
    """Whether the docs promise that a table of `t` and `vx` (rest 0) loads: increasing
    time at 10 Hz-5 kHz (median interval, kept clear of the bounds), vx missing or in
    [-5, 100] m/s, and at least one vx sample."""
    d = np.diff(t)
    if not np.all(d > 0) or (d.size and not 10.1 <= 1.0 / np.median(d) <= 4900.0):
        return False
    return bool(np.isfinite(vx).any() and np.all(np.isnan(vx) | ((vx >= -5) & (vx <= 100))))


@FUZZ
@given(values=st.lists(_VX, min_size=1, max_size=30), times=_STAMPS)
def test_numeric_tables_raise_only_log_errors(tmp_path, values, times):
    n = min(len(values), len(times))
    t, vx = np.asarray(times[:n], dtype=float), np.asarray(values[:n], dtype=float)
    rows = [f"{float(t[i])!r},{float(vx[i])!r},0,0,0,0,0,0" for i in range(n)]
    p = tmp_path / "n.csv"
    p.write_text(_HEADER + "\n".join(rows) + "\n")
    try:
        res = _load(p, require="lateral")
    except LogError:
        assert not _plausible(t, vx), "a valid table was refused"
        return
    assert_valid_ingest(res, ("lateral",))
    log, q = res.log, res.quality
    assert res.rate is None  # one table: its own time stamps are kept, not resampled
    np.testing.assert_array_equal(log.t, t)
    ok = np.isfinite(vx)
    np.testing.assert_array_equal(log["vx"][ok], vx[ok])  # valid samples are unchanged
    # a missing sample is interpolated between valid ones (or an edge value held) or left
    # NaN and held; flags mark only samples that were missing
    filled = log["vx"][~ok]
    filled = filled[np.isfinite(filled)]
    assert np.all((filled >= vx[ok].min()) & (filled <= vx[ok].max()))
    assert not ((q.hold | q.bridged) & ok).any()
    for name in ("ax", "ay", "r", "delta", "tau_s", "tau_m"):
        np.testing.assert_array_equal(log[name], 0.0)


_YAML = st.lists(st.sampled_from(["channels:", "\n", "  ", "vx:", "{source: V, unit: km/h}",
                                  "unit: deg", "scale: 0", "rate: -1", "!!python/object:os",
                                  "[", "]", "{", "}", ":", "- ", "&a", "*a", "1e5", "ay: A"]),
                  max_size=30).map("".join)


_MAP_COLUMNS = st.sampled_from(["vx", "ax", "ay", "r", "delta", "delta_dot", "tau_s", "tau_m",
                                 "omega_fl", "grade", "mu_ref", "t", "mu", "VX"])
_NUMBER = st.one_of(st.floats(-10.0, 10.0), st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(-3, 3), st.sampled_from([0.0, 1e-12, 2e9, "1", True, None]))
_SPEC = st.one_of(
    st.fixed_dictionaries(
        {"source": st.sampled_from(["VehSpd", " AccLat ", "Whl.Spd-1", "", "a\tb", "x" * 300, 7])},
        optional={"unit": st.sampled_from(["km/h", "m/s", "deg", "deg/s", "rad", "g", "m/s^2",
                                           "rpm", "N m", "Nm", "%", "s", "G", "furlong"]),
                  "scale": _NUMBER, "offset": _NUMBER,
                  "steering_ratio": st.one_of(_NUMBER, st.floats(0.5, 120.0)),
                  "gain": _NUMBER}),
    st.fixed_dictionaries({"source": st.just("Sig")},  # SI unit: valid unless the scale is 0
                          optional={"scale": st.floats(-10.0, 10.0),
                                    "offset": st.floats(-10.0, 10.0)}),
    st.sampled_from(["VehSpd", "", "  "]), _NUMBER)
_MAPS = st.fixed_dictionaries(
    {"channels": st.dictionaries(_MAP_COLUMNS, _SPEC, max_size=4)},
    optional={"rate": st.one_of(st.floats(10.0, 5000.0), st.floats(0.0, 1e4),
                                st.sampled_from(["fast", None, -1, float("nan")])),
              "max_bridge": st.one_of(st.floats(0.0, 60.0), st.floats(-1.0, 100.0))})
"""Channel maps from plausible and hostile parts, dumped with yaml.safe_dump."""


def _assert_valid_map(cmap) -> None:
    assert cmap.channels and list(cmap.channels) == [c for c in CANONICAL_COLUMNS
                                                     if c in cmap.channels]
    for col, spec in cmap.channels.items():
        assert spec.column == col and spec.source == spec.source.strip() and spec.source
        assert spec.source.isprintable() and UNITS[spec.unit].dimension == dimension_of(col)
        assert np.isfinite(spec.scale) and 1 / MAX_FACTOR <= abs(spec.scale) <= MAX_FACTOR
        assert np.isfinite(spec.offset) and abs(spec.offset) <= MAX_FACTOR
        assert spec.steering_ratio is None or (col in ("delta", "delta_dot")
                                               and 1.0 <= spec.steering_ratio <= 100.0)
        assert np.isfinite(spec.gain) and np.isfinite(spec.bias)
    assert cmap.rate is None or 10.0 <= cmap.rate <= 5000.0
    assert cmap.max_bridge is None or 0.0 <= cmap.max_bridge <= 60.0


@FUZZ
@given(text=_YAML)
def test_channel_maps_raise_only_config_errors(tmp_path, text):
    p = tmp_path / "m.yaml"
    p.write_text(text)
    try:
        cmap = load_channel_map(p)
    except ConfigError:
        return
    _assert_valid_map(cmap)


@settings(FUZZ, max_examples=150)  # about one map in ten loads
@given(data=_MAPS)
def test_structured_channel_maps_load_what_they_say(tmp_path, data):
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(data))
    try:
        cmap = load_channel_map(p)
    except ConfigError:
        return
    _assert_valid_map(cmap)
    assert set(cmap.channels) == set(data["channels"])
    for col, entry in data["channels"].items():
        spec, entry = cmap.channels[col], ({"source": entry} if isinstance(entry, str)
                                           else entry)
        assert spec.source == entry["source"].strip()
        assert spec.unit == entry.get("unit", channel(col).unit)
        assert spec.scale == entry.get("scale", 1.0)
        assert spec.offset == entry.get("offset", 0.0)
        assert spec.steering_ratio == entry.get("steering_ratio")
    assert cmap.rate == data.get("rate") and cmap.max_bridge == data.get("max_bridge")


# ---- the estimator step, both backends

_LO = np.array([MEAS_BOUNDS[m][0] for m in MEAS_NAMES])
_HI = np.array([MEAS_BOUNDS[m][1] for m in MEAS_NAMES])
STEPS = 12
"""Samples per example: a fixed length, so the CasADi backend reuses one mapaccum."""


@st.composite
def _sequences(draw):
    u = draw(st.lists(st.lists(st.floats(0.0, 1.0), min_size=len(MEAS_NAMES),
                               max_size=len(MEAS_NAMES)), min_size=STEPS, max_size=STEPS))
    meas = _LO + np.asarray(u) * (_HI - _LO)
    flags = np.asarray(draw(st.lists(st.lists(st.booleans(), min_size=len(FLAG_NAMES),
                                              max_size=len(FLAG_NAMES)),
                                     min_size=STEPS, max_size=STEPS)), dtype=float)
    dt = np.asarray(draw(st.lists(st.floats(1e-4, 0.1), min_size=STEPS, max_size=STEPS)))
    return meas, flags, dt


@pytest.fixture(scope="module")
def estimators(lib):
    i = inputs()
    c = Estimator(i.vehicle, i.gains, i.settings, "c", build_dir=lib)
    ref = Estimator(i.vehicle, i.gains, i.settings, "casadi")
    yield {"c": c, "casadi": ref}
    c.close()


@pytest.mark.slow
@pytest.mark.parametrize(("backend", "examples"), [("c", 80), ("casadi", 30)])
def test_step_is_finite_and_in_range(estimators, backend, examples):
    est = estimators[backend]
    s = inputs().settings

    @settings(max_examples=examples, deadline=None)
    @given(seq=_sequences(), warm=st.booleans())
    def check(seq, warm):
        meas, flags, dt = seq
        if not warm:
            est.reset()
        out = est.run_arrays(meas, flags, dt)
        assert np.all(np.isfinite(out))
        assert np.all((out[:, 0] >= s.mu_min) & (out[:, 0] <= s.mu_max))
        assert np.all(np.isfinite(est.memory))

    check()


# ---- safe native code


def _key():
    return inputs().key(codegen.find_compiler())


def test_refuses_a_build_for_another_casadi_version(lib, monkeypatch):
    monkeypatch.setattr(codegen, "_casadi_version", lambda: "3.5.5")
    with pytest.raises(LibraryMismatchError, match="other configs or versions"):
        NativeEstimator(lib, _key())


def test_refuses_a_manifest_naming_a_library_outside_the_folder(lib, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(lib, copy)
    m = json.loads((copy / "manifest.json").read_text())
    shutil.copy(copy / m["library"]["file"], tmp_path / "evil.so")
    m["library"]["file"] = "../evil.so"
    (copy / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(LibraryMismatchError, match="not inside"):
        NativeEstimator(copy, _key())


def test_refuses_an_unreadable_manifest(lib, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(lib, copy)
    (copy / "manifest.json").write_text("{not json")
    with pytest.raises(LibraryMismatchError, match="manifest"):
        NativeEstimator(copy, _key())


def test_arrays_are_checked_before_c(lib):
    with NativeEstimator(lib, _key()) as nat:
        mem = nat.initial_memory()
        good = np.zeros(nat.n_meas)
        with pytest.raises(UserInputError, match="shape"):
            nat.step(mem, np.zeros((1, nat.n_meas)), np.zeros(nat.n_flags), 0.01)
        with pytest.raises(UserInputError, match="mem"):
            nat.step(mem[:-1], good, np.zeros(nat.n_flags), 0.01)
        with pytest.raises(UserInputError, match="mem"):
            nat.step(np.zeros(2 * nat.n_mem)[::2], good,
                     np.zeros(nat.n_flags), 0.01)
        with pytest.raises(UserInputError, match="shape"):
            nat.run(mem, np.zeros((3, nat.n_meas)), np.zeros((3, nat.n_flags)), np.zeros(2))
        # other numeric dtypes are converted to float64 copies (values unchanged) ...
        out_int = nat.step(nat.initial_memory(), good.astype(np.int32),
                           np.zeros(nat.n_flags, dtype=np.int8), 0.01).copy()
        out_f = nat.step(nat.initial_memory(), good, np.zeros(nat.n_flags), 0.01).copy()
        np.testing.assert_array_equal(out_int, out_f)
        # ... and text or complex values are refused before any pointer is taken
        with pytest.raises(UserInputError, match="dtype"):
            nat.step(mem, np.array(["x"] * nat.n_meas), np.zeros(nat.n_flags), 0.01)
        with pytest.raises(UserInputError, match="dtype"):
            nat.step(mem, good.astype(complex), np.zeros(nat.n_flags), 0.01)
        with pytest.raises(UserInputError, match="dtype"):
            nat.run(mem, np.zeros((2, nat.n_meas), dtype=complex), np.zeros((2, nat.n_flags)),
                    np.zeros(2))
