"""Named ``casadi.Function`` wrappers of the model builders.

Parameters are inputs of every Function (never literals): the flat parameter
vector ``p`` follows :meth:`ModelParameters.names`; use :func:`parameter_vector`
to build it from a vehicle record.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from frictionlab.models.brush import (
    brush_combined_slip,
    brush_pure_slip,
    slip_angle_at_saturation,
)
from frictionlab.models.parameters import ModelParameters, VehicleParameters
from frictionlab.models.steering import aligning_moment_sensor, steering_acceleration
from frictionlab.models.vehicle import (
    axle_forces_from_measurements,
    axle_lateral_forces,
    front_slip_angle_rate,
)

OBSERVER_INPUTS = ("vx", "r", "delta", "delta_dot")
"""Order of the input vector u of the slip-angle / friction plant (Eq. 20)."""


def parameter_vector(veh: VehicleParameters | ModelParameters) -> np.ndarray:
    """Flat numeric parameter vector in the order of :meth:`ModelParameters.names`."""
    mp = veh if isinstance(veh, ModelParameters) else ModelParameters.from_vehicle(veh)
    return np.array([float(getattr(mp, n)) for n in ModelParameters.names()])


def symbolic_parameters(sym_type=ca.SX) -> tuple[ModelParameters, ca.SX]:
    """A :class:`ModelParameters` whose every attribute is a symbol, and the vector ``p``."""
    names = ModelParameters.names()
    symbols = [sym_type.sym(n) for n in names]
    return ModelParameters(**dict(zip(names, symbols, strict=True))), ca.vertcat(*symbols)


def brush_pure_slip_function() -> ca.Function:
    """``brush_pure_slip(alpha, mu, Fz, cp, l) -> (fy, tau_a)`` (Eq. 4), one tire."""
    alpha, mu, Fz, cp, l = (ca.SX.sym(n) for n in ("alpha", "mu", "Fz", "cp", "l"))  # noqa: E741
    fy, tau_a = brush_pure_slip(alpha, mu, Fz, cp, l)
    return ca.Function("brush_pure_slip", [alpha, mu, Fz, cp, l], [fy, tau_a],
                       ["alpha", "mu", "Fz", "cp", "l"], ["fy", "tau_a"])


def brush_combined_slip_function() -> ca.Function:
    """``brush_combined_slip(kappa, alpha, mu, Fz, cp, l, C_kappa) -> (Fx, Fy, tau_a)`` (Eq. 34).

    ``C_kappa <= 0`` selects the isotropic model of Eq. 34 (``C_kappa = 2 cp l^2``).
    """
    names = ("kappa", "alpha", "mu", "Fz", "cp", "l", "C_kappa")
    kappa, alpha, mu, Fz, cp, l, C_kappa = (ca.SX.sym(n) for n in names)  # noqa: E741
    C_eff = ca.if_else(C_kappa > 0, C_kappa, 2.0 * cp * l**2)  # noqa: N806
    Fx, Fy, tau_a = brush_combined_slip(kappa, alpha, mu, Fz, cp, l, C_eff)
    return ca.Function("brush_combined_slip", [kappa, alpha, mu, Fz, cp, l, C_kappa],
                       [Fx, Fy, tau_a], list(names), ["Fx", "Fy", "tau_a"])


def saturation_angle_function() -> ca.Function:
    """``alpha_sl(mu, Fz, cp, l)`` [rad] (Eq. 23)."""
    mu, Fz, cp, l = (ca.SX.sym(n) for n in ("mu", "Fz", "cp", "l"))  # noqa: E741
    return ca.Function("alpha_sl", [mu, Fz, cp, l], [slip_angle_at_saturation(mu, Fz, cp, l)],
                       ["mu", "Fz", "cp", "l"], ["alpha_sl"])


def slip_friction_plant_function(combined: bool = False) -> ca.Function:
    """Augmented plant of the slip-angle / friction observer (Eq. 20; Eq. 36 if ``combined``).

    ``plant(x, theta, u, p) -> (f, h)`` with ``x = alpha_f`` [rad], ``theta = mu``,
    ``u = (vx, r, delta, delta_dot)`` (:data:`OBSERVER_INPUTS`; with ``combined``
    followed by the slip ratios ``kappa_fl, kappa_fr, kappa_rl, kappa_rr``),
    ``f = d alpha_f/dt`` [rad/s] and ``h = (Fyf + Fyr, tau_a_tot)`` [N, N m],
    which the measurements ``(m ay, tau_a_tot)`` are compared against.
    Static tire loads (the paper ignores load transfer in the observer).
    """
    mp, p = symbolic_parameters()
    x = ca.SX.sym("alpha_f")
    theta = ca.SX.sym("mu")
    n_u = 8 if combined else 4
    u = ca.SX.sym("u", n_u)
    vx, r, delta, delta_dot = u[0], u[1], u[2], u[3]
    kf = (u[4], u[5]) if combined else None
    kr = (u[6], u[7]) if combined else None
    Fyf, Fyr, tau_a_tot, Fx_f, Fx_r = axle_lateral_forces(  # noqa: N806
        x, theta, vx, r, delta, mp, mp.Fz_front, mp.Fz_rear, kf, kr)
    f = front_slip_angle_rate(Fyf, Fyr, vx, r, delta_dot, mp.mass, mp.yaw_inertia, mp.a, mp.b,
                              Fx_left=Fx_f[0] + Fx_r[0], Fx_right=Fx_f[1] + Fx_r[1],
                              w=mp.track)
    h = ca.vertcat(Fyf + Fyr, tau_a_tot)
    name = "slip_friction_plant_combined" if combined else "slip_friction_plant"
    return ca.Function(name, [x, theta, u, p], [f, h], ["alpha_f", "mu", "u", "p"], ["f", "h"])


def steering_functions() -> tuple[ca.Function, ca.Function]:
    """``(steering_acceleration, aligning_moment_sensor)`` Functions (Eq. 5).

    ``steering_acceleration(delta, delta_dot, tau_s, tau_m, tau_a_tot, p) -> delta_ddot``;
    ``aligning_moment_sensor(delta, delta_dot, delta_ddot, tau_s, tau_m, p) -> tau_a_tot``.
    """
    mp, p = symbolic_parameters()
    d, dd, ddd, ts, tm, ta = (ca.SX.sym(n) for n in (
        "delta", "delta_dot", "delta_ddot", "tau_s", "tau_m", "tau_a_tot"))
    acc = steering_acceleration(d, dd, ts, tm, ta, mp.J_eff, mp.b_eff, mp.k,
                                tau_f=mp.coulomb_friction)
    sensor = aligning_moment_sensor(d, dd, ddd, ts, tm, mp.J_eff, mp.b_eff, mp.k,
                                    tau_f=mp.coulomb_friction)
    return (ca.Function("steering_acceleration", [d, dd, ts, tm, ta, p], [acc],
                        ["delta", "delta_dot", "tau_s", "tau_m", "tau_a_tot", "p"],
                        ["delta_ddot"]),
            ca.Function("aligning_moment_sensor", [d, dd, ddd, ts, tm, p], [sensor],
                        ["delta", "delta_dot", "delta_ddot", "tau_s", "tau_m", "p"],
                        ["tau_a_tot"]))


def axle_forces_function() -> ca.Function:
    """``axle_forces(ay, r_dot, delta, p) -> (Ff, Fr)`` [N] (Eq. 38)."""
    mp, p = symbolic_parameters()
    ay, r_dot, delta = (ca.SX.sym(n) for n in ("ay", "r_dot", "delta"))
    Ff, Fr = axle_forces_from_measurements(ay, r_dot, delta, mp.mass, mp.yaw_inertia,  # noqa: N806
                                           mp.a, mp.b)
    return ca.Function("axle_forces", [ay, r_dot, delta, p], [Ff, Fr],
                       ["ay", "r_dot", "delta", "p"], ["Ff", "Fr"])
