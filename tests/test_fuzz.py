"""Property tests (hypothesis, bounded examples): loaders fail only with documented errors,
the estimator step stays finite and in range, native code refuses bad builds and arrays."""

from __future__ import annotations

import json
import shutil
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from runtime_support import build_dir, inputs

from frictionlab.channels import load_channel_map
from frictionlab.config import ConfigError
from frictionlab.errors import UserInputError
from frictionlab.ingest import load_measurements
from frictionlab.logs import LogError, read_log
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
def lib(tmp_path_factory):
    return build_dir(str(tmp_path_factory.getbasetemp() / "issue7-lib"))


# ---- loaders

_TOKENS = st.sampled_from(["t", "vx", "ax", "ay", "r", "delta", "tau_s", "tau_m", "omega_fl",
                           "0", "1", "-1", "0.01", "1e308", "1e400", "-inf", "nan", "", " ",
                           "abc", "1,5", '"', "\r", "\n", ",", ";", "\x00", "\xff", "é"])
_CSV = st.lists(_TOKENS, max_size=60).map("".join)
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
    for load in (lambda: _load(p, require="any"), lambda: read_log(p, require="any")):
        try:
            load()
        except LogError:
            pass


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
            _load(p, require="any")
        except LogError:
            pass


@FUZZ
@given(values=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64),
                       min_size=1, max_size=30),
       times=st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=30))
def test_numeric_tables_raise_only_log_errors(tmp_path, values, times):
    n = min(len(values), len(times))
    rows = [f"{times[i]!r},{values[i]!r},0,0,0,0,0,0" for i in range(n)]
    p = tmp_path / "n.csv"
    p.write_text(_HEADER + "\n".join(rows) + "\n")
    try:
        res = _load(p, require="lateral")
    except LogError:
        return
    assert res.log.n_samples >= 1 and np.all(np.isfinite(res.log.t))


_YAML = st.lists(st.sampled_from(["channels:", "\n", "  ", "vx:", "{source: V, unit: km/h}",
                                  "unit: deg", "scale: 0", "rate: -1", "!!python/object:os",
                                  "[", "]", "{", "}", ":", "- ", "&a", "*a", "1e5", "ay: A"]),
                  max_size=30).map("".join)


@FUZZ
@given(text=_YAML)
def test_channel_maps_raise_only_config_errors(tmp_path, text):
    p = tmp_path / "m.yaml"
    p.write_text(text)
    try:
        load_channel_map(p)
    except ConfigError:
        pass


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
    monkeypatch.setattr(codegen.ca, "__version__", "3.5.5")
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
