"""Plots of logs (matplotlib, Agg backend; files written atomically).

:func:`save_figure` and :func:`is_frictionlab_png` live in :mod:`frictionlab.io.figures`
(the base layer, for the stages' plots too) and are re-exported here.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from frictionlab.io.figures import PNG_SOFTWARE, is_frictionlab_png, save_figure  # noqa: E402
from frictionlab.models.parameters import GRAVITY, VehicleParameters  # noqa: E402

__all__ = ["PNG_SOFTWARE", "is_frictionlab_png", "plot_log", "save_figure"]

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
