"""The compiled per-sample call (frictionlab.runtime.fastcall): the bits and errors of
the ctypes path, a modified extension is never imported, no headers means ctypes."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest
from runtime_support import inputs

from frictionlab.runtime import codegen, fastcall
from frictionlab.runtime.native import NativeEstimator

HEADERS = (Path(sysconfig.get_paths()["include"]) / "Python.h").is_file()
needs_headers = pytest.mark.skipif(not HEADERS, reason="no Python.h: the ctypes call is used")


@pytest.fixture(scope="module")
def samples(simulated):
    from frictionlab.runtime.api import measurement_matrix, method_flags

    _, res = simulated("combined")
    meas, has_w, has_dd = measurement_matrix(res.log)
    n = 300
    flags = np.tile(method_flags("integrated", has_w, has_dd), (n, 1))
    flags[100, 6] = 1.0  # a reset
    dt = 0.01 + np.random.default_rng(7).uniform(-1e-3, 1e-3, n)
    return np.ascontiguousarray(meas[:n]), flags, dt


def _native(lib) -> NativeEstimator:
    return NativeEstimator(lib, inputs().key(codegen.find_compiler()))


def _assert_per_sample_calls_give_the_batch(nat: NativeEstimator, samples, n: int = 50):
    """``nat.step`` over the first ``n`` samples gives the C batch's outputs, bit for bit."""
    meas, flags, dt = samples
    mem = nat.initial_memory()
    out = np.array([nat.step(mem, meas[i], flags[i], dt[i]).copy() for i in range(n)])
    batch = nat.run(nat.initial_memory(), meas[:n], flags[:n], dt[:n])
    assert out.tobytes() == batch.tobytes()


@needs_headers
def test_the_compiled_call_gives_the_bits_of_the_ctypes_call(estimator_lib, samples):
    meas, flags, dt = samples
    with _native(estimator_lib) as nat:
        assert type(nat.step).__name__ == "Caller"  # the compiled call is used
        ctypes_step = nat._bound_step()
        mem_a, mem_b = nat.initial_memory(), nat.initial_memory()
        for i in range(len(dt)):
            # strided rows and NumPy-float dt take the compiled path too
            a = nat.step(mem_a, np.asfortranarray(meas)[i], flags[i], np.float64(dt[i])).copy()
            b = ctypes_step(mem_b, meas[i], flags[i], float(dt[i])).copy()
            assert a.tobytes() == b.tobytes() and mem_a.tobytes() == mem_b.tobytes(), i


class _Subclass(np.ndarray):
    """An ndarray subclass: off the NumPy fast path (which takes exact ndarrays only)."""


def _memory_forms(mem: np.ndarray) -> dict:
    """Memory arrays the NumPy fast path must not take, each a fresh copy of ``mem``."""
    raw = bytearray(mem.nbytes + 1)
    unaligned = np.frombuffer(raw, dtype=np.float64, count=mem.size, offset=1)
    unaligned[:] = mem
    read_only = mem.copy()
    read_only.flags.writeable = False
    strided = np.repeat(mem, 2)[::2]
    return {"unaligned": unaligned, "read-only": read_only, "strided": strided,
            "2-D": mem.copy()[None, :], "subclass": mem.copy().view(_Subclass),
            "float32": mem.astype(np.float32), "too short": mem[:-1].copy()}


@needs_headers
def test_memory_off_the_numpy_fast_path_is_handled_as_by_the_ctypes_call(estimator_lib,
                                                                          samples):
    meas, flags, _ = samples
    with _native(estimator_lib) as nat:
        assert type(nat.step).__name__ == "Caller"
        ctypes_step = nat._bound_step()
        start = nat.initial_memory()
        nat.step(start, meas[0], flags[0], 0.01)
        compiled, reference = _memory_forms(start), _memory_forms(start)
        for name in compiled:
            a = b = None
            try:
                a = nat.step(compiled[name], meas[1], flags[1], 0.01).copy()
            except Exception as exc:  # noqa: BLE001 - compared with the ctypes path's
                a = (type(exc), str(exc))
            try:
                b = ctypes_step(reference[name], meas[1], flags[1], 0.01).copy()
            except Exception as exc:  # noqa: BLE001
                b = (type(exc), str(exc))
            if isinstance(a, tuple) or isinstance(b, tuple):
                assert a == b, name
            else:
                assert a.tobytes() == b.tobytes(), name
            assert np.asarray(compiled[name]).tobytes() == np.asarray(
                reference[name]).tobytes(), name

@needs_headers
def test_without_numpy_headers_the_buffer_protocol_gives_the_same_bits(monkeypatch, tmp_path,
                                                                      estimator_lib, samples):
    monkeypatch.setattr(fastcall, "numpy_flags", lambda: ())
    monkeypatch.setenv("FRICTIONLAB_CACHE", str(tmp_path / "cache"))
    fastcall._load.cache_clear()
    try:
        with _native(estimator_lib) as nat:
            assert type(nat.step).__name__ == "Caller"
            _assert_per_sample_calls_give_the_batch(nat, samples)
    finally:
        fastcall._load.cache_clear()
    assert len(list((tmp_path / "cache").glob("fastcall-*"))) == 1  # built, without NumPy


def test_a_modified_extension_is_not_imported(tmp_path, caplog):
    if fastcall.load_extension(tmp_path) is None:
        pytest.skip("the extension cannot be built here")
    (built,) = tmp_path.glob("fastcall-*/_frictionlab_fastcall*")
    # a new file renamed over it: this process has the old one mapped (an in-place
    # write would change the code it runs)
    modified = built.with_name("modified")
    modified.write_bytes(built.read_bytes() + b"\0")
    os.replace(modified, built)
    fastcall._load.cache_clear()
    with caplog.at_level(logging.WARNING, logger="frictionlab.runtime.fastcall"):
        assert fastcall.load_extension(tmp_path) is None
    assert "sha256 differs" in caplog.text


def test_without_python_headers_the_ctypes_call_is_used(monkeypatch, tmp_path, estimator_lib,
                                                         samples):
    monkeypatch.setattr(fastcall.sysconfig, "get_paths", lambda: {"include": str(tmp_path)})
    monkeypatch.setenv("FRICTIONLAB_CACHE", str(tmp_path / "cache"))
    fastcall._load.cache_clear()
    try:
        assert fastcall.load_extension() is None
        with _native(estimator_lib) as nat:
            assert type(nat.step).__name__ != "Caller"
            _assert_per_sample_calls_give_the_batch(nat, samples)
    finally:
        fastcall._load.cache_clear()
    assert not (tmp_path / "cache").exists()  # nothing was built


@needs_headers
def test_processes_building_it_at_once_both_load_it(tmp_path):
    script = ("import sys; from pathlib import Path; from frictionlab.runtime import fastcall; "
              "m = fastcall.load_extension(Path(sys.argv[1])); "
              "assert m is not None and callable(m.caller)")
    procs = [subprocess.Popen([sys.executable, "-c", script, str(tmp_path)]) for _ in range(3)]
    assert [p.wait(timeout=120) for p in procs] == [0, 0, 0]
    assert [p.name for p in tmp_path.iterdir()] == [p.name for p in tmp_path.glob(
        "fastcall-*")]  # one folder, no temporary one left
    (folder,) = tmp_path.glob("fastcall-*")
    assert sorted(p.name for p in folder.iterdir() if not p.name.startswith("_")) == [
        "fastcall.json"]
    fastcall._load.cache_clear()  # and it is intact: loaded, not refused
    try:
        assert fastcall.load_extension(tmp_path) is not None
    finally:
        fastcall._load.cache_clear()
