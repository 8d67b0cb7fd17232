"""Brush tire model, pure and combined slip (Eqs. 4, 23, 24-25, 34).

Sign convention (ISO 8855, ``docs/conventions.md``): the lateral force ``fy``
has the opposite sign of the slip angle ``alpha`` (a left turn has
``alpha_f < 0`` and ``fy > 0``); the aligning moment ``tau_a`` has the sign of
``alpha``: it acts on the steering as a restoring moment.

The piecewise definitions of the paper are written in clipped form: with
``rho_c = clip(theta tan(alpha), -1, 1)`` the polynomial branch evaluated at
``|rho_c| = 1`` equals the saturated branch exactly (``|fy| = mu Fz``,
``tau_a = 0``), so one expression is continuous, has no ``if_else`` and its
derivative is exact on both sides of ``alpha_sl``.
"""

from __future__ import annotations

import math

import casadi as ca

from frictionlab.models.casadi_ops import clip, safe_tan

LOAD_FLOOR = 1e-3
"""Smallest ``mu Fz`` [N] used as a divisor in theta."""

SLIP_NORM_FLOOR = 1e-20
"""Floor of the squared combined slip norm, keeps d sqrt / d sigma finite at 0."""

SLIP_NORM_MIN = math.sqrt(SLIP_NORM_FLOOR)
"""Floor of the combined slip norm itself [-] (``sqrt`` of :data:`SLIP_NORM_FLOOR`)."""


def _is_structural_zero(x) -> bool:
    """True if ``x`` is the number 0 or a CasADi SX/MX constant 0 (known before evaluation)."""
    if isinstance(x, (int, float)):
        return x == 0.0
    if isinstance(x, (ca.SX, ca.MX)):
        return x.is_scalar() and x.is_zero()
    return False


def brush_theta(mu, Fz, cp, l):  # noqa: E741 - paper symbol
    """Brush shape parameter ``theta = 2 cp l^2 / (3 mu Fz)`` [-] (Eq. 4).

    Parameters
    ----------
    mu : friction coefficient [-]
    Fz : normal load of one tire [N]
    cp : tread stiffness per unit length [N/m^2]
    l : half contact length [m]
    """
    return 2.0 * cp * l**2 / (3.0 * ca.fmax(mu * Fz, LOAD_FLOOR))


def slip_angle_at_saturation(mu, Fz, cp, l):  # noqa: E741
    """Full-sliding slip angle ``alpha_sl = atan(3 mu Fz / (2 cp l^2))`` [rad] (Eq. 23)."""
    return ca.atan(1.0 / brush_theta(mu, Fz, cp, l))


def brush_lateral_force(alpha, mu, Fz, cp, l):  # noqa: E741
    """Pure-slip lateral force of one tire ``fy`` [N] (Eq. 4).

    ``fy = -3 mu Fz rho (1 - |rho| + rho^2/3)`` with ``rho = theta tan(alpha)``
    clipped to [-1, 1] (full sliding: ``fy = -mu Fz sgn(alpha)``).

    Parameters
    ----------
    alpha : slip angle [rad], |alpha| < pi/2
    mu : friction coefficient [-]
    Fz : normal load [N]
    cp : tread stiffness [N/m^2]
    l : half contact length [m]
    """
    rho = clip(brush_theta(mu, Fz, cp, l) * safe_tan(alpha), -1.0, 1.0)
    return -3.0 * mu * Fz * rho * (1.0 - ca.fabs(rho) + rho**2 / 3.0)


def brush_aligning_moment(alpha, mu, Fz, cp, l):  # noqa: E741
    """Pure-slip aligning moment of one tire ``tau_a`` [N m] (Eq. 4).

    ``tau_a = mu Fz l rho (1 - |rho|)^3``, zero in full sliding; peak
    ``(27/256) mu Fz l`` at ``|rho| = 1/4`` (Eq. 25).
    """
    rho = clip(brush_theta(mu, Fz, cp, l) * safe_tan(alpha), -1.0, 1.0)
    return mu * Fz * l * rho * (1.0 - ca.fabs(rho)) ** 3


def brush_pure_slip(alpha, mu, Fz, cp, l):  # noqa: E741
    """``(fy, tau_a)`` of one tire in pure lateral slip [N, N m] (Eq. 4)."""
    return (brush_lateral_force(alpha, mu, Fz, cp, l),
            brush_aligning_moment(alpha, mu, Fz, cp, l))


