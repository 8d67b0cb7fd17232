"""Preprocessing pieces of the estimator step, as symbolic CasADi helpers.

These mirror, expression for expression, the preprocessing inside
:func:`frictionlab.runtime.estimator.build_step` (which is left untouched):

* input clipping to :data:`~frictionlab.runtime.estimator.MEAS_BOUNDS`;
* slip ratios of the four wheels (``kappa = (omega R - v_wheel) / max(v_wheel, 1 m/s)``,
  :doc:`conventions`) and per-wheel loads;
* the bank of second-order state-variable filters (SVF) on ``delta``, ``delta_dot``,
  ``tau_s + tau_m``, ``r`` and ``ay``;
* the aligning-moment sensor, Eq. 5 solved for ``tau_a,tot``.

The estimators that use them (:mod:`frictionlab.runtime.ekf`) therefore see the
same filtered signals as the integrated estimator; ``tests/test_ekf.py`` checks that
the filter states equal those in the integrated estimator's memory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from frictionlab.models.casadi_ops import clip, safe_speed, smooth_sign
from frictionlab.models.parameters import VehicleParameters
from frictionlab.models.steering import COULOMB_WIDTH
from frictionlab.runtime.lateral_model import WheelInputs, wheel_loads
from frictionlab.runtime.layout import FLAG_NAMES, MEAS_BOUNDS, MEAS_NAMES
from frictionlab.runtime.settings import EstimatorSettings

FILTER_NAMES = ("d1", "d2", "e1", "e2", "t1", "t2", "r1", "r2", "y1", "y2")
"""State of the SVF bank: (value, derivative) of ``delta`` [rad, rad/s], ``delta_dot``
[rad/s, rad/s^2], ``tau_s + tau_m`` [N m, N m/s], ``r`` [rad/s, rad/s^2], ``ay``
[m/s^2, m/s^3] -- the names of the integrated estimator's memory."""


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


@dataclass(frozen=True)
class FilterBank:
    """The SVF bank ``x'' = wn^2 (u - x) - 2 zeta wn x'`` on five signals.

    Attributes
    ----------
    wn : natural frequency [rad/s] (``2 pi filter_bandwidth``)
    zeta : damping ratio [-]
    """

    wn: float
    zeta: float

    @classmethod
    def from_settings(cls, settings: EstimatorSettings) -> FilterBank:
        """The bank of the integrated estimator's settings."""
        return cls(2.0 * math.pi * settings.filter_bandwidth, settings.filter_damping)

    def _svf(self, x1, x2, u):
        return x2, self.wn**2 * (u - x1) - 2.0 * self.zeta * self.wn * x2

    def rhs(self, x, m_: dict):
        """Time derivative of the bank state ``x`` (order :data:`FILTER_NAMES`)."""
        d1, d2, e1, e2, t1, t2, r1, r2, y1, y2 = ca.vertsplit(x)
        tau_drv = m_["tau_s"] + m_["tau_m"]
        out = [*self._svf(d1, d2, m_["delta"]), *self._svf(e1, e2, m_["delta_dot"]),
               *self._svf(t1, t2, tau_drv), *self._svf(r1, r2, m_["r"]),
               *self._svf(y1, y2, m_["ay"])]
        return ca.vertcat(*out)

    @staticmethod
    def initial(m_: dict):
        """Bank state started from the present sample (values, zero derivatives)."""
        return ca.vertcat(m_["delta"], 0.0, m_["delta_dot"], 0.0, m_["tau_s"] + m_["tau_m"],
                          0.0, m_["r"], 0.0, m_["ay"], 0.0)

    def signals(self, x, m_: dict, has_delta_dot) -> dict:
        """Filtered signals of a bank state.

        Returns
        -------
        dict
            ``delta`` [rad], ``delta_dot`` [rad/s], ``delta_ddot`` [rad/s^2] (from the
            logged ``delta_dot`` when ``has_delta_dot``, else from ``delta``), ``tau_drv``
            (driver + assist) [N m], ``r`` [rad/s], ``ay`` [m/s^2].
        """
        d1, d2, e1, e2, t1, _t2, r1, _r2, y1, _y2 = ca.vertsplit(x)
        d2_dot = self.wn**2 * (m_["delta"] - d1) - 2.0 * self.zeta * self.wn * d2
        return {"delta": d1, "delta_dot": ca.if_else(has_delta_dot, e1, d2),
                "delta_ddot": ca.if_else(has_delta_dot, e2, d2_dot), "tau_drv": t1,
                "r": r1, "ay": y1}


def aligning_moment_sensor(veh: VehicleParameters, sig: dict):
    """Eq. 5 solved for the front-axle aligning moment ``tau_a,tot`` [N m].

    ``tau_a,tot = J_eff delta_ddot + b_eff delta_dot + k delta - (tau_s + tau_m)
    + tau_f sgn(delta_dot)`` with the filtered signals ``sig`` of
    :meth:`FilterBank.signals` (``tau_fx = 0``: undriven front axle, zero scrub radius;
    ``sgn`` smoothed as ``tanh(. / 0.01 rad/s)``).
    """
    st = veh.steering
    return (st.J_eff * sig["delta_ddot"] + st.b_eff * sig["delta_dot"] + st.k * sig["delta"]
            - sig["tau_drv"] + st.coulomb_friction * smooth_sign(sig["delta_dot"],
                                                                   COULOMB_WIDTH))
