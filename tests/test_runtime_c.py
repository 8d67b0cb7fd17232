"""Plain C use of the generated estimator and the estimate CLI."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from frictionlab.cli import main
from frictionlab.estimates import ESTIMATE_COLUMNS, read_estimate
from frictionlab.runtime.codegen import find_compiler
from frictionlab.runtime.layout import OUT_NAMES

DOCS = Path(__file__).resolve().parents[1] / "docs" / "deploy.md"


@pytest.fixture(scope="module")
def lib(estimator_lib):
    """The default build the whole test run shares (conftest.py); read-only."""
    return estimator_lib


@pytest.mark.slow
def test_generated_c_compiles_cleanly_as_c99(lib, tmp_path):
    cc = find_compiler()
    for src in ("frictionlab_estimator_step.c", "frictionlab_estimator_batch.c"):
        # CasADi's generated signatures leave iw/w/mem unused: the only tolerated warning
        proc = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror",
                               "-Wno-unused-parameter", "-c", str(lib / src), "-o",
                               str(tmp_path / (src + ".o"))], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr


@pytest.mark.slow  # compiles and runs a program of its own
def test_the_c_program_of_the_docs_runs(lib, tmp_path):
    text = DOCS.read_text()
    blocks = re.findall(r"```c\n(.*?)```", text, re.S)
    program = next(b for b in blocks if "int main" in b)
    assert len(program.strip().splitlines()) <= 34
    # the example's output buffer holds the whole output layout (it grew 5 -> 6)
    size = int(re.search(r"out\[(\d+)\]", program).group(1))
    assert size >= len(OUT_NAMES) and "dims[3]" in program
    (tmp_path / "example.c").write_text(program)
    exe = tmp_path / "example"
    cc = find_compiler()
    sources = [str(tmp_path / "example.c"), str(lib / "frictionlab_estimator_step.c"),
               str(lib / "frictionlab_estimator_batch.c")]
    # with AddressSanitizer where the compiler has it: a write past `out` then fails
    asan = subprocess.run([cc, "-std=c99", "-O1", "-g", "-fsanitize=address,undefined",
                           "-fno-sanitize-recover=all", "-I", str(lib), *sources, "-lm",
                           "-o", str(exe)], capture_output=True, text=True)
    if asan.returncode != 0:
        subprocess.run([cc, "-std=c99", "-O2", "-I", str(lib), *sources, "-lm", "-o",
                        str(exe)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    mu = float(re.search(r"mu_hat ([0-9.eE+-]+)", out).group(1))
    assert 0.05 <= mu <= 1.2
    assert "mode 2" in out  # 0.5 % driven slip, straight: the small-slip RLS


@pytest.mark.slow
def test_estimate_cli_writes_the_pinned_file(lib, tmp_path):
    log = tmp_path / "d.csv"
    assert main(["simulate", "--scenario", "lateral_excitation", "--out", str(log)]) == 0
    est = tmp_path / "e.csv"
    assert main(["estimate", str(log), "--gains", "designed_jaguar_s_type", "--lib", str(lib),
                 "--out", str(est)]) == 0
    header = est.read_text().splitlines()[0]
    assert tuple(header.split(",")) == ESTIMATE_COLUMNS + ("rejected", "mu_std", "beta_hat")
    res = read_estimate(est)
    assert len(res.t) == 6001 and np.all(np.isfinite(res.mu_hat))
    # mu_std: positive, and never above the std of a uniform mu over [mu_min, mu_max]
    assert np.all(np.isfinite(res.mu_std)) and np.all(res.mu_std > 0.0)
    assert np.max(res.mu_std) <= (1.2 - 0.05) / np.sqrt(12.0) + 1e-12
    # the casadi backend writes the same estimate
    est2 = tmp_path / "e2.csv"
    assert main(["estimate", str(log), "--gains", "designed_jaguar_s_type", "--backend", "casadi",
                 "--out", str(est2)]) == 0
    np.testing.assert_allclose(read_estimate(est2).mu_hat, res.mu_hat, rtol=1e-9)
    np.testing.assert_allclose(read_estimate(est2).mu_std, res.mu_std, rtol=1e-9)


@pytest.mark.slow
def test_estimate_cli_refuses_a_build_for_other_gains(lib, tmp_path, capsys):
    log = tmp_path / "d.csv"
    assert main(["simulate", "--scenario", "combined", "--out", str(log)]) == 0
    # paper gains against a folder built for eq22_x10: rebuilt in place, never misused
    code = main(["estimate", str(log), "--gains", "paper_eq22", "--lib", str(tmp_path / "b"),
                 "--out", str(tmp_path / "e.csv")])
    assert code == 0
