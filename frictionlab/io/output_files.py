"""Output files and folders: atomic writes, folders the tool owns, outputs that are inputs.

The rules every writer of frictionlab follows (see docs/real-logs.md, "What we promise"):

- **Atomic writes.** A file is written to a temporary file *beside* its target, named
  ``.<name>.frictionlab-tmp-<8 hex>``, then renamed over the target
  (:func:`os.replace`), so the target is either the old or the new file, never half
  written. The temporary file is removed on every exception path Python sees
  (``KeyboardInterrupt`` included); only ``kill -9`` or a power cut can leave one, and
  such leftovers (older than :data:`STALE_SECONDS`, matching exactly that pattern) are
  removed by the next write of the same target (:func:`clean_stale_temps`).
  A new file gets the usual mode (``0o666`` minus the umask); an existing file keeps
  its mode.
- **Owned folders.** A folder frictionlab creates for a build or a run carries the
  marker file :data:`MARKER` (JSON ``{"tool": "frictionlab", "kind": ...}``).
  :func:`prepare_output_folder` uses a new or empty folder (and marks it) or one with
  the marker of the same kind, and refuses any other non-empty folder: frictionlab
  never writes into, or deletes from, a folder it did not create.
- **Outputs are not inputs.** :func:`refuse_output_is_input` refuses an output path
  that is (after resolving symlinks, or as the same inode) one of the command's inputs.
- **Foreign files are not overwritten.** :func:`refuse_foreign_file` refuses an existing
  single-file output (``--out FILE``, ``--json``, ``--plot P.png``) unless a
  *recogniser* of that kind of output (next to its writer) says the tool wrote it, or the
  user passed ``--overwrite``; a symbolic link or a non-regular file is never taken as
  the tool's. Text and JSON outputs carry a signature with a digest of their content
  (:func:`sign_text`, :func:`sign_json`), so a file the user edited since is no longer
  the tool's.

Errors: a refused path is a :class:`~frictionlab.errors.UserInputError` (exit code 2);
an ``OSError`` while writing (permissions, full disk) is re-raised naming the target
(exit code 1 from the CLI), with no temporary file left behind.

This module imports nothing of frictionlab but :mod:`frictionlab.errors` and
:mod:`frictionlab.io.version`.
"""

from __future__ import annotations

import contextlib
import contextvars
import json
import os
import re
import secrets
import shutil
import stat
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from frictionlab.errors import UserInputError
from frictionlab.io.version import __version__

__all__ = [
    "MARKER",
    "STALE_SECONDS",
    "TMP_TAG",
    "SIGNATURE",
    "ForeignFileError",
    "OutputFolderError",
    "atomic_file",
    "atomic_path",
    "check_output_folder",
    "clean_stale_temps",
    "is_temp_name",
    "json_kind",
    "make_temp_dir",
    "owner_kind",
    "prepare_output_folder",
    "recording_writes",
    "read_marker",
    "refuse_foreign_file",
    "refuse_output_is_input",
    "sign_json",
    "sign_text",
    "signed_json",
    "signed_text",
    "text_kind",
    "temp_path",
    "write_bytes_atomic",
    "write_marker",
    "write_signed_text",
    "write_text_atomic",
]

MARKER = ".frictionlab-owned"
"""Name of the marker file of a folder frictionlab created (build or run folder)."""

TMP_TAG = ".frictionlab-tmp-"
"""Tag of every temporary file or folder: ``.<target name>.frictionlab-tmp-<8 hex>``."""

STALE_SECONDS = 3600.0
"""Age [s] after which a temporary file of the tool's own pattern is a leftover of a
killed write (a write in progress is younger) and may be removed."""

_TMP_RE = re.compile(r"^\.(?P<target>.+)" + re.escape(TMP_TAG) + r"[0-9a-f]{8}$")


class OutputFolderError(UserInputError):
    """An output folder frictionlab must not write into (exit code 2)."""


# ---- temporary names -----------------------------------------------------------------


def is_temp_name(name: str, target: str | None = None) -> bool:
    """True if ``name`` is a temporary name of the tool (of ``target`` if given)."""
    m = _TMP_RE.match(name)
    return bool(m) and (target is None or m.group("target") == target)


def temp_path(target: str | os.PathLike[str]) -> Path:
    """A fresh temporary name beside ``target`` (not created)."""
    target = Path(target)
    return target.with_name(f".{target.name}{TMP_TAG}{secrets.token_hex(4)}")


