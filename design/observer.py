"""Augmented slip-angle / friction observer (Eqs. 8-10, 16, 20-21) as CasADi Functions.

The plant is :func:`frictionlab.models.functions.slip_friction_plant_function`
(Eq. 20): ``x = alpha_f`` [rad], ``theta = mu`` [-], ``u = (vx, r, delta, delta_dot)``
[m/s, rad/s, rad, rad/s], ``h = (Fyf + Fyr, tau_a_tot)`` [N, N m].  Augmented state
``z = (alpha_f, mu)``, ``F = (f, 0)``, ``H = h``.  Every partial derivative --
``A = dF/dz``, ``C = dH/dz`` and the gain family of Eq. 16 -- is obtained with
:func:`casadi.jacobian`; nothing is derived by hand.

Gain vector ``g = (p1, k1, k2, k3, k4)`` (all > 0), ``P = diag(p1, 1)`` and (Eq. 16)::

    L = [[l1, l2], [l3, l4]],  l2 = k2 dh2/dx,  l3 = k3 dh1/dtheta,  l4 = k4 dh2/dtheta

with ``l1`` read as one of :data:`frictionlab.models.parameters.L1_FORMS`
(EQUATIONS.md section 4): ``plain`` ``k1 h1x``; ``ratio`` ``k1 (h1x + fx/h1x)``;
``split`` ``k1 h1x + fx/h1x``; ``product`` ``k1 (h1x - fx h1x)``.

The gain itself (the readings of ``l1`` and the guard of ``fx / h1x``) is
:func:`frictionlab.models.observer_gain.observer_gain_matrix`, shared with the runtime.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from frictionlab.models.functions import slip_friction_plant_function, symbolic_parameters
from frictionlab.models.observer_gain import (  # noqa: F401 - re-exported for the design API
    H1X_FLOOR,
    check_l1_form,
    guarded_ratio,
    l1_expression,
    observer_gain_matrix,
)
from frictionlab.models.parameters import L1_FORMS, ModelParameters  # noqa: F401

N_P = len(ModelParameters.names())
"""Length of the flat parameter vector ``p`` (order of ``ModelParameters.names()``)."""

GAIN_NAMES = ("p1", "k1", "k2", "k3", "k4")
"""Order of the gain vector ``g`` (Eq. 16)."""

UNCERTAINTY_NAMES = ("cp_scale", "mu_scale", "mass_scale")
"""Order of the uncertainty vector ``s`` of a plant member (see :func:`true_plant`)."""

_P_INDEX = {n: i for i, n in enumerate(ModelParameters.names())}


@dataclass(frozen=True)
class ObserverFunctions:
    """The named CasADi Functions of the augmented observer (one ``l1_form``).

    Attributes
    ----------
    plant : casadi.Function
        ``(z[2], u[4], p[N_P]) -> (F[2], H[2])`` nominal augmented plant (Eq. 20).
    jacobians : casadi.Function
        ``(z, u, p) -> (A[2x2], C[2x2])``, ``A = dF/dz``, ``C = dH/dz`` (Eq. 9).
    gain : casadi.Function
        ``(z_hat, u, p, g[5]) -> L[2x2]`` (Eq. 16).
    lyapunov_q : casadi.Function
        ``(z_hat, u, p, g) -> Q[2x2]``, ``Q = -(A-LC)'P - P(A-LC)`` at ``z_hat`` (Eq. 10).
    observer_rhs : casadi.Function
        ``(z_hat, u, y[2], p, g) -> dz_hat/dt`` (Eq. 8 / 21).
    true_plant : casadi.Function
        ``(z, u, p, s[3]) -> (F[2], Y[2])`` a member of the uncertain plant (Eq. 13).
    error_dynamics : casadi.Function
        ``(z, e, u, p, g, s) -> (e_dot[2], V_dot, ePe)``: true nonlinear error dynamics
        ``e_dot = F~(z) - F(z_hat) - L(z_hat)(Y~(z) - H(z_hat))``, ``z_hat = z - e``,
        ``V_dot = 2 e'P e_dot`` [1/s in units of V] (Eq. 9-10, 14).
    l1_form : str
    """

    plant: ca.Function
    jacobians: ca.Function
    gain: ca.Function
    lyapunov_q: ca.Function
    observer_rhs: ca.Function
    true_plant: ca.Function
    error_dynamics: ca.Function
    l1_form: str


def _scaled_parameters(p, s):
    """``p`` with cp and the mass scaled by the uncertainty member ``s``."""
    parts = [p[i] for i in range(N_P)]
    parts[_P_INDEX["cp"]] = p[_P_INDEX["cp"]] * s[0]
    parts[_P_INDEX["mass"]] = p[_P_INDEX["mass"]] * s[2]
    return ca.vertcat(*parts)


def build_observer(l1_form: str = "plain") -> ObserverFunctions:
    """Build the observer Functions of Eqs. 8-10, 16, 20-21 for one ``l1_form``.

    Parameters
    ----------
    l1_form : str
        Reading of ``l1`` (:data:`L1_FORMS`); default ``plain`` (EQUATIONS.md sec. 4).

    Returns
    -------
    ObserverFunctions

    Raises
    ------
    UserInputError
        Unknown ``l1_form``.
    """
    check_l1_form(l1_form)
    plant0 = slip_friction_plant_function()
    z = ca.SX.sym("z", 2)
    u = ca.SX.sym("u", 4)
    _, p = symbolic_parameters()
    g = ca.SX.sym("g", 5)
    s = ca.SX.sym("s", 3)
    y = ca.SX.sym("y", 2)
    e = ca.SX.sym("e", 2)

    f, h = plant0(z[0], z[1], u, p)
    F = ca.vertcat(f, 0)  # noqa: N806 - paper symbol
    plant = ca.Function("aug_plant", [z, u, p], [F, h], ["z", "u", "p"], ["F", "H"])
    A = ca.jacobian(F, z)  # noqa: N806
    C = ca.jacobian(h, z)  # noqa: N806
    jac = ca.Function("aug_jacobians", [z, u, p], [A, C], ["z", "u", "p"], ["A", "C"])

    p1, k1, k2, k3, k4 = (g[i] for i in range(5))
    fx = A[0, 0]
    L = observer_gain_matrix(l1_form, k1, k2, k3, k4, C, fx)  # noqa: N806
    gain = ca.Function("observer_gain", [z, u, p, g], [L], ["z_hat", "u", "p", "g"], ["L"])
    P = ca.diag(ca.vertcat(p1, 1))  # noqa: N806
    M = A - L @ C  # noqa: N806
    Q = -(M.T @ P) - P @ M  # noqa: N806
    lyap = ca.Function("lyapunov_q", [z, u, p, g], [Q], ["z_hat", "u", "p", "g"], ["Q"])
    zdot = F + L @ (y - h)
    rhs = ca.Function("observer_rhs", [z, u, y, p, g], [zdot],
                      ["z_hat", "u", "y", "p", "g"], ["z_hat_dot"])

    # A member of the uncertain plant (Eq. 13): scaled cp and mass, scaled mu-curve.
    p_true = _scaled_parameters(p, s)
    f_t, h_t = plant0(z[0], s[1] * z[1], u, p_true)
    y_t = ca.vertcat(h_t[0] / s[2], h_t[1])  # m_nom a_y = (m_nom / m_true)(Fyf + Fyr)
    true_plant = ca.Function("true_plant", [z, u, p, s], [ca.vertcat(f_t, 0), y_t],
                             ["z", "u", "p", "s"], ["F", "Y"])

    z_hat = z - e
    F_hat, H_hat = plant(z_hat, u, p)  # noqa: N806
    L_hat = gain(z_hat, u, p, g)  # noqa: N806
    F_t, Y_t = true_plant(z, u, p, s)  # noqa: N806
    e_dot = F_t - F_hat - L_hat @ (Y_t - H_hat)
    v_dot = 2.0 * (e.T @ P @ e_dot)
    epe = e.T @ P @ e
    err = ca.Function("error_dynamics", [z, e, u, p, g, s], [e_dot, v_dot, epe],
                      ["z", "e", "u", "p", "g", "s"], ["e_dot", "V_dot", "ePe"])
    return ObserverFunctions(plant=plant, jacobians=jac, gain=gain, lyapunov_q=lyap,
                             observer_rhs=rhs, true_plant=true_plant, error_dynamics=err,
                             l1_form=l1_form)
