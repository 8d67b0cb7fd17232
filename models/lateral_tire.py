"""A lateral tire family beside the Brush: the mu-scaled Magic-Formula similarity curve.

The Brush curve of Eq. 4 has one shape: for a given cornering stiffness ``C_alpha`` and
``mu Fz`` it saturates fully at ``tan(alpha_sl) = 3 mu Fz / C_alpha`` (Eq. 23) and is flat
beyond.  Measured tires peak earlier and fall off after the peak.  This family keeps the
Brush's two physical scalings -- slope ``C_alpha`` at zero slip, peak ``mu Fz`` -- and adds
a shape factor ``C`` and a curvature factor ``E`` (Pacejka's similarity method,
*Tire and Vehicle Dynamics*, Sec. 4.3.2)::

    u = C_alpha tan(alpha) / (mu Fz)                    (normalised slip, [-])
    g(u) = sin(C atan(b u - E (b u - atan(b u)))),  b = 1 / C
    Fy = -mu Fz g(u)                                    (ISO sign, as the Brush)

so that ``B C D = C_alpha`` with ``D = mu Fz`` and ``B = C_alpha / (C mu Fz)``: ``g(0) = 0``,
``g'(0) = 1``, ``max g = 1`` at :func:`peak_normalised_slip` (for ``1 < C < 2``,
``E < 1``), ``g(inf) = sin(C pi / 2)``.  Like the Brush, the slope does not depend on mu and
the slip at the peak is proportional to ``mu Fz / C_alpha``, unless the vehicle file gives
``stiffness_mu_exponent``: then the callers pass ``C_alpha (mu / mu_fit)^n``
(:func:`cornering_stiffness`), the Magic-Formula law ``lambda_mu^n`` of the slip stiffness.

Combined slip is the similarity reduction of Eq. 34: with ``sigma_x = kappa/(1+kappa)``,
``sigma_y = tan(alpha)/(1+kappa)`` and the normalised slips ``u_x = C_kappa sigma_x /
(mu Fz)``, ``u_y = C_alpha sigma_y / (mu Fz)``, the force ``F = mu Fz g(|u|)`` acts along
the normalised slip: ``Fx = F u_x / |u|``, ``Fy = -F u_y / |u|`` (a friction circle in the
normalised slips, exactly what :func:`~frictionlab.models.brush.brush_combined_slip` does
with its ``theta`` scaling).  At ``kappa = 0`` it is the pure-slip curve.

Aligning moment (optional, with a trail in the vehicle file): ``Mz = -t Fy`` with a
similarity pneumatic trail in the same normalised slip (Pacejka's cosine formula without
its curvature term)::

    t(u) = t0 cos(Ct atan(Bt u)),   Bt = tan(pi / (2 Ct)) / u*

``t0`` the trail at zero slip, ``Ct`` in (1, 2) the one shape factor, and ``Bt`` tied to the
force peak ``u*`` (:func:`peak_normalised_slip`) so that the trail vanishes at the force
peak for every mu and load, as the Brush trail of Eq. 34 vanishes at full sliding (Eq. 23,
the premise of Eqs. 25-26: the moment peaks and falls before the force).  Beyond the peak
the trail is negative and tends to ``t0 cos(Ct pi / 2)``.  ``Ct`` sets how early the trail
falls: towards 1 it drops quickly and crawls to zero, at 2 it is
``(1 - (u/u*)^2) / (1 + (u/u*)^2)``.  In combined slip ``t`` is evaluated at the norm of the
normalised slip and ``Mz = -t Fy``, the reduction the Brush uses (Eq. 34,
:func:`~frictionlab.models.brush.pneumatic_trail`).  Without a trail only the force-only
EKF (``--method force``) uses the family; the aligning-moment estimators keep the Brush.

All functions take numbers or CasADi expressions for the slips, mu and loads; the shape
factors ``C`` and ``E`` are numbers of the vehicle file (baked into generated code).
"""

from __future__ import annotations

import math

import casadi as ca

from frictionlab.errors import UserInputError
from frictionlab.models.casadi_ops import safe_tan

