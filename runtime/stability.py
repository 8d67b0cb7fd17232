"""RK4 sub-step count of the estimator from the fastest pole of its continuous part.

The observer error dynamics ``A - L C`` (Eq. 9) are evaluated with CasADi
Jacobians on a grid of operating points (normalised slip angles, mu, speed) for
the gains in use; the state-variable and low-pass filters add their own poles.
``n_sub = ceil(|lambda|_max dt / margin)`` keeps every ``|lambda dt_sub|`` inside
RK4's stability region (|lambda dt| < 2.78 on the real axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from frictionlab.design.observer import l1_expression
from frictionlab.models.brush import slip_angle_at_saturation
from frictionlab.models.parameters import ObserverGains, VehicleParameters
from frictionlab.runtime.lateral_model import WheelInputs, lateral_model, wheel_loads
from frictionlab.runtime.settings import EstimatorSettings


@dataclass(frozen=True)
class SubStepChoice:
    """The RK4 sub-step decision, recorded in the build manifest.

    Attributes
    ----------
    lambda_max : largest |eigenvalue| over the grid and the filters [1/s]
    lambda_observer : largest |eigenvalue| of A - L C over the grid [1/s]
    n_sub : sub-steps per sample at the nominal rate
    dt_nominal : 1 / rate [s]
    dt_max : largest sample interval for which the choice stays stable [s]
    grid_points : operating points evaluated
    """

    lambda_max: float
    lambda_observer: float
    n_sub: int
    dt_nominal: float
    dt_max: float
    grid_points: int


def observer_poles(veh: VehicleParameters, gains: ObserverGains, settings: EstimatorSettings,
                   n_alpha: int = 15, n_mu: int = 8, speeds=(5.0, 10.0, 20.0, 40.0)) -> np.ndarray:
    """|eigenvalues| of ``A - L C`` (Eq. 9) on a grid of operating points [1/s]."""
    x, th, vx, r = (ca.SX.sym(n) for n in ("x", "th", "vx", "r"))
    loads = wheel_loads(veh, 0.0, 0.0, False)
    f, h = lateral_model(x, th, vx, r, 0.0, 0.0, WheelInputs((0.0,) * 4, loads), veh)
    z = ca.vertcat(x, th)
    C = ca.jacobian(h, z)  # noqa: N806
    A = ca.vertcat(ca.jacobian(f, z), ca.DM.zeros(1, 2))  # noqa: N806
    fx = ca.jacobian(f, x)
    L = ca.vertcat(ca.horzcat(l1_expression(gains.l1_form, gains.k1, C[0, 0], fx),  # noqa: N806
                              gains.k2 * C[1, 0]),
                   ca.horzcat(gains.k3 * C[0, 1], gains.k4 * C[1, 1]))
    M = A - ca.mtimes(L, C)  # noqa: N806
    fn = ca.Function("closed_loop", [x, th, vx, r], [ca.reshape(M, 4, 1)])
    pts = []
    for mu in np.linspace(max(settings.mu_min, 0.1), settings.mu_max, n_mu):
        sl_f = float(slip_angle_at_saturation(mu, veh.Fz_front, veh.tire.cp, veh.tire.l))
        sl_r = float(slip_angle_at_saturation(mu, veh.Fz_rear, veh.tire.cp, veh.tire.l))
        for af in np.linspace(-0.95, 0.95, n_alpha) * sl_f:
            for ar in np.linspace(-0.95, 0.95, n_alpha) * sl_r:
                for v in speeds:
                    pts.append((af, mu, v, (af - ar) * v / veh.wheelbase))
    P = np.asarray(pts).T  # noqa: N806
    m = np.asarray(fn.map(P.shape[1])(P[0:1], P[1:2], P[2:3], P[3:4]))
    mats = m.T.reshape(-1, 2, 2, order="F")
    return np.abs(np.linalg.eigvals(mats)).ravel()


def choose_substeps(veh: VehicleParameters, gains: ObserverGains,
                    settings: EstimatorSettings) -> SubStepChoice:
    """Sub-steps per sample so that ``|lambda_max| dt_sub <= settings.rk4_margin``."""
    lam_obs = float(np.max(observer_poles(veh, gains, settings)))
    wn = 2.0 * math.pi * settings.filter_bandwidth
    filters = [wn, 2.0 * math.pi * settings.moment_filter, 2.0 * math.pi * settings.slip_filter]
    lam = max([lam_obs, *filters])
    dt = 1.0 / settings.rate
    n_sub = max(1, math.ceil(lam * dt / settings.rk4_margin))
    n_grid = 8 * 15 * 15 * 4
    return SubStepChoice(lam, lam_obs, n_sub, dt, n_sub * settings.rk4_margin / lam, n_grid)
