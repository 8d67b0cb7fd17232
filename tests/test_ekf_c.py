"""The EKF's C build: one runner (runtime/api.py ``Estimator``) for both steps and backends."""

from __future__ import annotations

import json
import shutil
import subprocess
from dataclasses import replace

import numpy as np
import pytest
from runtime_support import ekf_setup

from frictionlab.cli import main
from frictionlab.config import load_gains
from frictionlab.errors import FrictionlabFailure
from frictionlab.estimates import read_estimate
from frictionlab.logs import write_log
from frictionlab.runtime import codegen
from frictionlab.runtime.api import (
    EKFEstimator,
    Estimator,
    create_estimator,
    measurement_matrix,
    method_flags,
    sample_intervals,
)
from frictionlab.runtime.codegen import BuildInputs
from frictionlab.runtime.ekf import memory_names
from frictionlab.runtime.gate import gate_memory_names
from frictionlab.runtime.step import StepSpec, build_step_for

SCENARIOS = ("daily_driving", "lateral_excitation")


_setup = ekf_setup


@pytest.fixture(scope="module")
def ekf_lib(tmp_path_factory):
    veh, s, e = _setup()
    folder = tmp_path_factory.mktemp("ekf") / "build"
    with EKFEstimator(veh, s, e, backend="c", build_dir=folder) as est:
        assert not est.build.reused
    return folder


@pytest.fixture(scope="module")
def ekf_casadi():
    veh, s, e = _setup()
    return EKFEstimator(veh, s, e)


