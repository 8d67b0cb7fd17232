"""The logs of a fleet run: ``LOG...`` arguments expanded to files, and their partition names.

No Dask here: the command checks its inputs before it starts a cluster.
"""

from __future__ import annotations

import glob
import hashlib
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from frictionlab.errors import UserInputError
from frictionlab.io.output_files import TMP_TAG

LOG_SUFFIXES = (".csv", ".parquet", ".mf4", ".mdf")
"""Files a folder argument is searched for (recursively; hidden files and folders are
skipped, and so is the output folder)."""

_GLOB_CHARS = re.compile(r"[*?\[]")
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


@dataclass(frozen=True)
class LogJob:
    """One log of a fleet run: one task.

    Attributes
    ----------
    index : position in the run (the summary's row order)
    given : the path as given on the command line, or as found in a given folder (the
        summary's ``log`` column)
    path : the absolute path the worker reads
    partition : the name of its estimate partition (``estimates/log=<partition>/``)
    """

    index: int
    given: str
    path: str
    partition: str


def _found_in(folder: Path, exclude: Path | None) -> list[Path]:
    found = []
    for root, dirs, files in os.walk(folder):
        here = Path(root)
        dirs[:] = sorted(d for d in dirs if not d.startswith(".")
                         and (exclude is None or not _same(here / d, exclude)))
        found += [here / f for f in sorted(files)
                  if Path(f).suffix.lower() in LOG_SUFFIXES and not f.startswith(".")
                  and TMP_TAG not in f]
    return found


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return False


def expand_logs(args: Sequence[str], exclude: str | os.PathLike[str] | None = None
                ) -> list[tuple[str, Path]]:
    """The log files named by ``args``: files, folders (searched recursively for
    :data:`LOG_SUFFIXES`) and glob patterns (``**`` recurses), in the order given, each
    file once.

    Parameters
    ----------
    args : the ``LOG...`` arguments
    exclude : a folder never searched (the run's output folder)

    Returns
    -------
    list of (given, path)
        ``given`` is the argument, or for a file found in a folder or by a pattern the
        path as found (the folder argument joined with the file's relative path).

    Raises
    ------
    UserInputError
        An argument that is neither a file nor a folder nor a pattern matching a file,
        or no log at all.
    """
    out: list[tuple[str, Path]] = []
    seen: set[Path] = set()
    excl = Path(exclude) if exclude is not None else None

    def add(given: str, path: Path) -> None:
        key = path.resolve()
        if key not in seen:
            seen.add(key)
            out.append((given, path))

    for arg in args:
        p = Path(arg)
        if p.is_dir():
            for f in _found_in(p, excl):
                add(str(f), f)
        elif p.is_file():
            add(arg, p)
        elif _GLOB_CHARS.search(arg):
            matches = [Path(m) for m in sorted(glob.glob(arg, recursive=True))]
            files: list[Path] = []
            for m in matches:
                if m.is_dir():
                    files += _found_in(m, excl)
                elif m.is_file() and m.suffix.lower() in LOG_SUFFIXES:
                    files.append(m)
            files = [f for f in files if excl is None or not _inside(f, excl)]
            if not files:
                raise UserInputError(f"{arg}: the pattern matches no log file "
                                     f"({', '.join(LOG_SUFFIXES)})")
            for f in files:
                add(str(f), f)
        else:
            raise UserInputError(f"{arg}: no such file or folder")
    if not out:
        raise UserInputError(f"no log file ({', '.join(LOG_SUFFIXES)}) in "
                             f"{', '.join(args) or 'the arguments'}")
    return out


def _inside(path: Path, folder: Path) -> bool:
    try:
        return path.resolve().is_relative_to(folder.resolve())
    except OSError:
        return False


def partition_name(path: str | os.PathLike[str]) -> str:
    """The estimate partition of a log: its file name (characters other than letters,
    digits, ``.``, ``_``, ``-`` replaced by ``_``), then ``-`` and 8 hex digits of the
    sha256 of its absolute path, so that equal names in different folders never
    collide and a log keeps its partition from run to run (resumption finds it)."""
    p = Path(path)
    stem = _UNSAFE.sub("_", p.name).strip("._") or "log"
    digest = hashlib.sha256(str(p.resolve()).encode()).hexdigest()[:8]
    return f"{stem[:80]}-{digest}"


def log_jobs(found: Iterable[tuple[str, Path]]) -> list[LogJob]:
    """One :class:`LogJob` per log, in order."""
    return [LogJob(i, given, str(path.resolve()), partition_name(path))
            for i, (given, path) in enumerate(found)]
