"""Longitudinal dynamics, slip ratio and resistances (Eqs. 27-33).

``ax`` is the CG acceleration along the body x axis, gravity-compensated
(``dvx/dt - vy r``); the road grade enters through ``g sin(grade)``.
"""

from __future__ import annotations

import casadi as ca

from frictionlab.errors import UserInputError
from frictionlab.models.brush import brush_combined_slip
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


STIFFNESS_CURVES = ("brush", "magic_formula")
"""Tire families of the K(mu) map: the curve through which K and mu give ``Fx(kappa)``."""

SIMILARITY_SHAPE = 1.65
"""Shape factor ``C`` of the Magic-Formula similarity curve [-] (Pacejka's typical ``Cx``).

Fixed, not fitted: below 2 % slip the data fix the slope and the secant's curvature,
not ``B``, ``C`` and ``E`` apart; the curvature of the secant,
``1 - (B kappa)^2 ((1 + E)/3 + C^2/6)``, is second order whatever ``C``."""

SIMILARITY_CURVATURE = 0.0
"""Curvature factor ``E`` of the Magic-Formula similarity curve [-]."""


def similarity_longitudinal_force(kappa, mu, Fz, K, Fz_ref):  # noqa: N803
    """Magic-Formula similarity longitudinal force of one tire ``Fx`` [N].

    ``Fx = D sin(C atan(B kappa - E (B kappa - atan(B kappa))))`` with the peak
    ``D = mu Fz``, the slope ``B C D = K Fz / Fz_ref`` (slip stiffness proportional to the
    load, Pacejka's similarity method) and :data:`SIMILARITY_SHAPE`,
    :data:`SIMILARITY_CURVATURE`.  Unlike the Brush curve of Eq. 34, whose secant
    ``Fx/kappa`` falls linearly with the slip from ``K``, this curve's secant is flat to
    second order: the shape of measured tires below the peak.

    Parameters
    ----------
    kappa : longitudinal slip [-] (driving positive)
    mu : road friction coefficient [-]
    Fz : normal load of the tire [N]
    K : slip stiffness ``dFx/dkappa`` at zero slip and load ``Fz_ref`` [N] (the map's K)
    Fz_ref : load at which the map's K applies (static load of a driven tire) [N]
    """
    C, E = SIMILARITY_SHAPE, SIMILARITY_CURVATURE  # noqa: N806
    D = ca.fmax(mu * Fz, 1e-3)  # noqa: N806
    B = K * Fz / Fz_ref / (C * D)  # noqa: N806
    bk = B * kappa
    return D * ca.sin(C * ca.atan(bk - E * (bk - ca.atan(bk))))


def longitudinal_tire_force(kappa, mu, Fz, K, Fz_ref, curve: str = "brush"):  # noqa: N803
    """Pure longitudinal force of one tire on a K(mu) map's curve ``Fx`` [N] (Eqs. 29, 34).

    ``curve`` (:data:`STIFFNESS_CURVES`) says what K means: ``"brush"`` is the Brush
    curve of Eq. 34 at zero slip angle with ``C_kappa = K`` for every load (the paper's);
    ``"magic_formula"`` is :func:`similarity_longitudinal_force`.  Identification
    (``identification/longitudinal.py``) and the runtime's K -> mu inversion (secants at
    the RLS's mean slip) must use the same curve, or K means two things.

    Parameters
    ----------
    kappa : longitudinal slip [-]
    mu : road friction coefficient [-]
    Fz : normal load of the tire [N]
    K : the map's slip stiffness [N]
    Fz_ref : load of the map's K [N] (used by ``"magic_formula"`` only)
    curve : ``"brush"`` or ``"magic_formula"``
    """
    if curve == "brush":
        # at zero slip angle the Brush Fx depends on cp and l only through C_kappa = K
        return brush_combined_slip(kappa, 0.0, mu, Fz, 1.0, 1.0, K)[0]
    if curve == "magic_formula":
        return similarity_longitudinal_force(kappa, mu, Fz, K, Fz_ref)
    raise UserInputError(f"unknown stiffness curve {curve!r}; expected one of "
                         f"{STIFFNESS_CURVES}")


def stiffness_secant(kappa, mu, Fz, K, curve: str = "brush"):  # noqa: N803
    """Secant ``Fx/kappa`` [N] of a map node's curve at slip ``kappa`` and load ``Fz``.

    What the small-slip RLS on Eq. 30 measures (``y/phi`` at the mean slip); inverting the
    map on it instead of on K removes the curve's bend (Brush: about 12 % at 1 % slip on
    concrete).  ``Fz`` is also the load of the map's K (the static load of a driven tire).
    """
    k = ca.fmax(kappa, 1e-4)
    return longitudinal_tire_force(k, mu, Fz, K, Fz, curve) / k
