"""Estimate files: ``t, mu_hat, alpha_f_hat, mode, mu_lower`` (pinned columns), then
``rejected`` (bit mask of the measurements the glitch gate replaced in that sample, bit
``i`` is ``MEAS_NAMES[i]``; :mod:`frictionlab.runtime.gate`) and ``mu_std`` (standard
deviation of ``mu_hat`` [-], docs/estimator.md "Uncertainty") and ``beta_hat`` (body
sideslip angle [rad], ISO sign).  Readers take the pinned columns first and ignore extra
columns they do not know; files of older versions (no ``mu_std``, no ``beta_hat``) still
read.

Two formats, chosen by the suffix:

- ``.csv``: a header line, then one line per sample, ``\\r\\n`` line ends; every float as
  Python's ``repr`` writes it (the shortest decimal that reads back as the same
  float64: ``0.1``, ``150.0``, ``1e-05``, ``nan``), ``mode`` by name
  (:data:`frictionlab.runtime.modes.MODES`), ``rejected`` as an integer.  Formatted by
  Arrow in columns (:func:`float_text`), not per value in Python: a 1-hour 100 Hz
  estimate (360 000 rows) took 0.7-1.4 s instead of 4.7 s on the loaded 2-core machine
  of 2026-12-17 (Parquet: 0.1 s).
- ``.parquet``: the same columns, float64 (``rejected`` int64, ``mode`` dictionary
  encoded strings), with the key ``frictionlab`` in the file's metadata naming it an
  estimate (:func:`is_estimate_file`); the format of ``frictionlab batch``'s dataset.

Files are written through a temporary file and an atomic rename
(:func:`frictionlab.output_files.atomic_file`).
"""

from __future__ import annotations

import csv
import functools
import json
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow as pa

from frictionlab.errors import UserInputError
from frictionlab.io.input_files import check_log_file
from frictionlab.io.output_files import atomic_file
from frictionlab.io.readers import arrow_float64
from frictionlab.io.version import __version__
from frictionlab.runtime.api import EstimateResult
from frictionlab.runtime.modes import MODES

ESTIMATE_COLUMNS = ("t", "mu_hat", "alpha_f_hat", "mode", "mu_lower")
"""The pinned columns, in this order."""
EXTRA_COLUMNS = ("rejected", "mu_std", "beta_hat")
"""Optional columns after the pinned ones."""

OLDER_HEADERS = (("t", "mu_hat", "alpha_f_hat", "mode", "mu_lower", "rejected"),
                 ("t", "mu_hat", "alpha_f_hat", "mode", "mu_lower", "rejected", "mu_std"))
"""Exact headers earlier versions wrote (recognised as the tool's own output)."""

FORMATS = (".csv", ".parquet")
"""Suffixes of the estimate formats."""

PARQUET_KEY = b"frictionlab"
"""Key of the Parquet file metadata that marks an estimate file (a JSON object with
``kind: estimate``, the version and the columns)."""

CSV_CHUNK = 1 << 18
"""Rows formatted at a time when writing CSV (bounds the memory of the text)."""