LOAD_FLOOR = 1e-3
"""Smallest ``mu Fz`` [N] used as a divisor in the normalised slip."""

SLIP_NORM_FLOOR = 1e-20
"""Floor of the squared normalised slip norm [-], keeps d sqrt / d u finite at zero slip."""


MU_STIFFNESS_FLOOR = 1e-2
"""Smallest mu [-] in the friction-scaled cornering stiffness of :func:`cornering_stiffness`."""


def cornering_stiffness(C_alpha, mu, exponent: float | None = None,  # noqa: N803
                        mu_fit: float | None = None):
    """Cornering stiffness of one tire at the friction ``mu`` [N/rad].

    ``C_alpha (max(mu, mu_floor) / mu_fit)^n`` with ``n = exponent`` and ``mu_floor =``
    :data:`MU_STIFFNESS_FLOOR`; with ``exponent`` None it is ``C_alpha`` itself (the same
    object: no expression is added).  ``n = 0.5`` is the Magic-Formula law of
    ``stiffness_mu_exponent`` in the tire file (slip stiffness scaled by ``lambda_mu^0.5``).

    Parameters
    ----------
    C_alpha : cornering stiffness of one tire at ``mu_fit`` [N/rad]
    mu : friction coefficient [-] (number or CasADi expression)
    exponent : friction exponent ``n`` [-], or None (stiffness independent of mu)
    mu_fit : friction at which ``C_alpha`` was identified [-], ``> 0``; needed with
        ``exponent``
    """
    if exponent is None:
        return C_alpha
    return C_alpha * (ca.fmax(mu, MU_STIFFNESS_FLOOR) / mu_fit) ** exponent


LOAD_RATIO_FLOOR = 0.05
"""Smallest ``Fz / Fz_ref`` used by :func:`load_scaled` (a lifting wheel keeps a positive
stiffness and trail)."""


def load_scaled(value, Fz, Fz_ref: float, exponent):  # noqa: N803
    """``value (Fz / Fz_ref)^exponent``: a tire quantity at the wheel load ``Fz`` [N] from
    its value at the reference load ``Fz_ref`` [N] (the static wheel load of its axle).

    Used for the cornering stiffness (``stiffness_load_exponent``: a real tire's grows less
    than its load, Magic Formula ``pKy1 Fz0 sin(2 atan(Fz / (pKy2 Fz0)))``) and the trail
    at zero slip (``trail_load_exponent``: the contact length grows with the load, Magic
    Formula ``Dt`` proportional to ``Fz``).  ``exponent`` None returns ``value`` itself
    (no added expression).  The load ratio is floored at :data:`LOAD_RATIO_FLOOR`.
    """
    if exponent is None:
        return value
    return value * ca.fmax(Fz / Fz_ref, LOAD_RATIO_FLOOR) ** exponent


def similarity_shape(u, C, E):  # noqa: N803 - Pacejka's symbols
    """Normalised force ``g(u) = sin(C atan(b u - E (b u - atan(b u))))``, ``b = 1/C`` [-].

    Parameters
    ----------
    u : normalised slip ``C_alpha tan(alpha) / (mu Fz)`` [-]
    C : shape factor [-], ``1 < C < 2``
    E : curvature factor [-], ``E < 1``

    Returns
    -------
    g : ``F / (mu Fz)`` [-]; ``g(0) = 0``, ``g'(0) = 1``, ``max g = 1``, odd in ``u``.
    """
    bu = u / C
    return ca.sin(C * ca.atan(bu - E * (bu - ca.atan(bu))))


def peak_normalised_slip(C: float, E: float) -> float:  # noqa: N803
    """Normalised slip ``u*`` [-] at which :func:`similarity_shape` reaches 1.

    ``C atan(x) = pi/2`` with ``x = (1 - E) b u + E atan(b u)``, increasing in ``u`` for
    ``E < 1``; solved by bracketing (the shape factors are numbers of the vehicle file).

    Raises
    ------
    UserInputError
        If ``C`` is not in (1, 2) or ``E >= 1`` (no finite peak).
    """
    if not 1.0 < C < 2.0 or not E < 1.0:
        raise UserInputError(f"similarity curve needs 1 < C < 2 and E < 1, got C={C}, E={E}")
    target = math.tan(math.pi / (2.0 * C))

    def gap(u: float) -> float:
        bu = u / C
        return (1.0 - E) * bu + E * math.atan(bu) - target

    hi = 1.0
    while gap(hi) < 0.0:
        hi *= 2.0
    from scipy.optimize import brentq  # scipy is slow to import: only where a root is needed

    return float(brentq(gap, 0.0, hi, xtol=1e-14, rtol=1e-14))


