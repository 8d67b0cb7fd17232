"""ASAM MDF4 measurement files through the optional ``asammdf`` package.

``asammdf`` is imported only when an MDF file is read: install it with
``pip install "frictionlab[mdf]"``. A missing package is a
:class:`~frictionlab.errors.UserInputError` naming the extra; every problem with a
file is a :class:`~frictionlab.io.record.LogError` naming the file and the channel.

Each channel of an MDF file has its own time stamps (its channel group's master
channel); :func:`read_signals` returns them per channel and
:mod:`frictionlab.io.ingest` aligns them on a common time base.
"""

from __future__ import annotations

import gc
import logging
import os
import shutil
import sys
import tempfile
import weakref
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.io.input_files import clip, excerpt
from frictionlab.io.readers import check_log_path
from frictionlab.io.record import LogError

__all__ = ["MDF_SUFFIXES", "channel_names", "read_signals"]

MDF_SUFFIXES = (".mf4", ".mdf")
"""File extensions read as MDF (case-insensitive)."""

_log = logging.getLogger(__name__)


def _asammdf() -> Any:
    try:
        import asammdf
    except ImportError:
        raise UserInputError(
            "reading MDF4 files needs the optional package asammdf: "
            "pip install \"frictionlab[mdf]\"") from None
    return asammdf


def _debug_unraisable(unraisable: Any) -> None:
    _log.debug("ignored in %r: %s", unraisable.object, unraisable.exc_value)


def _open(path: Path) -> Any:
    """``asammdf.MDF(path)``, or a one-line :class:`LogError`.

    When asammdf fails on a malformed (e.g. truncated) file, its half-initialised
    ``MDF4`` object is freed with the exception and its ``__del__`` raises
    (``AttributeError: ... '_file'``), which Python would print as an "Exception
    ignored in ... __del__" traceback. The exception is released, and cycles collected,
    here, with the unraisable hook logging at DEBUG level instead of printing.
    """
    asammdf = _asammdf()
    check_log_path(path)
    # asammdf copies an unfinalised MDF 4.10+ file into its temporary folder and deletes
    # the copy on close(), which a file it fails to parse never gets: the copy was left
    # in the system's temporary folder (one per malformed file).  A folder of ours
    # instead, removed on failure, and once the opened file is closed and freed.
    scratch = tempfile.mkdtemp(prefix=".frictionlab-mdf-")
    previous = sys.unraisablehook
    sys.unraisablehook = _debug_unraisable
    try:
        try:
            mdf = asammdf.MDF(str(path), temporary_folder=scratch)
            weakref.finalize(mdf, shutil.rmtree, scratch, True)
            return mdf
        # asammdf raises many exception types on malformed input (struct.error,
        # MdfException, KeyError, IndexError, ...): any failure to parse is a bad file.
        except Exception as exc:
            problem = f"not a readable MDF file: {type(exc).__name__}: {clip(str(exc))}"
        gc.collect()  # the half-built object may sit in a reference cycle
        shutil.rmtree(scratch, ignore_errors=True)
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        raise
    finally:
        sys.unraisablehook = previous
    raise LogError(problem, path)


def channel_names(path: str | os.PathLike[str]) -> list[str]:
    """Names of the data channels of an MDF file (master/time channels excluded).

    Raises
    ------
    LogError
        On a missing or unreadable file.
    UserInputError
        If asammdf is not installed.
    """
    path = Path(path)
    mdf = _open(path)
    try:
        masters = set()
        for gi, group in enumerate(mdf.groups):
            master = mdf.masters_db.get(gi)
            if master is not None:
                masters.add(group.channels[master].name)
        return [n for n in mdf.channels_db if n not in masters]
    except Exception as exc:  # malformed channel tables
        raise LogError(f"cannot list the MDF channels: {type(exc).__name__}: {exc}",
                       path) from None
    finally:
        mdf.close()


def read_signals(path: str | os.PathLike[str],
                 names: Iterable[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Read channels of an MDF file with their own time stamps.

    Parameters
    ----------
    path : str or Path
        An MDF (``.mf4``) file.
    names : iterable of str
        Channel names. A name present in several channel groups is read from the
        first one (logged at INFO level).

    Returns
    -------
    dict of str to (ndarray, ndarray)
        Name -> ``(t [s], values)``, float64, physical values (the file's
        conversion rules applied), in the file's units.

    Raises
    ------
    LogError
        On a missing or unreadable file, an absent channel (named), a channel that
        is not numeric or one-dimensional, or time stamps and samples of
        different lengths.
    UserInputError
        If asammdf is not installed.
    """
    path = Path(path)
    mdf = _open(path)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    try:
        for name in dict.fromkeys(names):
            where = mdf.channels_db.get(name)
            if not where:
                listed = ", ".join(clip(n, 40) for n in list(mdf.channels_db)[:30])
                raise LogError(f"no channel {excerpt(name, 60)} in the MDF file; it has: "
                               f"{listed or 'nothing'}", path, column=name, located=False)
            if len(where) > 1:
                _log.info("%s: channel %r appears in %d groups; reading group %d", path, name,
                          len(where), where[0][0])
            group, index = where[0]
            try:
                sig = mdf.get(name, group=group, index=index)
                samples = np.asarray(sig.samples)
                stamps = np.asarray(sig.timestamps, dtype=np.float64)
            except Exception as exc:  # malformed data blocks
                raise LogError(f"cannot read the channel: {type(exc).__name__}: {exc}",
                               path, column=name) from None
            if samples.ndim != 1 or samples.dtype.kind not in "biuf":
                raise LogError(f"is not a numeric scalar channel (dtype {samples.dtype}, "
                               f"shape {samples.shape})", path, column=name)
            if stamps.shape != samples.shape:
                raise LogError(f"{samples.shape[0]} samples but {stamps.shape[0]} time stamps",
                               path, column=name)
            if samples.shape[0] == 0:
                raise LogError("has no samples", path, column=name)
            out[name] = (stamps, samples.astype(np.float64))
    finally:
        mdf.close()
    return out