def _arrays(res):
    meas, has_w, has_dd = measurement_matrix(res.log)
    flags = np.tile(method_flags("ekf", has_w, has_dd), (len(meas), 1))
    return meas, flags, sample_intervals(res.log["t"], 0.01)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_c_equals_casadi(ekf_lib, ekf_casadi, simulated, scenario):
    veh, s, e = _setup()
    _, res = simulated(scenario)
    ekf_casadi.reset()
    ref = ekf_casadi.run(res.log)
    with EKFEstimator(veh, s, e, backend="c", build_dir=ekf_lib) as c:
        assert c.build.reused and c.backend == "c"
        got = c.run(res.log)
        np.testing.assert_allclose(c.covariance, ekf_casadi.covariance, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(got.mu_hat, ref.mu_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.alpha_f_hat, ref.alpha_f_hat, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got.mode, ref.mode)
    np.testing.assert_array_equal(got.rejected, ref.rejected)


def test_per_sample_calls_equal_the_batch_and_return_memory(ekf_lib, ekf_casadi, simulated):
    veh, s, e = _setup()
    _, res = simulated("lateral_excitation")
    meas, flags, dt = _arrays(res)
    n = 400
    with EKFEstimator(veh, s, e, backend="c", build_dir=ekf_lib) as c:
        batch = c.run_arrays(meas[:n], flags[:n], dt[:n])
        c.reset()
        steps = np.array([c.step(meas[i], dt[i], flags[i]) for i in range(n)])
        c.reset()
        out, mem = c.run_arrays(meas[:n], flags[:n], dt[:n], return_memory=True)
    np.testing.assert_array_equal(steps, batch)
    np.testing.assert_array_equal(out, batch)
    ekf_casadi.reset()
    _, mem_ref = ekf_casadi.run_arrays(meas[:n], flags[:n], dt[:n], return_memory=True)
    np.testing.assert_allclose(mem, mem_ref, rtol=1e-9, atol=1e-12)


def test_manifest_records_the_ekf_step(ekf_lib):
    m = json.loads((ekf_lib / "manifest.json").read_text())
    assert m["kind"] == "ekf"
    floor = _setup()[2].accel_floor > 0.0  # the layout of the packaged settings
    assert m["layout"]["memory"] == list(memory_names(floor) + gate_memory_names())
    assert set(m["inputs_sha256"]) == {"vehicle", "estimator", "ekf"}  # no observer gains
    assert m["substeps"]["n_sub"] >= 1 and m["substeps"]["dt_max"] > 0.01
    assert {"dims", "init", "step1", "run", "step1p"} <= set(m["functions"])
    header = (ekf_lib / "frictionlab_estimator.h").read_text()
    assert "EKF" in header and "frictionlab_estimator_step1(" in header


def test_generated_c_compiles_cleanly_as_c99(ekf_lib, tmp_path):
    for src in ("frictionlab_estimator_step.c", "frictionlab_estimator_batch.c"):
        proc = subprocess.run([codegen.find_compiler(), "-std=c99", "-Wall", "-Wextra", "-Werror",
                               "-Wno-unused-parameter", "-c", str(ekf_lib / src), "-o",
                               str(tmp_path / (src + ".o"))], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr


def test_build_key_has_the_kind_and_the_ekf_settings():
    veh, s, e = _setup()
    gains = load_gains("designed_jaguar_s_type")
    ekf = BuildInputs(veh, None, s, "ekf", e)
    assert ekf.key() == BuildInputs(veh, gains, s, "ekf", e).key()  # gains unused
    assert ekf.key() != BuildInputs(veh, None, s, "ekf", replace(e, q_mu=2 * e.q_mu)).key()
    assert ekf.key() != BuildInputs(veh, gains, s).key()  # the integrated step
    assert BuildInputs(veh, None, s, "ekf").ekf == e  # default: the packaged ekf.yaml


def test_reuse_needs_no_compiler(ekf_lib, monkeypatch):
    veh, s, e = _setup()

    def no_compiler():
        raise FrictionlabFailure("no C compiler found")

    monkeypatch.setattr(codegen, "find_compiler", no_compiler)
    with create_estimator(veh, None, s, backend="c", build_dir=ekf_lib, method="ekf",
                          ekf_settings=e) as est:
        assert isinstance(est, EKFEstimator) and est.build.reused and est.build.notice == ""
    other = replace(e, r_lateral_force=2 * e.r_lateral_force)  # another key: needs a build
    with pytest.raises(FrictionlabFailure, match="compiler"):
        EKFEstimator(veh, s, other, backend="c", build_dir=ekf_lib)


@pytest.mark.slow  # a C build of its own
def test_a_build_folder_of_the_other_step_is_rebuilt_with_a_notice(ekf_lib, tmp_path):
    veh, s, e = _setup()
    folder = tmp_path / "b"
    shutil.copytree(ekf_lib, folder)
    gains = load_gains("designed_jaguar_s_type")
    # a step built once runs on both backends (Estimator.from_step)
    step = build_step_for("integrated", veh, gains, s)
    assert isinstance(step, StepSpec) and step.kind == "integrated"
    with Estimator.from_step(step, backend="c", build_dir=folder) as est:
        assert not est.build.reused and est.build.manifest["kind"] == "integrated"
        assert "EKF" in est.build.notice and "integrated" in est.build.notice
        assert est.memory_names == step.memory


@pytest.mark.slow  # a C build of its own
def test_cli_codegen_and_estimate_method_ekf(ekf_lib, tmp_path, simulated, capsys):
    _, res = simulated("daily_driving")
    log = tmp_path / "d.csv"
    write_log(res.log, log)
    build = tmp_path / "ekf-build"
    assert main(["codegen", "--method", "ekf", "--out", str(build)]) == 0
    assert "(ekf)" in capsys.readouterr().err
    assert json.loads((build / "manifest.json").read_text())["kind"] == "ekf"
    out_c, out_py = tmp_path / "c.csv", tmp_path / "py.csv"
    assert main(["estimate", str(log), "--method", "ekf", "--backend", "c", "--lib", str(build),
                 "--out", str(out_c)]) == 0
    err = capsys.readouterr().err
    assert "library reused" in err and "c backend, ekf" in err
    assert main(["estimate", str(log), "--method", "ekf", "--backend", "casadi",
                 "--out", str(out_py)]) == 0
    c, py = read_estimate(out_c), read_estimate(out_py)
    np.testing.assert_allclose(c.mu_hat, py.mu_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c.alpha_f_hat, py.alpha_f_hat, rtol=0, atol=1e-9)
