"""Bicycle and four-wheel bicycle vehicle models (Eqs. 1-3, 17-20, 35-38).

All quantities in the body frame, ISO 8855 (x forward, y left, z up; yaw rate
and steer angle positive to the left).  Axle forces ``Fyf``, ``Fyr`` are the
sums over the two tires of an axle.
"""

from __future__ import annotations

import casadi as ca

from frictionlab.models.brush import brush_combined_slip, brush_pure_slip
from frictionlab.models.casadi_ops import safe_speed

COS_DELTA_FLOOR = 0.1
"""Smallest cos(delta) used as a divisor in Eq. 38 (|delta| <= 1 rad in practice)."""


def slip_angles(vy, r, vx, delta, a, b):
    """Axle slip angles ``(alpha_f, alpha_r)`` [rad] (Eq. 2, small angles).

    ``alpha_f = (vy + a r)/vx - delta``, ``alpha_r = (vy - b r)/vx``.

    Parameters
    ----------
    vy : lateral velocity of the CG [m/s]
    r : yaw rate [rad/s]
    vx : longitudinal velocity [m/s] (floored by :func:`safe_speed`)
    delta : front road-wheel steer angle [rad]
    a, b : CG to front / rear axle [m]
    """
    v = safe_speed(vx)
    return (vy + a * r) / v - delta, (vy - b * r) / v


def body_sideslip(alpha_f, r, vx, delta, a):
    """Body sideslip angle ``beta = atan(vy / vx)`` at the CG [rad] from the front slip
    angle (Eq. 2 solved for ``vy``: ``vy / vx = alpha_f + delta - a r / vx``).

    ISO 8855 sign: positive when the CG velocity points to the left of the x axis.

    Parameters
    ----------
    alpha_f : front slip angle [rad] (the convention of :func:`slip_angles`)
    r : yaw rate [rad/s]
    vx : longitudinal velocity [m/s] (floored by :func:`safe_speed`)
    delta : front road-wheel steer angle [rad]
    a : CG to front axle [m]
    """
    return ca.atan(alpha_f + delta - a * r / safe_speed(vx))


def rear_slip_angle(alpha_f, r, vx, delta, a, b):
    """``alpha_r = alpha_f - (a+b) r / vx + delta`` [rad] (below Eq. 19)."""
    return alpha_f - (a + b) * r / safe_speed(vx) + delta


def bicycle_dynamics(vy, r, vx, Fyf, Fyr, m, Iz, a, b, yaw_moment_extra=0.0):  # noqa: N803
    """``(dvy/dt, dr/dt)`` of the bicycle model [m/s^2, rad/s^2] (Eq. 1 / Eq. 18).

    ``m (dvy/dt + vx r) = Fyf + Fyr``, ``Iz dr/dt = a Fyf - b Fyr + M``, where
    ``M`` (``yaw_moment_extra`` [N m]) is e.g. the differential longitudinal
    force term of Eq. 35.
    """
    return (Fyf + Fyr) / m - vx * r, (a * Fyf - b * Fyr + yaw_moment_extra) / Iz


def four_wheel_yaw_moment(Fyf, Fyr, Fx_left, Fx_right, a, b, w):  # noqa: N803
    """Yaw moment of the four-wheel bicycle ``a Fyf - b Fyr + (w/2)(Fxr - Fxl)`` [N m] (Eq. 35).

    Parameters
    ----------
    Fyf, Fyr : front / rear axle lateral forces [N]
    Fx_left, Fx_right : longitudinal forces of the left / right side [N]
    a, b : CG to axles [m]
    w : track width [m]
    """
    return a * Fyf - b * Fyr + 0.5 * w * (Fx_right - Fx_left)