def clean_stale_temps(target: str | os.PathLike[str], older_than: float = STALE_SECONDS,
                      keep_dir=None) -> list[Path]:
    """Remove the tool's temporary files of ``target`` older than ``older_than`` s.

    Only entries beside ``target`` named exactly ``.<target name>.frictionlab-tmp-<8 hex>``
    are considered (leftovers of a killed write or build); younger ones may belong to a
    write in progress and are kept. Temporary *folders* are removed only if
    ``keep_dir`` is given and ``keep_dir(path)`` is false (the caller checks that they
    hold nothing but its own files). Errors are ignored. Returns what was removed.
    """
    target = Path(target)
    removed: list[Path] = []
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return removed
    now = time.time()
    for e in entries:
        if not is_temp_name(e.name, target.name):
            continue
        try:
            st = e.stat(follow_symlinks=False)
            if now - st.st_mtime < older_than:
                continue
            if stat.S_ISDIR(st.st_mode):
                if keep_dir is None or keep_dir(Path(e.path)):
                    continue
                shutil.rmtree(e.path)
            else:
                os.unlink(e.path)
            removed.append(Path(e.path))
        except OSError:
            continue
    return removed


def make_temp_dir(target: str | os.PathLike[str]) -> Path:
    """Create a temporary folder beside ``target`` (``.<name>.frictionlab-tmp-<hex>``)."""
    for _ in range(100):
        tmp = temp_path(target)
        try:
            tmp.mkdir(0o777)  # the umask decides, like any new folder
            return tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {target}")


def _with_target(exc: OSError, target: Path) -> OSError:
    """The OSError ``exc`` re-made to name ``target`` (not the temporary file)."""
    new = OSError(exc.errno, exc.strerror or str(exc), str(target))
    new.__cause__ = exc
    return new


def _create_temp(target: Path) -> tuple[int, Path]:
    for _ in range(100):
        tmp = temp_path(target)
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {target}")


def _existing_mode(target: Path) -> int | None:
    try:
        st = os.stat(target)
    except OSError:
        return None
    return stat.S_IMODE(st.st_mode) if stat.S_ISREG(st.st_mode) else None


# ---- atomic writes -------------------------------------------------------------------


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``.

    For writers that need a file name (``fig.savefig(tmp)``). The temporary file exists
    (empty) when the block starts and is removed if the block raises.
    """
    target = Path(path)
    clean_stale_temps(target)
    mode = _existing_mode(target)
    try:
        fd, tmp = _create_temp(target)
    except OSError as exc:
        raise _with_target(exc, target) from None
    os.close(fd)
    try:
        yield tmp
        _publish(tmp, target, mode)
    except OSError as exc:
        _unlink(tmp)
        raise _with_target(exc, target) from None
    except BaseException:
        _unlink(tmp)
        raise


_RECORDERS: contextvars.ContextVar[tuple[list[Path], ...]] = contextvars.ContextVar(
    "frictionlab_write_recorders", default=())
"""The lists that :func:`recording_writes` blocks in progress collect written paths in."""


@contextlib.contextmanager
def recording_writes() -> Iterator[list[Path]]:
    """Collect the path of every file :func:`atomic_file` completes inside the block.

    A run folder uses it to know exactly which files the run wrote (and may remove at
    the next run), instead of guessing from modification times, which would also catch
    a file the user saved into the folder meanwhile.  Per context (thread, task).
    """
    written: list[Path] = []
    token = _RECORDERS.set((*_RECORDERS.get(), written))
    try:
        yield written
    finally:
        _RECORDERS.reset(token)


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike[str], mode: str = "wb", *, encoding: str | None = None,
                newline: str | None = None, fsync: bool = True,
                new_mode: int | None = None) -> Iterator[IO[Any]]:
    """Yield an open file whose content replaces ``path`` when the block ends normally.

    ``mode`` is ``"wb"`` or ``"w"`` (text: ``encoding`` default UTF-8, ``newline`` as for
    :func:`open`). With ``fsync`` the data reach the disk before the rename. If the block
    (or the final flush/sync/rename) raises, the temporary file is removed and ``path``
    is untouched. An existing file keeps its mode; a new one gets ``new_mode`` if given,
    else ``0o666`` minus the umask.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_file: mode {mode!r}, expected 'w' or 'wb'")
    target = Path(path)
    clean_stale_temps(target)
    old_mode = _existing_mode(target)
    if old_mode is None:
        old_mode = new_mode
    try:
        fd, tmp = _create_temp(target)
    except OSError as exc:
        raise _with_target(exc, target) from None
    fh = None
    try:
        if mode == "w":
            fh = os.fdopen(fd, "w", encoding=encoding or "utf-8", newline=newline)
        else:
            fh = os.fdopen(fd, "wb")
        yield fh
        fh.flush()
        if fsync:
            os.fsync(fh.fileno())
        fh.close()
        _publish(tmp, target, old_mode)
    except OSError as exc:
        _close_quietly(fh, fd)
        _unlink(tmp)
        raise _with_target(exc, target) from None
    except BaseException:
        _close_quietly(fh, fd)
        _unlink(tmp)
        raise


