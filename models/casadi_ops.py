"""Guarded elementary operations on CasADi expressions (SX, MX, DM or float).

Every division in the models goes through one of these, so that the guard
(v_x -> 0, cos(alpha) -> 0, mu Fz -> 0) is stated once.
"""

from __future__ import annotations

import casadi as ca

SPEED_FLOOR = 0.5
"""Smallest |v_x| [m/s] used as a divisor; below it the kinematics are not defined."""

TAN_COS_FLOOR = 1e-6
"""Smallest cos(alpha) used in tan(alpha); |alpha| < 90 deg in every use."""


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
    """``tan(angle)`` with ``cos(angle)`` floored at :data:`TAN_COS_FLOOR` [-]."""
    return ca.sin(angle) / ca.fmax(ca.cos(angle), TAN_COS_FLOOR)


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
