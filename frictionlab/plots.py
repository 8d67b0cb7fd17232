"""Plots of logs (matplotlib, Agg backend; files written atomically)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from frictionlab.models.parameters import GRAVITY, VehicleParameters  # noqa: E402
from frictionlab.output_files import atomic_file  # noqa: E402

PNG_SOFTWARE = "frictionlab"
"""Start of the PNG ``Software`` text chunk of every PNG frictionlab writes
(``frictionlab VERSION``): :func:`is_frictionlab_png` recognises its own plots by it."""


def save_figure(fig: plt.Figure, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """Save a figure through a temporary file and an atomic rename; closes the figure.

    A PNG carries the text chunk ``Software: frictionlab VERSION`` (:data:`PNG_SOFTWARE`).
    """
    from frictionlab import __version__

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
    import struct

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


def plot_log(log: Mapping[str, np.ndarray], veh: VehicleParameters,
             path: str | os.PathLike[str], title: str = "") -> Path:
    """Overview plot of a canonical log: speeds, accelerations with the +-mu g band,
    yaw rate, steer angle, front slip angle (from ``vy_ref``) with the Brush range
    +-alpha_f,sl(mu) (Eq. 23), steering torques, driven-wheel slip and ``mu_ref``.
    """
    t = log["t"]
    has = set(log)
    rows = 8
    fig, ax = plt.subplots(rows, 1, figsize=(11, 2.0 * rows), sharex=True)
    mu = log["mu_ref"] if "mu_ref" in has else None

    ax[0].plot(t, log["vx"], label="vx")
    for wh in ("fl", "fr", "rl", "rr"):
        if f"omega_{wh}" in has:
            ax[0].plot(t, log[f"omega_{wh}"] * veh.wheel_radius, lw=0.7, label=f"omega_{wh} R")
    ax[0].set_ylabel("speed [m/s]")

    ax[1].plot(t, log["ay"], lw=0.8, label="ay")
    ax[1].plot(t, log["ax"], lw=0.8, label="ax")
    if mu is not None:
        ax[1].fill_between(t, -mu * GRAVITY, mu * GRAVITY, color="0.9", label="+-mu g")
    ax[1].set_ylabel("accel [m/s^2]")

    ax[2].plot(t, log["r"], lw=0.8)
    ax[2].set_ylabel("r [rad/s]")
    ax[3].plot(t, np.rad2deg(log["delta"]), lw=0.8)
    ax[3].set_ylabel("delta [deg]")

    if "vy_ref" in has:
        vx = np.maximum(log["vx"], 0.5)
        alpha_f = (log["vy_ref"] + veh.a * log["r"]) / vx - log["delta"]
        ax[4].plot(t, np.rad2deg(alpha_f), lw=0.8, label="alpha_f (vy_ref)")
        if mu is not None:
            sl = np.rad2deg(np.arctan(3.0 * mu * veh.Fz_front / veh.tire.cornering_stiffness))
            ax[4].plot(t, sl, "k--", lw=0.6, label="+-alpha_f,sl(mu)")
            ax[4].plot(t, -sl, "k--", lw=0.6)
    ax[4].set_ylabel("slip [deg]")

    for name in ("tau_s", "tau_m", "tau_a_ref"):
        if name in has:
            ax[5].plot(t, log[name], lw=0.7, label=name)
    ax[5].set_ylabel("kingpin [N m]")

    if {"omega_rl", "omega_rr"} <= has:
        v = np.maximum(np.abs(log["vx"]), 1.0)
        for wh in ("rl", "rr"):
            ax[6].plot(t, (log[f"omega_{wh}"] * veh.wheel_radius - log["vx"]) / v, lw=0.7,
                       label=f"kappa_{wh}")
    ax[6].set_ylabel("slip ratio [-]")

    if mu is not None:
        ax[7].plot(t, mu, "k", label="mu_ref")
    ax[7].set_ylabel("mu [-]")
    ax[7].set_xlabel("t [s]")
    for a in ax:
        a.grid(True, lw=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="upper right", fontsize=7, ncol=3)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