def _publish(tmp: Path, target: Path, mode: int | None) -> None:
    """Give the finished temporary file its mode, rename it over ``target`` and tell the
    :func:`recording_writes` blocks in progress."""
    if mode is not None:
        os.chmod(tmp, mode)
    os.replace(tmp, target)
    for written in _RECORDERS.get():
        written.append(target)


def _close_quietly(fh, fd: int) -> None:
    with contextlib.suppress(OSError, ValueError):
        if fh is not None:
            fh.close()
        else:
            os.close(fd)


def _unlink(path: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes, *, fsync: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically (see the module notes); returns the path."""
    with atomic_file(path, "wb", fsync=fsync) as fh:
        fh.write(data)
    return Path(path)


def write_text_atomic(path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8",
                      newline: str | None = None, fsync: bool = True) -> Path:
    """Write ``text`` to ``path`` atomically (see the module notes); returns the path."""
    with atomic_file(path, "w", encoding=encoding, newline=newline, fsync=fsync) as fh:
        fh.write(text)
    return Path(path)


# ---- owned folders -------------------------------------------------------------------


def read_marker(folder: str | os.PathLike[str]) -> dict | None:
    """The marker of a folder frictionlab created, or None (absent or not the tool's)."""
    try:
        data = json.loads((Path(folder) / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("tool") != "frictionlab":
        return None
    return data if isinstance(data.get("kind"), str) else None


def owner_kind(folder: str | os.PathLike[str]) -> str | None:
    """``"build"``, ``"run"``, ... if ``folder`` carries the tool's marker, else None."""
    marker = read_marker(folder)
    return None if marker is None else marker["kind"]


def write_marker(folder: str | os.PathLike[str], kind: str) -> Path:
    """Mark ``folder`` as created by frictionlab for ``kind`` (``"build"`` or ``"run"``)."""
    text = json.dumps({"tool": "frictionlab", "kind": kind, "version": __version__,
                       "note": "created by frictionlab; it may replace the files it wrote "
                               "here, and never touches others"}, indent=2) + "\n"
    return write_text_atomic(Path(folder) / MARKER, text, fsync=False)


def _visible_entries(folder: Path) -> list[str]:
    return [n for n in os.listdir(folder) if n != MARKER]


def check_output_folder(path: str | os.PathLike[str], kind: str, *,
                        option: str = "--out") -> bool:
    """Check, without touching anything, that ``path`` may become an output folder of
    ``kind`` (see :func:`prepare_output_folder`); True if it already is one (marked).

    Commands call it before a long computation, so that a refused folder is reported
    at once, and :func:`prepare_output_folder` when they write.

    Raises
    ------
    OutputFolderError
        As :func:`prepare_output_folder`.
    """
    folder = Path(path)
    if (folder.exists() or folder.is_symlink()) and not folder.is_dir():
        raise OutputFolderError(f"{option} {folder}: is a file, not a folder")
    if not folder.is_dir():
        return False
    found = owner_kind(folder)
    if found == kind:
        return True
    if found is not None:
        raise OutputFolderError(
            f"{option} {folder}: is a frictionlab {found} folder, not a {kind} folder; "
            f"choose another folder")
    if _visible_entries(folder):
        sub = {"run": "frictionlab-out"}.get(kind, kind)
        suggestion = folder / sub if folder.name != sub else folder.with_name(f"{sub}-2")
        older = ""
        if kind == "run" and (folder / "summary.json").is_file() and (
                folder / "report.md").is_file():
            older = (" (it looks like the run folder of an older frictionlab, which wrote no "
                     "marker: delete it, or move away what you keep, to run into it again)")
        raise OutputFolderError(
            f"{option} {folder}: the folder is not empty and was not created by "
            f"frictionlab (no {MARKER} marker){older}; frictionlab never writes into or "
            f"deletes from such a folder: choose a new or empty folder, e.g. "
            f"{option} {suggestion}")
    return False


def prepare_output_folder(path: str | os.PathLike[str], kind: str, *,
                          option: str = "--out") -> Path:
    """Make ``path`` an output folder of ``kind`` that frictionlab owns; returns it.

    A missing or empty folder is created/used and marked (:data:`MARKER`); a folder
    with the marker of the same kind is used as it is. Kinds: ``"build"``, ``"run"``,
    ``"report"`` (``identify --report``), ``"plots"`` (``design --plot``).

    Raises
    ------
    OutputFolderError
        If ``path`` is a file, a folder of another kind, or a non-empty folder without
        the marker (nothing in it is touched).
    OSError
        If the folder cannot be created or marked (permissions, full disk).
    """
    folder = Path(path)
    if check_output_folder(folder, kind, option=option):
        return folder
    folder.mkdir(parents=True, exist_ok=True)
    write_marker(folder, kind)
    return folder


# ---- outputs that are inputs ---------------------------------------------------------


def _same_path(a: Path, b: Path) -> bool:
    try:
        if os.path.samefile(a, b):
            return True
    except OSError:
        pass
    try:
        return a.resolve() == b.resolve()
    except (OSError, RuntimeError):
        return False


def refuse_output_is_input(output: str | os.PathLike[str] | None,
                           inputs: Iterable[str | os.PathLike[str] | None], *,
                           option: str = "--out") -> None:
    """Refuse an output path that is one of ``inputs`` (same file after resolution).

    ``None`` entries (options not given) are skipped; an input that is not an existing
    path (a packaged config name) is compared by its resolved path only.

    Raises
    ------
    UserInputError
        Naming the option and the input it would overwrite.
    """
    if output is None:
        return
    out = Path(output)
    for inp in inputs:
        if inp is None:
            continue
        if _same_path(out, Path(inp)):
            raise UserInputError(
                f"{option} {output}: is the input {inp}; frictionlab never overwrites an "
                f"input: choose another output file")


# ---- existing files: only the tool's own outputs are overwritten ------------------------


class ForeignFileError(UserInputError):
    """An existing output file frictionlab did not write (exit code 2)."""


SIGNATURE = "written by frictionlab"
"""Start of the signature of the tool's text and JSON outputs (:func:`sign_text`)."""

MAX_RECOGNISED_BYTES = 64 << 20
"""Largest file [bytes] a recogniser reads whole (a bigger one is not the tool's)."""

_TEXT_SIG_RE = re.compile(r"^# " + re.escape(SIGNATURE) + r" (?P<version>\S+): "
                          r"(?P<kind>[A-Za-z0-9_-]+) file; digest (?P<digest>[0-9a-f]{16})\b")


def _digest(data: bytes) -> str:
    import hashlib

    return hashlib.sha256(data).hexdigest()[:16]


def _version() -> str:
    return __version__


def sign_text(text: str, kind: str) -> str:
    """``text`` with a first line ``# written by frictionlab VERSION: KIND file; digest
    HEX ...``, HEX being the sha256 (16 hex digits) of ``text`` (``\\n`` line ends).

    For text formats with ``#`` comments (YAML): a file the user edits afterwards no
    longer matches its digest and is then not overwritten (:func:`text_kind`).
    """
    return (f"# {SIGNATURE} {_version()}: {kind} file; digest {_digest(text.encode())} "
            "(frictionlab replaces this file only while it is unchanged)\n" + text)


def write_signed_text(path: str | os.PathLike[str], kind: str, write) -> Path:
    """Write a signed text file atomically: ``write(tmp)`` writes the text (any writer
    taking a path, e.g. ``lambda p: save_yaml(obj, p, header=...)``), which is then
    signed (:func:`sign_text`) and replaces ``path`` in one rename."""
    with atomic_path(path) as tmp:
        write(tmp)
        text = Path(tmp).read_text(encoding="utf-8")
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(sign_text(text, kind))
            fh.flush()
            os.fsync(fh.fileno())
    return Path(path)


def _read_small(path: Path, limit: int = MAX_RECOGNISED_BYTES) -> bytes | None:
    """The bytes of a regular file of at most ``limit`` bytes, else None."""
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode) or st.st_size > limit:
            return None
        with open(path, "rb") as fh:
            return fh.read(limit + 1)
    except OSError:
        return None


def text_kind(path: str | os.PathLike[str]) -> str | None:
    """The kind of a file signed by :func:`sign_text` and unchanged since, else None."""
    data = _read_small(Path(path))
    if data is None:
        return None
    text = data.replace(b"\r\n", b"\n")
    first, sep, rest = text.partition(b"\n")
    m = _TEXT_SIG_RE.match(first.decode("utf-8", "replace"))
    if not m or not sep or _digest(rest) != m.group("digest"):
        return None
    return m.group("kind")


def signed_text(kind: str):
    """A recogniser (for :func:`refuse_foreign_file`): an unchanged signed file of ``kind``."""
    def recognise(path: Path) -> bool:
        return text_kind(path) == kind
    recognise.__doc__ = f"An unchanged file signed by frictionlab as a {kind} file."
    return recognise


def _canonical_json(data: Any) -> bytes:
    return json.dumps(data, sort_keys=True, separators=(",", ":")).encode()


def sign_json(data: dict, kind: str) -> dict:
    """``data`` with a first key ``"written_by"``: tool, version, ``kind`` and the digest
    of the canonical JSON of ``data`` (values, not layout), see :func:`json_kind`."""
    return {"written_by": {"tool": "frictionlab", "version": _version(), "kind": kind,
                           "digest": _digest(_canonical_json(data))}, **data}


def json_kind(path: str | os.PathLike[str]) -> str | None:
    """The kind of a JSON file signed by :func:`sign_json` whose values are unchanged."""
    data = _read_small(Path(path))
    if data is None:
        return None
    try:
        obj = json.loads(data.decode("utf-8"))
    except (ValueError, RecursionError):
        return None
    if not isinstance(obj, dict):
        return None
    sig = obj.pop("written_by", None)
    if not (isinstance(sig, dict) and sig.get("tool") == "frictionlab"
            and isinstance(sig.get("kind"), str)):
        return None
    try:
        ok = sig.get("digest") == _digest(_canonical_json(obj))
    except (ValueError, TypeError, RecursionError):
        return None
    return sig["kind"] if ok else None


def signed_json(kind: str):
    """A recogniser (for :func:`refuse_foreign_file`): an unchanged signed JSON of ``kind``."""
    def recognise(path: Path) -> bool:
        return json_kind(path) == kind
    recognise.__doc__ = f"An unchanged JSON file signed by frictionlab as {kind}."
    return recognise


def refuse_foreign_file(path: str | os.PathLike[str] | None, recognise, *,
                        option: str = "--out", overwrite: bool = False) -> None:
    """Refuse to overwrite an existing ``path`` that frictionlab did not write.

    Nothing happens if ``path`` is None or does not exist. An existing regular file is
    overwritten only if ``recognise(path)`` is true (the tool's own output of that kind:
    recognisers live next to their writers) or ``overwrite`` (the ``--overwrite`` flag)
    is given. A symbolic link is never taken as the tool's (only ``overwrite`` replaces
    the link itself, never its target); a folder, FIFO or device is always refused.

    Raises
    ------
    ForeignFileError
        ``"<path> exists and was not written by frictionlab; choose another <option> or
        pass --overwrite"`` (or why ``path`` cannot be a file at all).
    """
    if path is None:
        return
    p = Path(path)
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise ForeignFileError(f"{option} {p}: cannot be checked ({exc.strerror})") from None
    if stat.S_ISDIR(st.st_mode):
        raise ForeignFileError(f"{option} {p}: is a folder, not a file")
    link = stat.S_ISLNK(st.st_mode)
    if not link and not stat.S_ISREG(st.st_mode):
        raise ForeignFileError(f"{option} {p}: is not a regular file (a FIFO, socket or "
                               "device); frictionlab writes regular files only")
    if overwrite:
        return
    if not link:
        try:
            if recognise(p):
                return
        except (OSError, ValueError):
            pass
    what = "is a symbolic link" if link else "exists and was not written by frictionlab"
    raise ForeignFileError(f"{p} {what}; choose another {option} or pass --overwrite")