def estimate_format(path: str | os.PathLike[str]) -> str:
    """``"csv"`` or ``"parquet"`` from the suffix of ``path``.

    Raises
    ------
    UserInputError
        For any other suffix.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise UserInputError(f"{path}: an estimate file must end in .csv or .parquet")
    return suffix[1:]


def mode_codes(result: EstimateResult) -> np.ndarray:
    """The ``mode`` codes of a result as int8 indices into :data:`MODES` (rounded as
    :attr:`EstimateResult.mode_names` does: half to even)."""
    codes = np.rint(np.asarray(result.mode, dtype=float))
    if codes.size and not (np.all(np.isfinite(codes)) and codes.min() >= 0
                           and codes.max() < len(MODES)):
        raise UserInputError(f"mode codes outside 0..{len(MODES) - 1}")
    return codes.astype(np.int8)


def mode_fractions(result: EstimateResult) -> dict[str, float]:
    """Share of the samples in each mode (:data:`MODES`), 0..1 (NaN for no samples)."""
    n = len(result.t)
    counts = np.bincount(mode_codes(result), minlength=len(MODES))
    return {m: float(c / n) if n else float("nan") for m, c in zip(MODES, counts, strict=True)}


def _columns(result: EstimateResult) -> dict[str, np.ndarray]:
    """Every column of the file as an array (``mode`` as codes; an absent optional
    column as zeros (``rejected``) or NaN)."""
    n = len(result.t)
    rejected = (np.zeros(n, dtype=np.int64) if result.rejected is None
                else np.asarray(np.round(result.rejected), dtype=np.int64))
    mu_std = (np.full(n, np.nan) if result.mu_std is None
              else np.asarray(result.mu_std, dtype=float))
    beta_hat = (np.full(n, np.nan) if result.beta_hat is None
                else np.asarray(result.beta_hat, dtype=float))
    return {"t": np.asarray(result.t, dtype=float),
            "mu_hat": np.asarray(result.mu_hat, dtype=float),
            "alpha_f_hat": np.asarray(result.alpha_f_hat, dtype=float),
            "mode": mode_codes(result), "mu_lower": np.asarray(result.mu_lower, dtype=float),
            "rejected": rejected, "mu_std": mu_std, "beta_hat": beta_hat}


def _arrow(x: np.ndarray) -> pa.Array:
    """A numpy array (numeric or bool) as an Arrow array, sharing its memory.

    Not ``pa.array``: pyarrow's first ``pa.array``, ``pa.scalar`` or ``to_numpy`` call
    imports pandas (to ask whether the argument is a pandas object), about 1 s of a
    command that otherwise needs none of it.
    """
    x = np.ascontiguousarray(x)
    if x.dtype == np.bool_:
        bits = np.packbits(x, bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), len(x), [None, pa.py_buffer(bits)])
    return pa.Array.from_buffers(pa.from_numpy_dtype(x.dtype), len(x),
                                 [None, pa.py_buffer(x)])


def _strings(items: list[str]) -> pa.Array:
    """Python strings as an Arrow string array (built from its buffers, see :func:`_arrow`)."""
    data = [s.encode("utf-8") for s in items]
    offsets = np.zeros(len(data) + 1, dtype=np.int32)
    np.cumsum([len(b) for b in data], out=offsets[1:])
    return pa.Array.from_buffers(pa.string(), len(data),
                                 [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(data))])


def _scalar(text: str) -> pa.StringScalar:
    """An Arrow string scalar (for compute functions, which would call ``pa.scalar`` on a
    Python string; see :func:`_arrow`)."""
    return _strings([text])[0]


def _numpy(col: pa.ChunkedArray | pa.Array) -> np.ndarray:
    """A numeric Arrow column as a new (writable) float64 numpy array, nulls as NaN
    (:func:`frictionlab.io.readers.arrow_float64`, which avoids pyarrow's pandas import)."""
    return np.array(arrow_float64(col))


def _repr_ranges(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masks of ``x``: integral values Arrow writes without ``.0`` (``150``), and values
    whose notation differs between Arrow and ``repr`` (0 < |x| < 1e-4: Arrow
    ``0.0000123`` or ``1.2e-7``, repr ``1.23e-05``, ``1.2e-07``; 1e10 <= |x| < 1e16:
    Arrow scientific, repr positional)."""
    a = np.abs(x)
    with np.errstate(invalid="ignore"):
        integral = (a < 1e10) & (x == np.floor(x))
        other = ((a > 0) & (a < 1e-4)) | ((a >= 1e10) & (a < 1e16))
    return integral, other


@functools.cache
def _arrow_writes_repr() -> bool:
    """Whether this pyarrow writes floats as :func:`float_text` assumes: the shortest
    round-trip digits, positional from 1e-4 to 1e10 (checked once per process on
    values of every magnitude; an Arrow that differs gets ``repr`` for every value)."""
    probe = np.array([m * 10.0 ** e for e in range(-320, 309) for m in (1.0, 1.25, 3.0000001)]
                     + [0.0, -0.0, 150.0, -7.0, 1e9 + 0.5, 0.1, 1 / 3, 5e-324, np.nan, np.inf,
                        -np.inf])
    return _float_text(probe, arrow=True).to_pylist() == [repr(float(v)) for v in probe]


def _float_text(x: np.ndarray, arrow: bool) -> pa.Array:
    import pyarrow.compute as pc  # CSV only: a Parquet estimate needs none of it (40-70 ms)

    if not arrow:
        return _strings([repr(v) for v in x.tolist()])
    text = pc.cast(_arrow(x), pa.string())
    integral, other = _repr_ranges(x)
    if integral.any():
        mask = _arrow(integral)
        point = pc.binary_join_element_wise(pc.filter(text, mask), _scalar(".0"), _scalar(""))
        text = pc.replace_with_mask(text, mask, point)
    if other.any():
        text = pc.replace_with_mask(text, _arrow(other),
                                    _strings([repr(v) for v in x[other].tolist()]))
    return text


def float_text(values: np.ndarray) -> pa.Array:
    """Each float64 as Python's ``repr`` writes it (the shortest decimal that reads back
    as the same float64), as an Arrow string array.

    Arrow formats the same shortest digits as ``repr`` about five times faster, but
    places the decimal point by other rules; the difference is fixed on whole columns:
    an integral value gets ``.0`` (``150`` -> ``150.0``), the values Arrow writes in
    another notation (0 < |x| < 1e-4 and 1e10 <= |x| < 1e16: about a tenth of an
    estimate's ``alpha_f_hat`` and ``beta_hat``) are formatted by ``repr`` itself.
    Equality with ``repr`` is tested on random floats of every magnitude, and checked
    once per process on probe values (:func:`_arrow_writes_repr`).
    """
    x = np.ascontiguousarray(values, dtype=np.float64)
    return _float_text(x, arrow=_arrow_writes_repr())


def _csv_chunks(result: EstimateResult) -> Iterator[pa.Buffer]:
    """The body of the CSV (every line after the header), a buffer per
    :data:`CSV_CHUNK` rows."""
    import pyarrow.compute as pc

    cols = _columns(result)
    names = _strings(list(MODES))
    for i0 in range(0, len(cols["t"]), CSV_CHUNK):
        fields = []
        for c in ESTIMATE_COLUMNS + EXTRA_COLUMNS:
            part = cols[c][i0:i0 + CSV_CHUNK]
            if c == "mode":
                fields.append(pc.take(names, _arrow(part)))
            elif c == "rejected":
                fields.append(pc.cast(_arrow(part), pa.string()))
            else:
                fields.append(float_text(part))
        lines = pc.binary_join_element_wise(
            pc.binary_join_element_wise(*fields, _scalar(",")), _scalar(""), _scalar("\r\n"))
        # the lines end to end are the array's data buffer between its first and last offset
        offsets = np.frombuffer(lines.buffers()[1], dtype=np.int32,
                                count=len(lines) + 1, offset=4 * lines.offset)
        yield lines.buffers()[2][int(offsets[0]):int(offsets[-1])]


def _parquet_table(result: EstimateResult) -> pa.Table:
    cols = _columns(result)
    arrays = {c: (pa.DictionaryArray.from_arrays(_arrow(cols[c]), _strings(list(MODES)))
                  if c == "mode" else _arrow(cols[c]))
              for c in ESTIMATE_COLUMNS + EXTRA_COLUMNS}
    meta = {"kind": "estimate", "version": __version__,
            "columns": list(ESTIMATE_COLUMNS + EXTRA_COLUMNS)}
    return pa.table(arrays, metadata={PARQUET_KEY: json.dumps(meta).encode()})


def write_estimate(result: EstimateResult, path: str | os.PathLike[str], *,
                   fsync: bool = True) -> Path:
    """Write an estimate file atomically, CSV or Parquet by the suffix of ``path``.

    Parameters
    ----------
    result : EstimateResult
        Arrays of equal length (``t`` [s], ``mu_hat`` [-], ``alpha_f_hat`` [rad], ``mode``
        codes, ``mu_lower`` [-], optional ``rejected``, ``mu_std`` [-], ``beta_hat``
        [rad]; an absent ``rejected`` is written as 0, an absent float column as NaN).
    path : str or Path
        ``.csv`` or ``.parquet``; its folder is created if missing.
    fsync : bool
        Sync the file to the disk before it is renamed into place (the default); without,
        a power cut may leave it empty or lose it (a fleet run checks its files' sha256
        instead, :mod:`frictionlab.fleet.tasks`).  Atomic either way.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    UserInputError
        For another suffix.
    OSError
        If the file cannot be written (``path`` is then unchanged, no temporary file
        remains).
    """
    path = Path(path)
    fmt = estimate_format(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "parquet":
        import pyarrow.parquet as pq

        table = _parquet_table(result)
        with atomic_file(path, "wb", fsync=fsync) as fh:
            # dictionary pages only for the mode names: float columns do not repeat
            pq.write_table(table, fh, use_dictionary=["mode"])
        return path
    with atomic_file(path, "w", newline="", fsync=fsync) as fh:
        csv.writer(fh).writerow(ESTIMATE_COLUMNS + EXTRA_COLUMNS)
        fh.flush()
        for chunk in _csv_chunks(result):
            fh.buffer.write(memoryview(chunk))
    return path


def is_estimate_file(path: str | os.PathLike[str]) -> bool:
    """True if ``path`` looks like a file :func:`write_estimate` wrote.

    A CSV: its first line is exactly
    ``t,mu_hat,alpha_f_hat,mode,mu_lower,rejected,mu_std,beta_hat`` (or a header of an
    earlier version, :data:`OLDER_HEADERS`).  A Parquet file: its metadata has the key
    :data:`PARQUET_KEY` with ``kind: estimate``.

    The recogniser of ``estimate --out`` (:func:`frictionlab.output_files.refuse_foreign_file`):
    a CSV has no place for a signature, so an estimate file edited by hand, or written
    by another program with exactly this header, counts as the tool's; any other header
    (the five pinned columns alone, extra columns) does not.
    """
    if Path(path).suffix.lower() == ".parquet":
        return _parquet_meta(Path(path)).get("kind") == "estimate"
    try:
        with open(path, "rb") as fh:
            first = fh.readline(4096)
    except OSError:
        return False
    line = first.rstrip(b"\r\n")
    return any(line == ",".join(h).encode()
               for h in (ESTIMATE_COLUMNS + EXTRA_COLUMNS, *OLDER_HEADERS))


def _parquet_meta(path: Path) -> dict:
    """The :data:`PARQUET_KEY` metadata of a Parquet file ({} if none, or not Parquet)."""
    import pyarrow.parquet as pq

    try:
        with open(path, "rb") as fh:
            if fh.read(4) != b"PAR1":
                return {}
        meta = pq.read_schema(path).metadata or {}
        data = json.loads(meta.get(PARQUET_KEY, b"{}"))
    except (OSError, ValueError, pa.ArrowException):
        return {}
    return data if isinstance(data, dict) else {}


def _read_parquet_estimate(path: Path) -> EstimateResult:
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    check_log_file(path)
    try:  # ParquetFile, not read_table: the latter imports pandas (see _arrow)
        pf = pq.ParquetFile(path)
        try:
            table = pf.read()
        finally:
            pf.close()
    except OSError as exc:
        raise UserInputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except (ValueError, pa.ArrowException) as exc:
        raise UserInputError(f"{path}: not an estimate file ({exc})") from None
    missing = [c for c in ESTIMATE_COLUMNS if c not in table.column_names]
    if missing:
        raise UserInputError(f"{path}: no column(s) {', '.join(missing)}; an estimate file "
                             f"has {','.join(ESTIMATE_COLUMNS)}")
    mode = table["mode"].combine_chunks()
    if pa.types.is_dictionary(mode.type):
        mode = mode.dictionary_decode()
    if not (pa.types.is_string(mode.type) or pa.types.is_large_string(mode.type)):
        raise UserInputError(f"{path}: column 'mode' must hold mode names "
                             f"({', '.join(MODES)}), not {mode.type}")
    codes = pc.index_in(mode, value_set=pc.cast(_strings(list(MODES)), mode.type))
    code_values = _numpy(codes)
    if codes.null_count:
        row = int(np.flatnonzero(np.isnan(code_values))[0])
        raise UserInputError(f"{path}: row {row}: unknown mode {mode[row].as_py()!r} "
                             f"(modes: {', '.join(MODES)})")

    def column(name: str) -> np.ndarray | None:
        if name not in table.column_names:
            return None
        col = table[name]
        if not (pa.types.is_floating(col.type) or pa.types.is_integer(col.type)):
            raise UserInputError(f"{path}: column {name!r} must be numeric, not {col.type}")
        return _numpy(col)

    mu_std, beta_hat = column("mu_std"), column("beta_hat")
    return EstimateResult(column("t"), column("mu_hat"), column("alpha_f_hat"),
                          code_values, column("mu_lower"),
                          rejected=column("rejected"),
                          mu_std=None if _all_nan(mu_std) else mu_std,
                          beta_hat=None if _all_nan(beta_hat) else beta_hat)


def _all_nan(a: np.ndarray | None) -> bool:
    """True for a non-empty all-NaN column (written without that estimate)."""
    return a is not None and bool(a.size) and bool(np.all(np.isnan(a)))


def read_estimate(path: str | os.PathLike[str]) -> EstimateResult:
    """Read an estimate file written by :func:`write_estimate` (CSV or Parquet).

    Raises
    ------
    UserInputError
        On a missing file, wrong header or columns, unknown mode or non-numeric value
        (row named).
    """
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        return _read_parquet_estimate(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise UserInputError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise UserInputError(f"{path}: not an estimate file (not UTF-8 text at byte "
                             f"{exc.start})") from None
    except csv.Error as exc:
        raise UserInputError(f"{path}: not an estimate file ({exc})") from None
    header = tuple(c.strip() for c in rows[0]) if rows else ()
    if header[:len(ESTIMATE_COLUMNS)] != ESTIMATE_COLUMNS:
        raise UserInputError(f"{path}: header must start with {','.join(ESTIMATE_COLUMNS)}")
    # the extra columns a file of this version or an older one has: (index, parser, what)
    extras = {name: (header.index(name), parse, what)
              for name, parse, what in (("rejected", lambda v: float(int(v)),
                                         "an integer bit mask"),
                                        ("mu_std", float, "a number"),
                                        ("beta_hat", float, "a number"))
              if name in header}
    cols: list[list[float]] = [[], [], [], [], []]
    extra_vals: dict[str, list[float]] = {name: [] for name in extras}
    for i, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise UserInputError(f"{path}: row {i}: expected {len(header)} fields, "
                                 f"got {len(row)}")
        try:
            vals = [float(row[0]), float(row[1]), float(row[2]), MODES.index(row[3].strip()),
                    float(row[4])]
        except ValueError:
            raise UserInputError(f"{path}: row {i}: non-numeric value or unknown mode "
                                 f"(modes: {', '.join(MODES)})") from None
        for c, v in zip(cols, vals, strict=True):
            c.append(v)
        for name, (j, parse, what) in extras.items():
            try:
                extra_vals[name].append(parse(row[j]))
            except ValueError:
                raise UserInputError(f"{path}: row {i}: column {name!r} must be "
                                     f"{what}") from None
    arr = [np.asarray(c, dtype=float) for c in cols]
    got = {name: np.asarray(v, dtype=float) for name, v in extra_vals.items()}
    mu_std, beta_hat = got.get("mu_std"), got.get("beta_hat")
    return EstimateResult(*arr, rejected=got.get("rejected"),
                          mu_std=None if _all_nan(mu_std) else mu_std,
                          beta_hat=None if _all_nan(beta_hat) else beta_hat)
