"""Joint validation of the identified model on a held-back transient (Fig. 17 analogue).

The bicycle model (Eqs. 1-2) with the identified Brush tires (Eq. 4) and the
identified steering system (Eq. 5) is simulated *together*, driven only by the
measured driver + assist torque and speed: the steer angle results from the torque
balance with the model's own aligning moment, the yaw rate and lateral acceleration
from the tire forces at the model's slip angles.  Nothing measured about the lateral
motion enters the simulation, so the fit tests the combination of every identified
tire and steering parameter.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from frictionlab.identification.common import rms
from frictionlab.models.brush import brush_pure_slip
from frictionlab.models.integration import rk4
from frictionlab.models.parameters import VehicleParameters
from frictionlab.models.steering import steering_acceleration
from frictionlab.models.vehicle import bicycle_dynamics, slip_angles


def _rhs(veh: VehicleParameters, mu: float, coulomb_width: float) -> ca.Function:
    x = ca.SX.sym("x", 4)  # vy, r, delta, delta_dot
    u = ca.SX.sym("u", 2)  # vx, tau_s + tau_m
    vy, r, d, dd = ca.vertsplit(x)
    vx, tau = u[0], u[1]
    a_f, a_r = slip_angles(vy, r, vx, d, veh.a, veh.b)
    fyf, taf = brush_pure_slip(a_f, mu, veh.Fz_front, veh.tire.cp, veh.tire.l)
    fyr, _ = brush_pure_slip(a_r, mu, veh.Fz_rear, veh.tire.cp, veh.tire.l)
    Fyf, Fyr = 2.0 * fyf * ca.cos(d), 2.0 * fyr  # noqa: N806
    vy_dot, r_dot = bicycle_dynamics(vy, r, vx, Fyf, Fyr, veh.mass, veh.yaw_inertia, veh.a,
                                     veh.b)
    st = veh.steering
    ddd = steering_acceleration(d, dd, tau, 0.0, 2.0 * taf, st.J_eff, st.b_eff, st.k,
                                tau_f=st.coulomb_friction, coulomb_width=coulomb_width)
    ay = (Fyf + Fyr) / veh.mass
    return ca.Function("validation_rhs", [x, u], [ca.vertcat(vy_dot, r_dot, dd, ddd), ay])


def _fit(sim: np.ndarray, meas: np.ndarray) -> float:
    """Normalised fit ``100 (1 - |sim - meas| / |meas - mean(meas)|)`` [%]."""
    return float(100.0 * (1.0 - np.linalg.norm(sim - meas)
                          / max(np.linalg.norm(meas - meas.mean()), 1e-12)))


def simulate_vehicle(veh: VehicleParameters, mu: float, t: np.ndarray, vx: np.ndarray,
                     tau_drv: np.ndarray, x0: np.ndarray, coulomb_width: float,
                     substeps: int = 4) -> dict[str, np.ndarray]:
    """RK4 simulation of vehicle + tires + steering from the driver torque [N m] and speed.

    Returns the simulated ``delta`` [rad], ``r`` [rad/s] and ``ay`` [m/s^2].
    """
    f = _rhs(veh, mu, coulomb_width)
    step_h = ca.SX.sym("h")
    xs, us = ca.SX.sym("x", 4), ca.SX.sym("u", 2)
    z = rk4(lambda x: f(x, us)[0], xs, substeps * step_h, substeps)
    step = ca.Function("step", [xs, us, step_h], [z])
    n = len(t)
    dt = np.diff(t)
    roll = step.mapaccum(n - 1)
    U = np.vstack([vx[:-1], tau_drv[:-1]])  # noqa: N806 - zero-order hold
    X = np.hstack([x0[:, None], np.asarray(roll(x0, U, dt / substeps))])  # noqa: N806
    ay = np.asarray(f.map(n)(X, np.vstack([vx, tau_drv]))[1]).ravel()
    return {"delta": X[2], "r": X[1], "ay": ay}


def validate_vehicle(lg, sl: slice, veh: VehicleParameters, mu: float,
                     coulomb_width: float) -> dict:
    """Joint simulation on ``lg[sl]`` and its fit to the measured delta, r and ay."""
    t = np.asarray(lg["t"])[sl]
    vx = np.asarray(lg["vx"])[sl]
    tau = (np.asarray(lg["tau_s"]) + np.asarray(lg["tau_m"]))[sl]
    meas = {k: np.asarray(lg[k])[sl] for k in ("delta", "r", "ay")}
    vy0 = float(np.asarray(lg["vy_ref"])[sl][0]) if "vy_ref" in lg else 0.0
    dd0 = float(np.asarray(lg["delta_dot"])[sl][0]) if "delta_dot" in lg else 0.0
    x0 = np.array([vy0, meas["r"][0], meas["delta"][0], dd0])
    sim = simulate_vehicle(veh, mu, t, vx, tau, x0, coulomb_width)
    return {"mu": mu,
            "fit_percent": {k: _fit(sim[k], meas[k]) for k in meas},
            "rms_error": {k: rms(sim[k] - meas[k]) for k in meas},
            "plot": {"t": t, **{f"{k}_meas": meas[k] for k in meas},
                     **{f"{k}_sim": sim[k] for k in sim}}}