def peak_slip_angle(mu, Fz, C_alpha, C: float, E: float):  # noqa: N803
    """Pure-slip angle of the force peak ``atan(u* mu Fz / C_alpha)`` [rad].

    The similarity curve's counterpart of the Brush full-sliding angle (Eq. 23): beyond it
    the force falls, so the measured force no longer fixes the slip angle.

    Parameters
    ----------
    mu : friction coefficient [-]
    Fz : normal load of one tire [N]
    C_alpha : cornering stiffness of one tire [N/rad]
    C, E : shape and curvature factors [-]
    """
    return ca.atan(peak_normalised_slip(C, E) * ca.fmax(mu * Fz, LOAD_FLOOR) / C_alpha)


def similarity_lateral_force(alpha, mu, Fz, C_alpha, C, E):  # noqa: N803
    """Pure-slip lateral force of one tire ``Fy = -mu Fz g(C_alpha tan(alpha) / (mu Fz))``
    [N] (ISO sign: opposite to ``alpha``).

    Parameters
    ----------
    alpha : slip angle [rad], ``|alpha| < pi/2``
    mu : friction coefficient [-]
    Fz : normal load [N]
    C_alpha : cornering stiffness of one tire, ``-dFy/dalpha`` at zero slip [N/rad]
    C, E : shape and curvature factors [-]
    """
    d = ca.fmax(mu * Fz, LOAD_FLOOR)
    return -mu * Fz * similarity_shape(C_alpha * safe_tan(alpha) / d, C, E)


def similarity_combined_slip(kappa, alpha, mu, Fz, C_alpha, C, E, C_kappa):  # noqa: N803
    """Combined-slip similarity tire: ``(Fx, Fy)`` of one tire [N, N].

    The force ``mu Fz g(|u|)`` along the normalised slip ``u = (u_x, u_y)`` (module notes);
    at ``kappa = 0`` it equals :func:`similarity_lateral_force`, at ``alpha = 0`` it is the
    same similarity curve in ``kappa`` with slope ``C_kappa``.  ``F / |u|`` is finite at zero
    slip (``g(u)/u -> 1``): the norm carries a floor instead of a division by zero.

    Parameters
    ----------
    kappa : longitudinal slip [-], ``> -1`` (driving positive)
    alpha : slip angle [rad]
    mu : friction coefficient [-]
    Fz : normal load [N]
    C_alpha : cornering stiffness of one tire [N/rad]
    C, E : shape and curvature factors [-]
    C_kappa : longitudinal slip stiffness of one tire [N] (the K(mu) map's value)
    """
    Fx, Fy, _ = _combined_forces(kappa, alpha, mu, Fz, C_alpha, C, E, C_kappa)  # noqa: N806
    return Fx, Fy


def _combined_forces(kappa, alpha, mu, Fz, C_alpha, C, E, C_kappa):  # noqa: N803
    """``(Fx, Fy, |u|)`` of :func:`similarity_combined_slip` (``|u|`` floored, [-])."""
    one_plus_kappa = ca.fmax(1.0 + kappa, 1e-3)
    d = ca.fmax(mu * Fz, LOAD_FLOOR)
    ux = C_kappa * kappa / one_plus_kappa / d
    uy = C_alpha * safe_tan(alpha) / one_plus_kappa / d
    u = ca.sqrt(ca.fmax(ux**2 + uy**2, SLIP_NORM_FLOOR))
    force_per_u = mu * Fz * similarity_shape(u, C, E) / u
    return force_per_u * ux, -force_per_u * uy, u


