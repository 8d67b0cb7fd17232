"""Guarded elementary operations on CasADi expressions (SX, MX, DM or float).

Every division in the models goes through one of these, so that the guard
(v_x -> 0, cos(alpha) -> 0, mu Fz -> 0) is stated once.
"""

from __future__ import annotations

import math

import casadi as ca

SPEED_FLOOR = 0.5
"""Smallest |v_x| [m/s] used as a divisor; below it the kinematics are not defined."""

TAN_COS_FLOOR = 1e-6
"""Smallest cos(alpha) used in tan(alpha); |alpha| < 90 deg in every use."""

TAN_ANGLE_MAX = math.acos(TAN_COS_FLOOR)
"""Largest |angle| [rad] passed to ``tan`` in :func:`safe_tan`: the angle whose cosine is
:data:`TAN_COS_FLOOR` (``pi/2 - 1e-6``; ``tan`` of it is about ``1/TAN_COS_FLOOR``)."""


def safe_speed(vx, floor: float = SPEED_FLOOR):
    """Return ``max(vx, floor)`` [m/s], the divisor used for every ``1/v_x``.

    Parameters
    ----------
    vx : casadi expression or float
        Longitudinal speed [m/s].
    floor : float
        Smallest value returned [m/s] (default :data:`SPEED_FLOOR`).
    """
    return ca.fmax(vx, floor)


def safe_tan(angle):
    """``tan(angle)`` [-] with ``|angle|`` clipped at :data:`TAN_ANGLE_MAX` [rad].

    Below the clip this is ``tan(angle)`` itself, i.e. ``sin/cos`` with ``cos`` at least
    :data:`TAN_COS_FLOOR`; beyond it the value saturates at ``+-tan(TAN_ANGLE_MAX)``
    (about ``+-1e6``), with the sign of ``angle``.

    Notes
    -----
    One ``tan`` call instead of ``sin``, ``cos`` and a division: the C library's ``tan``
    costs about half of its ``sincos`` (glibc 2.36), and the Brush tire evaluates this
    for both axles at every RK4 stage of the estimator step (docs/deploy.md, "Speed of
    the step").  The result differs from ``sin/cos`` by rounding only (a few ulp) below
    the clip.  Beyond ``pi/2`` the former ``sin / max(cos, floor)`` turned back towards
    zero; no model is defined there, and the saturated value keeps the sign.
    """
    return ca.tan(clip(angle, -TAN_ANGLE_MAX, TAN_ANGLE_MAX))


def clip(x, lower, upper):
    """``min(max(x, lower), upper)`` for CasADi expressions."""
    return ca.fmin(ca.fmax(x, lower), upper)


def smooth_sign(x, width: float):
    """``tanh(x / width)``: a smooth sign; exact ``sign(x)`` when ``width == 0``.

    Used for Coulomb friction (Eq. 5), where a true discontinuity would make the
    simulator's ODE non-Lipschitz and the identification non-differentiable.
    """
    if width <= 0.0:
        return ca.sign(x)
    return ca.tanh(x / width)
