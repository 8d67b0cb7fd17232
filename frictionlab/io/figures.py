"""Saving figures: atomically, and marked so that frictionlab recognises its own PNGs."""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import TYPE_CHECKING

from frictionlab.io.output_files import atomic_file
from frictionlab.io.version import __version__

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["PNG_SOFTWARE", "is_frictionlab_png", "save_figure"]

PNG_SOFTWARE = "frictionlab"
"""Start of the PNG ``Software`` text chunk of every PNG frictionlab writes
(``frictionlab VERSION``): :func:`is_frictionlab_png` recognises its own plots by it."""


def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """Save a figure through a temporary file and an atomic rename; closes the figure.

    A PNG carries the text chunk ``Software: frictionlab VERSION`` (:data:`PNG_SOFTWARE`).
    """
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = path.suffix.lstrip(".").lower() or "png"
    meta = {"metadata": {"Software": f"{PNG_SOFTWARE} {__version__}"}} if fmt == "png" else {}
    try:
        with atomic_file(path, "wb") as fh:
            fig.savefig(fh, dpi=dpi, format=fmt, **meta)
    finally:
        plt.close(fig)
    return path


def is_frictionlab_png(path: str | os.PathLike[str]) -> bool:
    """True if ``path`` is a PNG written by :func:`save_figure` (its ``Software`` text
    chunk, before the image data, starts with ``frictionlab``): the recogniser of
    ``simulate --plot``. Other formats (PDF, SVG) are never recognised."""
    try:
        with open(path, "rb") as fh:
            if fh.read(8) != b"\x89PNG\r\n\x1a\n":
                return False
            for _ in range(64):  # the text chunks come before IDAT
                head = fh.read(8)
                if len(head) < 8:
                    return False
                length, ctype = struct.unpack(">I4s", head)
                if ctype in (b"IDAT", b"IEND") or length > 1 << 20:
                    return False
                data = fh.read(length)
                fh.seek(4, os.SEEK_CUR)  # CRC
                if ctype == b"tEXt":
                    key, _, value = data.partition(b"\0")
                    if key == b"Software" and value.startswith(PNG_SOFTWARE.encode() + b" "):
                        return True
    except OSError:
        return False
    return False
