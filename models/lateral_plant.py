"""The estimators' lateral plant: Eq. 36 with per-wheel combined-slip Brush tires.

Compared with the paper's observer model (Eq. 20/36 with static axle loads) this
one takes per-wheel normal loads (load transfer from measured ``ax``, ``ay``) and
uses the vehicle's K(mu) map as the longitudinal slip stiffness of the Brush tire,
as the truth of :mod:`frictionlab.models.four_wheel` does.  The integrated
estimator, its stability check and the EKF (:mod:`frictionlab.runtime`) use it, and
identification uses :func:`wheel_loads`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from frictionlab.models.brush import brush_combined_slip
from frictionlab.models.lateral_tire import (
    cornering_stiffness,
    load_scaled,
    peak_slip_angle,
    similarity_combined_moment,
    similarity_combined_slip,
)
from frictionlab.models.longitudinal import stiffness_from_mu
from frictionlab.models.parameters import VehicleParameters
from frictionlab.models.vehicle import (
    four_wheel_yaw_moment,
    front_slip_angle_rate,
    rear_slip_angle,
)


@dataclass(frozen=True)
class WheelInputs:
    """Per-wheel slip ratios [-] and loads [N] (order fl, fr, rl, rr)."""

    kappa: tuple
    Fz: tuple  # noqa: N815


MIN_LOAD_FRACTION = 0.1
"""Floor of a wheel load as a fraction of its static load [-] (a lifting wheel keeps a
tenth of its load in the model, so the tire model's divisions by mu Fz stay finite)."""


def _floor(x, lower):
    if isinstance(x, (ca.SX, ca.MX, ca.DM)):
        return ca.fmax(x, lower)
    return np.maximum(x, lower)


def wheel_loads(veh: VehicleParameters, ax, ay, load_transfer: bool) -> tuple:
    """Per-wheel normal loads ``(fl, fr, rl, rr)`` [N].

    Static loads plus, with ``load_transfer``, the longitudinal transfer
    ``m ax h / (2L)`` per wheel and the lateral transfer ``m ay h / w`` split by
    static axle load (ay > 0 loads the right wheels), each floored at
    :data:`MIN_LOAD_FRACTION` of static.  ``ax``, ``ay`` [m/s^2] may be numbers, numpy
    arrays or CasADi expressions.
    """
    fzf, fzr = veh.Fz_front, veh.Fz_rear
    if not load_transfer:
        zero = 0.0 * ax
        return (fzf + zero, fzf + zero, fzr + zero, fzr + zero)
    L, h, w, m = veh.wheelbase, veh.cg_height, veh.track, veh.mass  # noqa: N806
    dlong = m * ax * h / (2.0 * L)
    dlat_f = m * ay * h / w * (veh.b / L)
    dlat_r = m * ay * h / w * (veh.a / L)
    loads = (fzf - dlong - 0.5 * dlat_f, fzf - dlong + 0.5 * dlat_f,
             fzr + dlong - 0.5 * dlat_r, fzr + dlong + 0.5 * dlat_r)
    floors = tuple(MIN_LOAD_FRACTION * f for f in (fzf, fzf, fzr, fzr))
    return tuple(_floor(fz, lo) for fz, lo in zip(loads, floors, strict=True))


def _wheel_forces(alpha_f, mu, vx, r, delta, wheels: WheelInputs, veh: VehicleParameters):
    """Per-wheel combined-slip Brush forces ``(fl, fr, rl, rr)``, each ``(Fx, Fy, tau_a)``,
    and the axle forces ``(Fyf, Fyr)`` [N] (Eqs. 34-36)."""
    smap = veh.longitudinal.stiffness_map
    C_kappa = stiffness_from_mu(mu, [p.mu for p in smap], [p.K for p in smap])  # noqa: N806
    alpha_r = rear_slip_angle(alpha_f, r, vx, delta, veh.a, veh.b)
    cp, l = veh.tire.cp, veh.tire.l  # noqa: E741
    k, fz = wheels.kappa, wheels.Fz
    fl = brush_combined_slip(k[0], alpha_f, mu, fz[0], cp, l, C_kappa)
    fr = brush_combined_slip(k[1], alpha_f, mu, fz[1], cp, l, C_kappa)
    rl = brush_combined_slip(k[2], alpha_r, mu, fz[2], cp, l, C_kappa)
    rr = brush_combined_slip(k[3], alpha_r, mu, fz[3], cp, l, C_kappa)
    Fyf = (fl[1] + fr[1]) * ca.cos(delta)  # noqa: N806
    Fyr = rl[1] + rr[1]  # noqa: N806
    return (fl, fr, rl, rr), Fyf, Fyr


def lateral_model(alpha_f, mu, vx, r, delta, delta_dot, wheels: WheelInputs,
                  veh: VehicleParameters):
    """``(f, h)`` of the combined-slip observer (Eqs. 34-36).

    Parameters
    ----------
    alpha_f : front slip angle [rad]
    mu : friction coefficient [-]
    vx, r, delta, delta_dot : speed [m/s], yaw rate [rad/s], steer [rad], steer rate [rad/s]
    wheels : per-wheel slip ratios and loads
    veh : vehicle parameters (numbers; baked into generated code)

    Returns
    -------
    f : d alpha_f / dt [rad/s] (Eq. 36 without the correction terms)
    h : vertcat(Fyf + Fyr [N], tau_a,tot [N m]) -- compared with (m ay, tau_a,tot)
    """
    (fl, fr, rl, rr), Fyf, Fyr = _wheel_forces(alpha_f, mu, vx, r, delta, wheels, veh)  # noqa: N806
    f = front_slip_angle_rate(Fyf, Fyr, vx, r, delta_dot, veh.mass, veh.yaw_inertia,
                              veh.a, veh.b, Fx_left=fl[0] + rl[0], Fx_right=fr[0] + rr[0],
                              w=veh.track)
    return f, ca.vertcat(Fyf + Fyr, fl[2] + fr[2])


def force_measurement_model(alpha_f, mu, vx, r, delta, wheels: WheelInputs,
                            veh: VehicleParameters):
    """The force-only measurement model: ``vertcat(Fyf + Fyr [N], M_z [N m])``, compared
    with ``(m ay, Iz r_dot)`` (Eq. 35 / Eq. 38 read the other way round).

    ``M_z = a Fyf - b Fyr + (w/2)(Fx_right - Fx_left)`` is the yaw moment of the
    four-wheel bicycle (:func:`~frictionlab.models.vehicle.four_wheel_yaw_moment`).  With
    the lateral force it measures both axle forces, so a log without steering torques
    still observes the front and rear slip angles and, at high utilisation, mu.
    Arguments as for :func:`lateral_model`.
    """
    (fl, fr, rl, rr), Fyf, Fyr = _wheel_forces(alpha_f, mu, vx, r, delta, wheels, veh)  # noqa: N806
    yaw = four_wheel_yaw_moment(Fyf, Fyr, fl[0] + rl[0], fr[0] + rr[0], veh.a, veh.b,
                                veh.track)
    return ca.vertcat(Fyf + Fyr, yaw)


# ---- the optional lateral tire (vehicle.lateral_tire): the force-only EKF's own path ------
# The functions above are the Brush model every estimator shares; the ones below are used
# only when the vehicle file has a ``lateral_tire`` block, and fall back to the functions
# above (the same expressions) when it has none.

def _lateral_tire_wheel_forces(alpha_f, mu, vx, r, delta, wheels: WheelInputs,
                               veh: VehicleParameters, with_moment: bool = False):
    """Per-wheel combined-slip similarity forces ``(fl, fr, rl, rr)``, each ``(Fx, Fy)``, and
    the axle forces ``(Fyf, Fyr)`` [N], with the front and rear cornering stiffness of
    ``veh.lateral_tire`` (:func:`~frictionlab.models.lateral_tire.similarity_combined_slip`)
    and the K(mu) map's slip stiffness, as :func:`_wheel_forces` does for the Brush.  With
    ``with_moment`` (needs the tire's trail) the front wheels are ``(Fx, Fy, Mz)``
    (:func:`~frictionlab.models.lateral_tire.similarity_combined_moment`).  The cornering
    stiffnesses are :func:`lateral_tire_stiffness` (scaled with mu when the tire has
    ``stiffness_mu_exponent``; the trail's normalised slip uses the same scaled value), each
    wheel's scaled with its load when the tire has ``stiffness_load_exponent``, and so is
    the trail at zero slip with ``trail_load_exponent``
    (:func:`~frictionlab.models.lateral_tire.load_scaled`, reference: the axle's static
    wheel load)."""
    lt = veh.lateral_tire
    smap = veh.longitudinal.stiffness_map
    C_kappa = stiffness_from_mu(mu, [p.mu for p in smap], [p.K for p in smap])  # noqa: N806
    alpha_r = rear_slip_angle(alpha_f, r, vx, delta, veh.a, veh.b)
    C, E = lt.shape_C, lt.curvature_E  # noqa: N806
    c_front, c_rear = lateral_tire_stiffness(mu, veh)
    k, fz = wheels.kappa, wheels.Fz
    p = lt.stiffness_load_exponent
    c = [load_scaled(c_front, fz[i], veh.Fz_front, p) for i in (0, 1)] + \
        [load_scaled(c_rear, fz[i], veh.Fz_rear, p) for i in (2, 3)]
    if with_moment:
        fl, fr = (similarity_combined_moment(
                      k[i], alpha_f, mu, fz[i], c[i], C, E, C_kappa,
                      load_scaled(lt.trail_front, fz[i], veh.Fz_front, lt.trail_load_exponent),
                      lt.trail_shape_C)
                  for i in (0, 1))
    else:
        fl, fr = (similarity_combined_slip(k[i], alpha_f, mu, fz[i], c[i], C, E,
                                           C_kappa) for i in (0, 1))
    rl, rr = (similarity_combined_slip(k[i], alpha_r, mu, fz[i], c[i], C, E,
                                       C_kappa) for i in (2, 3))
    Fyf = (fl[1] + fr[1]) * ca.cos(delta)  # noqa: N806
    Fyr = rl[1] + rr[1]  # noqa: N806
    return (fl, fr, rl, rr), Fyf, Fyr


def force_only_model(alpha_f, mu, vx, r, delta, delta_dot, wheels: WheelInputs,
                     veh: VehicleParameters):
    """``(f, h)`` of the force-only EKF: Eq. 36 and ``vertcat(Fyf + Fyr [N], M_z [N m])``.

    With ``veh.lateral_tire`` the wheel forces are the similarity tire's (per-axle
    stiffness, curve shape); without it ``f`` is :func:`lateral_model`'s and ``h``
    :func:`force_measurement_model`'s, the same expressions.  Arguments as for
    :func:`lateral_model`.
    """
    if veh.lateral_tire is None:
        f, _ = lateral_model(alpha_f, mu, vx, r, delta, delta_dot, wheels, veh)
        return f, force_measurement_model(alpha_f, mu, vx, r, delta, wheels, veh)
    (fl, fr, rl, rr), Fyf, Fyr = _lateral_tire_wheel_forces(  # noqa: N806
        alpha_f, mu, vx, r, delta, wheels, veh)
    fx_left, fx_right = fl[0] + rl[0], fr[0] + rr[0]
    f = front_slip_angle_rate(Fyf, Fyr, vx, r, delta_dot, veh.mass, veh.yaw_inertia,
                              veh.a, veh.b, Fx_left=fx_left, Fx_right=fx_right, w=veh.track)
    yaw = four_wheel_yaw_moment(Fyf, Fyr, fx_left, fx_right, veh.a, veh.b, veh.track)
    return f, ca.vertcat(Fyf + Fyr, yaw)


def aligning_moment_model(alpha_f, mu, vx, r, delta, delta_dot, wheels: WheelInputs,
                          veh: VehicleParameters):
    """``(f, h)`` of the aligning-moment EKF: Eq. 36 and ``vertcat(Fyf + Fyr [N],
    tau_a,tot [N m])``, compared with ``(m ay, tau_a,tot)`` of the Eq. 5 sensor.

    With a trail in ``veh.lateral_tire`` (``has_trail``) the wheel forces and the front
    aligning moments ``Mz = -t Fy`` are the similarity tire's; otherwise this is
    :func:`lateral_model` (the Brush, Eq. 34), the same expressions.  Arguments as for
    :func:`lateral_model`.
    """
    lt = veh.lateral_tire
    if lt is None or not lt.has_trail:
        return lateral_model(alpha_f, mu, vx, r, delta, delta_dot, wheels, veh)
    (fl, fr, rl, rr), Fyf, Fyr = _lateral_tire_wheel_forces(  # noqa: N806
        alpha_f, mu, vx, r, delta, wheels, veh, with_moment=True)
    f = front_slip_angle_rate(Fyf, Fyr, vx, r, delta_dot, veh.mass, veh.yaw_inertia,
                              veh.a, veh.b, Fx_left=fl[0] + rl[0], Fx_right=fr[0] + rr[0],
                              w=veh.track)
    return f, ca.vertcat(Fyf + Fyr, fl[2] + fr[2])


def front_peak_slip_angle(mu, veh: VehicleParameters):
    """Front slip angle of the lateral tire's force peak at the static front load [rad]:
    the similarity counterpart of the Brush full-sliding angle (Eq. 23) for the EKF's slide
    cap (:func:`~frictionlab.models.lateral_tire.peak_slip_angle`; needs
    ``veh.lateral_tire``), with the same mu-scaled stiffness as the forces."""
    lt = veh.lateral_tire
    c_front, _ = lateral_tire_stiffness(mu, veh)
    return peak_slip_angle(mu, veh.Fz_front, c_front, lt.shape_C, lt.curvature_E)


def lateral_tire_stiffness(mu, veh: VehicleParameters):
    """Front and rear cornering stiffness of one tire of ``veh.lateral_tire`` at ``mu``
    [N/rad, N/rad]: ``C_alpha (max(mu, 0.01) / stiffness_mu_fit)^stiffness_mu_exponent``,
    or the constant ``C_alpha_front``, ``C_alpha_rear`` (the same numbers, no added
    expression) without the exponent
    (:func:`~frictionlab.models.lateral_tire.cornering_stiffness`)."""
    lt = veh.lateral_tire
    n, mu_fit = lt.stiffness_mu_exponent, lt.stiffness_mu_fit
    return (cornering_stiffness(lt.C_alpha_front, mu, n, mu_fit),
            cornering_stiffness(lt.C_alpha_rear, mu, n, mu_fit))
