"""Parquet columns to numpy without pandas: nulls become NaN at exactly their rows, in
any chunk (row group) and for integer columns too, and the values are bit-exact."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from frictionlab.io.readers import TableFile, read_table
from frictionlab.io.record import LogError


def test_parquet_nulls_read_as_nan_at_their_rows_across_row_groups(tmp_path):
    rng = np.random.default_rng(3)
    n = 1000
    x = rng.standard_normal(n)
    null_x = rng.random(n) < 0.1
    k = rng.integers(-50, 50, n)
    null_k = rng.random(n) < 0.1
    null_k[[0, 63, 64, 999]] = True  # bitmap byte and row-group boundaries, the ends
    table = pa.table({"x": pa.array(x, mask=null_x), "k": pa.array(k, mask=null_k),
                      "full": pa.array(x)})
    path = tmp_path / "nulls.parquet"
    pq.write_table(table, path, row_group_size=64)  # 16 chunks, each at an offset
    got = read_table(path, ["x", "k", "full"])
    # exact: every non-null value is the file's float64 value (integers converted)
    np.testing.assert_array_equal(np.isnan(got["x"]), null_x)
    np.testing.assert_array_equal(got["x"][~null_x], x[~null_x])
    np.testing.assert_array_equal(np.isnan(got["k"]), null_k)
    np.testing.assert_array_equal(got["k"][~null_k], k[~null_k].astype(float))
    np.testing.assert_array_equal(got["full"], x)
    assert all(v.dtype == np.float64 and v.shape == (n,) for v in got.values())


def test_a_closed_parquet_table_refuses_reads_with_a_log_error(tmp_path):
    path = tmp_path / "log.parquet"
    pq.write_table(pa.table({"t": [0.0, 0.01], "vx": [10.0, 10.1]}), path)
    with TableFile(path) as table:
        np.testing.assert_array_equal(table.read(["vx"])["vx"], [10.0, 10.1])
    with pytest.raises(LogError, match="closed before its columns were read"):
        table.read(["vx"])