def trail_slope(Ct: float, C: float, E: float) -> float:  # noqa: N803
    """Trail factor ``Bt = tan(pi / (2 Ct)) / u*`` [-]: the trail's zero at the force peak.

    Parameters
    ----------
    Ct : trail shape factor [-], ``1 < Ct < 2`` (a number, or a CasADi symbol whose
        range the caller bounds)
    C, E : shape and curvature factors of the force curve [-] (numbers)

    Raises
    ------
    UserInputError
        If ``Ct`` is not in (1, 2) (no zero crossing, or a second one) or the force curve
        has no finite peak.
    """
    if isinstance(Ct, (ca.SX, ca.MX)):  # a decision variable of the fit: bounds elsewhere
        return ca.tan(math.pi / (2.0 * Ct)) / peak_normalised_slip(C, E)
    if not 1.0 < Ct < 2.0:
        raise UserInputError(f"similarity trail needs 1 < Ct < 2, got Ct={Ct}")
    return math.tan(math.pi / (2.0 * Ct)) / peak_normalised_slip(C, E)


def similarity_trail(u, t0, Ct, Bt):  # noqa: N803
    """Pneumatic trail ``t = t0 cos(Ct atan(Bt u))`` [m] at the normalised slip ``u`` [-].

    Even in ``u``; ``t(0) = t0``, ``t = 0`` at ``u = tan(pi/(2 Ct)) / Bt`` (the force peak
    with :func:`trail_slope`), ``t -> t0 cos(Ct pi/2) < 0`` for large ``|u|``.

    Parameters
    ----------
    u : normalised slip ``C_alpha tan(alpha) / (mu Fz)`` (or its combined-slip norm) [-]
    t0 : trail at zero slip [m]
    Ct : trail shape factor [-], ``1 < Ct < 2``
    Bt : trail slope factor [-] (:func:`trail_slope`)
    """
    return t0 * ca.cos(Ct * ca.atan(Bt * u))


def similarity_aligning_moment(alpha, mu, Fz, C_alpha, C, E, t0, Ct):  # noqa: N803
    """Pure-slip aligning moment of one tire ``Mz = -t(u) Fy`` [N m] (module notes).

    Positive for positive ``alpha`` below the force peak (a restoring moment with the sign
    of the Brush ``tau_a`` of Eq. 4), zero at the peak, negative beyond.

    Parameters
    ----------
    alpha : slip angle [rad], ``|alpha| < pi/2``
    mu : friction coefficient [-]
    Fz : normal load [N]
    C_alpha : cornering stiffness of one tire [N/rad]
    C, E : shape and curvature factors of the force curve [-] (numbers)
    t0 : trail at zero slip [m]
    Ct : trail shape factor [-], ``1 < Ct < 2``
    """
    d = ca.fmax(mu * Fz, LOAD_FLOOR)
    u = C_alpha * safe_tan(alpha) / d
    fy = -mu * Fz * similarity_shape(u, C, E)
    return -similarity_trail(u, t0, Ct, trail_slope(Ct, C, E)) * fy


def similarity_combined_moment(kappa, alpha, mu, Fz, C_alpha, C, E, C_kappa, t0, Ct):  # noqa: N803
    """Combined-slip similarity tire with its aligning moment: ``(Fx, Fy, Mz)`` [N, N, N m].

    ``(Fx, Fy)`` of :func:`similarity_combined_slip`; ``Mz = -t(|u|) Fy`` with the trail of
    :func:`similarity_trail` at the norm of the normalised slip (the Brush's reduction,
    Eq. 34).  At ``kappa = 0`` it equals :func:`similarity_aligning_moment`.

    Parameters
    ----------
    kappa, alpha, mu, Fz, C_alpha, C, E, C_kappa : as for :func:`similarity_combined_slip`
    t0 : trail at zero slip [m]
    Ct : trail shape factor [-], ``1 < Ct < 2``
    """
    Fx, Fy, u = _combined_forces(kappa, alpha, mu, Fz, C_alpha, C, E, C_kappa)  # noqa: N806
    return Fx, Fy, -similarity_trail(u, t0, Ct, trail_slope(Ct, C, E)) * Fy
