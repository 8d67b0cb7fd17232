"""Longitudinal dynamics, slip ratio and resistances (Eqs. 27-33).

``ax`` is the CG acceleration along the body x axis, gravity-compensated
(``dvx/dt - vy r``); the road grade enters through ``g sin(grade)``.
"""

from __future__ import annotations

import casadi as ca

from frictionlab.models.casadi_ops import safe_speed
from frictionlab.models.parameters import GRAVITY


def slip_ratio(omega, R, v_wheel, v_floor=1.0):  # noqa: N803
    """Longitudinal slip ``kappa = (omega R - v) / max(v, v_floor)`` [-] (Eqs. 29, 34).

    This is the practical slip of Eq. 34 (``sigma_x = kappa/(1+kappa)``):
    positive when driving, -1 for a locked wheel, and 1 when the wheel turns
    at twice the road speed -- the paper's "30-100 %" wheel-spin range.

    Parameters
    ----------
    omega : wheel angular speed [rad/s]
    R : effective rolling radius [m]
    v_wheel : longitudinal velocity of the wheel centre in the wheel frame [m/s]
    v_floor : divisor floor [m/s]; slip is undefined at standstill
    """
    return (omega * R - v_wheel) / safe_speed(v_wheel, v_floor)


def drag_force(vx, air_density, drag_area):
    """Aerodynamic drag ``D_A = rho Cd A vx |vx| / 2`` [N] (Eq. 28)."""
    return 0.5 * air_density * drag_area * vx * ca.fabs(vx)


def rolling_resistance(f_r, Fz_axle):  # noqa: N803
    """Rolling resistance of an axle ``R_x = f_r Fz`` [N] (Eq. 27; coast-down model)."""
    return f_r * Fz_axle


def resistance_force(vx, veh):
    """Total resistance ``R_xf + R_xr + D_A`` [N] of a vehicle (Eq. 27).

    Parameters
    ----------
    vx : speed [m/s]
    veh : object with ``mass``, ``rolling_resistance``, ``air_density``, ``drag_area``
    """
    return (rolling_resistance(veh.rolling_resistance, veh.mass * GRAVITY)
            + drag_force(vx, veh.air_density, veh.drag_area))


def small_slip_regression(ax, grade, vx, kappa_rl, kappa_rr, veh):
    """Regression pair ``(y, phi)`` of Eq. 30, ``y = phi K(mu)``.

    ``y = ax + g sin(grade) + (R_xf + R_xr + D_A)/m`` [m/s^2],
    ``phi = (kappa_rl + kappa_rr) / m`` [1/kg].
    """
    y = ax + GRAVITY * ca.sin(grade) + resistance_force(vx, veh) / veh.mass
    return y, (kappa_rl + kappa_rr) / veh.mass


def large_slip_regression(ax, grade, vx, veh):
    """Friction from the saturated driven axle, ``y = mu`` (Eqs. 31-33, rear drive).

    ``mu = ((a+b)/a) (ax/g + sin(grade) + (R_xf + R_xr + D_A)/(m g))`` [-].
    """
    return ((veh.a + veh.b) / veh.a) * (ax / GRAVITY + ca.sin(grade)
                                         + resistance_force(vx, veh) / (veh.mass * GRAVITY))


def longitudinal_acceleration(Fx_driven, vx, grade, veh):  # noqa: N803
    """``ax = (F_x,driven - R_xf - R_xr - D_A)/m - g sin(grade)`` [m/s^2] (Eq. 27)."""
    return (Fx_driven - resistance_force(vx, veh)) / veh.mass - GRAVITY * ca.sin(grade)


def stiffness_from_mu(mu, mus, Ks):  # noqa: N803
    """Piecewise-linear K(mu) [N] of the map (Table 2), held constant outside it."""
    mus = [float(m) for m in mus]
    Ks = [float(k) for k in Ks]  # noqa: N806
    if len(mus) == 1:
        return Ks[0] + 0.0 * mu
    out = Ks[0] + 0.0 * mu
    for i in range(len(mus) - 1):
        slope = (Ks[i + 1] - Ks[i]) / (mus[i + 1] - mus[i])
        seg = ca.fmin(ca.fmax(mu, mus[i]), mus[i + 1]) - mus[i]
        out = out + slope * seg
    return out


def mu_from_stiffness(K, mus, Ks):  # noqa: N803
    """Inverse of :func:`stiffness_from_mu` for a strictly increasing map [-] (Table 2)."""
    return stiffness_from_mu(K, Ks, mus)
