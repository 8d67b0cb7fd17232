"""Preprocessing of the estimator steps (integrated and EKF), as symbolic CasADi helpers:

* input clipping to :data:`~frictionlab.runtime.layout.MEAS_BOUNDS` and the flags;
* slip ratios of the four wheels (``kappa = (omega R - v_wheel) / max(v_wheel, 1 m/s)``,
  :doc:`conventions`) and per-wheel loads (:func:`frictionlab.models.lateral_plant.wheel_loads`);
* the state-variable filter bank of the estimator settings
  (:class:`frictionlab.models.filters.FilterBank`; the filtered Eq. 5 sensor is
  :func:`frictionlab.models.filters.filtered_aligning_moment`).
"""

from __future__ import annotations

import math

import casadi as ca

from frictionlab.models.casadi_ops import clip, safe_speed
from frictionlab.models.filters import FILTER_NAMES, FilterBank
from frictionlab.models.lateral_plant import WheelInputs, wheel_loads
from frictionlab.models.parameters import VehicleParameters
from frictionlab.runtime.layout import FLAG_NAMES, MEAS_BOUNDS, MEAS_NAMES
from frictionlab.runtime.settings import EstimatorSettings

__all__ = ["FILTER_NAMES", "FilterBank", "clipped_inputs", "filter_bank", "wheel_inputs"]


def clipped_inputs(meas, flags) -> tuple[dict, dict]:
    """Measurement and flag dictionaries of a step's symbolic inputs.

    Parameters
    ----------
    meas : SX (n_meas,)
        Measurements in the order of :data:`MEAS_NAMES` (SI units).
    flags : SX (n_flags,)
        Flags in the order of :data:`FLAG_NAMES` (0 or 1).

    Returns
    -------
    m_ : dict
        Each measurement clipped to its :data:`MEAS_BOUNDS` range.
    f_ : dict
        Each flag as a boolean expression (``> 0.5``).
    """
    m_ = {n: clip(meas[i], *MEAS_BOUNDS[n]) for i, n in enumerate(MEAS_NAMES)}
    f_ = {n: flags[i] > 0.5 for i, n in enumerate(FLAG_NAMES)}
    return m_, f_


def wheel_inputs(veh: VehicleParameters, settings: EstimatorSettings, m_: dict,
                 has_wheel_speeds) -> tuple[WheelInputs, object]:
    """Per-wheel slip ratios and loads, as in the integrated step.

    Parameters
    ----------
    veh : vehicle parameters
    settings : estimator settings (``speed_reference``, ``load_transfer``)
    m_ : clipped measurements (:func:`clipped_inputs`)
    has_wheel_speeds : boolean expression; without wheel speeds every ``kappa`` is 0

    Returns
    -------
    wheels : WheelInputs
        ``kappa`` [-] and ``Fz`` [N] of (fl, fr, rl, rr).
    kappa_driven : SX
        Mean slip ratio of the driven wheels [-].
    """
    cfg = settings
    vx, r, delta = m_["vx"], m_["r"], m_["delta"]
    R, w = veh.wheel_radius, veh.track  # noqa: N806
    driven = {"rear": (2, 3), "front": (0, 1), "all": (0, 1, 2, 3)}[veh.drive]
    omegas = [m_[f"omega_{wh}"] for wh in ("fl", "fr", "rl", "rr")]
    if cfg.speed_reference == "undriven_wheels" and veh.drive != "all":
        undriven = tuple(i for i in range(4) if i not in driven)
        v_ref = 0.5 * (omegas[undriven[0]] + omegas[undriven[1]]) * R
        if undriven == (0, 1):
            v_ref = v_ref / ca.fmax(ca.cos(delta), 0.5)
    else:
        v_ref = vx
    v_wheel = [v_ref - r * w / 2, v_ref + r * w / 2, v_ref - r * w / 2, v_ref + r * w / 2]
    kappas = []
    for i in range(4):
        if i in driven or cfg.speed_reference == "vx" or veh.drive == "all":
            k_i = (omegas[i] * R - v_wheel[i]) / safe_speed(v_wheel[i], 1.0)
            kappas.append(ca.if_else(has_wheel_speeds, clip(k_i, -0.99, 5.0), 0.0))
        else:
            kappas.append(0.0 * vx)  # the reference wheels roll free by construction
    kappa_driven = sum(kappas[i] for i in driven) / len(driven)
    loads = wheel_loads(veh, m_["ax"], m_["ay"], cfg.load_transfer)
    return WheelInputs(tuple(kappas), loads), kappa_driven


def filter_bank(settings: EstimatorSettings) -> FilterBank:
    """The SVF bank of the estimator settings (``filter_bandwidth`` [Hz], ``filter_damping``)."""
    return FilterBank(2.0 * math.pi * settings.filter_bandwidth, settings.filter_damping)