def mu_from_peak_aligning_moment(tau_a_peak, Fz, l):  # noqa: E741
    """``mu = 256 tau_a,peak / (27 Fz l)`` [-] for one tire (Eq. 25; Eq. 26 lower bound).

    Parameters
    ----------
    tau_a_peak : largest |aligning moment| of one tire [N m]
    Fz : normal load of that tire [N]
    l : half contact length [m]
    """
    return 256.0 * tau_a_peak / (27.0 * ca.fmax(Fz * l, LOAD_FLOOR))


def brush_combined_slip(kappa, alpha, mu, Fz, cp, l, C_kappa=None):  # noqa: E741, N803
    """Combined-slip Brush tire: ``(Fx, Fy, tau_a)`` of one tire [N, N, N m] (Eq. 34).

    With the paper's notation ``sigma_x = kappa/(1+kappa)``,
    ``sigma_y = tan(alpha)/(1+kappa)``, ``u = theta sigma`` (``sigma`` the norm):
    ``F = mu Fz (1 - (1-u)^3)`` for ``u < 1`` else ``mu Fz``;
    ``Fx = F sigma_x/sigma``, ``Fy = -F sigma_y/sigma`` (the minus sign is the
    ISO convention of :func:`brush_lateral_force`) and the aligning moment
    ``tau_a = t(sigma) |F sigma_y/sigma| sgn(alpha)`` with the pneumatic trail
    ``t = l (1-u)^3 / (3 - 3u + u^2)``.  At ``kappa = 0`` this is exactly Eq. 4.

    ``F/sigma`` is written without a division, ``mu Fz theta (3 - 3u + u^2)``
    for ``u < 1`` and ``mu Fz theta / u`` beyond, so the model is finite and
    differentiable at zero slip.

    Parameters
    ----------
    kappa : longitudinal slip ``(omega R - v_x,wheel)/v_x,wheel`` [-], > -1
        (driving positive; see ``docs/conventions.md``)
    alpha : slip angle [rad]
    mu : friction coefficient [-]
    Fz : normal load [N]
    cp : tread stiffness [N/m^2]
    l : half contact length [m]
    C_kappa : optional longitudinal slip stiffness [N] (small-slip ``dFx/dkappa``).
        ``None`` gives the isotropic model of Eq. 34 (``C_kappa = 2 cp l^2``).
        Otherwise the longitudinal tread stiffness is scaled by
        ``C_kappa / (2 cp l^2)`` (anisotropic brush; the force direction follows
        the stiffness-weighted slip), which lets the simulator reproduce the
        K(mu) map of Table 2 that an isotropic brush cannot (Sec. 3 of the paper).
    """
    one_plus_kappa = ca.fmax(1.0 + kappa, 1e-3)
    sigma_x = kappa / one_plus_kappa
    sigma_y = safe_tan(alpha) / one_plus_kappa
    theta_y = brush_theta(mu, Fz, cp, l)
    if C_kappa is None:
        theta_x = theta_y
    else:
        theta_x = theta_y * C_kappa / (2.0 * cp * l**2)
    sx = theta_x * sigma_x
    sy = theta_y * sigma_y
    if _is_structural_zero(sx) or _is_structural_zero(sy):
        # pure slip known when the expression is built (kappa = 0: the undriven wheels that
        # are the speed reference; alpha = 0: the K(mu) secants): sqrt(s^2) is |s| exactly
        # in binary floating point, so the norm needs no square root (docs/deploy.md,
        # "Speed of the step")
        u = ca.fmax(ca.fabs(sx + sy), SLIP_NORM_MIN)
    else:
        u = ca.sqrt(ca.fmax(sx**2 + sy**2, SLIP_NORM_FLOOR))
    uc = ca.fmin(u, 1.0)
    # (F / u): equals mu Fz (3 - 3u + u^2) below saturation and mu Fz / u above.
    force_per_u = mu * Fz * (3.0 - 3.0 * uc + uc**2) / ca.fmax(u, 1.0)
    Fx = force_per_u * sx
    Fy = -force_per_u * sy
    tau_a = mu * Fz * l * (1.0 - uc) ** 3 * sy
    return Fx, Fy, tau_a


def pneumatic_trail(kappa, alpha, mu, Fz, cp, l):  # noqa: E741
    """Pneumatic trail ``t(sigma) = l (1-u)^3 / (3 - 3u + u^2)`` [m] (Eq. 34, isotropic)."""
    one_plus_kappa = ca.fmax(1.0 + kappa, 1e-3)
    theta = brush_theta(mu, Fz, cp, l)
    s = theta * ca.sqrt(ca.fmax((kappa / one_plus_kappa) ** 2
                                + (safe_tan(alpha) / one_plus_kappa) ** 2, SLIP_NORM_FLOOR))
    uc = ca.fmin(s, 1.0)
    return l * (1.0 - uc) ** 3 / (3.0 - 3.0 * uc + uc**2)
