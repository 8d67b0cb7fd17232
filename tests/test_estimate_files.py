"""Estimate files: the vectorised CSV is byte for byte what the per-value writer made
(``csv.writer`` and ``repr``), the Parquet format round-trips and is recognised, and
``frictionlab estimate --out x.parquet`` writes it."""

from __future__ import annotations

import csv
import io
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from runtime_support import GAINS

from frictionlab.cli import main
from frictionlab.estimates import (
    ESTIMATE_COLUMNS,
    EXTRA_COLUMNS,
    float_text,
    is_estimate_file,
    read_estimate,
    write_estimate,
)
from frictionlab.logs import write_log
from frictionlab.runtime.api import EstimateResult
from frictionlab.runtime.modes import MODES

FIELDS = ("t", "mu_hat", "alpha_f_hat", "mode", "mu_lower", "rejected", "mu_std", "beta_hat")


def _per_value_csv(result: EstimateResult) -> bytes:
    """The CSV as the writer before the vectorised one made it (the reference)."""
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(ESTIMATE_COLUMNS + EXTRA_COLUMNS)
    for i in range(len(result.t)):
        w.writerow([repr(float(result.t[i])), repr(float(result.mu_hat[i])),
                    repr(float(result.alpha_f_hat[i])), MODES[int(round(result.mode[i]))],
                    repr(float(result.mu_lower[i])), int(round(result.rejected[i])),
                    repr(float(result.mu_std[i])), repr(float(result.beta_hat[i]))])
    return buf.getvalue().encode()


def _tricky(n: int, seed: int = 0) -> EstimateResult:
    """Values of every notation: integral, tiny, huge, signed zeros, NaN, infinities."""
    rng = np.random.default_rng(seed)
    special = np.array([0.0, -0.0, 150.0, -3.0, 1e-4, 9.99e-5, 1e-5, 1.5e-7, 1e-10, 1e10,
                        1.2345e15, 1e16, 1e22, 5e-324, np.nan, np.inf, -np.inf, 0.1, 1 / 3])

    def col():
        x = rng.uniform(-1, 1, n) * 10.0 ** rng.integers(-12, 18, n)
        x[: len(special)] = special
        return rng.permutation(x)

    return EstimateResult(np.arange(n) * 0.01, col(), col(), rng.integers(0, 5, n) * 1.0,
                          col(), rng.integers(0, 1 << 13, n) * 1.0, col(), col())


def test_csv_is_byte_for_byte_the_per_value_writers(tmp_path):
    result = _tricky(3000)
    path = write_estimate(result, tmp_path / "est.csv")
    assert path.read_bytes() == _per_value_csv(result)
    assert is_estimate_file(path)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=40))
def test_float_text_is_repr(values):
    assert float_text(np.array(values, dtype=float)).to_pylist() == [repr(v) for v in values]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, (1 << 64) - 1), max_size=40))
def test_float_text_is_repr_on_any_bit_pattern(bits):
    values = [struct.unpack("<d", struct.pack("<Q", b))[0] for b in bits]
    assert float_text(np.array(values, dtype=float)).to_pylist() == [repr(v) for v in values]


def test_parquet_round_trips_exactly_and_is_recognised(tmp_path):
    result = _tricky(500, seed=1)
    path = write_estimate(result, tmp_path / "est.parquet")
    assert is_estimate_file(path)
    back = read_estimate(path)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(back, name), getattr(result, name), err_msg=name)
    other = write_log({"t": np.arange(3) * 0.1}, tmp_path / "log.parquet")
    assert not is_estimate_file(other)
    (tmp_path / "text.parquet").write_text("t,mu_hat\n")
    assert not is_estimate_file(tmp_path / "text.parquet")


def test_absent_optional_columns_read_back_as_absent(tmp_path):
    z = np.zeros(4)
    result = EstimateResult(np.arange(4) * 0.01, z + 0.5, z, z + 4, z)
    for suffix in (".csv", ".parquet"):
        back = read_estimate(write_estimate(result, tmp_path / f"e{suffix}"))
        assert back.mu_std is None and back.beta_hat is None, suffix
        np.testing.assert_array_equal(back.rejected, z)


def test_parquet_with_an_unknown_mode_names_the_row(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = {c: pa.array([0.0, 0.1, 0.2]) for c in ESTIMATE_COLUMNS}
    cols["mode"] = pa.array(["lateral", "lateral", "skidding"])
    pq.write_table(pa.table(cols), tmp_path / "e.parquet")
    with pytest.raises(ValueError, match="row 2: unknown mode 'skidding'"):
        read_estimate(tmp_path / "e.parquet")
    with pytest.raises(ValueError, match=r"\.csv or \.parquet"):
        write_estimate(EstimateResult(*(np.zeros(1) for _ in range(5))), tmp_path / "e.txt")


@pytest.mark.slow
def test_estimate_writes_parquet_equal_to_its_csv(estimator_lib, simulated, tmp_path):
    _, res = simulated("lateral_excitation")
    log = write_log({k: np.asarray(v)[:400] for k, v in res.log.items()}, tmp_path / "l.csv")
    for suffix in (".csv", ".parquet"):
        assert main(["estimate", str(log), "--gains", GAINS, "--lib", str(estimator_lib),
                     "--out", str(tmp_path / f"est{suffix}")]) == 0
    a, b = read_estimate(tmp_path / "est.csv"), read_estimate(tmp_path / "est.parquet")
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    (tmp_path / "mine.parquet").write_bytes((tmp_path / "est.parquet").read_bytes()[:-8])
    assert main(["estimate", str(log), "--gains", GAINS, "--lib", str(estimator_lib),
                 "--out", str(tmp_path / "mine.parquet")]) == 2  # not recognisably ours
