"""The estimators' causal preprocessing filters and the filtered Eq. 5 sensor.

A bank of second-order state-variable filters (SVF) ``x'' = wn^2 (u - x) - 2 zeta wn x'``
on ``delta``, ``delta_dot``, ``tau_s + tau_m``, ``r`` and ``ay`` gives each signal and
its derivative with one common delay (about 28 ms at 8 Hz, damping 0.7), so that the
observer model (driven by the filtered ``delta``, ``delta_dot``, ``r``) and both of its
measurements (``m ay`` and the aligning moment) line up.  Used by the integrated
estimator and the EKF (both in :mod:`frictionlab.runtime`), written once here.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from frictionlab.models.parameters import SteeringParameters
from frictionlab.models.steering import COULOMB_WIDTH, aligning_moment_sensor

FILTER_NAMES = ("d1", "d2", "e1", "e2", "t1", "t2", "r1", "r2", "y1", "y2")
"""State of the SVF bank: (value, derivative) of ``delta`` [rad, rad/s], ``delta_dot``
[rad/s, rad/s^2], ``tau_s + tau_m`` [N m, N m/s], ``r`` [rad/s, rad/s^2], ``ay``
[m/s^2, m/s^3] -- also the names in the estimators' memory."""


def svf_rhs(x1, x2, u, wn: float, zeta: float):
    """Derivatives ``(x1', x2')`` of one state-variable filter on input ``u``.

    ``x1`` follows ``u`` through ``wn^2 / (s^2 + 2 zeta wn s + wn^2)`` [unit of u] and
    ``x2 = x1'`` [unit of u per s]; ``wn`` [rad/s], ``zeta`` [-].
    """
    return x2, wn**2 * (u - x1) - 2.0 * zeta * wn * x2


@dataclass(frozen=True)
class FilterBank:
    """The SVF bank on five signals (state order :data:`FILTER_NAMES`).

    Attributes
    ----------
    wn : natural frequency [rad/s] (``2 pi filter_bandwidth``)
    zeta : damping ratio [-]
    """

    wn: float
    zeta: float

    def rhs(self, x, m_: dict):
        """Time derivative of the bank state ``x`` driven by the measurements ``m_``
        (a mapping with ``delta``, ``delta_dot``, ``tau_s``, ``tau_m``, ``r``, ``ay``)."""
        d1, d2, e1, e2, t1, t2, r1, r2, y1, y2 = ca.vertsplit(x)
        tau_drv = m_["tau_s"] + m_["tau_m"]
        out = [*svf_rhs(d1, d2, m_["delta"], self.wn, self.zeta),
               *svf_rhs(e1, e2, m_["delta_dot"], self.wn, self.zeta),
               *svf_rhs(t1, t2, tau_drv, self.wn, self.zeta),
               *svf_rhs(r1, r2, m_["r"], self.wn, self.zeta),
               *svf_rhs(y1, y2, m_["ay"], self.wn, self.zeta)]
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
            (driver + assist) [N m], ``r`` [rad/s], ``r_dot`` (the filter's derivative
            of ``r``) [rad/s^2], ``ay`` [m/s^2].
        """
        d1, d2, e1, e2, t1, _t2, r1, r2, y1, _y2 = ca.vertsplit(x)
        d2_dot = svf_rhs(d1, d2, m_["delta"], self.wn, self.zeta)[1]
        return {"delta": d1, "delta_dot": ca.if_else(has_delta_dot, e1, d2),
                "delta_ddot": ca.if_else(has_delta_dot, e2, d2_dot), "tau_drv": t1,
                "r": r1, "r_dot": r2, "ay": y1}


def filtered_aligning_moment(st: SteeringParameters, sig: dict):
    """Eq. 5 solved for the front-axle aligning moment ``tau_a,tot`` [N m] on filtered
    signals ``sig`` (:meth:`FilterBank.signals`).

    :func:`frictionlab.models.steering.aligning_moment_sensor` with the driver + assist
    torque as one input, ``tau_fx = 0`` (undriven front axle, zero scrub radius) and the
    Coulomb sign smoothed as ``tanh(. / COULOMB_WIDTH)``.
    """
    return aligning_moment_sensor(sig["delta"], sig["delta_dot"], sig["delta_ddot"],
                                  sig["tau_drv"], 0.0, st.J_eff, st.b_eff, st.k,
                                  tau_f=st.coulomb_friction, coulomb_width=COULOMB_WIDTH)


__all__ = ["FILTER_NAMES", "FilterBank", "filtered_aligning_moment", "svf_rhs"]
