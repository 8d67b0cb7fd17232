"""Estimate files: ``t, mu_hat, alpha_f_hat, mode, mu_lower`` (pinned columns), then
``rejected`` (bit mask of the measurements the glitch gate replaced in that sample, bit
``i`` is ``MEAS_NAMES[i]``; :mod:`frictionlab.runtime.gate`) and ``mu_std`` (standard
deviation of ``mu_hat`` [-], docs/estimator.md "Uncertainty") and ``beta_hat`` (body
sideslip angle [rad], ISO sign).  Readers take the pinned columns first and ignore extra
columns they do not know; files of older versions (no ``mu_std``, no ``beta_hat``) still
read.

``mode`` is written by name (:data:`frictionlab.runtime.modes.MODES`).  Files are
written through a temporary file and an atomic rename
(:func:`frictionlab.output_files.atomic_file`).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.io.output_files import atomic_file
from frictionlab.runtime.api import EstimateResult
from frictionlab.runtime.modes import MODES

ESTIMATE_COLUMNS = ("t", "mu_hat", "alpha_f_hat", "mode", "mu_lower")
"""The pinned columns, in this order."""
EXTRA_COLUMNS = ("rejected", "mu_std", "beta_hat")
"""Optional columns after the pinned ones."""

OLDER_HEADERS = (("t", "mu_hat", "alpha_f_hat", "mode", "mu_lower", "rejected"),
                 ("t", "mu_hat", "alpha_f_hat", "mode", "mu_lower", "rejected", "mu_std"))
"""Exact headers earlier versions wrote (recognised as the tool's own output)."""


def write_estimate(result: EstimateResult, path: str | os.PathLike[str]) -> Path:
    """Write an estimate CSV atomically."""
    path = Path(path)
    if path.suffix.lower() != ".csv":
        raise UserInputError(f"{path}: an estimate file must end in .csv")
    path.parent.mkdir(parents=True, exist_ok=True)
    rejected = (np.zeros(len(result.t), dtype=np.int64) if result.rejected is None
                else np.asarray(np.round(result.rejected), dtype=np.int64))
    mu_std = (np.full(len(result.t), np.nan) if result.mu_std is None
              else np.asarray(result.mu_std, dtype=float))
    beta_hat = (np.full(len(result.t), np.nan) if result.beta_hat is None
                else np.asarray(result.beta_hat, dtype=float))
    with atomic_file(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(ESTIMATE_COLUMNS + EXTRA_COLUMNS)
        for row in zip(result.t, result.mu_hat, result.alpha_f_hat, result.mode_names,
                       result.mu_lower, rejected, mu_std, beta_hat, strict=True):
            w.writerow([repr(float(row[0])), repr(float(row[1])), repr(float(row[2])),
                        row[3], repr(float(row[4])), int(row[5]), repr(float(row[6])),
                        repr(float(row[7]))])
    return path


def is_estimate_file(path: str | os.PathLike[str]) -> bool:
    """True if ``path`` looks like a file :func:`write_estimate` wrote: its first line is
    exactly ``t,mu_hat,alpha_f_hat,mode,mu_lower,rejected,mu_std,beta_hat`` (or a header of an
    earlier version, :data:`OLDER_HEADERS`).

    The recogniser of ``estimate --out`` (:func:`frictionlab.output_files.refuse_foreign_file`):
    a CSV has no place for a signature, so an estimate file edited by hand, or written
    by another program with exactly this header, counts as the tool's; any other header
    (the five pinned columns alone, extra columns) does not.
    """
    try:
        with open(path, "rb") as fh:
            first = fh.readline(4096)
    except OSError:
        return False
    line = first.rstrip(b"\r\n")
    return any(line == ",".join(h).encode()
               for h in (ESTIMATE_COLUMNS + EXTRA_COLUMNS, *OLDER_HEADERS))


def read_estimate(path: str | os.PathLike[str]) -> EstimateResult:
    """Read an estimate CSV written by :func:`write_estimate`.

    Raises
    ------
    UserInputError
        On a missing file, wrong header, unknown mode or non-numeric value (row named).
    """
    path = Path(path)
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
    i_rej = header.index("rejected") if "rejected" in header else None
    i_std = header.index("mu_std") if "mu_std" in header else None
    i_beta = header.index("beta_hat") if "beta_hat" in header else None
    cols: list[list[float]] = [[], [], [], [], []]
    rej: list[float] = []
    std: list[float] = []
    beta: list[float] = []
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
        if i_rej is not None:
            try:
                rej.append(float(int(row[i_rej])))
            except ValueError:
                raise UserInputError(f"{path}: row {i}: column 'rejected' must be an "
                                     "integer bit mask") from None
        if i_std is not None:
            try:
                std.append(float(row[i_std]))
            except ValueError:
                raise UserInputError(f"{path}: row {i}: column 'mu_std' must be a "
                                     "number") from None
        if i_beta is not None:
            try:
                beta.append(float(row[i_beta]))
            except ValueError:
                raise UserInputError(f"{path}: row {i}: column 'beta_hat' must be a "
                                     "number") from None
    arr = [np.asarray(c, dtype=float) for c in cols]
    mu_std = np.asarray(std) if i_std is not None else None
    if mu_std is not None and mu_std.size and np.all(np.isnan(mu_std)):
        mu_std = None  # written without one (an estimate read from an older file)
    beta_hat = np.asarray(beta) if i_beta is not None else None
    if beta_hat is not None and beta_hat.size and np.all(np.isnan(beta_hat)):
        beta_hat = None
    return EstimateResult(*arr, rejected=np.asarray(rej) if i_rej is not None else None,
                          mu_std=mu_std, beta_hat=beta_hat)
