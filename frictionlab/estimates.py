"""Estimate files: ``t, mu_hat, alpha_f_hat, mode, mu_lower`` (pinned columns).

``mode`` is written by name (:data:`frictionlab.runtime.modes.MODES`).  Files are
written through a temporary file and an atomic rename.
"""

from __future__ import annotations

import csv
import os
import tempfile
from pathlib import Path

import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.runtime.api import EstimateResult
from frictionlab.runtime.modes import MODES

ESTIMATE_COLUMNS = ("t", "mu_hat", "alpha_f_hat", "mode", "mu_lower")


def write_estimate(result: EstimateResult, path: str | os.PathLike[str]) -> Path:
    """Write an estimate CSV atomically."""
    path = Path(path)
    if path.suffix.lower() != ".csv":
        raise UserInputError(f"{path}: an estimate file must end in .csv")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(ESTIMATE_COLUMNS)
            for row in zip(result.t, result.mu_hat, result.alpha_f_hat, result.mode_names,
                           result.mu_lower, strict=True):
                w.writerow([repr(float(row[0])), repr(float(row[1])), repr(float(row[2])),
                            row[3], repr(float(row[4]))])
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def read_estimate(path: str | os.PathLike[str]) -> EstimateResult:
    """Read an estimate CSV written by :func:`write_estimate`.

    Raises
    ------
    UserInputError
        On a missing file, wrong header, unknown mode or non-numeric value (row named).
    """
    path = Path(path)
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise UserInputError(f"{path}: cannot read ({exc.strerror})") from None
    if not rows or tuple(c.strip() for c in rows[0]) != ESTIMATE_COLUMNS:
        raise UserInputError(f"{path}: header must be {','.join(ESTIMATE_COLUMNS)}")
    cols: list[list[float]] = [[], [], [], [], []]
    for i, row in enumerate(rows[1:]):
        if len(row) != 5:
            raise UserInputError(f"{path}: row {i}: expected 5 fields, got {len(row)}")
        try:
            vals = [float(row[0]), float(row[1]), float(row[2]), MODES.index(row[3].strip()),
                    float(row[4])]
        except ValueError:
            raise UserInputError(f"{path}: row {i}: non-numeric value or unknown mode "
                                 f"(modes: {', '.join(MODES)})") from None
        for c, v in zip(cols, vals, strict=True):
            c.append(v)
    arr = [np.asarray(c, dtype=float) for c in cols]
    return EstimateResult(*arr)
