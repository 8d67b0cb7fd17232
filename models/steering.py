"""Steering system and the aligning-moment "sensor" (Eq. 5).

Reading of Eq. 5 (EQUATIONS.md section 3), referred to the kingpin axis::

    J_eff ddelta + b_eff ddelta_dt + k delta
        = tau_s + tau_m + tau_a_tot - tau_fx - tau_f sgn(ddelta_dt)

with ``tau_a_tot`` the front-axle aligning moment in the steer-left-positive
sense (negative in a steady left turn: it restores the wheels).
"""

from __future__ import annotations

from frictionlab.models.casadi_ops import smooth_sign

COULOMB_WIDTH = 1e-2
"""Default width [rad/s] of the smooth sign used for Coulomb friction."""


def steering_acceleration(delta, delta_dot, tau_s, tau_m, tau_a_tot, J_eff, b_eff, k,  # noqa: N803
                          tau_f=0.0, tau_fx=0.0, coulomb_width=COULOMB_WIDTH):
    """Steer angular acceleration ``d^2 delta / dt^2`` [rad/s^2] (Eq. 5).

    Parameters
    ----------
    delta, delta_dot : steer angle [rad] and rate [rad/s]
    tau_s, tau_m : driver and assist torques at the kingpin [N m]
    tau_a_tot : front-axle aligning moment [N m]
    J_eff, b_eff, k : inertia [kg m^2], damping [N m s/rad], jack-up stiffness [N m/rad]
    tau_f : Coulomb friction torque [N m]
    tau_fx : moment of the longitudinal forces about the kingpin [N m]
    coulomb_width : width of ``tanh`` replacing ``sgn`` [rad/s]; 0 for the exact sign
    """
    friction = tau_f * smooth_sign(delta_dot, coulomb_width)
    return (tau_s + tau_m + tau_a_tot - tau_fx - friction
            - b_eff * delta_dot - k * delta) / J_eff


def aligning_moment_sensor(delta, delta_dot, delta_ddot, tau_s, tau_m, J_eff, b_eff, k,  # noqa: N803
                           tau_f=0.0, tau_fx=0.0, coulomb_width=COULOMB_WIDTH):
    """Front-axle aligning moment from steering signals ``tau_a_tot`` [N m] (Eq. 5 solved).

    ``tau_a_tot = J_eff ddelta + b_eff delta_dot + k delta - tau_s - tau_m
    + tau_fx + tau_f sgn(delta_dot)``.  This is the measurement ``y2`` of the
    observer (Eq. 20) and has the sign of the log channel ``tau_a_ref``.
    """
    friction = tau_f * smooth_sign(delta_dot, coulomb_width)
    return (J_eff * delta_ddot + b_eff * delta_dot + k * delta
            - tau_s - tau_m + tau_fx + friction)