def axle_lateral_forces(alpha_f, mu, vx, r, delta, veh, Fz_f, Fz_r,  # noqa: N803
                        kappa_f=None, kappa_r=None):
    """Model axle forces ``(Fyf, Fyr, tau_a_tot, Fx_f, Fx_r)`` for the observer (Eqs. 20, 36).

    ``Fyf = 2 fy(alpha_f, mu) cos(delta)``, ``Fyr = 2 fy(alpha_r, mu)`` and the
    front-axle aligning moment ``tau_a_tot = 2 tau_a(alpha_f, mu)``.  With slip
    ratios ``kappa_f``/``kappa_r`` (tuples ``(left, right)``) the combined-slip
    tire of Eq. 34 is used and ``Fx_f``/``Fx_r`` are ``(left, right)`` tuples of
    longitudinal forces; otherwise pure slip (Eq. 4) and zero ``Fx``.

    Parameters
    ----------
    alpha_f : front slip angle [rad]
    mu : friction coefficient [-]
    vx, r, delta : speed [m/s], yaw rate [rad/s], steer angle [rad]
    veh : object with attributes ``a``, ``b``, ``cp``, ``l`` (numbers or symbols)
    Fz_f, Fz_r : normal load of one front / rear tire [N]
    """
    alpha_r = rear_slip_angle(alpha_f, r, vx, delta, veh.a, veh.b)
    if kappa_f is None and kappa_r is None:
        fyf, taf = brush_pure_slip(alpha_f, mu, Fz_f, veh.cp, veh.l)
        fyr, _ = brush_pure_slip(alpha_r, mu, Fz_r, veh.cp, veh.l)
        zero = 0.0 * alpha_f
        return 2.0 * fyf * ca.cos(delta), 2.0 * fyr, 2.0 * taf, (zero, zero), (zero, zero)
    kf = kappa_f if kappa_f is not None else (0.0, 0.0)
    kr = kappa_r if kappa_r is not None else (0.0, 0.0)
    fl = brush_combined_slip(kf[0], alpha_f, mu, Fz_f, veh.cp, veh.l)
    fr = brush_combined_slip(kf[1], alpha_f, mu, Fz_f, veh.cp, veh.l)
    rl = brush_combined_slip(kr[0], alpha_r, mu, Fz_r, veh.cp, veh.l)
    rr = brush_combined_slip(kr[1], alpha_r, mu, Fz_r, veh.cp, veh.l)
    Fyf = (fl[1] + fr[1]) * ca.cos(delta)
    Fyr = rl[1] + rr[1]
    return Fyf, Fyr, fl[2] + fr[2], (fl[0], fr[0]), (rl[0], rr[0])


def front_slip_angle_rate(Fyf, Fyr, vx, r, delta_dot, m, Iz, a, b,  # noqa: N803
                          Fx_left=0.0, Fx_right=0.0, w=0.0):
    """Front slip-angle dynamics ``d alpha_f / dt`` [rad/s] (Eq. 19; Eq. 36/37 with Fx).

    ``(1/(m vx) + a^2/(Iz vx)) Fyf + (1/(m vx) - a b/(Iz vx)) Fyr - r - delta_dot``
    plus the differential-traction term ``a w (Fxr - Fxl) / (2 Iz vx)``.

    The paper prints that term as ``w/(2 Iz vx)``; differentiating Eq. 17 with
    the yaw equation (35) gives the factor ``a`` (``a dr/dt / vx``), used here.
    """
    v = safe_speed(vx)
    return ((1.0 / (m * v) + a**2 / (Iz * v)) * Fyf
            + (1.0 / (m * v) - a * b / (Iz * v)) * Fyr
            + a * w * (Fx_right - Fx_left) / (2.0 * Iz * v)
            - r - delta_dot)


def axle_forces_from_measurements(ay, r_dot, delta, m, Iz, a, b):  # noqa: N803
    """Axle lateral forces from measured signals ``(Ff, Fr)`` [N] (Eq. 38).

    ``Ff = (b m ay + Iz r_dot) / ((a+b) cos(delta))``, ``Fr = (a m ay - Iz r_dot)/(a+b)``.

    Parameters
    ----------
    ay : lateral acceleration at the CG [m/s^2]
    r_dot : yaw acceleration [rad/s^2] (from a zero-phase filter)
    delta : steer angle [rad]
    """
    L = a + b
    return ((b * m * ay + Iz * r_dot) / (L * ca.fmax(ca.cos(delta), COS_DELTA_FLOOR)),
            (a * m * ay - Iz * r_dot) / L)
