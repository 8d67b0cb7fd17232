"""Input files must be regular files of bounded size (logs, configs, MDF files).

Every reader of a user-supplied file calls :func:`check_input_file` (or
:func:`read_bounded` for the small text files it reads whole) before handing the path
to a parser. That refuses, with one clear line and before anything blocks or grows:

- a missing path, a directory;
- anything that is not a regular file after following symlinks: a FIFO (whose
  ``open()`` would block forever), a character device such as ``/dev/zero`` (endless
  data), a block device, a socket;
- a file larger than the limit of its kind: :data:`MAX_CONFIG_BYTES` for YAML configs
  and channel maps, :func:`max_log_bytes` (default :data:`DEFAULT_MAX_LOG_BYTES`,
  environment variable :data:`MAX_LOG_BYTES_ENV`) for logs.

The problem is raised as :class:`InputFileError`; :mod:`frictionlab.io.yaml_files` and
:mod:`frictionlab.io.readers` turn it into their own ``ConfigError`` / ``LogError`` so
that the message names the file in their usual format. This module is a leaf: it imports
nothing of frictionlab but :mod:`frictionlab.errors`.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from frictionlab.errors import UserInputError

__all__ = [
    "DEFAULT_MAX_LOG_BYTES",
    "MAX_CONFIG_BYTES",
    "MAX_LOG_BYTES_ENV",
    "InputFileError",
    "check_input_file",
    "check_log_file",
    "clip",
    "excerpt",
    "max_log_bytes",
    "read_bounded",
]

MAX_CONFIG_BYTES = 1 << 20
"""Largest YAML config or channel-map file [bytes] (1 MiB; the packaged ones are < 10 KB)."""

DEFAULT_MAX_LOG_BYTES = 4 << 30
"""Default largest log file (CSV, Parquet, MDF) [bytes]: 4 GiB."""

MAX_LOG_BYTES_ENV = "FRICTIONLAB_MAX_LOG_BYTES"
"""Environment variable that overrides :data:`DEFAULT_MAX_LOG_BYTES` (a byte count)."""

_KINDS = {
    stat.S_IFIFO: "a FIFO (named pipe)",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFSOCK: "a socket",
}


class InputFileError(UserInputError):
    """An input file that must not be opened or read.

    Attributes
    ----------
    path : Path
        The file as given.
    problem : str
        What is wrong, without the file name (``"is a FIFO (named pipe), not a
        regular file"``).
    """

    def __init__(self, path: str | os.PathLike[str], problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


def max_log_bytes() -> int:
    """The log size limit [bytes]: ``$FRICTIONLAB_MAX_LOG_BYTES`` or 4 GiB.

    Raises
    ------
    UserInputError
        If the environment variable is set but is not a positive integer.
    """
    text = os.environ.get(MAX_LOG_BYTES_ENV, "").strip()
    if not text:
        return DEFAULT_MAX_LOG_BYTES
    try:
        value = int(text.replace("_", ""))
    except ValueError:
        value = 0
    if value <= 0:
        raise UserInputError(f"{MAX_LOG_BYTES_ENV} must be a positive number of bytes, "
                             f"got {excerpt(text, 40)}")
    return value


def _size(n: int) -> str:
    for unit, factor in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= factor:
            return f"{n / factor:.3g} {unit}"
    return f"{n} bytes"


def _check_stat(path: str | os.PathLike[str], st: os.stat_result, max_bytes: int,
                what: str, env_hint: str) -> None:
    if stat.S_ISDIR(st.st_mode):
        raise InputFileError(path, f"is a directory, not a {what} file")
    if not stat.S_ISREG(st.st_mode):
        kind = _KINDS.get(stat.S_IFMT(st.st_mode), "not a regular file")
        raise InputFileError(path, f"is {kind}, not a regular {what} file")
    if st.st_size > max_bytes:
        raise InputFileError(path, f"is {_size(st.st_size)}, larger than the limit of "
                                   f"{_size(max_bytes)} for a {what} file{env_hint}")


def check_input_file(path: str | os.PathLike[str], max_bytes: int, what: str = "log",
                     env_hint: str = "") -> os.stat_result:
    """Refuse anything but an existing regular file of at most `max_bytes`.

    Symlinks are followed (a link to ``/dev/zero`` is a character device). Nothing is
    opened, so a FIFO cannot block.

    Parameters
    ----------
    path : str or Path
        The file.
    max_bytes : int
        Size limit [bytes].
    what : str
        The kind of file, for messages (``"log"``, ``"config"``).
    env_hint : str
        Appended to the size message (how to raise the limit).

    Returns
    -------
    os.stat_result
        Of the file.

    Raises
    ------
    InputFileError
        Missing, a directory, not a regular file, too large or not stat-able.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputFileError(path, "no such file") from None
    except NotADirectoryError:
        raise InputFileError(path, "no such file (a parent is not a directory)") from None
    except OSError as exc:
        raise InputFileError(path, f"cannot read the file ({exc.strerror or exc})") from None
    except ValueError as exc:  # an embedded NUL byte in the path
        raise InputFileError(path, f"invalid file name ({exc})") from None
    _check_stat(path, st, max_bytes, what, env_hint)
    return st


def check_log_file(path: str | os.PathLike[str]) -> os.stat_result:
    """:func:`check_input_file` with the log limit :func:`max_log_bytes`."""
    return check_input_file(path, max_log_bytes(), "log",
                            f" (set {MAX_LOG_BYTES_ENV} to raise it)")


def read_bounded(path: str | os.PathLike[str], max_bytes: int = MAX_CONFIG_BYTES,
                 what: str = "config") -> bytes:
    """The whole content of a small regular file, read safely.

    The file is opened with ``O_NONBLOCK`` (a FIFO does not block the open), checked
    on the open descriptor (regular file, size), and at most ``max_bytes + 1`` bytes
    are read, so a file that grows, or a special file that slipped through, cannot
    exhaust memory.

    Raises
    ------
    InputFileError
        As :func:`check_input_file`, or when the read exceeds `max_bytes`.
    """
    check_input_file(path, max_bytes, what)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise InputFileError(path, f"cannot read the file ({exc.strerror or exc})") from None
    try:
        _check_stat(path, os.fstat(fd), max_bytes, what, "")
        chunks, total = [], 0
        while total <= max_bytes:
            chunk = os.read(fd, min(1 << 16, max_bytes + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
    except OSError as exc:
        raise InputFileError(path, f"cannot read the file ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if total > max_bytes:
        raise InputFileError(path, f"is larger than the limit of {_size(max_bytes)} for a "
                                   f"{what} file")
    return b"".join(chunks)


def excerpt(text: object, limit: int = 80) -> str:
    """A short, escaped quotation of `text` for an error message.

    ``repr`` escaping (control characters, quotes, invalid bytes as ``\\x..``), cut to
    at most about `limit` characters, with ``...`` appended when cut.
    """
    if isinstance(text, bytes | bytearray):
        text = bytes(text[: limit + 1])
    if isinstance(text, int) and not isinstance(text, bool):
        digits = len(str(abs(text))) if abs(text) < 10**1000 else None
        if digits is None or digits > limit:
            return f"<an integer of {digits or 'over 1000'} digits>"
    try:
        s = text if isinstance(text, str) else repr(text)
    except Exception:  # a repr that fails (e.g. an int beyond the str digit limit)
        return f"<{type(text).__name__}>"
    shown = repr(s[: limit + 1]) if isinstance(text, str) else s
    return shown[:limit] + "..." if len(shown) > limit + 2 else shown


def clip(text: str, limit: int = 160) -> str:
    """`text` on one line (whitespace runs collapsed), cut to `limit` characters.

    For a parser's message, which may quote the file it failed on.
    """
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
